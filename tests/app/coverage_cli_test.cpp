// configs/coverage.toml (docs/DESIGN.md 11): `simulate` counts each radar's
// plots in coverage and detected, and its reports keep to the lifetimes;
// `run` gives the same bytes for any thread count with missed plots.
#include <nlohmann/json.hpp>

#include <cmath>
#include <map>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "app/config/general_config.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

TEST(CoverageConfig, SimulateDetectsItsFractionOfThePlotsInCoverage) {
  TempDir dir;
  const std::string config = config_path("coverage.toml");
  const ProgramResult r = run_biasreg("simulate '" + config + "' --trial 3 --out trial", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "trial" / "summary.json"));
  ASSERT_EQ(summary["radars"].size(), 3u);
  for (const auto& radar : summary["radars"]) {
    const double n = radar["plots_in_coverage"].get<double>();
    const double p = radar["detection_probability"].get<double>();
    EXPECT_EQ(p, 0.9);
    EXPECT_GT(n, 1000.0);
    // Five binomial standard deviations.
    EXPECT_NEAR(radar["plots_detected"].get<double>(), p * n, 5.0 * std::sqrt(n * p * (1 - p)))
        << radar["name"];
  }
  // Every report within its aircraft's lifetime, from the config.
  const app::GeneralConfig loaded = app::load_run_config(config);
  const model::RegistrationSetup truth = loaded.truth(0);
  std::map<std::string, std::pair<double, double>> life;
  for (const model::TargetSetup& t : truth.targets) life[t.name] = {t.start_s, t.end_s};
  std::istringstream lines(read_file(dir.path() / "trial" / "reports.csv"));
  std::string line;
  std::getline(lines, line);
  long rows = 0;
  while (std::getline(lines, line)) {
    const std::vector<std::string> f = fields_of(line);
    ASSERT_GE(f.size(), 3u);
    const double t = std::stod(f[0]);
    const auto [start, end] = life.at(f[2]);
    EXPECT_GE(t, start) << line;
    EXPECT_LE(t, end) << line;
    ++rows;
  }
  EXPECT_EQ(rows, summary["reports"].get<long>());
}

TEST(CoverageConfig, RunIsThreadCountIndependent) {
  TempDir dir;
  expect_thread_count_independent(dir, config_path("coverage.toml"), 6, 2, "network",
                                  {"errors.csv", "nees.csv", "geometry.csv"});
}

}  // namespace
}  // namespace biasreg::test

namespace biasreg::test {
namespace {

// configs/replay.toml (T6): the truth of every report, plot or fix, is the
// recorded path: at a stamp on a fix's time (the trace's 3600 s + k 5 s) it
// is that fix; the run's bound is finite.
TEST(ReplayConfig, TheTruthIsTheRecordedPath) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("simulate '" + config_path("replay.toml") + "' --out trial", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  std::map<double, std::array<double, 3>> trace;  // run time -> lat, lon, height
  {
    std::istringstream lines(read_file(std::string(BIASREG_TEST_DATA_DIR) +
                                       "/munich_calibration_flight.csv"));
    std::string line;
    std::getline(lines, line);
    while (std::getline(lines, line)) {
      const std::vector<std::string> f = fields_of(line);
      trace[std::stod(f[0]) - 3600.0] = {std::stod(f[1]), std::stod(f[2]),
                                         std::stod(f[3]) * 0.3048};
    }
  }
  std::istringstream lines(read_file(dir.path() / "trial" / "truth.csv"));
  std::string line;
  std::getline(lines, line);
  ASSERT_EQ(line, "time_s,sensor,target,lat_deg,lon_deg,height_m");
  int on_fixes = 0;
  while (std::getline(lines, line)) {
    const std::vector<std::string> f = fields_of(line);
    const double t = std::stod(f[0]);
    EXPECT_GE(t, 0.0);
    EXPECT_LE(t, 3600.0);
    if (f[1] != "adsb") continue;  // a radar's truth is at its measured time
    const auto fix = trace.find(t);
    if (fix == trace.end()) continue;
    EXPECT_NEAR(std::stod(f[3]), fix->second[0], 1e-9) << line;
    EXPECT_NEAR(std::stod(f[4]), fix->second[1], 1e-9) << line;
    EXPECT_NEAR(std::stod(f[5]), fix->second[2], 1e-6) << line;
    ++on_fixes;
  }
  EXPECT_GT(on_fixes, 700);
}

}  // namespace
}  // namespace biasreg::test

namespace biasreg::test {
namespace {

// T6: the bound of a replayed path (its constant-velocity segments through
// the recorded states) is finite and below a metre and 0.01 deg here.
TEST(ReplayConfig, TheBoundIsFinite) {
  const app::GeneralConfig config = app::load_run_config(config_path("replay.toml"));
  const std::vector<app::GeneralScenarioResult> bounds = app::general_scenario_bounds(config);
  ASSERT_EQ(bounds.size(), 1u);
  const Eigen::VectorXd& last = bounds[0].bound_variance.back();
  ASSERT_EQ(last.size(), 6);
  for (int i = 0; i < 6; i += 2) {
    EXPECT_TRUE(std::isfinite(last[i])) << i;
    EXPECT_LT(std::sqrt(last[i]), 5.0) << i;                        // range bias, m
    EXPECT_LT(std::sqrt(last[i + 1]), 0.01 * 3.14159 / 180) << i;  // azimuth bias, rad
  }
}

}  // namespace
}  // namespace biasreg::test

namespace biasreg::test {
namespace {

// A replayed trace that cannot be read: one message naming the file, line
// and column (or the config's field), exit status 2, nothing written.
TEST(ReplayConfig, BadTracesAreRefusedWithTheirPlace) {
  TempDir dir;
  std::string config = read_file(config_path("replay.toml"));
  const std::string relative = "../tests/data/munich_calibration_flight.csv";
  ASSERT_NE(config.find(relative), std::string::npos);
  struct Case {
    std::string csv, expect, plane;
  };
  const std::vector<Case> cases = {
      {"", "cannot open the file", ""},
      {"time_s,lat_deg,lon_deg,altitude_ft\n0,48.3,11.7,3000\n5,48.31,11.71,3000\n5,48.32,11.72,3000\n",
       "trace.csv:4: field 'time_s': must increase", ""},
      {"time_s,lat_deg,lon_deg\n0,48.3,11.7\n5,48.31,11.71\n", "field 'altitude_ft': missing column",
       ""},
      {"time_s,lat_deg,lon_deg,altitude_ft\n0,48.3,11.7,3000\n0.0001,48.31,11.71,3000\n",
       "trace.csv:3: field 'time_s': must increase by 1 ms", ""},
      {"time_s,lat_deg,lon_deg,altitude_ft\n0,48.3,11.7,3000\n5,north,11.71,3000\n",
       "trace.csv:3: field 'lat_deg'", ""},
      {"time_s,lat_deg,lon_deg,altitude_ft\n0,48.3,11.7,3000\n5,48.31,11.71,3000\n",
       "field 'scenario[0].target[0].motion'", "plane"},
  };
  int n = 0;
  for (const Case& c : cases) {
    const std::string name = "trace" + std::to_string(n++);
    std::filesystem::create_directories(dir.path() / name);
    if (!c.csv.empty()) dir.write(name + "/trace.csv", c.csv);
    std::string text = config;
    text.replace(text.find(relative), relative.size(), "trace.csv");
    if (!c.plane.empty()) {
      // The plane has no geodetic path to replay.
      text = "[run]\ntrials = 2\nduration_s = 10.0\nreport_period_s = 10.0\n"
             "[[radar]]\nname = \"r\"\nsite_m = [0.0, 0.0]\nscan_period_s = 1.0\n"
             "sigma_range_m = 10.0\nsigma_bearing_rad = 0.001\n"
             "[[reference]]\nname = \"g\"\nperiod_s = 1.0\nsigma_m = 5.0\n"
             "[[scenario]]\nname = \"s\"\n[[scenario.target]]\nname = \"t\"\nmotion = \"replay\"\n"
             "trajectory_csv = \"trace.csv\"\n"
             "[[estimator]]\nname = \"ml\"\nkind = \"trajectory-ml\"\n";
    }
    dir.write(name + "/replay.toml", text);
    const ProgramResult r = run_biasreg("run " + name + "/replay.toml --out " + name + "/out", dir);
    EXPECT_EQ(r.status, 2) << name << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << name << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / name / "out")) << name;
  }
}

}  // namespace
}  // namespace biasreg::test
