#include "estimators/exact_ml.hpp"

#include <Eigen/Dense>

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

const SensorNoise kPaperNoise{1.0, 0.01, 10.0};

std::vector<Observation> noisy_rows(int n, std::uint64_t seed) {
  return test::noisy(test::straight_path({2500.0, 2500.0}, {-30.0, 10.0}, n), Bias(15.0, 0.3),
                     kPaperNoise, seed);
}

TEST(ExactMl, NoiseFreeRecoversBiases) {
  const Bias beta(15.0, 0.3);
  const auto rows = test::noise_free(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50), beta);
  const BiasEstimate r = estimate_exact_ml(rows, kPaperNoise, {});
  EXPECT_EQ(r.status, Status::converged);
  EXPECT_NEAR(r.bias[0], 15.0, 1e-6);
  EXPECT_NEAR(r.bias[1], 0.3, 1e-9);
  EXPECT_LT(r.final_cost, 1e-12);
}

TEST(ExactMl, NoiseFreeWithBearingsWrappingAtPi) {
  const Bias beta(-8.0, test::kWrappingBearingBias);
  const auto rows = test::noise_free(test::wrapping_path(), beta);
  ASSERT_TRUE(test::bearings_jump(rows));
  const BiasEstimate r = estimate_exact_ml(rows, kPaperNoise, {});
  EXPECT_NEAR(r.bias[0], beta[0], 1e-6);
  EXPECT_NEAR(r.bias[1], beta[1], 1e-9);
}

// One Schur-complement Gauss-Newton step equals the dense solve of
// (J^T J) dx = -J^T f over all 2n + 2 unknowns, J by central differences.
TEST(ExactMl, SchurStepEqualsDenseSolve) {
  const auto rows = noisy_rows(4, 7);
  ExactMlProblem problem(kPaperNoise, {});
  const Bias beta(10.0, 0.25);
  for (const auto& obs : rows) problem.add(obs, beta);
  const std::vector<Eigen::Vector2d> positions = problem.positions();
  const int n = static_cast<int>(rows.size());
  auto residuals = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
    std::vector<Eigen::Vector2d> p(n);
    for (int k = 0; k < n; ++k) p[k] = x.segment<2>(2 * k);
    return problem.residuals(Bias(x[2 * n], x[2 * n + 1]), p);
  };
  Eigen::VectorXd x(2 * n + 2);
  for (int k = 0; k < n; ++k) x.segment<2>(2 * k) = positions[k];
  x.tail<2>() = beta;
  Eigen::VectorXd h = Eigen::VectorXd::Constant(x.size(), 1e-4);
  h.tail<1>()[0] = 1e-7;
  const Eigen::MatrixXd J = test::central_difference(residuals, x, h);
  const Eigen::VectorXd dense = (J.transpose() * J).ldlt().solve(-J.transpose() * residuals(x));

  const ExactMlProblem::Step step = problem.gauss_newton_step(beta);
  EXPECT_NEAR(step.delta_beta[0], dense[2 * n], 1e-6 * std::abs(dense[2 * n]));
  EXPECT_NEAR(step.delta_beta[1], dense[2 * n + 1], 1e-6 * std::abs(dense[2 * n + 1]));
  for (int k = 0; k < n; ++k) {
    EXPECT_VEC_NEAR(step.delta_positions[k], Eigen::Vector2d(dense.segment<2>(2 * k)),
                    1e-6 * dense.norm());
  }
}

TEST(ExactMl, LevenbergMarquardtReachesTheSameOptimum) {
  const auto rows = noisy_rows(30, 8);
  ExactMlOptions lm;
  lm.solver.kind = SolverKind::levenberg_marquardt;
  const BiasEstimate a = estimate_exact_ml(rows, kPaperNoise, {});
  const BiasEstimate b = estimate_exact_ml(rows, kPaperNoise, lm);
  EXPECT_EQ(b.status, Status::converged);
  EXPECT_NEAR(a.bias[0], b.bias[0], 1e-7);
  EXPECT_NEAR(a.bias[1], b.bias[1], 1e-10);
}

TEST(ExactMl, RecursiveLastStepEqualsBatch) {
  const auto rows = noisy_rows(25, 9);
  RecursiveExactMl recursive(kPaperNoise, {}, 25);
  BiasEstimate last;
  for (const auto& obs : rows) last = recursive.update(obs);
  const BiasEstimate batch = estimate_exact_ml(rows, kPaperNoise, {});
  EXPECT_NEAR(last.bias[0], batch.bias[0], 1e-7);
  EXPECT_NEAR(last.bias[1], batch.bias[1], 1e-10);
  // Covariance: the reduced Fisher information, close to C1 at these ranges.
  EXPECT_NEAR(batch.covariance(0, 0), 101.0 / 25.0, 1e-3);
}

}  // namespace
}  // namespace biasreg::est
