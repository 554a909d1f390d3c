// The general model through the real program (DESIGN 8): `biasreg run` on
// general configs, `biasreg estimate --config --input`, and their bad inputs.
#include <fmt/format.h>

#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <tuple>

#include "app/app_test_helpers.hpp"
#include "app/config/estimator_spec.hpp"
#include "app/io/observation_csv.hpp"
#include "app/io/report_csv.hpp"
#include "app/io/run_output.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "estimators/registration_bound.hpp"
#include "estimators/trajectory_ml.hpp"
#include "registration_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

// configs/atc.toml: every output file, the per-parameter summary against G4,
// byte-identical results for 1 and 2 threads.
TEST(GeneralRun, AtcConfigWritesItsOutputs) {
  TempDir dir;
  // 70 trials: more than one block of 64, spread over 1 and 3 threads.
  expect_thread_count_independent(dir, config_path("atc.toml"), 70, 3, "atc",
                                  {"errors.csv", "nees.csv", "geometry.csv"});
  if (HasFatalFailure()) return;
  EXPECT_EQ(read_file(dir.path() / "one" / "atc" / "errors.csv").substr(0, 59),
            "time_s,estimator,radar,parameter,rmse,mean_error,crlb_sqrt\n");
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "one" / "summary.json"));
  const auto& ml = summary["scenarios"][0]["estimators"]["ml"];
  ASSERT_EQ(ml["parameters"].size(), 8u);
  for (const auto& p : ml["parameters"]) {
    for (const char* key : {"radar", "parameter", "truth", "final_rmse", "final_mean_error",
                            "final_crlb_sqrt", "final_efficiency"}) {
      EXPECT_TRUE(p.contains(key)) << key;
    }
    // 70 trials: RMSE^2/G4 ~ chi2(70)/70, 1e-4 quantiles 0.37 and 1.63.
    EXPECT_GT(p["final_efficiency"].get<double>(), 0.61) << p["parameter"];
    EXPECT_LT(p["final_efficiency"].get<double>(), 1.28) << p["parameter"];
  }
  EXPECT_EQ(ml["converged_fraction"].get<double>(), 1.0);
}

// The paper form keeps its files and gains errors.csv and nees.csv, and the
// summary's per-parameter list (bound G4, the motion model known).
TEST(GeneralRun, PaperFormGainsParameterOutputs) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("run '" + config_path("quick.toml") + "' --trials 10 --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* file :
       {"rmse.csv", "moments.csv", "estimates.csv", "trajectory.csv", "errors.csv", "nees.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(dir.path() / "out" / "cv" / file)) << file;
  }
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  const auto& wnls = summary["scenarios"][1]["estimators"]["wnls"];
  ASSERT_EQ(wnls["parameters"].size(), 2u);
  EXPECT_EQ(wnls["parameters"][0]["parameter"], "range_bias");
  EXPECT_NEAR(wnls["parameters"][0]["final_crlb_sqrt"].get<double>(), 1.41110, 1e-5);
  EXPECT_TRUE(wnls.contains("final_nees"));
}

// With one step the moving targets' bound is infinite (the motion is not yet
// determined): the summary says null, never a number.
// An infinite bound (no information on a bias at the last evaluation: the
// load refuses that for a run's config, so it is put into the results
// here) is null in summary.json, never a number.
TEST(GeneralRun, InfiniteBoundIsNullInTheSummary) {
  TempDir dir;
  std::string text = read_file(config_path("quick.toml"));
  const auto at = text.find("trials = 100");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 12, "trials = 4");
  const app::GeneralConfig config = app::load_run_config(dir.write("one.toml", text));
  app::RunOptions options;
  options.threads = 1;
  std::vector<app::GeneralScenarioResult> results = app::run_general_monte_carlo(config, options);
  results[1].bound_variance.back()[0] = std::numeric_limits<double>::infinity();
  const auto summary = app::run_summary(config, results, 1.0);
  const auto& p = summary["scenarios"][1]["estimators"]["wnls"]["parameters"][0];
  EXPECT_TRUE(p["final_crlb_sqrt"].is_null());
  EXPECT_TRUE(p["final_efficiency"].is_null());
  const auto& q = summary["scenarios"][1]["estimators"]["wnls"]["parameters"][1];
  EXPECT_TRUE(q["final_crlb_sqrt"].is_number());
}

struct BadGeneral {
  const char* name;
  std::string from, to;  // substitution in configs/atc.toml
  std::string expect;
};
void PrintTo(const BadGeneral& c, std::ostream* os) { *os << c.name; }
class GeneralBadConfig : public ::testing::TestWithParam<BadGeneral> {};

TEST_P(GeneralBadConfig, ExitsTwoBeforeAnyTrial) {
  const BadGeneral c = GetParam();
  TempDir dir;
  std::string text = read_file(config_path("atc.toml"));
  const auto at = text.find(c.from);
  ASSERT_NE(at, std::string::npos) << c.from;
  text.replace(at, c.from.size(), c.to);
  const std::string path = dir.write("bad.toml", text);
  const ProgramResult r = run_biasreg("run '" + path + "' --out out", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.toml:"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, GeneralBadConfig,
    ::testing::Values(
        BadGeneral{"period_not_dividing", "report_period_s = 40.0", "report_period_s = 70.0",
                   "field 'run.report_period_s'"},
        BadGeneral{"unknown_bias", "\"range_gain\", \"time_bias\"]\n\n[[radar]]",
                   "\"gain\"]\n\n[[radar]]", "unknown parameter 'gain'"},
        BadGeneral{"unknown_reference_target", "targets = [\"a1\", \"a2\", \"a3\"]",
                   "targets = [\"a1\", \"zz\"]", "unknown target 'zz'"},
        BadGeneral{"paper_estimator", "kind = \"trajectory-ml\"", "kind = \"wnls\"",
                   "field 'estimator[0].kind'"},
        // docs/DESIGN.md T1-T4: coverage and lifetimes.
        BadGeneral{"elevation_in_the_plane", "scan_phase_s = 0.5",
                   "scan_phase_s = 0.5\nmin_elevation_deg = 1.0", "field 'radar[1].min_elevation_deg'"},
        BadGeneral{"detection_probability_zero", "scan_phase_s = 0.5",
                   "scan_phase_s = 0.5\ndetection_probability = 0.0",
                   "field 'radar[1].detection_probability'"},
        BadGeneral{"detection_probability_above_one", "scan_phase_s = 0.5",
                   "scan_phase_s = 0.5\ndetection_probability = 1.5",
                   "field 'radar[1].detection_probability'"},
        BadGeneral{"max_range_negative", "scan_phase_s = 0.5",
                   "scan_phase_s = 0.5\nmax_range_m = -5.0", "field 'radar[1].max_range_m'"},
        BadGeneral{"never_reported", "name = \"a2\"",
                   "name = \"a2\"\nstart_s = 5000.0\nend_s = 6000.0",
                   "field 'scenario[0].target[1]': target 'a2' has no report"},
        BadGeneral{"segment_too_short", "kind = \"trajectory-ml\"",
                   "kind = \"trajectory-ml\"\nsegment_s = 0.5", "field 'estimator[0].segment_s'"},
        BadGeneral{"end_before_start", "name = \"a2\"",
                   "name = \"a2\"\nstart_s = 100.0\nend_s = 50.0",
                   "field 'scenario[0].target[1].end_s'"},
        BadGeneral{"missing_site", "site_m = [20000.0, -3000.0]\n", "", "radar[1].site_m"},
        BadGeneral{"unknown_key", "scan_phase_s = 0.5", "scan_phaze_s = 0.5",
                   "field 'radar[1].scan_phaze_s': unknown key"},
        BadGeneral{"duplicate_sensor", "name = \"east\"", "name = \"west\"",
                   "duplicate sensor name 'west'"},
        BadGeneral{"too_many_reports", "scan_period_s = 4.0", "scan_period_s = 1e-5",
                   "reports per trial (at most 1e+07)"},
        BadGeneral{"huge_reference_sigma", "sigma_m = 12.0", "sigma_m = 1e300",
                   "field 'reference[0].sigma_m': must be between 1e-9 and 1e6 m"},
        // 1e-300 made the whitened residuals overflow: null bounds in summary.json.
        BadGeneral{"tiny_bearing_sigma", "sigma_bearing_rad = 0.001", "sigma_bearing_rad = 1e-300",
                   "field 'radar[0].sigma_bearing_rad': must be between 1e-9 and 10 rad"},
        BadGeneral{"target_too_far", "position_m = [30000.0, 20000.0]",
                   "position_m = [3e7, 20000.0]", "the model needs 1 m to 1e7 m"},
        // Bad values among several read into one vector (a
        // radar's biases, a turn's speed, heading and rate): the
        // message, and no assertion while unwinding (debug builds).
        BadGeneral{"bias_not_a_number", "range_bias_m = 40.0", "range_bias_m = \"x\"",
                   "field 'radar[0].range_bias_m'"},
        BadGeneral{"turn_speed_not_a_number", "speed_mps = 200.0", "speed_mps = \"fast\"",
                   "field 'scenario[0].target[1].speed_mps'"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// DESIGN 8, last point: the paper's estimators run on the paper's case written
// in the general form (several targets pooled), next to trajectory-ml.
TEST(GeneralRun, PaperEstimatorsRunOnThePaperCase) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("run '" + config_path("paper_general.toml") + "' --trials 60 --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  for (const auto& scenario : summary["scenarios"]) {
    for (const char* name : {"ml", "polar-wls", "exact-ml", "wnls-posterior"}) {
      const auto& e = scenario["estimators"][name];
      EXPECT_EQ(e["converged_fraction"].get<double>(), 1.0) << name;
      for (const auto& p : e["parameters"]) {
        // 60 trials: RMSE^2/bound ~ chi2(60)/60, 1e-4 quantiles 0.32 and 1.68.
        EXPECT_GT(p["final_efficiency"].get<double>(), 0.57) << name << p["parameter"];
        EXPECT_LT(p["final_efficiency"].get<double>(), 1.30) << name << p["parameter"];
      }
    }
    // The Taylor baseline keeps its r dth^2 / 2 range error.
    EXPECT_GT(scenario["estimators"]["taylor"]["parameters"][0]["final_efficiency"].get<double>(),
              20.0);
  }
}

// Every registered estimator, of either model, on the paper's case in the
// general form (one target, so every paper-model estimator applies): results
// are byte-identical for 1 and 3 threads.
TEST(GeneralRun, EveryEstimatorIsThreadCountIndependent) {
  std::string config =
      "[run]\ntrials = 21\nduration_s = 49.0\nreport_period_s = 7.0\nseed = 5\n"
      "[[radar]]\nname = \"radar\"\nsite_m = [100.0, -200.0]\nscan_period_s = 1.0\n"
      "sigma_range_m = 1.0\nsigma_bearing_rad = 0.01\nrange_bias_m = 15.0\n"
      "bearing_bias_rad = 0.3\n"
      "[[reference]]\nname = \"gps\"\nperiod_s = 1.0\nsigma_m = 10.0\n"
      "[[scenario]]\nname = \"cv\"\n[[scenario.target]]\nname = \"cv\"\n"
      "motion = \"constant-velocity\"\nposition_m = [3000.0, 500.0]\n"
      "velocity_mps = [-40.0, 20.0]\n";
  int count = 0;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    config += fmt::format("[[estimator]]\nname = \"{0}\"\nkind = \"{0}\"\n", entry->name);
    ++count;
  }
  TempDir dir;
  dir.write("every.toml", config);
  const ProgramResult one = run_biasreg("run every.toml --out one --threads 1", dir);
  ASSERT_EQ(one.status, 0) << one.err;
  const ProgramResult three = run_biasreg("run every.toml --out three --threads 3", dir);
  ASSERT_EQ(three.status, 0) << three.err;
  EXPECT_EQ(untimed_summary(read_file(dir.path() / "one" / "summary.json")),
            untimed_summary(read_file(dir.path() / "three" / "summary.json")));
  for (const char* file : {"errors.csv", "nees.csv"}) {
    EXPECT_EQ(read_file(dir.path() / "one" / "cv" / file),
              read_file(dir.path() / "three" / "cv" / file))
        << file;
  }
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "one" / "summary.json"));
  EXPECT_EQ(summary["scenarios"][0]["estimators"].size(), static_cast<std::size_t>(count));
}

// An estimator is refused, before any trial, where its model does not apply.
TEST(GeneralRun, EstimatorsAreRefusedWhereTheyDoNotApply) {
  TempDir dir;
  struct Case {
    const char* config;
    std::string estimator;
    std::string expect;
  };
  for (const Case& c :
       {Case{"relative.toml", "polar-regression",
             "'polar-regression' does not apply: radar 'west' sees no target"},
        Case{"quick.toml", "trajectory-ml", "'trajectory-ml' solves the general model only"},
        Case{"quick.toml", "polar-regression",
             "'polar-regression' solves the general model only"}}) {
    std::string text = read_file(config_path(c.config));
    const auto at = text.find("kind = \"");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, text.find('\n', at) - at, "kind = \"" + c.estimator + "\"");
    const ProgramResult r = run_biasreg("run '" + dir.write("bad.toml", text) + "' --out out", dir);
    EXPECT_EQ(r.status, 2) << c.config << " " << c.estimator << ": " << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("field 'estimator[0].kind'"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
  }
}

// [sweep] in the general form: any numeric key by its path, a row per value,
// scenario, estimator and estimated parameter; bad paths and values refused.
TEST(GeneralRun, SweepOverATimeBiasWritesItsRows) {
  TempDir dir;
  std::string text = read_file(config_path("atc.toml"));
  text += "\n[sweep]\nparameter = \"radar[1].time_bias_s\"\nvalues = [0.0, 1.5]\n";
  const ProgramResult r =
      run_biasreg("run '" + dir.write("sweep.toml", text) + "' --trials 12 --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string csv = read_file(dir.path() / "out" / "sweep.csv");
  const std::string header =
      "value,scenario,estimator,radar,parameter,final_rmse,final_crlb_sqrt,efficiency,final_nees,"
      "seconds,converged_fraction,efficiency_converged,final_nees_converged\n";
  ASSERT_EQ(csv.substr(0, header.size()), header);
  // 2 values x 1 scenario x 4 estimators x 8 parameters.
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 2 * 4 * 8);
  EXPECT_NE(csv.find("\n1.5,atc,polar-regression,east,time_bias,"), std::string::npos);
  EXPECT_NE(csv.find("\n0,atc,ml,west,range_bias,"), std::string::npos);
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  EXPECT_EQ(summary["sweep"]["parameter"], "radar[1].time_bias_s");
  for (const auto& [path, values, expect] :
       {std::tuple<std::string, std::string, std::string>{"radar[7].time_bias_s", "[1.0]",
                                                          "there is no [[radar]] number 7"},
        {"radar[0].name", "[1.0]", "'radar[0].name' is not a numeric key"},
        {"scenario[0].target[1].speed_mps", "[-3.0]",
         "value -3 makes scenario[0].target[1].speed_mps wrong: must be >= 0"},
        {"radar[0].sigma_range_m", "[1e9]",
         "value 1000000000 makes radar[0].sigma_range_m wrong"}}) {
    std::string bad = read_file(config_path("atc.toml"));
    bad += "\n[sweep]\nparameter = \"" + path + "\"\nvalues = " + values + "\n";
    const ProgramResult b = run_biasreg("run '" + dir.write("bad.toml", bad) + "' --out bad", dir);
    EXPECT_EQ(b.status, 2) << path << ": " << b.err;
    EXPECT_NE(b.err.find(expect), std::string::npos) << b.err;
    EXPECT_NE(b.err.find("field 'sweep."), std::string::npos) << b.err;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "bad"));
  }
}

struct NotPaperCase {
  const char* name;
  std::string from, to;
  std::string expect;
};
void PrintTo(const NotPaperCase& c, std::ostream* os) { *os << c.name; }
class GeneralPaperRefused : public ::testing::TestWithParam<NotPaperCase> {};

TEST_P(GeneralPaperRefused, ExitsTwoSayingWhy) {
  const NotPaperCase c = GetParam();
  TempDir dir;
  std::string text = read_file(config_path("paper_general.toml"));
  const auto at = text.find(c.from);
  ASSERT_NE(at, std::string::npos) << c.from;
  text.replace(at, c.from.size(), c.to);
  const ProgramResult r = run_biasreg("run '" + dir.write("bad.toml", text) + "' --out out", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("needs the paper's case (DESIGN 8): " + c.expect), std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, GeneralPaperRefused,
    ::testing::Values(NotPaperCase{"time_bias", "bearing_bias_rad = 0.3\n",
                                   "bearing_bias_rad = 0.3\ntime_bias_s = 0.5\n",
                                   "range_gain and time_bias_s of 0"},
                      NotPaperCase{
                          "gain_estimated", "bearing_bias_rad = 0.3\n",
                          "bearing_bias_rad = 0.3\nestimate = [\"range_bias\", \"bearing_bias\", "
                          "\"range_gain\"]\n",
                          "the radar estimates range_bias and bearing_bias only"},
                      NotPaperCase{"reference_off_stamp", "\nperiod_s = 1.0", "\nperiod_s = 2.0",
                                   "a reference fix of target 'cv' at every radar stamp"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// DESIGN G5: a time bias with only stationary targets is refused naming the
// radar and the parameter.
// A reference with an empty target list is refused (absent means every target).
TEST(GeneralRun, EmptyReferenceTargetListIsRefused) {
  TempDir dir;
  std::string text = read_file(config_path("atc.toml"));
  const std::string from = "targets = [\"a1\", \"a2\", \"a3\"]";
  text.replace(text.find(from), from.size(), "targets = []");
  const ProgramResult r = run_biasreg("run '" + dir.write("bad.toml", text) + "' --out out", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("field 'reference[0].targets': empty"), std::string::npos) << r.err;
}

TEST(GeneralRun, UnobservableTimeBiasIsRefused) {
  TempDir dir;
  const std::string path = dir.write("stationary.toml", R"(
[run]
trials = 10
duration_s = 60.0
report_period_s = 20.0
[[radar]]
name = "r1"
site_m = [0.0, 0.0]
scan_period_s = 4.0
sigma_range_m = 20.0
sigma_bearing_rad = 0.001
estimate = ["range_bias", "bearing_bias", "time_bias"]
[[reference]]
name = "gps"
period_s = 1.0
sigma_m = 10.0
[[scenario]]
name = "s"
[[scenario.target]]
name = "t1"
motion = "stationary"
position_m = [10000.0, 5000.0]
[[estimator]]
name = "ml"
kind = "trajectory-ml"
)");
  const ProgramResult r = run_biasreg("run '" + path + "' --out out", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("radar 'r1': parameter 'time_bias' is not observable"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("stationary.toml:12: field 'radar[0].estimate'"), std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
}

// ------------------------------------------------ goodness of fit, weak geometry

// Two radars without a reference (test::relative_setup's shape) as a config:
// radar b at `site_b`, its first scan at `phase_b`, radar a's bearing bias.
std::string relative_config(double bearing_bias_a, const std::string& site_b, double phase_b,
                            int trials) {
  return fmt::format(R"(
[run]
trials = {}
duration_s = 200.0
report_period_s = 40.0
seed = 77
[[radar]]
name = "a"
site_m = [-15000.0, 0.0]
scan_period_s = 4.0
sigma_range_m = 20.0
sigma_bearing_rad = 0.001
range_bias_m = 30.0
bearing_bias_rad = {}
estimate = ["range_bias", "bearing_bias"]
[[radar]]
name = "b"
site_m = {}
scan_period_s = 5.0
scan_phase_s = {}
sigma_range_m = 25.0
sigma_bearing_rad = 0.0012
range_bias_m = -20.0
bearing_bias_rad = 0.01
estimate = ["range_bias", "bearing_bias"]
[[scenario]]
name = "s"
[[scenario.target]]
name = "t1"
motion = "constant-velocity"
position_m = [20000.0, 25000.0]
velocity_mps = [-150.0, 30.0]
[[scenario.target]]
name = "t2"
motion = "constant-turn"
position_m = [-5000.0, 30000.0]
speed_mps = 200.0
heading_rad = -0.5
turn_rate_radps = 0.01
[[scenario.target]]
name = "t3"
motion = "constant-velocity"
position_m = [0.0, -20000.0]
velocity_mps = [120.0, 150.0]
[[estimator]]
name = "ml"
kind = "trajectory-ml"
[[estimator]]
name = "ekf"
kind = "ekf"
)",
                     trials, bearing_bias_a, site_b, phase_b);
}

// DESIGN G8 in the summary: at a 1 rad bearing bias without a reference the
// filter diverges in every trial and says so (converged 0, the statistics of
// its converged trials null), while trajectory ML converges at the truth in
// every trial (its converged statistics are then its statistics).
TEST(GeneralRun, ConvergedStatisticsLeaveOutPoorFits) {
  TempDir dir;
  const std::string path = dir.write("lm.toml", relative_config(1.0, "[15000.0, 2000.0]", 1.0, 40));
  const ProgramResult r = run_biasreg("run '" + path + "' --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  const auto& s = summary["scenarios"][0];
  EXPECT_TRUE(s["weak_directions"].empty());
  const auto& ml = s["estimators"]["ml"];
  EXPECT_EQ(ml["converged_fraction"].get<double>(), 1.0);
  EXPECT_EQ(ml["final_nees_converged"], ml["final_nees"]);
  // 40 trials of 4 parameters: NEES ~ chi2(160)/40, 1e-4 band 2.6-5.8.
  EXPECT_LT(ml["final_nees"].get<double>(), 5.8);
  for (const auto& p : ml["parameters"]) {
    EXPECT_EQ(p["final_rmse_converged"], p["final_rmse"]);
    // RMSE^2 / G4 ~ chi2(40)/40: below 1.53 in efficiency with probability 1 - 1e-4.
    EXPECT_LT(p["final_efficiency_converged"].get<double>(), 1.53) << p["parameter"];
  }
  const auto& ekf = s["estimators"]["ekf"];
  EXPECT_EQ(ekf["converged_fraction"].get<double>(), 0.0);
  EXPECT_TRUE(ekf["final_nees_converged"].is_null());
  EXPECT_GT(ekf["final_nees"].get<double>(), 100.0);
  for (const auto& p : ekf["parameters"]) EXPECT_TRUE(p["final_rmse_converged"].is_null());
}

// DESIGN G9: radars 200 m apart without a reference see a common rotation
// only weakly.  One warning names the direction's parameters, the summary
// lists it, and the filter (overconfident along it) is not counted converged.
TEST(GeneralRun, WeakDirectionIsWarnedAndListed) {
  TempDir dir;
  const std::string path =
      dir.write("weak.toml", relative_config(0.05, "[-14800.0, 0.0]", 1.0, 10));
  const ProgramResult r = run_biasreg("run '" + path + "' --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: scenario 's': 1 weak direction(s)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("radar 'a' bearing_bias"), std::string::npos) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  const auto& weak = summary["scenarios"][0]["weak_directions"];
  ASSERT_EQ(weak.size(), 1u);
  EXPECT_LT(weak[0]["eigenvalue"].get<double>(), 1e-4);
  EXPECT_GT(weak[0]["eigenvalue"].get<double>(), 1e-9);
  bool names_bearing = false;
  for (const auto& name : weak[0]["parameters"]) {
    names_bearing =
        names_bearing || name.get<std::string>().find("bearing_bias") != std::string::npos;
  }
  EXPECT_TRUE(names_bearing) << weak;
  const auto& estimators = summary["scenarios"][0]["estimators"];
  EXPECT_EQ(estimators["ekf"]["converged_fraction"].get<double>(), 0.0);
  EXPECT_GT(estimators["ml"]["converged_fraction"].get<double>(), 0.5);
}

// DESIGN G5 and G9 are judged at the last evaluation: a radar whose first
// scan comes at 100 s runs, and before it reports (40 and 80 s) the errors
// have no value while the bound is infinite.
TEST(GeneralRun, LateRadarRunsAndItsEarlyEvaluationsHaveNoValue) {
  TempDir dir;
  const std::string path =
      dir.write("late.toml", relative_config(0.05, "[15000.0, 2000.0]", 100.0, 10));
  const ProgramResult r = run_biasreg("run '" + path + "' --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string errors = read_file(dir.path() / "out" / "s" / "errors.csv");
  EXPECT_NE(errors.find("\n40,ml,a,range_bias,,,inf\n"), std::string::npos) << errors;
  EXPECT_NE(errors.find("\n80,ml,b,bearing_bias,,,inf\n"), std::string::npos) << errors;
  EXPECT_EQ(errors.find("\n200,ml,a,range_bias,,"), std::string::npos) << errors;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  EXPECT_EQ(summary["scenarios"][0]["estimators"]["ml"]["converged_fraction"].get<double>(), 1.0);
}

// ---------------------------------------------------------------- estimate

// Writes a trial of the air-traffic case as SENSORS.toml + REPORTS.csv.
struct Recorded {
  std::string sensors, reports;
  model::RegistrationSetup truth;
  std::vector<model::Report> rows;
};

Recorded record(const TempDir& dir) {
  Recorded r{"", "", atc_setup(), {}};
  const auto schedule = sim::report_schedule(r.truth, 240.0);
  r.rows.resize(schedule.size());
  sim::generate_reports(r.truth, schedule, 5, 0, 0, r.rows);
  std::string toml;
  for (const model::RadarSetup& radar : r.truth.radars) {
    toml += fmt::format(
        "[[radar]]\nname = \"{}\"\nsite_m = [{}, {}]\nsigma_range_m = {}\nsigma_bearing_rad = {}\n"
        "estimate = [\"range_bias\", \"bearing_bias\", \"range_gain\", \"time_bias\"]\n\n",
        radar.name, radar.site_m.x(), radar.site_m.y(), radar.sigma_range_m,
        radar.sigma_bearing_rad);
  }
  toml += "[[reference]]\nname = \"adsb\"\nsigma_m = 12.0\n\n";
  for (const model::TargetSetup& target : r.truth.targets) {
    toml += fmt::format("[[target]]\nname = \"{}\"\nmotion = \"{}\"\n\n", target.name,
                        model::to_string(target.kind));
  }
  r.sensors = dir.write("sensors.toml", toml);
  std::string csv = "time_s,sensor,target,range_m,bearing_rad,x_m,y_m\n";
  // Reverse order: rows may come in any order.
  for (auto it = r.rows.rbegin(); it != r.rows.rend(); ++it) {
    const bool radar = r.truth.radar_of(it->sensor) >= 0;
    const std::string sensor = r.truth.sensor_name(it->sensor);
    const std::string target = r.truth.targets[static_cast<std::size_t>(it->target)].name;
    csv += radar ? fmt::format("{},{},{},{},{},,\n", it->time_s, sensor, target,
                                        it->value[0], it->value[1])
                          : fmt::format("{},{},{},,,{},{}\n", it->time_s, sensor, target,
                                        it->value[0], it->value[1]);
  }
  r.reports = dir.write("reports.csv", csv);
  return r;
}

// Every general-model estimator on the recorded reports: the references'
// targets come from their rows (ADS-B reports a1 and a2), estimates within 5
// sigma of the truth, and the same answer whatever the rows' order.
TEST(GeneralEstimate, EveryGeneralEstimatorOnRecordedReports) {
  TempDir dir;
  const Recorded rec = record(dir);
  std::string text = read_file(rec.reports);
  const std::string header = text.substr(0, text.find('\n') + 1);
  std::vector<std::string> lines;
  for (std::size_t at = header.size(); at < text.size();) {
    const std::size_t end = text.find('\n', at);
    lines.push_back(text.substr(at, end - at + 1));
    at = end + 1;
  }
  std::string shuffled = header;  // every third row first, then the rest
  for (std::size_t k = 0; k < lines.size(); k += 3) shuffled += lines[k];
  for (std::size_t k = 0; k < lines.size(); ++k) {
    if (k % 3 != 0) shuffled += lines[k];
  }
  const std::string other = dir.write("shuffled.csv", shuffled);
  const Eigen::VectorXd truth = model::ParameterLayout(rec.truth).pack(rec.truth).head(8);
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (!entry->solves_general_model()) continue;
    const std::string command = "estimate --config '" + rec.sensors + "' --estimator " +
                                std::string(entry->name) + " --input ";
    const ProgramResult a = run_biasreg(command + "'" + rec.reports + "'", dir);
    ASSERT_EQ(a.status, 0) << entry->name << ": " << a.err;
    const ProgramResult b = run_biasreg(command + "'" + other + "'", dir);
    ASSERT_EQ(b.status, 0) << entry->name << ": " << b.err;
    EXPECT_EQ(without_provenance(a.out), without_provenance(b.out))
        << entry->name << ": the rows' order changed the answer";
    const auto doc = nlohmann::json::parse(a.out);
    EXPECT_EQ(doc["estimator"], entry->name);
    ASSERT_EQ(doc["parameters"].size(), 8u) << entry->name;
    for (std::size_t i = 0; i < 8; ++i) {
      const auto& p = doc["parameters"][i];
      const double estimate = p["estimate"].get<double>(), sigma = p["sigma"].get<double>();
      EXPECT_LT(std::abs(estimate - truth[static_cast<Eigen::Index>(i)]), 5.0 * sigma)
          << entry->name << " " << p["radar"] << " " << p["parameter"];
    }
  }
}

// One estimate path: the paper's rows are shorthand for their general form
// (one radar at the origin, a GPS fix at each stamp), so every paper-model
// estimator given that form with --config answers as on the rows, to the
// bit; two stamps alike pair in order.  A sensors file that is not the
// paper's case is refused, saying why.
TEST(GeneralEstimate, PaperEstimatorsOnThePaperCaseAreThePapersEstimate) {
  TempDir dir;
  std::istringstream in(read_file(data_path("sample_paper_cv.csv")));
  std::string line, paper = std::string(app::kObservationHeader) + "\n";
  std::string reports = std::string(app::kReportHeader) + "\n";
  std::getline(in, line);
  std::string repeated = paper;  // the rows with row 10 at row 9's stamp
  double previous = 0.0;
  for (int k = 0; std::getline(in, line) && k < 60; ++k) {
    double t, r, b, x, y;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf", &t, &r, &b, &x, &y), 5);
    paper += fmt::format("{},{},{},{},{}\n", t, r, b, x, y);
    repeated += fmt::format("{},{},{},{},{}\n", k == 10 ? previous : t, r, b, x, y);
    reports += fmt::format("{},radar,cv,{},{},,\n{},gps,cv,,,{},{}\n", t, r, b, t, x, y);
    previous = t;
  }
  const std::string rows = dir.write("paper.csv", paper), csv = dir.write("reports.csv", reports);
  const std::string repeats = dir.write("repeated.csv", repeated);
  const std::string sensors = dir.write("sensors.toml", R"(
[[radar]]
name = "radar"
site_m = [0.0, 0.0]
sigma_range_m = 1.0
sigma_bearing_rad = 0.01
[[reference]]
name = "gps"
sigma_m = 10.0
[[target]]
name = "cv"
motion = "constant-velocity"
)");
  int paper_estimators = 0;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (entry->solves_general_model()) continue;
    ++paper_estimators;
    const std::string name(entry->name);
    const ProgramResult a = run_biasreg("estimate --input '" + rows + "' --estimator " + name, dir);
    ASSERT_EQ(a.status, 0) << name << ": " << a.err;
    const ProgramResult b = run_biasreg(
        "estimate --config '" + sensors + "' --input '" + csv + "' --estimator " + name, dir);
    ASSERT_EQ(b.status, 0) << name << ": " << b.err;
    const auto p = nlohmann::json::parse(a.out), g = nlohmann::json::parse(b.out);
    ASSERT_EQ(g["parameters"].size(), 2u) << name;
    EXPECT_EQ(g["parameters"][0]["estimate"], p["range_bias_m"]) << name;
    EXPECT_EQ(g["parameters"][1]["estimate"], p["bearing_bias_rad"]) << name;
    EXPECT_EQ(g["covariance"], p["covariance"]) << name;
    EXPECT_EQ(g["status"], p["status"]) << name;
    EXPECT_EQ(g["final_cost"], p["final_cost"]) << name;
    // A stamp twice: each row's report with its own fix, as the library's
    // estimate on the rows.
    const ProgramResult c =
        run_biasreg("estimate --input '" + repeats + "' --estimator " + name, dir);
    ASSERT_EQ(c.status, 0) << name << ": " << c.err;
    const est::BiasEstimate library = app::estimate_batch(
        app::make_estimator(name), app::read_observations(repeats), est::SensorNoise{});
    EXPECT_EQ(nlohmann::json::parse(c.out)["range_bias_m"].get<double>(), library.bias[0]) << name;
    EXPECT_EQ(nlohmann::json::parse(c.out)["bearing_bias_rad"].get<double>(), library.bias[1])
        << name;
  }
  EXPECT_GE(paper_estimators, 3);
  const std::string two_radars = dir.write("two.toml", read_file(sensors) + R"(
[[radar]]
name = "other"
site_m = [1000.0, 0.0]
sigma_range_m = 1.0
sigma_bearing_rad = 0.01
)");
  const ProgramResult refused = run_biasreg(
      "estimate --config '" + two_radars + "' --input '" + csv + "' --estimator wnls", dir);
  EXPECT_EQ(refused.status, 2) << refused.err;
  EXPECT_NE(refused.err.find("'wnls' solves the paper model only"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("exactly one radar"), std::string::npos) << refused.err;
}

TEST(GeneralEstimate, MatchesTheLibrarySolve) {
  TempDir dir;
  const Recorded rec = record(dir);
  const ProgramResult r = run_biasreg("estimate --config '" + rec.sensors + "' --input '" +
                                          rec.reports + "' --estimator trajectory-ml",
                                      dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto doc = nlohmann::json::parse(r.out);
  for (const char* key :
       {"estimator", "parameters", "covariance", "converged", "iterations", "final_cost"}) {
    EXPECT_TRUE(doc.contains(key)) << key;
  }
  EXPECT_TRUE(doc["converged"].get<bool>());
  model::RegistrationSetup known = rec.truth;
  for (model::RadarSetup& radar : known.radars) radar.biases.setZero();
  std::vector<model::Report> sorted = rec.rows;
  const est::RegistrationEstimate lib = est::estimate_trajectory_ml(known, sorted, {});
  ASSERT_EQ(doc["parameters"].size(), 8u);
  for (std::size_t i = 0; i < 8; ++i) {
    const auto& p = doc["parameters"][i];
    const double sigma =
        std::sqrt(lib.bias_covariance(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i)));
    // The CSV carries shortest round-trip decimals: the same numbers.
    EXPECT_NEAR(p["estimate"].get<double>(), lib.x[static_cast<Eigen::Index>(i)], 1e-6 * sigma)
        << p["parameter"];
    EXPECT_NEAR(p["sigma"].get<double>(), sigma, 1e-6 * sigma);
    // And within a few sigma of the truth.
    const Eigen::VectorXd truth = model::ParameterLayout(rec.truth).pack(rec.truth);
    EXPECT_NEAR(p["estimate"].get<double>(), truth[static_cast<Eigen::Index>(i)], 5.0 * sigma);
  }
  EXPECT_NEAR(doc["final_cost"].get<double>(), lib.summary.final_cost,
              1e-9 * lib.summary.final_cost);
}

struct BadReports {
  const char* name;
  std::string row;  // appended to a valid file
  std::string expect;
};
void PrintTo(const BadReports& c, std::ostream* os) { *os << c.name; }
class GeneralBadReports : public ::testing::TestWithParam<BadReports> {};

TEST_P(GeneralBadReports, ExitsTwoWithFileLineField) {
  TempDir dir;
  const Recorded rec = record(dir);
  std::string csv = read_file(rec.reports) + GetParam().row + "\n";
  const std::string path = dir.write("bad.csv", csv);
  const ProgramResult r =
      run_biasreg("estimate --config '" + rec.sensors + "' --input '" + path + "'", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_TRUE(r.out.empty());
  EXPECT_NE(r.err.find(GetParam().expect), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.csv:"), std::string::npos) << r.err;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, GeneralBadReports,
    ::testing::Values(
        BadReports{"unknown_sensor", "1.0,north,a1,30000,0.5,,", "unknown sensor 'north'"},
        BadReports{"unknown_target", "1.0,west,a9,30000,0.5,,", "unknown target 'a9'"},
        BadReports{"radar_with_xy", "1.0,west,a1,30000,0.5,1,2", "field 'x_m': must be empty"},
        BadReports{"reference_with_range", "1.0,adsb,a1,30000,,1,2", "field 'range_m'"},
        BadReports{"non_finite", "1.0,west,a1,inf,0.5,,", "not a finite number"},
        BadReports{"text", "1.0,west,a1,far,0.5,,", "not a number: 'far'"},
        BadReports{"columns", "1.0,west,a1,30000", "expected 7 comma-separated fields"},
        // The column out of range is the one named (a bad bearing was blamed on range_m).
        BadReports{"bearing_out_of_range", "1.0,west,a1,30000,500,,", "field 'bearing_rad': beyond"},
        BadReports{"range_out_of_range", "1.0,west,a1,3e7,0.5,,", "field 'range_m': beyond"},
        BadReports{"y_out_of_range", "1.0,adsb,a1,,,10,-2e7", "field 'y_m': beyond"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

TEST(GeneralEstimate, TooFewReportsForATarget) {
  TempDir dir;
  const std::string sensors = dir.write("s.toml", R"(
[[radar]]
name = "r"
site_m = [0.0, 0.0]
sigma_range_m = 10.0
sigma_bearing_rad = 0.001
[[target]]
name = "t"
motion = "constant-velocity"
)");
  const std::string reports = dir.write(
      "r.csv",
      "time_s,sensor,target,range_m,bearing_rad,x_m,y_m\n0,r,t,1000,0.1,,\n4,r,t,1010,0.1,,\n");
  const ProgramResult r =
      run_biasreg("estimate --config '" + sensors + "' --input '" + reports + "'", dir);
  // Two reports of one target: taken (a target seen briefly is determined
  // in part), but the biases are then not observable, and G5 says which.
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("parameter 'range_bias' is not observable"), std::string::npos) << r.err;
  // A target without any report has nothing to estimate: refused by name.
  const std::string more = dir.write("s2.toml", read_file(sensors) +
                                                    "[[target]]\nname = \"u\"\nmotion = "
                                                    "\"constant-velocity\"\n");
  const ProgramResult none =
      run_biasreg("estimate --config '" + more + "' --input '" + reports + "'", dir);
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.err.find("field 'target': target 'u' has no report"), std::string::npos)
      << none.err;
}

}  // namespace
}  // namespace biasreg::test

namespace biasreg::test {
namespace {

// DESIGN G8 in `estimate`: the fit's cost, degrees of freedom and threshold
// are in the document; reports whose noise is ten times what SENSORS.toml
// says fail the test, `"converged": false` with status `poor-fit`.
TEST(GeneralEstimate, PoorFitIsReportedWithItsCostAndThreshold) {
  TempDir dir;
  const Recorded rec = record(dir);
  for (bool understated : {false, true}) {
    std::string sensors = read_file(rec.sensors);
    if (understated) {
      for (const auto& [from, to] :
           {std::pair<std::string, std::string>{"sigma_range_m = 20\n", "sigma_range_m = 2\n"},
            {"sigma_bearing_rad = 0.001\n", "sigma_bearing_rad = 0.0001\n"},
            {"sigma_m = 12.0\n", "sigma_m = 1.2\n"}}) {
        for (auto at = sensors.find(from); at != std::string::npos; at = sensors.find(from)) {
          sensors.replace(at, from.size(), to);
        }
      }
    }
    const std::string path = dir.write("sensors_fit.toml", sensors);
    const ProgramResult r = run_biasreg(
        "estimate --config '" + path + "' --input '" + rec.reports + "' --estimator trajectory-ml",
        dir);
    ASSERT_EQ(r.status, 0) << r.err;
    const auto doc = nlohmann::json::parse(r.out);
    const auto& fit = doc["fit"];
    const double cost = fit["cost"].get<double>(), threshold = fit["threshold"].get<double>();
    EXPECT_EQ(cost, doc["final_cost"].get<double>());
    EXPECT_EQ(
        fit["degrees_of_freedom"].get<double>(),
        2.0 * static_cast<double>(rec.rows.size()) - model::ParameterLayout(rec.truth).size());
    EXPECT_EQ(doc["converged"].get<bool>(), !understated) << sensors;
    EXPECT_EQ(doc["status"], understated ? "poor-fit" : "converged");
    EXPECT_EQ(cost > threshold, understated);
  }
}

}  // namespace
}  // namespace biasreg::test
