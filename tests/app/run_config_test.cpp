#include "app/config/run_config.hpp"

#include <chrono>

#include "app/app_test_helpers.hpp"
#include "app/io/input_error.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

// Replaces the first line equal to `old_line` and returns the 1-based line number.
long replace_line(std::string& text, const std::string& old_line, const std::string& new_line) {
  const auto at = text.find(old_line + "\n");
  EXPECT_NE(at, std::string::npos) << old_line;
  text.replace(at, old_line.size(), new_line);
  return 1 + std::count(text.begin(), text.begin() + static_cast<long>(at), '\n');
}

TEST(RunConfig, PaperConfigIsThePapersSetup) {
  const RunConfig c = load_paper_config(std::string(BIASREG_SOURCE_DIR) + "/configs/paper.toml");
  EXPECT_EQ(c.trials, 1000);
  EXPECT_EQ(c.steps, 50);
  EXPECT_EQ(c.seed, 2016u);
  EXPECT_DOUBLE_EQ(c.radar.range_bias_m, 15.0);
  EXPECT_DOUBLE_EQ(c.radar.bearing_bias_rad, 0.3);
  EXPECT_DOUBLE_EQ(c.radar.sigma_bearing_rad, 0.01);
  EXPECT_DOUBLE_EQ(c.gps.sigma_m, 10.0);
  ASSERT_EQ(c.scenarios.size(), 3u);
  EXPECT_EQ(c.scenarios[2].motion.kind, sim::MotionKind::constant_turn);
  EXPECT_DOUBLE_EQ(c.scenarios[2].motion.turn_rate_radps, 0.05);
  ASSERT_EQ(c.estimators.size(), 2u);
  EXPECT_EQ(c.estimators[0].kind(), "wnls");
  EXPECT_EQ(c.estimators[1].kind(), "taylor");
}

struct BadConfig {
  const char* name;
  std::string old_line;
  std::string new_line;
  std::string field;     // expected field
  long line_offset = 0;  // expected line = the replaced line + this
};

void PrintTo(const BadConfig& c, std::ostream* os) { *os << c.name; }

class RunConfigBad : public ::testing::TestWithParam<BadConfig> {};

TEST_P(RunConfigBad, NamesLineAndKey) {
  const BadConfig& c = GetParam();
  std::string text = test::paper_config();
  const long line = replace_line(text, c.old_line, c.new_line);
  test::TempDir dir;
  const auto path = dir.write("bad.toml", text);
  try {
    load_paper_config(path);
    FAIL() << "accepted: " << c.name;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), line + c.line_offset) << e.what();
    EXPECT_EQ(e.field(), c.field) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, RunConfigBad,
    ::testing::Values(
        BadConfig{"unknown_key", "seed = 2016", "sede = 2016", "run.sede"},
        BadConfig{"wrong_type", "trials = 1000", "trials = \"many\"", "run.trials"},
        BadConfig{"float_trials", "trials = 1000", "trials = 10.5", "run.trials"},
        BadConfig{"zero_trials", "trials = 1000", "trials = 0", "run.trials"},
        BadConfig{"zero_steps", "steps = 50", "steps = 0", "run.steps"},
        BadConfig{"negative_sigma", "sigma_range_m = 1.0", "sigma_range_m = -1.0",
                  "radar.sigma_range_m"},
        BadConfig{"zero_gps_sigma", "sigma_m = 10.0", "sigma_m = 0.0", "gps.sigma_m"},
        BadConfig{"nan_sigma", "sigma_bearing_rad = 0.01", "sigma_bearing_rad = nan",
                  "radar.sigma_bearing_rad"},
        BadConfig{"unknown_motion", "motion = \"constant-turn\"", "motion = \"spiral\"",
                  "scenario[2].motion"},
        BadConfig{"bad_position", "position_m = [2000.0, 2000.0]", "position_m = [2000.0]",
                  "scenario[0].position_m"},
        BadConfig{"unknown_estimator", "kind = \"taylor\"", "kind = \"magic\"",
                  "estimator[1].kind"},
        BadConfig{"unknown_solver",
                  "kind = \"wnls\"            # solver = \"gauss-newton\", "
                  "conversion = \"conditional\", weights = \"measured\"",
                  "kind = \"wnls\"\nsolver = \"newton\"", "estimator[0].solver", 1},
        BadConfig{"unknown_table", "[gps]", "[gsp]", "gsp"},
        BadConfig{"huge_sample_time", "sample_time_s = 1.0", "sample_time_s = 1e300",
                  "run.sample_time_s"},
        BadConfig{"huge_gps_sigma", "sigma_m = 10.0", "sigma_m = 1e300", "gps.sigma_m"},
        BadConfig{"target_at_radar", "position_m = [2000.0, 2000.0]", "position_m = [0.0, 0.0]",
                  "scenario[0].position_m"},
        BadConfig{"integer_beyond_2_53", "sigma_range_m = 1.0", "sigma_range_m = 9007199254740993",
                  "radar.sigma_range_m"},
        BadConfig{"integer_beyond_2_53_array", "position_m = [2000.0, 2000.0]",
                  "position_m = [9007199254740993, 2000.0]", "scenario[0].position_m"},
        BadConfig{"reserved_name", "name = \"stationary\"", "name = \"summary.json\"",
                  "scenario[0].name"},
        BadConfig{"reserved_name_report", "name = \"stationary\"", "name = \"report.html\"",
                  "scenario[0].name"},
        BadConfig{"reserved_name_config", "name = \"stationary\"", "name = \"config.toml\"",
                  "scenario[0].name"},
        BadConfig{"long_name", "name = \"stationary\"", "name = \"" + std::string(150, 's') + "\"",
                  "scenario[0].name"},
        BadConfig{"syntax_error", "[radar]", "[radar", "radar"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

TEST(RunConfig, BadSolverLineIsTheSolverLine) {
  // The replaced line above is the estimator's; the solver key sits one line below.
  std::string text = test::paper_config();
  const long line =
      replace_line(text, "name = \"taylor\"", "name = \"taylor\"\nsolver = \"gauss-newton\"");
  test::TempDir dir;
  try {
    load_paper_config(dir.write("bad.toml", text));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), line + 1) << e.what();
    EXPECT_EQ(e.field(), "estimator[1].solver");  // taylor takes no solver: unknown key
  }
}

TEST(RunConfig, DuplicateNamesAreRejected) {
  std::string text = test::paper_config();
  replace_line(text, "name = \"cv\"", "name = \"stationary\"");
  test::TempDir dir;
  EXPECT_THROW(load_paper_config(dir.write("bad.toml", text)), InputError);
}

TEST(RunConfig, MissingEstimatorsAreNamed) {
  std::string text = test::paper_config();
  text = text.substr(0, text.find("[[estimator]]"));
  test::TempDir dir;
  try {
    load_paper_config(dir.write("bad.toml", text));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 1);
    EXPECT_EQ(e.field(), "estimator");
  }
}

TEST(RunConfig, MissingRequiredKeyNamesItsTable) {
  std::string text = test::paper_config();
  const long line = replace_line(text, "motion = \"constant-velocity\"", "");
  test::TempDir dir;
  try {
    load_paper_config(dir.write("bad.toml", text));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "scenario[1].motion") << e.what();
    EXPECT_EQ(e.line(), line - 2) << e.what();  // the [[scenario]] header
  }
}

TEST(RunConfig, MissingFileIsAnInputError) {
  EXPECT_THROW(load_paper_config("/nonexistent/paper.toml"), InputError);
}

// A folder and an endless stream are refused at once with a message of their
// own (a folder gave exit 1 `basic_filebuf::underflow`, /dev/zero was read
// until memory ran out).
TEST(RunConfig, FoldersAndEndlessStreamsAreRefusedAtOnce) {
  test::TempDir dir;
  for (const auto& [path, says] : {std::pair{dir.path().string(), std::string("is a folder")},
                                   std::pair{std::string("/dev/zero"), std::string("16 MiB")}}) {
    try {
      load_run_config(path);
      ADD_FAILURE() << path << " accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  }
}

// The paper form's sweep is the general form's mechanism: the key set in the
// document, the document read again, its general form the sweep's config.
TEST(RunConfig, SweepIsValidatedAndApplied) {
  std::string text = test::paper_config() +
                     "\n[sweep]\nparameter = \"radar.bearing_bias_rad\"\nvalues = [0.0, 0.1]\n";
  test::TempDir dir;
  const GeneralConfig c = load_run_config(dir.write("sweep.toml", text));
  EXPECT_TRUE(c.step_moments);
  EXPECT_EQ(c.sweep_parameter, "radar.bearing_bias_rad");
  ASSERT_EQ(c.sweep_configs.size(), 2u);
  EXPECT_EQ(c.sweep_configs[0].radars[0].biases[1], 0.0);
  EXPECT_EQ(c.sweep_configs[1].radars[0].biases[1], 0.1);
  EXPECT_EQ(c.sweep_configs[1].radars[0].biases[0], c.radars[0].biases[0]);
  EXPECT_TRUE(c.sweep_configs[1].step_moments);

  const auto refused = [&](const std::string& parameter, const std::string& values,
                           const std::string& field, const std::string& says) {
    const std::string bad = test::paper_config() + "\n[sweep]\nparameter = \"" + parameter +
                            "\"\nvalues = " + values + "\n";
    try {
      load_run_config(dir.write("bad.toml", bad));
      ADD_FAILURE() << parameter << " accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), field) << e.what();
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  refused("radar.color", "[1.0]", "sweep.values", "radar.color");  // an unknown key
  refused("gps.sigma_m", "[1.0, -1.0]", "sweep.values", "value -1 makes gps.sigma_m wrong");
  refused("scenario.nothing", "[1.0]", "sweep.parameter", "no scenario has the numeric key");
  refused("scenario.name", "[1.0]", "sweep.parameter", "not a numeric key");
  refused("run.steps", "[2.5]", "sweep.values", "run.steps");
  std::string many = "[";
  for (int i = 0; i <= 1000; ++i) many += i == 0 ? "1.0" : ", 1.0";
  refused("gps.sigma_m", many + "]", "sweep.values", "at most 1000 values");
}

// scenario.KEY edits every scenario that sets KEY; scenario.NAME.KEY the one.
TEST(RunConfig, PolarStartPlacesTheTarget) {
  std::string text = test::paper_config();
  replace_line(text, "position_m = [2000.0, 2000.0]", "range_m = 1000.0\nbearing_rad = 0.5");
  test::TempDir dir;
  const RunConfig c = load_paper_config(dir.write("polar.toml", text));
  EXPECT_VEC_NEAR(c.scenarios[0].motion.position_m,
                  Eigen::Vector2d(1000 * std::cos(0.5), 1000 * std::sin(0.5)), 1e-9);
  for (const std::string& parameter :
       {std::string("scenario.range_m"), "scenario." + c.scenarios[0].name + ".range_m"}) {
    const GeneralConfig g = load_run_config(dir.write(
        "sweep.toml", text + "\n[sweep]\nparameter = \"" + parameter + "\"\nvalues = [5000.0]\n"));
    ASSERT_EQ(g.sweep_configs.size(), 1u);
    const model::TargetSetup& target = g.sweep_configs[0].scenarios[0].targets[0];
    EXPECT_NEAR(model::motion_position(target.kind, target.theta, 0.0).norm(), 5000.0, 1e-9);
    EXPECT_EQ(g.sweep_configs[0].scenarios[1].targets[0].theta,
              g.scenarios[1].targets[0].theta);  // a start without range_m is left alone
  }
}

// A scenario's name may hold dots: scenario.NAME.KEY splits at the last one.
TEST(RunConfig, SweepNamesAScenarioWithDots) {
  std::string text = test::paper_config();
  replace_line(text, "position_m = [2000.0, 2000.0]", "range_m = 1000.0\nbearing_rad = 0.5");
  replace_line(text, "name = \"stationary\"", "name = \"st.1\"");
  test::TempDir dir;
  const GeneralConfig g = load_run_config(dir.write(
      "dots.toml", text + "\n[sweep]\nparameter = \"scenario.st.1.range_m\"\nvalues = [7000.0]\n"));
  const model::TargetSetup& target = g.sweep_configs.at(0).scenarios[0].targets[0];
  EXPECT_NEAR(model::motion_position(target.kind, target.theta, 0.0).norm(), 7000.0, 1e-9);
}

// Found by fuzzing (fuzz/findings/run_config-slow-validation.toml: the bearing
// sweep at 1e7 steps of 0.1 ms): the range check walked every step of every
// scenario once per sweep value, 12 s in a release build and over a minute
// under the sanitizers before any error.  Paths well inside the limits are
// now settled from their bounds.  The deadline is a hang guard, 100 times
// what the load takes, not a speed measurement.
TEST(RunConfig, LongSweptRunsAreCheckedWithoutWalkingEveryStep) {
  const auto start = std::chrono::steady_clock::now();
  const GeneralConfig c = load_run_config(std::string(BIASREG_SOURCE_DIR) +
                                         "/fuzz/findings/run_config-slow-validation.toml");
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(c.evaluations(), 10000000);
  EXPECT_EQ(c.sweep_configs.size(), 22u);
  EXPECT_LT(seconds, 2.0);
}

// Where the bounds do not settle it, the steps still do: a turn whose circle
// passes through the radar is refused only when a step comes within 1 mm, and
// names that step.
TEST(RunConfig, TargetsNearTheRadarAreJudgedByTheirSteps) {
  test::TempDir dir;
  auto config = [](const std::string& speed, const std::string& turn_rate) {
    return "[run]\nsteps = 8\n[[scenario]]\nname = \"ct\"\nmotion = \"constant-turn\"\n"
           "position_m = [100.0, 0.0]\nspeed_mps = " +
           speed + "\nheading_rad = 1.5707963267948966\nturn_rate_radps = " + turn_rate +
           "\n[[estimator]]\nname = \"w\"\nkind = \"wnls\"\n";
  };
  // Circles of radius 50 m (speed / turn rate) through the radar.  At 10 m/s
  // the target would reach it at t = 5 pi s, long after the 8 steps (0 to 7 s).
  EXPECT_NO_THROW(load_paper_config(dir.write("near.toml", config("10.0", "0.2"))));
  // At pi/7 rad/s it is there at t = 7 s, step 8.
  try {
    load_paper_config(dir.write("at.toml", config("22.43994752564138", "0.4487989505128276")));
    FAIL() << "a step at the radar was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "scenario[0].position_m") << e.what();
    EXPECT_NE(std::string(e.what()).find("at step 8"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace biasreg::app
