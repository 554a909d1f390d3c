#include "estimators/wnls.hpp"

#include <numbers>

#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

const SensorNoise kPaperNoise{1.0, 0.01, 10.0};
// Noise small enough that noise-free data fit the model to ~1e-9.
const SensorNoise kTinyNoise{1e-3, 1e-7, 1e-3};

std::vector<Observation> noisy_rows(int n, std::uint64_t seed, const Bias& beta,
                                    const SensorNoise& noise) {
  return test::noisy(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, n), beta, noise, seed);
}

class WnlsJacobian : public ::testing::TestWithParam<Conversion> {};

TEST_P(WnlsJacobian, MatchesCentralDifferences) {
  const WnlsModel model(kPaperNoise, GetParam(), Weighting::measured);
  for (const Observation& obs : noisy_rows(5, 3, {15.0, 0.3}, kPaperNoise)) {
    const WnlsRow row = model.make_row(obs, Bias::Zero());
    for (const Bias& beta : {Bias(0.0, 0.0), Bias(15.0, 0.3), Bias(-40.0, 3.0)}) {
      const Eigen::MatrixXd numeric = test::central_difference(
          [&](const Eigen::VectorXd& b) -> Eigen::VectorXd {
            return wnls_residual(row, model.kappa(), Bias(b[0], b[1]));
          },
          beta, Eigen::Vector2d(1e-3, 1e-6));
      // Central differences: error ~ h^2 f''' ~ (1e-6)^2 * r = 3e-9 in the dth column.
      EXPECT_VEC_NEAR(wnls_jacobian(row, model.kappa(), beta), numeric, 1e-6);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Conversions, WnlsJacobian,
                         ::testing::Values(Conversion::conditional, Conversion::classical,
                                           Conversion::unbiased));

// The running sums give the same cost, gradient and normal matrix as the rows.
TEST(WnlsSums, EqualsBatchEvaluationAtAnyBeta) {
  for (Conversion conversion :
       {Conversion::conditional, Conversion::classical, Conversion::unbiased}) {
    const WnlsModel model(kPaperNoise, conversion, Weighting::measured);
    std::vector<WnlsRow> rows;
    WnlsSums sums(model.kappa());
    for (const Observation& obs : noisy_rows(50, 4, {15.0, 0.3}, kPaperNoise)) {
      rows.push_back(model.make_row(obs, Bias::Zero()));
      sums.add(rows.back());
    }
    WnlsBatchProblem batch(model, rows);
    for (const Bias& beta : {Bias(0.0, 0.0), Bias(15.0, 0.3), Bias(100.0, -1.0)}) {
      const NormalEquations a = batch.normal(beta), b = sums.normal(beta);
      EXPECT_NEAR(a.cost, b.cost, 1e-9 * a.cost + b.cost_noise);
      EXPECT_NEAR(sums.cost(beta), b.cost, 1e-12 * b.cost);
      EXPECT_VEC_NEAR(a.gradient, b.gradient, 1e-8 * a.gradient.norm() + 1e-9);
      EXPECT_VEC_NEAR(a.hessian, b.hessian, 1e-10 * a.hessian.norm());
    }
  }
}

// The gradient returned is half the gradient of J (J = sum eps^T W eps).
TEST(WnlsBatchProblem, GradientIsHalfTheCostGradient) {
  const WnlsModel model(kPaperNoise, Conversion::conditional, Weighting::measured);
  std::vector<WnlsRow> rows;
  for (const Observation& obs : noisy_rows(20, 5, {15.0, 0.3}, kPaperNoise))
    rows.push_back(model.make_row(obs, Bias::Zero()));
  WnlsBatchProblem problem(model, rows);
  const Bias beta(10.0, 0.2);
  const Eigen::MatrixXd numeric = test::central_difference(
      [&](const Eigen::VectorXd& b) -> Eigen::VectorXd {
        return Eigen::VectorXd::Constant(1, problem.cost(Bias(b[0], b[1])));
      },
      beta, Eigen::Vector2d(1e-4, 1e-7));
  EXPECT_VEC_NEAR(Eigen::Vector2d(2.0 * problem.normal(beta).gradient),
                  Eigen::Vector2d(numeric.transpose()), 1e-4 * numeric.norm());
}

struct NoiseFreeCase {
  const char* name;
  Conversion conversion;
  Weighting weights;
  SolverKind solver;
};

void PrintTo(const NoiseFreeCase& c, std::ostream* os) { *os << c.name; }

class WnlsNoiseFree : public ::testing::TestWithParam<NoiseFreeCase> {};

TEST_P(WnlsNoiseFree, RecoversTheBiases) {
  const NoiseFreeCase c = GetParam();
  WnlsOptions options;
  options.conversion = c.conversion;
  options.weights = c.weights;
  options.solver.kind = c.solver;
  const Bias beta(15.0, 0.3);
  const auto rows = test::noise_free(test::straight_path({3000.0, 500.0}, {-40.0, 20.0}, 50), beta);
  const BiasEstimate r = estimate_wnls(rows, kTinyNoise, options);
  EXPECT_EQ(r.status, Status::converged);
  EXPECT_NEAR(r.bias[0], beta[0], 1e-6);
  EXPECT_NEAR(r.bias[1], beta[1], 1e-9);
}

INSTANTIATE_TEST_SUITE_P(
    Variants, WnlsNoiseFree,
    ::testing::Values(NoiseFreeCase{"conditional", Conversion::conditional, Weighting::measured,
                                    SolverKind::gauss_newton},
                      NoiseFreeCase{"classical", Conversion::classical, Weighting::measured,
                                    SolverKind::gauss_newton},
                      NoiseFreeCase{"unbiased", Conversion::unbiased, Weighting::measured,
                                    SolverKind::gauss_newton},
                      NoiseFreeCase{"corrected", Conversion::conditional, Weighting::corrected,
                                    SolverKind::gauss_newton},
                      NoiseFreeCase{"lm", Conversion::conditional, Weighting::measured,
                                    SolverKind::levenberg_marquardt},
                      NoiseFreeCase{"sd", Conversion::conditional, Weighting::measured,
                                    SolverKind::steepest_descent}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

TEST(Wnls, RecoversBiasesWhenBearingsWrapAtPi) {
  const Bias beta(-8.0, test::kWrappingBearingBias);
  const auto rows = test::noise_free(test::wrapping_path(), beta);
  ASSERT_TRUE(test::bearings_jump(rows));
  const BiasEstimate r = estimate_wnls(rows, kTinyNoise, {});
  EXPECT_NEAR(r.bias[0], beta[0], 1e-6);
  EXPECT_NEAR(r.bias[1], beta[1], 1e-9);
}

TEST(Wnls, BearingBiasNearPiIsReportedWrapped) {
  const Bias beta(5.0, 3.0);
  const auto rows = test::noise_free(test::straight_path({1000.0, 2000.0}, {10.0, 0.0}, 20), beta);
  WnlsOptions options;
  options.initial = Bias(0.0, 2.9);
  const BiasEstimate r = estimate_wnls(rows, kTinyNoise, options);
  EXPECT_NEAR(r.bias[0], 5.0, 1e-6);
  EXPECT_NEAR(r.bias[1], 3.0, 1e-9);
  EXPECT_LE(r.bias[1], std::numbers::pi);
}

// From the default start (0, 0) a bearing bias near +-pi falls into J's
// spurious minimum near (2 r - dr, dth - pi); the batch solve restarts from
// P1 and keeps the lower cost.
TEST(Wnls, BatchFindsTheGlobalMinimumForBiasesNearPi) {
  for (double dth : {2.8, -3.0, 3.1}) {
    const Bias beta(12.0, dth);
    const auto rows = noisy_rows(40, 61, beta, kPaperNoise);
    WnlsOptions no_restart;
    no_restart.polar_restart = false;
    const BiasEstimate local = estimate_wnls(rows, kPaperNoise, no_restart);
    const BiasEstimate global = estimate_wnls(rows, kPaperNoise, {});
    EXPECT_NEAR(global.bias[0], beta[0], 5.0) << dth;
    EXPECT_NEAR(wrap_angle(global.bias[1] - beta[1]), 0.0, 5e-3) << dth;
    EXPECT_LE(global.final_cost, local.final_cost) << dth;
    EXPECT_GT(std::abs(local.bias[0] - beta[0]), 1000.0) << "the trap this test is about";
  }
}

// With one or two steps the mirror solution (2 r - dr, dth - pi) fits as well
// as the true one; it puts the target behind the radar and is never reported.
TEST(Wnls, FewStepsNeverReturnTheMirrorSolution) {
  for (double dth : {-2.3, 2.34, 0.3, 3.0}) {
    for (int n : {1, 2}) {
      const Bias beta(-20.0, dth);
      const auto rows = noisy_rows(n, 71, beta, kPaperNoise);
      const BiasEstimate r = estimate_wnls(rows, kPaperNoise, {});
      for (const auto& obs : rows) EXPECT_GT(obs.range_m - r.bias[0], 0.0) << dth << " n=" << n;
      EXPECT_NEAR(wrap_angle(r.bias[1] - dth), 0.0, 0.1) << dth << " n=" << n;
    }
  }
}

TEST(Wnls, SingleStepIsExactlyDetermined) {
  const Bias beta(15.0, 0.3);
  const auto rows = test::noise_free({{2000.0, 2000.0}}, beta);
  const BiasEstimate r = estimate_wnls(rows, kTinyNoise, {});
  EXPECT_EQ(r.status, Status::converged);
  EXPECT_NEAR(r.bias[0], beta[0], 1e-6);
  EXPECT_NEAR(r.bias[1], beta[1], 1e-9);
  EXPECT_LT(r.final_cost, 1e-6);
}

TEST(Wnls, ZeroBiasIsRecovered) {
  const auto rows =
      test::noise_free(test::straight_path({2000.0, 2000.0}, {0.0, 0.0}, 10), Bias::Zero());
  const BiasEstimate r = estimate_wnls(rows, kTinyNoise, {});
  EXPECT_NEAR(r.bias[0], 0.0, 1e-6);
  EXPECT_NEAR(r.bias[1], 0.0, 1e-9);
}

TEST(Wnls, ThreeSolversReachTheSameOptimum) {
  const auto rows = noisy_rows(50, 11, {15.0, 0.3}, kPaperNoise);
  WnlsOptions gn, lm, sd;
  lm.solver.kind = SolverKind::levenberg_marquardt;
  sd.solver.kind = SolverKind::steepest_descent;
  sd.solver.max_iterations = 5000;
  const BiasEstimate a = estimate_wnls(rows, kPaperNoise, gn);
  const BiasEstimate b = estimate_wnls(rows, kPaperNoise, lm);
  const BiasEstimate c = estimate_wnls(rows, kPaperNoise, sd);
  for (const BiasEstimate* r : {&a, &b, &c}) EXPECT_EQ(r->status, Status::converged);
  EXPECT_NEAR(b.bias[0], a.bias[0], 1e-6);
  EXPECT_NEAR(b.bias[1], a.bias[1], 1e-9);
  EXPECT_NEAR(c.bias[0], a.bias[0], 1e-6);
  EXPECT_NEAR(c.bias[1], a.bias[1], 1e-9);
  // Steepest descent zig-zags: many more iterations than Gauss-Newton.
  EXPECT_GT(c.iterations, 3 * a.iterations);
}

TEST(Wnls, CorrectedWeightsMoveTheOptimumSlightly) {
  const auto rows = noisy_rows(50, 12, {15.0, 0.3}, kPaperNoise);
  WnlsOptions corrected;
  corrected.weights = Weighting::corrected;
  const BiasEstimate m = estimate_wnls(rows, kPaperNoise, {});
  const BiasEstimate c = estimate_wnls(rows, kPaperNoise, corrected);
  EXPECT_EQ(c.status, Status::converged);
  // Both are efficient estimates of the same biases: within a CRLB sigma of each other.
  EXPECT_NEAR(c.bias[0], m.bias[0], 1.5);
  EXPECT_NEAR(c.bias[1], m.bias[1], 1.5e-3);
  EXPECT_NE(c.bias[0], m.bias[0]);
  // The corrected covariance is smaller in range (DESIGN E4: measured is ~30% too large).
  EXPECT_LT(c.covariance(0, 0), m.covariance(0, 0));
}

// The O(1) recursion (running sums) and a batch solve over the same rows agree
// at every step, on noisy and on recorded-like data.
TEST(RecursiveWnls, MatchesBatchAtEveryStep) {
  for (std::uint64_t seed : {21u, 22u, 23u}) {
    const auto rows = noisy_rows(50, seed, {15.0, 0.3}, kPaperNoise);
    RecursiveWnls recursive(kPaperNoise, {}, 50);
    for (std::size_t n = 1; n <= rows.size(); ++n) {
      const BiasEstimate r = recursive.update(rows[n - 1]);
      const BiasEstimate b = estimate_wnls(std::span(rows.data(), n), kPaperNoise, {});
      EXPECT_NEAR(r.bias[0], b.bias[0], 1e-9 * std::abs(b.bias[0]) + 1e-9) << "n=" << n;
      EXPECT_NEAR(r.bias[1], b.bias[1], 1e-9 * std::abs(b.bias[1]) + 1e-12) << "n=" << n;
    }
  }
}

TEST(RecursiveWnls, CorrectedWeightsRecursionMatchesBatch) {
  WnlsOptions options;
  options.weights = Weighting::corrected;
  const auto rows = noisy_rows(30, 31, {15.0, 0.3}, kPaperNoise);
  RecursiveWnls recursive(kPaperNoise, options, 30);
  BiasEstimate r;
  for (const Observation& obs : rows) r = recursive.update(obs);
  const BiasEstimate b = estimate_wnls(rows, kPaperNoise, options);
  EXPECT_NEAR(r.bias[0], b.bias[0], 1e-8);
  EXPECT_NEAR(r.bias[1], b.bias[1], 1e-11);
}

TEST(RecursiveWnls, ResetStartsANewTrial) {
  const auto rows = noisy_rows(10, 41, {15.0, 0.3}, kPaperNoise);
  RecursiveWnls recursive(kPaperNoise, {}, 10);
  BiasEstimate first, second;
  for (const auto& obs : rows) first = recursive.update(obs);
  recursive.reset();
  for (const auto& obs : rows) second = recursive.update(obs);
  EXPECT_EQ(first.bias, second.bias);
}

TEST(Wnls, MaxIterationsIsReported) {
  WnlsOptions options;
  options.solver.kind = SolverKind::steepest_descent;
  options.solver.max_iterations = 2;
  const BiasEstimate r =
      estimate_wnls(noisy_rows(50, 51, {15.0, 0.3}, kPaperNoise), kPaperNoise, options);
  EXPECT_EQ(r.status, Status::max_iterations);
  EXPECT_EQ(r.iterations, 2);
}

TEST(Wnls, DegenerateDataIsSingular) {
  // Every radar report at zero range: no information about the bearing bias.
  std::vector<Observation> rows(3, Observation{0.0, 1e-300, 0.0, {0.0, 0.0}});
  const BiasEstimate r = estimate_wnls(rows, kPaperNoise, {});
  EXPECT_EQ(r.status, Status::singular);
}

}  // namespace
}  // namespace biasreg::est
