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

// The same estimate written out as one dense weighted least-squares problem:
// each usable radar report's two rows (DESIGN G6) over every estimated bias,
// the reference line at its stamp fitted by a dense solve of its own.
void dense_solution(const model::RegistrationSetup& setup, std::span<const model::Report> reports,
                    Eigen::VectorXd& x, Eigen::MatrixXd& covariance) {
  const model::ParameterLayout layout(setup);
  std::vector<Eigen::RowVectorXd> rows;
  std::vector<double> values;
  for (const model::Report& r : reports) {
    if (!r.from_radar) continue;
    std::vector<const model::Report*> fixes;
    for (const model::Report& f : reports) {
      if (!f.from_radar && f.target == r.target) fixes.push_back(&f);
    }
    const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(r.sensor)];
    const double t = r.time_s, half = 0.5 * radar.scan_period_s;
    if (fixes.empty() || !(fixes.back()->time_s > t + half) || fixes.front()->time_s > t) continue;
    std::size_t i0 = 0;
    while (i0 + 1 < fixes.size() && fixes[i0 + 1]->time_s <= t) ++i0;
    std::vector<const model::Report*> used;
    for (std::size_t k = 0; k < fixes.size(); ++k) {
      if (std::abs(fixes[k]->time_s - t) <= half || k == i0 || k == i0 + 1) used.push_back(fixes[k]);
    }
    // Weighted line p(s) = p_g + v_g (s - t), both axes at once.
    const auto n = static_cast<Eigen::Index>(used.size());
    Eigen::MatrixXd X(n, 2), P(n, 2);
    for (Eigen::Index k = 0; k < n; ++k) {
      const double w =
          1.0 / setup.references[static_cast<std::size_t>(used[static_cast<std::size_t>(k)]->sensor)]
                    .sigma_m;
      X.row(k) << w, w * (used[static_cast<std::size_t>(k)]->time_s - t);
      P.row(k) = w * used[static_cast<std::size_t>(k)]->value.transpose();
    }
    const Eigen::MatrixXd line = X.colPivHouseholderQr().solve(P);  // rows: p_g', v_g'
    const double variance = (X.transpose() * X).inverse()(0, 0);
    const Eigen::Vector2d p_g = line.row(0).transpose(), v_g = line.row(1).transpose();
    const Eigen::Vector2d q = p_g - radar.site_m;
    const double r_g = q.norm();
    const Eigen::Vector2d u = q / r_g, u_perp(-u.y(), u.x());
    const Eigen::Vector4d range_row(1.0, 0.0, r_g, -u.dot(v_g));
    const Eigen::Vector4d bearing_row(0.0, 1.0, 0.0, -u_perp.dot(v_g) / r_g);
    double y_range = r.value[0] - r_g;
    double y_bearing = model::wrap_angle(r.value[1] - std::atan2(q.y(), q.x()));
    Eigen::RowVectorXd a_range = Eigen::RowVectorXd::Zero(layout.bias_count());
    Eigen::RowVectorXd a_bearing = a_range;
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int i = layout.bias_index(r.sensor, static_cast<model::BiasKind>(k));
      if (i >= 0) {
        a_range[i] = range_row[k];
        a_bearing[i] = bearing_row[k];
      } else {
        y_range -= range_row[k] * radar.biases[k];
        y_bearing -= bearing_row[k] * radar.biases[k];
      }
    }
    const double s_range = std::sqrt(radar.sigma_range_m * radar.sigma_range_m + variance);
    const double s_bearing = std::sqrt(radar.sigma_bearing_rad * radar.sigma_bearing_rad +
                                       variance / (r_g * r_g));
    rows.push_back(a_range / s_range);
    values.push_back(y_range / s_range);
    rows.push_back(a_bearing / s_bearing);
    values.push_back(y_bearing / s_bearing);
  }
  Eigen::MatrixXd A(static_cast<Eigen::Index>(rows.size()), layout.bias_count());
  Eigen::VectorXd y(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) {
    A.row(static_cast<Eigen::Index>(k)) = rows[k];
    y[static_cast<Eigen::Index>(k)] = values[k];
  }
  x = A.colPivHouseholderQr().solve(y);
  covariance = (A.transpose() * A).inverse();
}

TEST(PolarRegression, EqualsADenseLeastSquaresSolve) {
  const Case c(120.0);
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;
  dense_solution(c.known, c.reports, x, covariance);
  PolarRegression estimator(c.known, c.reports.size());
  for (const model::Report& r : c.reports) estimator.add(r);
  const RegistrationEstimate& e = estimator.estimate();
  ASSERT_EQ(e.summary.status, Status::converged);
  ASSERT_EQ(e.x.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double sigma = std::sqrt(covariance(i, i));
    EXPECT_NEAR(e.x[i], x[i], 1e-8 * sigma) << i;
    for (Eigen::Index k = 0; k < x.size(); ++k) {
      EXPECT_NEAR(e.bias_covariance(i, k), covariance(i, k),
                  1e-8 * sigma * std::sqrt(covariance(k, k)))
          << i << "," << k;
    }
  }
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
    Eigen::VectorXd x;
    Eigen::MatrixXd covariance;
    dense_solution(c.known, prefix, x, covariance);
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      EXPECT_NEAR(e.x[i], x[i], 1e-8 * std::sqrt(covariance(i, i))) << n << " " << i;
    }
  }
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
