#include "estimators/polar_regression.hpp"

#include <Eigen/Dense>

#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

struct Case {
  model::RegistrationSetup truth = test::atc_setup();  // ADS-B on a1, a2; a3 has none
  model::RegistrationSetup known;
  std::vector<model::Report> reports;
  explicit Case(double duration_s) {
    const auto schedule = sim::report_schedule(truth, duration_s);
    reports.resize(schedule.size());
    sim::generate_reports(truth, schedule, 3, 0, 0, reports);
    known = truth;
    known.radars[0].estimated = {true, true, false, true};  // west: the gain known
    known.radars[0].biases << 0.0, 0.0, 3e-4, 0.0;
    for (int b = 0; b < model::kBiasKinds; ++b) known.radars[1].biases[b] = 0.0;
  }
};

// The ATC radars with ADS-B at 1 s on three aircraft, a3 flying over the west
// site: at t = 100 s it passes `miss_m` from it at 200 m/s.
model::RegistrationSetup overflight_setup(double miss_m) {
  model::RegistrationSetup setup = test::atc_setup();
  setup.references[0].targets = {0, 1, 2};
  setup.targets[2].theta = test::motion({-40000.0, miss_m, 200.0, 0.0});
  return setup;
}

// The estimate and its claimed covariance written out densely (DESIGN G6):
// each usable radar report's local track by a dense solve of its own (a
// line, a parabola for a turning target), its two rows over every estimated
// bias, linearised or, near a site, exact (the rule of the header, with the
// default time-bias bound); a dense Gauss-Newton over all rows from the
// linearised rows' solution; then the sandwich H^-1 A' E E' A H^-1 of the
// whitened rows, E their errors per unit noise source: each row's radar
// noise, each fix's x and y through the fit's pseudo-inverse.
struct DenseReference {
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;        // the sandwich
  Eigen::MatrixXd independent_rows;  // H^-1, the rows taken as independent
  int exact_reports = 0, dropped_reports = 0;
  int late_reports = 0;  // the fix completing the window came over 60 s after its end
};

DenseReference dense_reference(const model::RegistrationSetup& setup,
                               std::span<const model::Report> reports) {
  const double time_bias_bound_s = PolarRegressionOptions{}.time_bias_bound_s;
  const model::ParameterLayout layout(setup);
  std::vector<const model::Report*> all_fixes;
  for (const model::Report& f : reports) {
    if (setup.reference_of(f.sensor) >= 0) all_fixes.push_back(&f);
  }
  const auto sigma_of = [&](std::size_t f) {
    return setup.references[static_cast<std::size_t>(setup.reference_of(all_fixes[f]->sensor))]
        .sigma_m;
  };
  struct Used {
    const model::Report* report;
    Eigen::Vector2d p_g, v_g;
    std::vector<std::pair<std::size_t, Eigen::Vector2d>> fixes;  // fix, (c_f, d_f)
    bool exact;
  };
  DenseReference dense;
  std::vector<Used> used;
  for (const model::Report& r : reports) {
    if (setup.radar_of(r.sensor) < 0) continue;
    std::vector<std::size_t> fixes;  // indices into all_fixes
    for (std::size_t k = 0; k < all_fixes.size(); ++k) {
      if (all_fixes[k]->target == r.target) fixes.push_back(k);
    }
    const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(setup.radar_of(r.sensor))];
    const auto time = [&](std::size_t k) { return all_fixes[fixes[k]]->time_s; };
    const double t = r.time_s, half = 0.5 * radar.scan_period_s;
    if (fixes.empty() || !(time(fixes.size() - 1) > t + half) || time(0) > t) continue;
    std::size_t i0 = 0;
    while (i0 + 1 < fixes.size() && time(i0 + 1) <= t) ++i0;
    std::size_t lo = i0, hi = i0 + 1;
    while (lo > 0 && time(lo - 1) >= t - half) --lo;
    while (hi + 1 < fixes.size() && time(hi + 1) <= t + half) ++hi;
    const model::MotionKind kind = setup.targets[static_cast<std::size_t>(r.target)].kind;
    const int degree = kind == model::MotionKind::stationary          ? 0
                       : kind == model::MotionKind::constant_velocity ? 1
                                                                      : 2;
    // The report is used when the first fix after its window comes: the
    // fixes after that one are not there yet.
    std::size_t arrived = hi + 1;
    while (time(arrived - 1) <= t + half) ++arrived;
    if (time(arrived - 1) - (t + half) > 60.0) {  // a reference gap: no track through it
      ++dense.late_reports;
      continue;
    }
    if (static_cast<int>(hi - lo) < degree && lo > 0) --lo;
    if (static_cast<int>(hi - lo) < degree && hi + 1 < arrived) ++hi;
    if (static_cast<int>(hi - lo) < degree) continue;
    // Weighted polynomial p(s) = p_g + v_g (s - t) + ..., both axes at once.
    const auto n = static_cast<Eigen::Index>(hi - lo + 1);
    Eigen::MatrixXd X(n, degree + 1), P(n, 2);
    for (Eigen::Index k = 0; k < n; ++k) {
      const std::size_t f = fixes[lo + static_cast<std::size_t>(k)];
      for (int c = 0; c <= degree; ++c)
        X(k, c) = std::pow(all_fixes[f]->time_s - t, c) / sigma_of(f);
      P.row(k) = all_fixes[f]->value.transpose() / sigma_of(f);
    }
    const Eigen::MatrixXd pinv = X.completeOrthogonalDecomposition().pseudoInverse();
    const Eigen::MatrixXd track = pinv * P;  // rows: p_g', v_g', ...
    Used u{&r,
           track.row(0).transpose(),
           degree > 0 ? Eigen::Vector2d(track.row(1).transpose()) : Eigen::Vector2d::Zero(),
           {},
           false};
    for (Eigen::Index k = 0; k < n; ++k) {
      const std::size_t f = fixes[lo + static_cast<std::size_t>(k)];
      u.fixes.emplace_back(f, Eigen::Vector2d(pinv(0, k) / sigma_of(f),
                                              degree > 0 ? pinv(1, k) / sigma_of(f) : 0.0));
    }
    // Near the site: too near, or the exact model.
    const double variance = pinv.row(0).squaredNorm();
    const double r_g = (u.p_g - radar.site_m).norm();
    const double bound = radar.estimated[3] ? time_bias_bound_s : std::abs(radar.biases[3]);
    const double nearest = r_g - u.v_g.norm() * bound;
    if (nearest < 10.0 * std::sqrt(variance)) {
      ++dense.dropped_reports;
      continue;
    }
    const double range_error = 0.5 * bound * bound * u.v_g.squaredNorm() / nearest;
    const double s2_range = radar.sigma_range_m * radar.sigma_range_m + variance;
    const double s2_bearing =
        radar.sigma_bearing_rad * radar.sigma_bearing_rad + variance / (r_g * r_g);
    u.exact = range_error > 0.1 * std::sqrt(s2_range) ||
              range_error / nearest > 0.1 * std::sqrt(s2_bearing);
    dense.exact_reports += u.exact ? 1 : 0;
    used.push_back(u);
  }
  // The whitened rows at x: residuals, Jacobians and errors per unit noise.
  const auto rows = static_cast<Eigen::Index>(2 * used.size());
  const auto sources = rows + 2 * static_cast<Eigen::Index>(all_fixes.size());
  Eigen::MatrixXd A(rows, layout.bias_count()), E(rows, sources);
  Eigen::VectorXd residual(rows);
  const auto rows_at = [&](const Eigen::VectorXd& x, bool linear_only) {
    A.setZero();
    E.setZero();
    residual.setZero();
    for (std::size_t k = 0; k < used.size(); ++k) {
      const Used& u = used[k];
      if (linear_only && u.exact) continue;
      const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(u.report->sensor)];
      const model::RadarBiases b = layout.radar_biases(u.report->sensor, x);
      const double tau = b[3];
      Eigen::Vector2d h, s_range, s_bearing;
      Eigen::Vector4d J_range, J_bearing;
      double variance = 0.0;
      for (const auto& [f, cd] : u.fixes) {
        const double coefficient = cd[0] - (u.exact ? tau : 0.0) * cd[1];
        variance += sigma_of(f) * sigma_of(f) * coefficient * coefficient;
      }
      if (!u.exact) {
        const Eigen::Vector2d q = u.p_g - radar.site_m;
        const double r_g = q.norm();
        const Eigen::Vector2d e = q / r_g, e_perp(-e.y(), e.x());
        J_range << 1.0, 0.0, r_g, -e.dot(u.v_g);
        J_bearing << 0.0, 1.0, 0.0, -e_perp.dot(u.v_g) / r_g;
        h << r_g + J_range.dot(b), std::atan2(q.y(), q.x()) + J_bearing.dot(b);
        s_range = e;
        s_bearing = e_perp / r_g;
      } else {
        const Eigen::Vector2d q = u.p_g - u.v_g * tau - radar.site_m;
        const double range = q.norm();
        const Eigen::Vector2d e = q / range, e_perp(-e.y(), e.x());
        J_range << 1.0, 0.0, range, -(1.0 + b[2]) * e.dot(u.v_g);
        J_bearing << 0.0, 1.0, 0.0, -e_perp.dot(u.v_g) / range;
        h << (1.0 + b[2]) * range + b[0], std::atan2(q.y(), q.x()) + b[1];
        s_range = (1.0 + b[2]) * e;
        s_bearing = e_perp / range;
      }
      const double r_g = (u.p_g - u.v_g * (u.exact ? tau : 0.0) - radar.site_m).norm();
      const double gain2 = u.exact ? (1.0 + b[2]) * (1.0 + b[2]) : 1.0;
      const double s_radar[2] = {radar.sigma_range_m, radar.sigma_bearing_rad};
      const double whiten[2] = {1.0 / std::sqrt(s_radar[0] * s_radar[0] + gain2 * variance),
                                1.0 / std::sqrt(s_radar[1] * s_radar[1] + variance / (r_g * r_g))};
      const Eigen::Vector4d J[2] = {J_range, J_bearing};
      const Eigen::Vector2d s[2] = {s_range, s_bearing};
      for (int row = 0; row < 2; ++row) {
        const auto at = static_cast<Eigen::Index>(2 * k) + row;
        const double difference = u.report->value[row] - h[row];
        residual[at] = whiten[row] * (row == 1 ? model::wrap_angle(difference) : difference);
        for (int kind = 0; kind < model::kBiasKinds; ++kind) {
          const int i = layout.bias_index(u.report->sensor, static_cast<model::BiasKind>(kind));
          if (i >= 0) A(at, i) = whiten[row] * J[row][kind];
        }
        E(at, at) = whiten[row] * s_radar[row];
        for (const auto& [f, cd] : u.fixes) {
          const Eigen::Vector2d share = -whiten[row] * (cd[0] - tau * cd[1]) * sigma_of(f) * s[row];
          E(at, rows + 2 * static_cast<Eigen::Index>(f)) = share.x();
          E(at, rows + 2 * static_cast<Eigen::Index>(f) + 1) = share.y();
        }
      }
    }
  };
  dense.x = Eigen::VectorXd::Zero(layout.bias_count());
  for (int iteration = 0; iteration < 50; ++iteration) {
    rows_at(dense.x, iteration == 0);
    const Eigen::VectorXd step = A.colPivHouseholderQr().solve(residual);
    dense.x += step;
    if (iteration > 0 && (step.array().abs() <= 1e-14 * (1.0 + dense.x.array().abs())).all()) {
      break;
    }
  }
  rows_at(dense.x, false);
  dense.independent_rows = (A.transpose() * A).inverse();
  const Eigen::MatrixXd gain = dense.independent_rows * A.transpose() * E;
  dense.covariance = gain * gain.transpose();
  return dense;
}

// |a - b| <= tolerance sqrt(reference_ii reference_kk), entry by entry.
::testing::AssertionResult CovarianceNear(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                          double tolerance) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure() << "the shapes differ";
  }
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index k = 0; k < a.cols(); ++k) {
      const double scale = std::sqrt(b(i, i) * b(k, k));
      if (!(std::abs(a(i, k) - b(i, k)) <= tolerance * scale)) {
        return ::testing::AssertionFailure()
               << "(" << i << ", " << k << "): " << a(i, k) << " against " << b(i, k) << ", beyond "
               << tolerance << " of sqrt(C_ii C_kk) = " << scale;
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// The estimate is the dense solve's: converged, each bias to 1e-8 of its
// sigma, the sandwich to 1e-10 of it.
void expect_equals_dense(const RegistrationEstimate& e, const DenseReference& dense) {
  ASSERT_EQ(e.summary.status, Status::converged);
  ASSERT_EQ(e.x.size(), dense.x.size());
  for (Eigen::Index i = 0; i < dense.x.size(); ++i) {
    EXPECT_NEAR(e.x[i], dense.x[i], 1e-8 * std::sqrt(dense.covariance(i, i))) << i;
  }
  EXPECT_TRUE(CovarianceNear(e.bias_covariance, dense.covariance, 1e-10));
}

// The covariance is the sandwich over every estimated bias of both radars;
// before it was H^-1 (each report's rows independent, no cross-radar block),
// which this case tells apart from it by several percent.
TEST(PolarRegression, EqualsADenseLeastSquaresSolve) {
  const Case c(120.0);
  const DenseReference dense = dense_reference(c.known, c.reports);
  PolarRegression estimator(c.known, c.reports.size());
  std::size_t fixes = 0;
  for (const model::Report& r : c.reports) {
    estimator.add(r);
    fixes += c.known.reference_of(r.sensor) >= 0 ? 1 : 0;
  }
  EXPECT_LT(estimator.held_fixes(), fixes);  // streamed: the dense solve holds them all
  const RegistrationEstimate& e = estimator.estimate();
  ASSERT_EQ(e.summary.status, Status::converged);
  ASSERT_EQ(e.x.size(), dense.x.size());
  for (Eigen::Index i = 0; i < dense.x.size(); ++i) {
    EXPECT_NEAR(e.x[i], dense.x[i], 1e-8 * std::sqrt(dense.covariance(i, i))) << i;
  }
  EXPECT_TRUE(CovarianceNear(e.bias_covariance, dense.covariance, 1e-10));
  EXPECT_FALSE(CovarianceNear(dense.independent_rows, dense.covariance, 0.01));
  // Its own information (G5's and G9's question) is H, the rows' normal matrix.
  EXPECT_TRUE(CovarianceNear(e.bias_information.inverse(), dense.independent_rows, 1e-10));
  // The radars' estimates are correlated through the fixes they share (a
  // correlation of 0.04 here; H^-1 has no cross-radar block).
  const model::ParameterLayout layout(c.known);
  double cross = 0.0;
  for (Eigen::Index i = 0; i < dense.x.size(); ++i) {
    for (Eigen::Index k = 0; k < dense.x.size(); ++k) {
      if (layout.biases()[static_cast<std::size_t>(i)].radar == 0 &&
          layout.biases()[static_cast<std::size_t>(k)].radar == 1) {
        cross = std::max(cross, std::abs(e.bias_covariance(i, k)) /
                                    std::sqrt(e.bias_covariance(i, i) * e.bias_covariance(k, k)));
      }
    }
  }
  EXPECT_GT(cross, 0.02);
}

// Near the west site the time bias moves the target's bearing by up to a
// radian: there the rows take the exact model (and the nearest stamps none),
// and the estimate and the sandwich still equal the dense solve's.
TEST(PolarRegression, EqualsADenseSolveNearASite) {
  const model::RegistrationSetup truth = overflight_setup(150.0);
  const auto schedule = sim::report_schedule(truth, 160.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 5, 0, 0, reports);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const DenseReference dense = dense_reference(known, reports);
  EXPECT_GT(dense.exact_reports, 10);
  EXPECT_GT(dense.dropped_reports, 0);
  PolarRegression estimator(known, reports.size());
  std::size_t fixes = 0;
  for (const model::Report& r : reports) {
    estimator.add(r);
    fixes += known.reference_of(r.sensor) >= 0 ? 1 : 0;
  }
  // Streamed: fixes let go, those the exact rows use kept (the estimate
  // would fail on one it lost).
  EXPECT_LT(estimator.held_fixes(), fixes);
  const RegistrationEstimate& e = estimator.estimate();
  ASSERT_EQ(e.summary.status, Status::converged);
  EXPECT_GT(e.summary.iterations, 1);
  for (Eigen::Index i = 0; i < dense.x.size(); ++i) {
    EXPECT_NEAR(e.x[i], dense.x[i], 1e-8 * std::sqrt(dense.covariance(i, i))) << i;
  }
  EXPECT_TRUE(CovarianceNear(e.bias_covariance, dense.covariance, 1e-10));
  // H with the exact rows' Jacobians at the solution.
  EXPECT_TRUE(CovarianceNear(e.bias_information.inverse(), dense.independent_rows, 1e-10));
}

// Noise-free reports: the linearised model is exact up to its neglected
// second-order terms, so every bias comes back to a small fraction of sigma.
TEST(PolarRegression, NoiseFreeReportsRecoverTheBiases) {
  const Case c(240.0);
  const auto schedule = sim::report_schedule(c.truth, 240.0);
  PolarRegression estimator(c.known, schedule.size());
  for (const model::Report& r : schedule) estimator.add(r);
  const RegistrationEstimate& e = estimator.estimate();
  const model::ParameterLayout layout(c.known);
  const Eigen::VectorXd beta = layout.pack(c.truth).head(layout.bias_count());
  for (Eigen::Index i = 0; i < beta.size(); ++i) {
    EXPECT_NEAR(e.x[i], beta[i], 0.2 * std::sqrt(e.bias_covariance(i, i))) << i;
  }
}

// A turning target's track near each stamp is a parabola: through a turn of
// 4 m/s^2 a line is off by metres at every stamp, and from noise-free reports
// it gave the range offset 3.4 m (14 sigma) off.
TEST(PolarRegression, TurningTargetsTrackIsAParabola) {
  model::RegistrationSetup truth;
  model::RadarSetup radar;
  radar.name = "radar";
  radar.scan_period_s = 4.0;
  radar.sigma_range_m = 1.0;
  radar.sigma_bearing_rad = 1e-4;
  radar.biases << 15.0, 0.002, 0.0, 0.0;
  truth.radars.push_back(radar);
  truth.references.push_back({"gps", 1.0, 0.0, 3.0, {0}});
  truth.targets.push_back({"turning", model::MotionKind::constant_turn,
                           test::motion({10000.0, 2000.0, 200.0, 1.0, 0.02})});
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const auto schedule = sim::report_schedule(truth, 240.0);
  PolarRegression estimator(known, schedule.size());
  for (const model::Report& r : schedule) estimator.add(r);
  const RegistrationEstimate& e = estimator.estimate();
  ASSERT_EQ(e.summary.status, Status::converged);
  EXPECT_NEAR(e.x[0], 15.0, 0.1 * std::sqrt(e.bias_covariance(0, 0)));
  EXPECT_NEAR(e.x[1], 0.002, 0.1 * std::sqrt(e.bias_covariance(1, 1)));
}

// With fixes every 8 s and scans every 4 s a turning target's parabola takes
// a fix from before the window: the fixes let go over 20 minutes (DESIGN G6,
// streamed) are never those, and the estimate is the dense solve's.
TEST(PolarRegression, EqualsADenseSolveOnATurnWithSparseFixes) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.references[0].period_s = 8.0;
  truth.references[0].targets = {1};  // a2, turning
  const auto schedule = sim::report_schedule(truth, 1200.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 7, 0, 0, reports);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const DenseReference dense = dense_reference(known, reports);
  PolarRegression estimator(known, reports.size());
  for (const model::Report& r : reports) estimator.add(r);
  EXPECT_LT(estimator.held_fixes(), 1200 / 8 / 2);
  expect_equals_dense(estimator.estimate(), dense);
}

// A report waits until its window is complete: on every prefix of the
// reports (cut anywhere, so windows are left open at the end) the estimate
// uses exactly the reports the dense solve takes.
TEST(PolarRegression, UsesOnlyReportsWhoseWindowIsComplete) {
  const Case c(60.0);
  PolarRegression running(c.known, c.reports.size());
  for (std::size_t n = 120; n <= c.reports.size(); n += 53) {
    const std::span<const model::Report> prefix(c.reports.data(), n);
    running.reset();
    for (const model::Report& r : prefix) running.add(r);
    const RegistrationEstimate& e = running.estimate();
    const DenseReference dense = dense_reference(c.known, prefix);
    for (Eigen::Index i = 0; i < dense.x.size(); ++i) {
      EXPECT_NEAR(e.x[i], dense.x[i], 1e-8 * std::sqrt(dense.covariance(i, i))) << n << " " << i;
    }
    EXPECT_TRUE(CovarianceNear(e.bias_covariance, dense.covariance, 1e-10)) << n;
  }
}

// Streamed (DESIGN G6): what it holds does not grow with the recording's
// length; held in full it would grow 4 times from 10 to 40 minutes.
TEST(PolarRegression, HoldsWhatIsInReachNotTheRecording) {
  const Case c(2400.0);
  PolarRegression estimator(c.known, c.reports.size());
  std::size_t most_fixes = 0, most_reports = 0, at_ten_fixes = 0, at_ten_reports = 0;
  for (const model::Report& r : c.reports) {
    estimator.add(r);
    most_fixes = std::max(most_fixes, estimator.held_fixes());
    most_reports = std::max(most_reports, estimator.held_reports());
    if (r.time_s <= 600.0) {
      at_ten_fixes = most_fixes;
      at_ten_reports = most_reports;
    }
  }
  ASSERT_GT(at_ten_fixes, 0u);
  ASSERT_GT(at_ten_reports, 0u);
  // Up to twice what is in reach is held between looks (kLookEvery).
  EXPECT_LE(most_fixes, 3 * at_ten_fixes / 2);
  EXPECT_LE(most_reports, 3 * at_ten_reports / 2);
  EXPECT_EQ(estimator.estimate().summary.status, Status::converged);
}

// Aircraft that come and go (each 200 s, one more every 40 s for 40
// minutes): the room of those gone is given back, so the buffers do not grow
// with the recording either (without the sweep they grew 2.7 times).
TEST(PolarRegression, AircraftGoneTakeNoRoom) {
  model::RegistrationSetup truth = test::atc_setup();
  const model::TargetSetup a1 = truth.targets[0];
  truth.targets.clear();
  truth.references[0].targets.clear();
  for (int k = 0; k < 60; ++k) {
    model::TargetSetup target = a1;
    target.name = std::to_string(k);
    target.start_s = 40.0 * k;
    target.end_s = target.start_s + 200.0;
    truth.targets.push_back(target);
    truth.references[0].targets.push_back(k);
  }
  const auto schedule = sim::report_schedule(truth, 2400.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 3, 0, 0, reports);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  PolarRegression estimator(known, reports.size());
  std::size_t most = 0, at_ten = 0;
  for (const model::Report& r : reports) {
    estimator.add(r);
    most = std::max(most, estimator.buffer_bytes());
    if (r.time_s <= 600.0) at_ten = most;
  }
  ASSERT_GT(at_ten, 0u);
  EXPECT_LE(most, 3 * at_ten / 2);
  EXPECT_EQ(estimator.estimate().summary.status, Status::converged);
}

// A reference gap of more than a minute: the reports in it are not used
// (the fix that completes their windows comes too late), and the estimate is
// the dense solve's under that rule.
TEST(PolarRegression, ReportsInALongReferenceGapAreNotUsed) {
  const Case c(600.0);
  std::vector<model::Report> reports;
  for (const model::Report& r : c.reports) {
    const bool gap = c.known.reference_of(r.sensor) >= 0 && r.target == 0 && r.time_s > 200.0 &&
                     r.time_s < 400.0;
    if (!gap) reports.push_back(r);
  }
  const DenseReference dense = dense_reference(c.known, reports);
  EXPECT_GT(dense.late_reports, 20);
  PolarRegression estimator(c.known, reports.size());
  for (const model::Report& r : reports) estimator.add(r);
  expect_equals_dense(estimator.estimate(), dense);
}

// A1's reference stops at 100 s while both radars keep seeing it for 40
// minutes: its plots, which no fix will ever complete, are let go too.
TEST(PolarRegression, PlotsAfterTheLastFixAreNotHeldForEver) {
  const Case c(2400.0);
  PolarRegression estimator(c.known, c.reports.size());
  std::size_t most = 0, at_ten = 0;
  for (const model::Report& r : c.reports) {
    if (c.known.reference_of(r.sensor) >= 0 && r.target == 0 && r.time_s > 100.0) continue;
    estimator.add(r);
    most = std::max(most, estimator.held_reports());
    if (r.time_s <= 600.0) at_ten = most;
  }
  ASSERT_GT(at_ten, 0u);
  EXPECT_LE(most, 3 * at_ten / 2);
}

TEST(PolarRegression, RefusesAReportStampedBeforeTheLast) {
  const Case c(30.0);
  PolarRegression estimator(c.known, c.reports.size());
  estimator.add(c.reports[10]);
  EXPECT_THROW(estimator.add(c.reports[0]), std::invalid_argument);
}

// The mean NEES over trials of the claimed covariance, on `truth` told to the
// estimator as known_to_estimators() does, evaluated at `duration_s`.
double mean_nees(const model::RegistrationSetup& truth, double duration_s, int trials) {
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const model::ParameterLayout layout(known);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());
  const auto schedule = sim::report_schedule(truth, duration_s);
  std::vector<model::Report> reports(schedule.size());
  PolarRegression estimator(known, reports.size());
  double sum = 0.0;
  int poor = 0;
  for (int trial = 0; trial < trials; ++trial) {
    sim::generate_reports(truth, schedule, 11, 0, static_cast<std::uint64_t>(trial), reports);
    estimator.reset();
    for (const model::Report& r : reports) estimator.add(r);
    const RegistrationEstimate& e = estimator.estimate();
    // DESIGN G8 fails a consistent fit once in 10^4: at most 2 of up to 2000
    // trials (Poisson(0.2) exceeds 2 with probability 1e-3).
    poor += e.summary.status == Status::poor_fit;
    EXPECT_NE(e.summary.status, Status::singular) << "trial " << trial;
    Eigen::VectorXd error = e.x - beta;
    for (Eigen::Index i = 0; i < error.size(); ++i) {
      if (layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias) {
        error[i] = model::wrap_angle(error[i]);
      }
    }
    sum += error.dot(e.bias_covariance.ldlt().solve(error));
  }
  EXPECT_LE(poor, 2) << "poor fits in " << trials << " trials";
  return sum / trials;
}

// Fixes 8 s apart against 4 s and 5 s scans: every stamp's line rests on the
// two fixes around it, shared by the stamps of both radars between them.
// Taken as independent rows the NEES was about 10 of 8.  A mean of n NEES of
// d parameters has sigma sqrt(2 d / n) when the covariance is right: the
// tolerance is 4 of those.
TEST(PolarRegression, ClaimedCovarianceMatchesItsErrorsWithSparseFixes) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.references[0].period_s = 8.0;
  truth.references[0].targets = {0, 1, 2};
  constexpr int kTrials = 1000;
  const double d = 8.0;
  EXPECT_NEAR(mean_nees(truth, 240.0, kTrials), d, 4.0 * std::sqrt(2.0 * d / kTrials));
}

// An aircraft passing 60 m from the west site (the shape of
// configs/regression_near_site.toml): linearised there, the rows gave a NEES
// of 42 of 8 with the sandwich covariance (the west time bias 10 sigma off).
TEST(PolarRegression, ClaimedCovarianceMatchesItsErrorsNearASite) {
  constexpr int kTrials = 500;
  const double d = 8.0;
  EXPECT_NEAR(mean_nees(overflight_setup(60.0), 200.0, kTrials), d,
              4.0 * std::sqrt(2.0 * d / kTrials));
}

// DESIGN A5 on the earth (two SSRs, all four biases each, ADS-B on two of
// four aircraft): from noise-free reports the rows are exact up to the local
// fit of the fixes in ECEF and the neglected second-order terms.
TEST(PolarRegression, OnTheEarthNoiseFreeReportsRecoverTheBiases) {
  const model::RegistrationSetup truth = test::earth_setup();
  const auto schedule = sim::report_schedule(truth, test::kEarthDuration);
  PolarRegression estimator(model::known_to_estimators(truth), schedule.size());
  for (const model::Report& r : schedule) estimator.add(r);
  const RegistrationEstimate& e = estimator.estimate();
  EXPECT_EQ(e.summary.status, Status::converged);
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());
  ASSERT_EQ(beta.size(), 8);
  for (Eigen::Index i = 0; i < beta.size(); ++i) {
    EXPECT_NEAR(e.x[i], beta[i], 0.1 * std::sqrt(e.bias_covariance(i, i))) << layout.name(static_cast<int>(i));
  }
}

// The claimed covariance on the earth with ADS-B whose vertical sigma (200
// m) is a hundred times its horizontal one: each fix's error reaches the
// slant range and azimuth rows of the stamps around it mostly along its own
// vertical.  Taken as sigma^2 I (the vertical ignored) the NEES was 9.8 of 8.
// Tolerance as above: 4 sigma of a mean of n NEES of 8.
TEST(PolarRegression, OnTheEarthClaimedCovarianceMatchesItsErrors) {
  model::RegistrationSetup truth = test::earth_setup();
  truth.references[0].sigma_m = 2.0;
  truth.references[0].sigma_height_m = 200.0;
  constexpr int kTrials = 1000;
  const double d = 8.0;
  EXPECT_NEAR(mean_nees(truth, test::kEarthDuration, kTrials), d,
              4.0 * std::sqrt(2.0 * d / kTrials));
}

TEST(PolarRegression, NeedsAReference) {
  model::RegistrationSetup setup = test::atc_setup();
  EXPECT_EQ(polar_regression_unsupported(setup), "");
  setup.references.clear();
  EXPECT_NE(polar_regression_unsupported(setup).find("radar 'west' sees no target"),
            std::string::npos);
}

}  // namespace
}  // namespace biasreg::est

namespace biasreg::est {
namespace {

// DESIGN D6 with a radar that estimates nothing: its rows enter neither the
// degrees of freedom nor the robust fit test's cost, as in the squared fit
// (with them the test failed on clean reports).  On clean reports huber's fit
// is the squared one's to within the few reports beyond its scale.
TEST(PolarRegression, RobustFitTestCountsTheRadarsItSolves) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.radars[1].estimated.fill(false);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  const auto schedule = sim::report_schedule(truth, 240.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 23, 0, 0, reports);
  PolarRegressionOptions robust;
  robust.loss.kind = LossKind::huber;
  robust.loss.gate_sigma = kDefaultGateSigma;
  PolarRegression squared_fit(known, reports.size()), huber_fit(known, reports.size(), robust);
  for (const model::Report& r : reports) {
    squared_fit.add(r);
    huber_fit.add(r);
  }
  const RegistrationEstimate squared = squared_fit.estimate();
  const RegistrationEstimate huber = huber_fit.estimate();
  ASSERT_EQ(squared.summary.status, Status::converged);
  EXPECT_EQ(huber.summary.status, Status::converged);
  EXPECT_EQ(huber.summary.fit.degrees_of_freedom, squared.summary.fit.degrees_of_freedom);
  EXPECT_NEAR(huber.summary.fit.cost, squared.summary.fit.cost, 0.05 * squared.summary.fit.cost);
}

}  // namespace
}  // namespace biasreg::est
