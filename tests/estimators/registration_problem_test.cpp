#include "estimators/registration_problem.hpp"

#include <Eigen/LU>

#include "registration_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

struct Noisy {
  model::RegistrationSetup setup;
  std::vector<model::Report> reports;
};

Noisy atc_reports(double duration_s = 240.0) {
  Noisy n{test::atc_setup(), {}};
  const auto schedule = sim::report_schedule(n.setup, duration_s);
  n.reports.resize(schedule.size());
  sim::generate_reports(n.setup, schedule, 7, 0, 0, n.reports);
  return n;
}

// The whitened residual's Jacobian against central differences in every
// parameter, for a radar report and a reference fix.
TEST(RegistrationProblem, WhitenedJacobianMatchesCentralDifferences) {
  const Noisy n = atc_reports(20.0);
  const RegistrationProblem problem(n.setup, n.reports);
  const model::ParameterLayout& layout = problem.layout();
  const Eigen::VectorXd x = layout.pack(n.setup);
  for (const model::Report& report : n.reports) {
    const RegistrationProblem::Whitened w = problem.whiten(report, x);
    Eigen::VectorXd step(layout.size());
    // Positions get at least 1 mm: a position of 0 m must not get a step that
    // rounding of the ~1e3-sized whitened range swamps.
    for (int i = 0; i < layout.size(); ++i) {
      const std::string name = layout.name(i);
      const bool metres = name.size() > 2 && name.substr(name.size() - 2) == "_m";
      step[i] = std::max(metres ? 1e-3 : 0.0, 1e-6 * std::max(1.0, std::abs(x[i])));
    }
    const Eigen::MatrixXd numeric = test::central_difference(
        [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
          return problem.whiten(report, y).residual;
        },
        x, step);
    Eigen::MatrixXd analytic = Eigen::MatrixXd::Zero(model::kJacobianRows, layout.size());
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int index = layout.sensor_bias_index(report.sensor, static_cast<model::BiasKind>(k));
      if (index >= 0) analytic.col(index) = w.J_res_b.col(k);
    }
    const int o = layout.target_offset(report.target), m = layout.target_size(report.target);
    analytic.middleCols(o, m) = w.J_res_theta.leftCols(m);
    // Column by column: the entries span 1e-2 (whitened metres) to 1e7 (gain).
    for (int c = 0; c < layout.size(); ++c) {
      EXPECT_VEC_NEAR(analytic.col(c), numeric.col(c),
                      1e-6 * (1e-3 + numeric.col(c).cwiseAbs().maxCoeff()))
          << layout.name(c) << " " << n.setup.sensor_name(report.sensor)
          << " t=" << report.time_s;
    }
  }
}

// The Schur-complement step equals the dense solve of the full normal
// equations, with and without damping; S^-1 is the bias block of H^-1.
TEST(RegistrationProblem, SchurSolveEqualsDenseSolve) {
  const Noisy n = atc_reports();
  const RegistrationProblem problem(n.setup, n.reports);
  Eigen::VectorXd x = problem.layout().pack(n.setup);
  x[0] += 5.0;  // away from the optimum, so the gradient is not small
  ArrowheadSystem system;
  problem.linearize(x, system);
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  problem.dense(system, H, g);
  const int nb = problem.layout().bias_count();
  for (double damping : {0.0, 1e-2}) {
    Eigen::MatrixXd damped = H;
    damped.diagonal() += damping * H.diagonal();
    // The parameters span 1e-4 (gains) to 1e4 m: solve the dense system in
    // unit-diagonal scaling, where it is well conditioned.
    const Eigen::VectorXd scale = damped.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd scaled = scale.asDiagonal() * damped * scale.asDiagonal();
    const Eigen::VectorXd dense =
        scale.asDiagonal() * scaled.fullPivLu().solve(-(scale.asDiagonal() * g));
    Eigen::VectorXd schur;
    Eigen::MatrixXd covariance;
    ASSERT_TRUE(solve_arrowhead(system, problem.layout(), damping, schur, &covariance));
    EXPECT_VEC_NEAR(schur, dense, 1e-8 * dense.cwiseAbs().maxCoeff()) << damping;
    if (damping == 0.0) {
      const Eigen::MatrixXd inverse =
          (scale.asDiagonal() * scaled.inverse() * scale.asDiagonal()).topLeftCorner(nb, nb);
      EXPECT_VEC_NEAR(covariance, inverse, 1e-8 * inverse.cwiseAbs().maxCoeff());
    }
  }
  EXPECT_NEAR(system.cost, problem.cost(x), 1e-12 * system.cost);
}

}  // namespace
}  // namespace biasreg::est
