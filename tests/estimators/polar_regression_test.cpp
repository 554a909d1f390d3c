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

// The estimate and its claimed covariance written out densely (DESIGN G6):
// each usable radar report's two rows over every estimated bias, the
// reference track at its stamp fitted by a dense solve of its own (a line,
// a parabola for a turning target), then one weighted least-squares solve and
// the sandwich H^-1 A' W E E' W A H^-1, E the rows' errors per unit noise
// source: each row's radar noise, each fix's x and y through the fit's
// pseudo-inverse.
struct DenseReference {
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;        // the sandwich
  Eigen::MatrixXd independent_rows;  // H^-1, the rows taken as independent
};

DenseReference dense_reference(const model::RegistrationSetup& setup,
                               std::span<const model::Report> reports) {
  const model::ParameterLayout layout(setup);
  struct Row {
    int radar;
    Eigen::RowVectorXd a;
    double y, s2_radar, s2_reference;
    Eigen::Vector2d direction;  // of p_g - v_g tau's error into the row
    std::vector<std::pair<std::size_t, Eigen::Vector2d>> fixes;  // fix, (c_f, d_f)
  };
  std::vector<Row> rows;
  std::vector<const model::Report*> all_fixes;
  for (const model::Report& f : reports) {
    if (!f.from_radar) all_fixes.push_back(&f);
  }
  for (const model::Report& r : reports) {
    if (!r.from_radar) continue;
    std::vector<std::size_t> fixes;  // indices into all_fixes
    for (std::size_t k = 0; k < all_fixes.size(); ++k) {
      if (all_fixes[k]->target == r.target) fixes.push_back(k);
    }
    const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(r.sensor)];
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
    if (static_cast<int>(hi - lo) < degree && lo > 0) --lo;
    if (static_cast<int>(hi - lo) < degree && hi + 1 < fixes.size()) ++hi;
    if (static_cast<int>(hi - lo) < degree) continue;
    // Weighted polynomial p(s) = p_g + v_g (s - t) + ..., both axes at once.
    const auto n = static_cast<Eigen::Index>(hi - lo + 1);
    Eigen::MatrixXd X(n, degree + 1), P(n, 2);
    Eigen::VectorXd sigma(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      const model::Report& f = *all_fixes[fixes[lo + static_cast<std::size_t>(k)]];
      sigma[k] = setup.references[static_cast<std::size_t>(f.sensor)].sigma_m;
      for (int c = 0; c <= degree; ++c) X(k, c) = std::pow(f.time_s - t, c) / sigma[k];
      P.row(k) = f.value.transpose() / sigma[k];
    }
    const Eigen::MatrixXd pinv = X.completeOrthogonalDecomposition().pseudoInverse();
    const Eigen::MatrixXd track = pinv * P;  // rows: p_g', v_g', ...
    const Eigen::Vector2d p_g = track.row(0).transpose();
    const Eigen::Vector2d v_g =
        degree > 0 ? Eigen::Vector2d(track.row(1).transpose()) : Eigen::Vector2d::Zero();
    const double variance = pinv.row(0).squaredNorm();
    const Eigen::Vector2d q = p_g - radar.site_m;
    const double r_g = q.norm();
    const Eigen::Vector2d u = q / r_g, u_perp(-u.y(), u.x());
    const Eigen::Vector4d range_row(1.0, 0.0, r_g, -u.dot(v_g));
    const Eigen::Vector4d bearing_row(0.0, 1.0, 0.0, -u_perp.dot(v_g) / r_g);
    Row range{r.sensor,
              Eigen::RowVectorXd::Zero(layout.bias_count()),
              r.value[0] - r_g,
              radar.sigma_range_m * radar.sigma_range_m,
              variance,
              u,
              {}};
    Row bearing{r.sensor,
                range.a,
                model::wrap_angle(r.value[1] - std::atan2(q.y(), q.x())),
                radar.sigma_bearing_rad * radar.sigma_bearing_rad,
                variance / (r_g * r_g),
                u_perp / r_g,
                {}};
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int i = layout.bias_index(r.sensor, static_cast<model::BiasKind>(k));
      if (i >= 0) {
        range.a[i] = range_row[k];
        bearing.a[i] = bearing_row[k];
      } else {
        range.y -= range_row[k] * radar.biases[k];
        bearing.y -= bearing_row[k] * radar.biases[k];
      }
    }
    for (Eigen::Index k = 0; k < n; ++k) {
      const Eigen::Vector2d cd(pinv(0, k) / sigma[k], degree > 0 ? pinv(1, k) / sigma[k] : 0.0);
      range.fixes.emplace_back(fixes[lo + static_cast<std::size_t>(k)], cd);
    }
    bearing.fixes = range.fixes;
    rows.push_back(range);
    rows.push_back(bearing);
  }
  const auto m = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd A(m, layout.bias_count());
  Eigen::VectorXd y(m), w(m);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Row& row = rows[static_cast<std::size_t>(k)];
    w[k] = 1.0 / (row.s2_radar + row.s2_reference);
    A.row(k) = std::sqrt(w[k]) * row.a;
    y[k] = std::sqrt(w[k]) * row.y;
  }
  DenseReference dense;
  dense.x = A.colPivHouseholderQr().solve(y);
  dense.independent_rows = (A.transpose() * A).inverse();
  // Each row's error per unit noise source (whitened by its weight).
  const auto sources = m + 2 * static_cast<Eigen::Index>(all_fixes.size());
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(m, sources);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Row& row = rows[static_cast<std::size_t>(k)];
    const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(row.radar)];
    const int tau_index = layout.bias_index(row.radar, model::BiasKind::time_bias);
    const double tau = tau_index >= 0 ? dense.x[tau_index] : radar.biases[3];
    E(k, k) = std::sqrt(w[k] * row.s2_radar);
    for (const auto& [f, cd] : row.fixes) {
      const double sigma = setup.references[static_cast<std::size_t>(all_fixes[f]->sensor)].sigma_m;
      const Eigen::Vector2d share =
          -std::sqrt(w[k]) * (cd[0] - tau * cd[1]) * sigma * row.direction;
      E(k, m + 2 * static_cast<Eigen::Index>(f)) = share.x();
      E(k, m + 2 * static_cast<Eigen::Index>(f) + 1) = share.y();
    }
  }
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

// The covariance is the sandwich over every estimated bias of both radars;
// before it was H^-1 (each report's rows independent, no cross-radar block),
// which this case tells apart from it by several percent.
TEST(PolarRegression, EqualsADenseLeastSquaresSolve) {
  const Case c(120.0);
  const DenseReference dense = dense_reference(c.known, c.reports);
  PolarRegression estimator(c.known, c.reports.size());
  for (const model::Report& r : c.reports) estimator.add(r);
  const RegistrationEstimate& e = estimator.estimate();
  ASSERT_EQ(e.summary.status, Status::converged);
  ASSERT_EQ(e.x.size(), dense.x.size());
  for (Eigen::Index i = 0; i < dense.x.size(); ++i) {
    EXPECT_NEAR(e.x[i], dense.x[i], 1e-8 * std::sqrt(dense.covariance(i, i))) << i;
  }
  EXPECT_TRUE(CovarianceNear(e.bias_covariance, dense.covariance, 1e-10));
  EXPECT_FALSE(CovarianceNear(dense.independent_rows, dense.covariance, 0.01));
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
  for (int trial = 0; trial < trials; ++trial) {
    sim::generate_reports(truth, schedule, 11, 0, static_cast<std::uint64_t>(trial), reports);
    estimator.reset();
    for (const model::Report& r : reports) estimator.add(r);
    const RegistrationEstimate& e = estimator.estimate();
    EXPECT_EQ(e.summary.status, Status::converged);
    Eigen::VectorXd error = e.x - beta;
    for (Eigen::Index i = 0; i < error.size(); ++i) {
      if (layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias) {
        error[i] = model::wrap_angle(error[i]);
      }
    }
    sum += error.dot(e.bias_covariance.ldlt().solve(error));
  }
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

TEST(PolarRegression, NeedsAReference) {
  model::RegistrationSetup setup = test::atc_setup();
  EXPECT_EQ(polar_regression_unsupported(setup), "");
  setup.references.clear();
  EXPECT_NE(polar_regression_unsupported(setup).find("radar 'west' sees no target"),
            std::string::npos);
}

}  // namespace
}  // namespace biasreg::est
