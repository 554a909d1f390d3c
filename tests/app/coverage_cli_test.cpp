// configs/coverage.toml (docs/DESIGN.md 11): `simulate` counts each radar's
// plots in coverage and detected, and its reports keep to the lifetimes;
// `run` gives the same bytes for any thread count with missed plots.
#include <nlohmann/json.hpp>

#include <cmath>
#include <map>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "app/config/general_config.hpp"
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
  const std::string args = "run '" + config_path("coverage.toml") + "' --trials 6 --out ";
  const ProgramResult one = run_biasreg(args + "one --threads 1", dir);
  ASSERT_EQ(one.status, 0) << one.err;
  const ProgramResult two = run_biasreg(args + "two --threads 2", dir);
  ASSERT_EQ(two.status, 0) << two.err;
  EXPECT_EQ(untimed_summary(read_file(dir.path() / "one" / "summary.json")),
            untimed_summary(read_file(dir.path() / "two" / "summary.json")));
  for (const char* file : {"errors.csv", "nees.csv"}) {
    const std::string a = read_file(dir.path() / "one" / "network" / file);
    EXPECT_FALSE(a.empty()) << file;
    EXPECT_EQ(a, read_file(dir.path() / "two" / "network" / file)) << file;
  }
}

}  // namespace
}  // namespace biasreg::test
