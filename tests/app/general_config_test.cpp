// Pieces of the general config loader (DESIGN 8) on their own.
#include "app/config/general_config.hpp"
#include "app/config/toml_path.hpp"

#include <gtest/gtest.h>

#include <toml++/toml.h>

#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::app {
namespace {

TEST(SetNumericKey, KeepsTheTypeAndRefusesOddPaths) {
  toml::table root = toml::parse(
      "[run]\ntrials = 5\n[[radar]]\nname = \"a\"\n[[radar]]\nname = \"b\"\nrange_bias_m = 1.0\n"
      "[[estimator]]\nname = \"ml\"\n");
  EXPECT_EQ(set_numeric_key(root, "radar[1].range_bias_m", 2.5), "");
  EXPECT_EQ(root["radar"][1]["range_bias_m"].value<double>(), 2.5);
  EXPECT_EQ(set_numeric_key(root, "run.trials", 7.0), "");  // an integer stays one
  EXPECT_TRUE(root["run"]["trials"].is_integer());
  // An absent key: an integer value is written as an integer.
  EXPECT_EQ(set_numeric_key(root, "estimator[0].max_iterations", 3.0, true), "");
  EXPECT_TRUE(root["estimator"][0]["max_iterations"].is_integer());
  EXPECT_EQ(set_numeric_key(root, "radar[0].time_bias_s", 0.5), "");
  EXPECT_TRUE(root["radar"][0]["time_bias_s"].is_floating_point());
  for (const char* bad : {"radar[2].x", "radar[01].x", "radar[-1].x", "radar[0]", "radar.0.x",
                          "radar[0].name", "nothing.x", "radar[0]x.y", ".x", "radar[].x"}) {
    EXPECT_NE(set_numeric_key(root, bad, 1.0), "") << bad;
  }
}

// `key[*]` sets the rest of the path in every table of the array, nested too;
// a table of the array without the key gains it, a path through none fails.
TEST(SetNumericKey, StarSetsEveryTableOfTheArray) {
  toml::table root = toml::parse(
      "[[scenario]]\nname = \"a\"\n[[scenario.target]]\nheight_m = 1.0\n"
      "[[scenario.target]]\nname = \"t\"\n"
      "[[scenario]]\nname = \"b\"\n[[scenario.target]]\nheight_m = 3.0\n");
  EXPECT_EQ(set_numeric_key(root, "scenario[*].target[*].height_m", 9000.0), "");
  EXPECT_EQ(root["scenario"][0]["target"][0]["height_m"].value<double>(), 9000.0);
  EXPECT_EQ(root["scenario"][0]["target"][1]["height_m"].value<double>(), 9000.0);
  EXPECT_EQ(root["scenario"][1]["target"][0]["height_m"].value<double>(), 9000.0);
  EXPECT_EQ(set_numeric_key(root, "scenario[1].target[*].height_m", 5.0), "");
  EXPECT_EQ(root["scenario"][0]["target"][0]["height_m"].value<double>(), 9000.0);
  EXPECT_EQ(root["scenario"][1]["target"][0]["height_m"].value<double>(), 5.0);
  for (const char* bad : {"radar[*].x", "scenario[*]", "scenario[**].x", "scenario[*].name"}) {
    EXPECT_NE(set_numeric_key(root, bad, 1.0), "") << bad;
  }
}

// A reference on the radar's stamps to rounding (radar phase 0.3 s, fixes
// every 0.1 s) pairs each radar report with its fix.
TEST(PaperPairs, MatchStampsToRounding) {
  model::RegistrationSetup setup = test::paper_setup(1);
  setup.radars[0].scan_phase_s = 0.3;
  setup.references[0].period_s = 0.1;
  const auto schedule = sim::report_schedule(setup, 10.0);
  PaperPairs pairs;
  EXPECT_EQ(paper_pairs(setup, schedule, pairs), "");
  EXPECT_EQ(pairs.pairs.size(), 10u);  // 0.3, 1.3, ..., 9.3
}

}  // namespace
}  // namespace biasreg::app
