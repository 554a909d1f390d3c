#include "sim/trial_generator.hpp"

#include <cmath>

#include "test_helpers.hpp"

namespace biasreg::sim {
namespace {

TEST(TrialGenerator, SameTrialIsReproducible) {
  TargetMotion m{MotionKind::constant_velocity, {3000.0, 500.0}, {-40.0, 20.0}};
  const auto truth = make_truth(m, 50, 1.0);
  std::vector<SensorSample> a(50), b(50);
  generate_trial(truth, {}, {}, 2016, 1, 42, a);
  generate_trial(truth, {}, {}, 2016, 1, 42, b);
  for (int k = 0; k < 50; ++k) {
    EXPECT_EQ(a[k].range_m, b[k].range_m);
    EXPECT_EQ(a[k].gps_m, b[k].gps_m);
  }
}

// Over M trials of one step the errors have the DESIGN S2/S4 means and sigmas:
// the mean within 5 sigma/sqrt(M), the variance within 5 sigma^2 sqrt(2/M).
TEST(TrialGenerator, MeasurementErrorsHaveTheConfiguredBiasAndNoise) {
  TargetMotion m{MotionKind::stationary, {2000.0, 2000.0}};
  const auto truth = make_truth(m, 1, 1.0);
  const RadarParams radar{15.0, 0.3, 2.0, 0.02};
  const GpsParams gps{10.0};
  constexpr int M = 40000;
  double sr = 0, sr2 = 0, sb = 0, sb2 = 0, sg = 0, sg2 = 0;
  std::vector<SensorSample> out(1);
  for (int t = 0; t < M; ++t) {
    generate_trial(truth, radar, gps, 9, 0, static_cast<std::uint64_t>(t), out);
    const double er = out[0].range_m - truth[0].range_m - radar.range_bias_m;
    const double eb = out[0].bearing_rad - truth[0].bearing_rad - radar.bearing_bias_rad;
    const double eg = out[0].gps_m.x() - truth[0].position_m.x();
    sr += er;
    sr2 += er * er;
    sb += eb;
    sb2 += eb * eb;
    sg += eg;
    sg2 += eg * eg;
  }
  const double n = M;
  EXPECT_NEAR(sr / n, 0.0, 5.0 * 2.0 / std::sqrt(n));
  EXPECT_NEAR(sr2 / n, 4.0, 5.0 * 4.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(sb / n, 0.0, 5.0 * 0.02 / std::sqrt(n));
  EXPECT_NEAR(sb2 / n, 4e-4, 5.0 * 4e-4 * std::sqrt(2.0 / n));
  EXPECT_NEAR(sg / n, 0.0, 5.0 * 10.0 / std::sqrt(n));
  EXPECT_NEAR(sg2 / n, 100.0, 5.0 * 100.0 * std::sqrt(2.0 / n));
}

}  // namespace
}  // namespace biasreg::sim
