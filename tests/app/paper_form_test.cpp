// The paper form as shorthand for its general form (docs/DESIGN.md 8): the
// general world's reports of the shorthand are the paper world's draws, bit
// for bit, and the step view is the paper's truth.
#include <gtest/gtest.h>

#include <cstring>

#include "app/config/run_config.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "sim/registration_world.hpp"
#include "sim/trial_generator.hpp"

namespace biasreg::app {
namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

RunConfig paper() {
  RunConfig c = load_paper_config(std::string(BIASREG_SOURCE_DIR) + "/configs/paper.toml");
  c.steps = 40;
  c.sample_time_s = 0.7;  // stamps that are not integers
  return c;
}

TEST(PaperForm, TheGeneralWorldDrawsThePaperWorldsNumbers) {
  const RunConfig config = paper();
  const GeneralConfig general = general_form(config);
  ASSERT_EQ(general.evaluations(), config.steps);
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    const model::RegistrationSetup truth = general.truth(s);
    const std::vector<model::Report> schedule = sim::report_schedule(truth, general.duration_s);
    ASSERT_EQ(schedule.size(), 2u * static_cast<std::size_t>(config.steps));
    const auto steps = sim::make_truth(config.scenarios[s].motion, config.steps,
                                       config.sample_time_s);
    for (long trial : {0L, 1L, 977L}) {
      std::vector<sim::SensorSample> samples(steps.size());
      sim::generate_trial(steps, config.radar, config.gps, config.seed, s,
                          static_cast<std::uint64_t>(trial), samples);
      std::vector<model::Report> reports(schedule.size());
      sim::generate_reports(truth, schedule, config.seed, s, static_cast<std::uint64_t>(trial),
                            reports);
      for (std::size_t k = 0; k < steps.size(); ++k) {
        const model::Report& radar = reports[2 * k];
        const model::Report& fix = reports[2 * k + 1];
        ASSERT_EQ(radar.sensor, truth.radar_sensor(0));
        ASSERT_EQ(fix.sensor, truth.reference_sensor(0));
        EXPECT_TRUE(same_bits(radar.time_s, steps[k].time_s)) << k;
        EXPECT_TRUE(same_bits(radar.value[0], samples[k].range_m)) << s << " " << trial << " " << k;
        EXPECT_TRUE(same_bits(radar.value[1], samples[k].bearing_rad)) << k;
        EXPECT_TRUE(same_bits(fix.value[0], samples[k].gps_m.x())) << k;
        EXPECT_TRUE(same_bits(fix.value[1], samples[k].gps_m.y())) << k;
      }
    }
  }
}

TEST(PaperForm, TheStepViewIsThePapersTruthAndBound) {
  const RunConfig config = paper();
  const std::vector<GeneralScenarioResult> bounds =
      general_scenario_bounds(general_form(config));
  ASSERT_EQ(bounds.size(), config.scenarios.size());
  for (std::size_t s = 0; s < bounds.size(); ++s) {
    ASSERT_TRUE(bounds[s].steps.has_value());
    const StepMoments& view = *bounds[s].steps;
    const auto steps = sim::make_truth(config.scenarios[s].motion, config.steps,
                                       config.sample_time_s);
    ASSERT_EQ(view.truth.size(), steps.size());
    for (std::size_t k = 0; k < steps.size(); ++k) {
      EXPECT_TRUE(same_bits(bounds[s].times_s[k], steps[k].time_s)) << k;
      EXPECT_TRUE(same_bits(view.truth[k].position_m.x(), steps[k].position_m.x())) << k;
      EXPECT_TRUE(same_bits(view.truth[k].range_m, steps[k].range_m)) << k;
      EXPECT_TRUE(same_bits(view.truth[k].bearing_rad, steps[k].bearing_rad)) << k;
    }
    // C1 falls as steps add information; G4 (the motion model known) is
    // finite from the second step on.
    EXPECT_LT(view.crlb_variance.back()[0], view.crlb_variance.front()[0]);
    EXPECT_TRUE(bounds[s].bound_variance.back().allFinite());
  }
}

// A config in the general form, the paper's geometry or not, has no step view:
// it belongs to the paper form's tables.
TEST(PaperForm, OnlyThePaperFormHasTheStepView) {
  const GeneralConfig general =
      load_run_config(std::string(BIASREG_SOURCE_DIR) + "/configs/paper_general.toml");
  EXPECT_FALSE(general.step_moments);
  for (const GeneralScenarioResult& r : general_scenario_bounds(general)) {
    EXPECT_FALSE(r.steps.has_value());
  }
}

}  // namespace
}  // namespace biasreg::app
