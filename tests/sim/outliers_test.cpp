// DESIGN D6: the simulator's outliers.
#include <cmath>
#include <numbers>

#include "../estimators/registration_test_helpers.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::sim {
namespace {

struct Drawn {
  std::vector<model::Report> schedule, clean, dirty;
};

Drawn draw(const model::RegistrationSetup& truth, std::uint64_t trial) {
  Drawn d;
  d.schedule = report_schedule(truth, 240.0);
  d.clean.resize(d.schedule.size());
  d.dirty.resize(d.schedule.size());
  model::RegistrationSetup clean = truth;
  for (model::RadarSetup& r : clean.radars) r.outlier_fraction = 0.0;
  for (model::ReferenceSetup& r : clean.references) r.outlier_fraction = 0.0;
  generate_reports(clean, d.schedule, 9, 0, trial, d.clean);
  generate_reports(truth, d.schedule, 9, 0, trial, d.dirty);
  return d;
}

bool same(const model::Report& a, const model::Report& b) {
  return a.time_s == b.time_s && a.sensor == b.sensor && a.target == b.target &&
         a.value == b.value;
}

// Outliers change only the reports they replace: every other report keeps
// its noise to the bit, and the count of replaced plots is binomial, within
// 5 standard deviations of f n.
TEST(Outliers, ReplaceTheirFractionOfPlotsAndNothingElse) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.radars[0].outlier_fraction = 0.05;
  const Drawn d = draw(truth, 3);
  double farthest = 0.0;
  for (const model::Report& r : d.schedule) {
    if (r.sensor == 0) farthest = std::max(farthest, r.value[0]);
  }
  int plots = 0, replaced = 0, far_side = 0;
  for (std::size_t k = 0; k < d.schedule.size(); ++k) {
    if (d.schedule[k].sensor != 0) {
      EXPECT_TRUE(same(d.clean[k], d.dirty[k])) << k;
      continue;
    }
    ++plots;
    if (same(d.clean[k], d.dirty[k])) continue;
    ++replaced;
    EXPECT_EQ(d.dirty[k].target, d.clean[k].target);
    EXPECT_GT(d.dirty[k].value[0], 0.0);
    EXPECT_LE(d.dirty[k].value[0], farthest);
    EXPECT_GT(d.dirty[k].value[1], -std::numbers::pi);
    EXPECT_LE(d.dirty[k].value[1], std::numbers::pi);
    // Clutter anywhere: about half of it more than 90 degrees off the target.
    const double off = model::wrap_angle(d.dirty[k].value[1] - d.clean[k].value[1]);
    far_side += std::abs(off) > std::numbers::pi / 2 ? 1 : 0;
  }
  const double n = plots, f = 0.05;
  EXPECT_NEAR(replaced, f * n, 5.0 * std::sqrt(n * f * (1 - f)));
  EXPECT_NEAR(far_side, 0.5 * replaced, 5.0 * std::sqrt(0.25 * replaced));
}

// A reference's outlier is a fix given another target: its value is the
// clean fix's, its target another one.
TEST(Outliers, GiveReferenceFixesAnotherTarget) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.references[0].outlier_fraction = 0.1;
  const Drawn d = draw(truth, 4);
  const int reference = truth.reference_sensor(0);
  int fixes = 0, moved = 0;
  std::vector<int> to(truth.targets.size(), 0);
  for (std::size_t k = 0; k < d.schedule.size(); ++k) {
    EXPECT_EQ(d.dirty[k].value, d.clean[k].value) << k;
    if (d.schedule[k].sensor != reference) {
      EXPECT_EQ(d.dirty[k].target, d.clean[k].target);
      continue;
    }
    ++fixes;
    if (d.dirty[k].target == d.clean[k].target) continue;
    ++moved;
    ASSERT_GE(d.dirty[k].target, 0);
    ASSERT_LT(d.dirty[k].target, static_cast<int>(truth.targets.size()));
    ++to[static_cast<std::size_t>(d.dirty[k].target)];
  }
  const double n = fixes, f = 0.1;
  EXPECT_NEAR(moved, f * n, 5.0 * std::sqrt(n * f * (1 - f)));
  for (int count : to) EXPECT_GT(count, 0) << "every other target is named";
}

// The same seed and trial give the same outliers; another trial others.
TEST(Outliers, AreDrawnFromTheTrialsOwnStream) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.radars[1].outlier_fraction = 0.2;
  const Drawn a = draw(truth, 5), b = draw(truth, 5), c = draw(truth, 6);
  int differ = 0;
  for (std::size_t k = 0; k < a.dirty.size(); ++k) {
    EXPECT_TRUE(same(a.dirty[k], b.dirty[k])) << k;
    const bool replaced_a = !same(a.dirty[k], a.clean[k]);
    const bool replaced_c = !same(c.dirty[k], c.clean[k]);
    differ += replaced_a != replaced_c ? 1 : 0;
  }
  EXPECT_GT(differ, 0);
}

// A plan without outliers changes nothing (and a single target cannot be
// given another's identity: the plan ignores that reference's fraction).
TEST(Outliers, NoneWithoutAFraction) {
  model::RegistrationSetup truth = test::atc_setup();
  EXPECT_FALSE(outlier_plan(truth, report_schedule(truth, 10.0)).any());
  truth.targets.resize(1);
  truth.references[0].targets = {0};
  truth.references[0].outlier_fraction = 0.3;
  EXPECT_FALSE(outlier_plan(truth, report_schedule(truth, 10.0)).any());
}

}  // namespace
}  // namespace biasreg::sim
