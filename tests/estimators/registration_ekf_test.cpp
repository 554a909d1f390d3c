#include "estimators/registration_ekf.hpp"

#include "estimators/registration_bound.hpp"

#include <Eigen/Dense>

#include "model/radar_model.hpp"
#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

// Two radars estimating their offsets, gains and time biases known (non-zero),
// three constant-velocity aircraft, and a reference on all of them so precise
// (1e-9 m) that every target is known exactly once it is in the filter.  The
// reference's fixes come first (radars scan at phase 0.5 s), so each target
// enters the filter from two fixes.  The radar model is then linear in the
// offsets and the filter is the linear-Gaussian posterior.
model::RegistrationSetup linear_case() {
  model::RegistrationSetup setup = test::atc_setup();
  for (model::RadarSetup& radar : setup.radars) {
    radar.estimated = {true, true, false, false};
    radar.scan_phase_s = 0.5;
  }
  setup.targets[1] = {"a2", model::MotionKind::constant_velocity,
                      test::motion({-10000.0, 30000.0, 200.0, -90.0})};
  setup.references[0].sigma_m = 1e-9;
  setup.references[0].targets = {0, 1, 2};
  return setup;
}

TEST(RegistrationEkf, EqualsTheLinearGaussianPosteriorWhenTheModelIsLinear) {
  const model::RegistrationSetup truth = linear_case();
  const auto schedule = sim::report_schedule(truth, 120.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 21, 0, 0, reports);
  model::RegistrationSetup known = truth;
  for (model::RadarSetup& radar : known.radars) radar.biases[0] = radar.biases[1] = 0.0;
  RegistrationEkfOptions options;
  options.accel_sigma_mps2 = 0.0;
  // The posterior of each radar's offsets: prior N(0, diag(100^2, 1)), and a
  // row z - h(p, known biases) = (dr, dth) + w for every radar report the
  // filter uses (those after the target's second fix, at t >= 1).
  const model::ParameterLayout layout(known);
  Eigen::VectorXd posterior(layout.bias_count());
  Eigen::MatrixXd posterior_covariance = Eigen::MatrixXd::Zero(4, 4);
  for (int i = 0; i < 2; ++i) {
    const model::RadarSetup& radar = truth.radars[static_cast<std::size_t>(i)];
    Eigen::Matrix2d information = Eigen::Vector2d(1e-4, 1.0).asDiagonal();
    Eigen::Vector2d weighted = Eigen::Vector2d::Zero();
    const Eigen::Matrix2d R_inv =
        Eigen::Vector2d(1.0 / (radar.sigma_range_m * radar.sigma_range_m),
                        1.0 / (radar.sigma_bearing_rad * radar.sigma_bearing_rad))
            .asDiagonal();
    for (const model::Report& r : reports) {
      if (r.sensor != truth.radar_sensor(i) || r.time_s < 1.0) continue;
      const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
      model::RadarBiases no_offsets = radar.biases;
      no_offsets[0] = no_offsets[1] = 0.0;
      const Eigen::Vector2d h =
          model::report_measurement(radar.site_m, target.kind, target.theta, r.time_s, no_offsets);
      const Eigen::Vector2d y(r.value[0] - h[0], model::wrap_angle(r.value[1] - h[1]));
      information += R_inv;
      weighted += R_inv * y;
    }
    const Eigen::Matrix2d covariance = information.inverse();
    posterior.segment<2>(2 * i) = covariance * weighted;
    posterior_covariance.block<2, 2>(2 * i, 2 * i) = covariance;
  }
  for (bool unscented : {false, true}) {
    options.unscented = unscented;
    RegistrationEkf filter(known, options);
    for (const model::Report& r : reports) filter.add(r);
    const RegistrationEstimate& e = filter.estimate();
    // A 1e-9 m reference is below what the covariance's arithmetic resolves
    // beside biases known to 100 m: its innovations' normalisation is rounding,
    // so the fit test (DESIGN G8) is not meaningful here; the estimate is.
    ASSERT_TRUE(e.summary.status == Status::converged || e.summary.status == Status::poor_fit);
    for (int i = 0; i < 4; ++i) {
      const double sigma = std::sqrt(posterior_covariance(i, i));
      EXPECT_NEAR(e.x[i], posterior[i], 1e-6 * sigma) << i << " unscented " << unscented;
      for (int k = 0; k < 4; ++k) {
        EXPECT_NEAR(e.bias_covariance(i, k), posterior_covariance(i, k),
                    1e-6 * sigma * std::sqrt(posterior_covariance(k, k)))
            << i << "," << k << " unscented " << unscented;
      }
    }
  }
}

// Honest covariance on constant-velocity and gently turning aircraft (the ATC
// case, all four biases of both radars): over M = 100 trials the mean NEES of
// 8 parameters has sd sqrt(2 * 8 / M) = 0.4, so 4 sd is 1.6 either side.
TEST(RegistrationEkf, NeesIsInItsBandOnTheAtcCase) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.references[0].targets = {0, 1, 2};
  model::RegistrationSetup known = truth;
  for (model::RadarSetup& radar : known.radars) radar.biases.setZero();
  const auto schedule = sim::report_schedule(truth, 240.0);
  std::vector<model::Report> reports(schedule.size());
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());
  RegistrationEkf filter(known, {});
  const int trials = 100;
  double nees = 0.0;
  for (int trial = 0; trial < trials; ++trial) {
    sim::generate_reports(truth, schedule, 9, 0, static_cast<std::uint64_t>(trial), reports);
    filter.reset();
    for (const model::Report& r : reports) filter.add(r);
    const RegistrationEstimate& e = filter.estimate();
    Eigen::VectorXd error = e.x - beta;
    error[1] = model::wrap_angle(error[1]);
    error[5] = model::wrap_angle(error[5]);
    nees += error.dot(e.bias_covariance.ldlt().solve(error)) / trials;
  }
  EXPECT_GT(nees, 8.0 - 1.6);
  EXPECT_LT(nees, 8.0 + 1.6);
}

// On the earth (DESIGN A5): the two SSRs with ADS-B on two of four climbing
// and turning aircraft, each target's state its plane point and height with
// their rates.  Over M = 60 trials the mean NEES of 8 parameters has sd
// sqrt(2 * 8 / M) = 0.52, so 4 sd is 2.1 either side.  Its efficiency
// against G4 is at least 0.57 (chi2(60)/60's 1e-4 quantile) and at most 1.4,
// but the time biases': a filter does not smooth, and a time bias is told by
// the whole track (2.1 for radar north's here), at most 2.5.
void expect_consistent_on_the_earth(bool ssr) {
  model::RegistrationSetup truth = test::earth_setup();
  for (model::RadarSetup& radar : truth.radars) radar.reports_altitude = ssr;
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const auto schedule = sim::report_schedule(truth, test::kEarthDuration);
  const Eigen::MatrixXd bound = registration_bound(truth, schedule);
  std::vector<model::Report> reports(schedule.size());
  const model::ParameterLayout layout(truth);
  const int nb = layout.bias_count();
  const Eigen::VectorXd beta = layout.pack(truth).head(nb);
  RegistrationEkf filter(known, {});
  const int trials = 60;
  double nees = 0.0;
  Eigen::VectorXd squared = Eigen::VectorXd::Zero(nb);
  for (int trial = 0; trial < trials; ++trial) {
    sim::generate_reports(truth, schedule, 19, 0, static_cast<std::uint64_t>(trial), reports);
    filter.reset();
    for (const model::Report& r : reports) filter.add(r);
    const RegistrationEstimate& e = filter.estimate();
    ASSERT_EQ(e.summary.status, Status::converged) << trial;
    const Eigen::VectorXd error = e.x - beta;
    squared += error.cwiseProduct(error) / trials;
    nees += error.dot(e.bias_covariance.ldlt().solve(error)) / trials;
  }
  for (int i = 0; i < nb; ++i) {
    const double efficiency = std::sqrt(squared[i] / bound(i, i));
    const bool time = layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::time_bias;
    EXPECT_GE(efficiency, 0.57) << layout.name(i);
    EXPECT_LE(efficiency, time ? 2.5 : 1.4) << layout.name(i);
  }
  EXPECT_NEAR(nees, 8.0, 2.1);
}

TEST(RegistrationEkf, IsConsistentOnTheEarth) { expect_consistent_on_the_earth(true); }

// The same with PSRs: the two aircraft without ADS-B enter at 9 km (their
// plots located there, the 3 km sigma carried through the location), and
// the filter stays consistent.
TEST(RegistrationEkf, IsConsistentOnTheEarthWithPsrs) { expect_consistent_on_the_earth(false); }

}  // namespace
}  // namespace biasreg::est

namespace biasreg::est {
namespace {

// DESIGN G8 for a filter: without a reference the filter linearises a 1 rad
// bearing bias badly and diverges (estimates ~100 sigma off); the sum of its
// normalised innovations squared fails the test in every trial, so it is
// `poor-fit`, never converged.  With no bearing bias the same filter passes.
TEST(RegistrationEkf, DivergenceIsPoorFit) {
  for (double bias : {1.0, 0.0}) {
    const model::RegistrationSetup truth = test::relative_setup(bias);
    const model::RegistrationSetup known = model::known_to_estimators(truth);
    const auto schedule = sim::report_schedule(truth, test::kRelativeDuration);
    std::vector<model::Report> reports(schedule.size());
    for (std::uint64_t trial = 0; trial < 10; ++trial) {
      sim::generate_reports(truth, schedule, 5, 0, trial, reports);
      const RegistrationEstimate r = estimate_registration_ekf(known, reports, {});
      EXPECT_EQ(r.summary.status, bias > 0.0 ? Status::poor_fit : Status::converged)
          << "bias " << bias << " trial " << trial;
      // Two innovations a report once its target is in the filter.
      EXPECT_GT(r.summary.fit.degrees_of_freedom, 1.8 * static_cast<double>(reports.size()));
      EXPECT_LE(r.summary.fit.degrees_of_freedom, 2.0 * static_cast<double>(reports.size()));
    }
  }
}

}  // namespace
}  // namespace biasreg::est

namespace biasreg::est {
namespace {

// The ATC case with radar 0's time bias known and non-zero (so the radar
// rows' velocity columns, -tau dh/dp, are not zero) and its offsets and gain
// estimated; target 0 enters the filter from two fixes 1 s apart (its
// velocity uncertain to ~17 m/s).
struct OneTarget {
  model::RegistrationSetup setup = test::atc_setup();
  RegistrationEkfOptions options;
  std::unique_ptr<RegistrationEkf> filter;
  model::Report fix(double t, int target) const {
    const model::TargetSetup& s = setup.targets[static_cast<std::size_t>(target)];
    model::Measurement z(2);
    z = model::motion_position(s.kind, s.theta, t) + Eigen::Vector2d(7.0, -4.0);
    return {t, setup.reference_sensor(0), target, z};
  }
  explicit OneTarget(const RobustLoss& loss = {}) {
    options.loss = loss;
    for (model::RadarSetup& radar : setup.radars) {
      radar.estimated = {true, true, true, false};
      radar.biases.setZero();
    }
    setup.radars[0].biases[3] = 0.8;  // known
    filter = std::make_unique<RegistrationEkf>(setup, options);
    filter->add(fix(0.0, 0));
    filter->add(fix(1.0, 0));
  }
};

// DESIGN G7's prediction: over dt every moving target's block goes to
// F P F' + Q, F = [I dt I; 0 I], Q = sigma_a^2 [dt^4/4 dt^3/2; dt^3/2 dt^2]
// per axis (white acceleration constant over the step), written out here.
TEST(RegistrationEkf, PredictionIsFPFtPlusQ) {
  OneTarget c;
  const Eigen::MatrixXd P = c.filter->covariance();
  const Eigen::VectorXd x = c.filter->state();
  c.filter->add(c.fix(3.0, 1));  // target 1's first fix: a prediction of target 0 alone
  const double dt = 2.0, q = c.options.accel_sigma_mps2 * c.options.accel_sigma_mps2;
  Eigen::MatrixXd F = Eigen::MatrixXd::Identity(P.rows(), P.cols());
  F(0, 2) = F(1, 3) = dt;
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(P.rows(), P.cols());
  for (int axis = 0; axis < 2; ++axis) {
    Q(axis, axis) = q * std::pow(dt, 4) / 4.0;
    Q(axis, 2 + axis) = Q(2 + axis, axis) = q * std::pow(dt, 3) / 2.0;
    Q(2 + axis, 2 + axis) = q * dt * dt;
  }
  const Eigen::MatrixXd expected = F * P * F.transpose() + Q;
  const Eigen::MatrixXd& got = c.filter->covariance();
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    for (Eigen::Index j = 0; j < P.cols(); ++j) {
      EXPECT_NEAR(got(i, j), expected(i, j), 1e-9 * std::sqrt(expected(i, i) * expected(j, j)))
          << i << "," << j;
    }
  }
  EXPECT_VEC_NEAR(c.filter->state(), (F * x).eval(), 1e-9);
}

// DESIGN G7's radar update is the EKF's: H by central differences of
// h(x) = measure(p - v tau, v, b) over every state, S = H P H' + R,
// K = P H' S^-1, x + K nu, P - K S K'; computed here for a plot at the stamp
// of the last fix (no prediction) and compared with the filter's.
// (With loss = huber, an innovation of d^2 = nu' S^-1 nu beyond c^2 scales the
// gain by w = c / sqrt(d^2) and the covariance update by 2 w - w^2.)
void expect_extended_kalman_update(const RobustLoss& loss, double range_sigmas);

TEST(RegistrationEkf, RadarUpdateIsTheExtendedKalmanUpdate) {
  expect_extended_kalman_update({}, 1.0);
  RobustLoss huber;
  huber.kind = LossKind::huber;
  huber.gate_sigma = kDefaultGateSigma;
  expect_extended_kalman_update(huber, 1.0);  // within c: the plain update
  expect_extended_kalman_update(huber, 4.0);  // between c and the gate: down-weighted
}

void expect_extended_kalman_update(const RobustLoss& loss, double range_sigmas) {
  OneTarget c(loss);
  const Eigen::VectorXd x = c.filter->state();
  const Eigen::MatrixXd P = c.filter->covariance();
  const model::Sensors sensors(c.setup);
  const model::ParameterLayout layout(c.setup);
  const int n = static_cast<int>(x.size()), bias_offset = 4 * 3;
  auto h = [&](const Eigen::VectorXd& s) {
    model::RadarBiases b = c.setup.radars[0].biases;
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int i = layout.bias_index(0, static_cast<model::BiasKind>(k));
      if (i >= 0) b[k] = s[bias_offset + i];
    }
    const model::Place p(s[0], s[1], 0.0), v(s[2], s[3], 0.0);
    return Eigen::Vector2d(sensors[0].measure(p - v * b[3], v, b).head<2>());
  };
  Eigen::MatrixXd H(2, n);
  for (int i = 0; i < n; ++i) {
    const double step = 1e-6 * std::max(1.0, std::sqrt(P(i, i)));
    Eigen::VectorXd up = x, down = x;
    up[i] += step;
    down[i] -= step;
    const Eigen::Vector2d d = h(up) - h(down);
    H.col(i) = Eigen::Vector2d(d[0], model::wrap_angle(d[1])) / (2.0 * step);
  }
  EXPECT_GT(H.block(0, 2, 2, 2).norm(), 0.1) << "the velocity columns matter";
  const model::RadarSetup& radar = c.setup.radars[0];
  const Eigen::Matrix2d R = Eigen::Vector2d(radar.sigma_range_m * radar.sigma_range_m,
                                            radar.sigma_bearing_rad * radar.sigma_bearing_rad)
                                .asDiagonal();
  const Eigen::Vector2d predicted = h(x);
  const Eigen::Matrix2d S = H * P * H.transpose() + R;
  // The plot: the prediction moved by `range_sigmas` of the innovation's
  // range sigma, and 2 mrad.
  model::Measurement z(2);
  z << predicted[0] + range_sigmas * std::sqrt(S(0, 0)), model::wrap_angle(predicted[1] + 2e-3);
  const Eigen::Vector2d nu(z[0] - predicted[0], model::wrap_angle(z[1] - predicted[1]));
  const Eigen::MatrixXd K = P * H.transpose() * S.inverse();
  const double d2 = nu.dot(S.inverse() * nu);
  const double w = loss.weight(d2);
  if (loss.robust()) {
    EXPECT_FALSE(loss.beyond_gate(d2)) << d2;
    if (range_sigmas > 3.5) {
      EXPECT_LT(w, 0.9) << "the case is down-weighted: d2 " << d2;
    }
  }
  const Eigen::VectorXd x_expected = x + w * K * nu;
  const Eigen::MatrixXd P_expected = P - (2.0 * w - w * w) * K * S * K.transpose();
  c.filter->add({1.0, c.setup.radar_sensor(0), 0, z});
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(c.filter->state()[i], x_expected[i], 1e-5 * std::sqrt(P(i, i))) << i;
    for (int j = 0; j < n; ++j) {
      EXPECT_NEAR(c.filter->covariance()(i, j), P_expected(i, j), 1e-5 * std::sqrt(P(i, i) * P(j, j)))
          << i << "," << j;
    }
  }
}

}  // namespace
}  // namespace biasreg::est
