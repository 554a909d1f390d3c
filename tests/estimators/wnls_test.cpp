#include "estimators/wnls.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "estimators/crlb.hpp"
#include "sim/trial_generator.hpp"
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
                                           Conversion::unbiased, Conversion::posterior));

// One small rotation against cos and sin of a + d in extended precision
// (x86's 80-bit long double, so the reference's own rounding is ~1e-19): the
// inputs' rounding and the series' own give at most ~2 units of 2^-53, while a
// wrong d^4 coefficient (1/25 for 1/24) would give ~15 at |d| = 1e-3.
TEST(WnlsSums, SmallRotationIsExactToRounding) {
  double worst = 0.0;
  for (int i = 0; i <= 200; ++i) {
    const double a = -std::numbers::pi + 2.0 * std::numbers::pi * i / 200.0;
    for (double d : {1e-3, -1e-3, 7.3e-4, -2.1e-4, 3e-6, -1e-9}) {
      double c = 0.0, s = 0.0;
      rotate_by_small_angle(d, std::cos(a), std::sin(a), c, s);
      const long double exact = static_cast<long double>(a) + static_cast<long double>(d);
      worst = std::max({worst, std::abs(static_cast<double>(c - std::cos(exact))),
                        std::abs(static_cast<double>(s - std::sin(exact)))});
    }
  }
  EXPECT_LE(worst, 4.0 * 0x1.0p-53);
}

// The running sums give the same cost, gradient and normal matrix as the rows.
TEST(WnlsSums, EqualsBatchEvaluationAtAnyBeta) {
  for (Conversion conversion : {Conversion::conditional, Conversion::classical,
                                Conversion::unbiased, Conversion::posterior}) {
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
                      NoiseFreeCase{"posterior", Conversion::posterior, Weighting::measured,
                                    SolverKind::gauss_newton},
                      NoiseFreeCase{"posterior_corrected", Conversion::posterior,
                                    Weighting::corrected, SolverKind::gauss_newton},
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
// mirror minimum near (2 r + dr, dth - pi) (DESIGN E3); without restarts the
// solve stops there and says so, with them it ends at the physical optimum.
TEST(Wnls, BatchFindsThePhysicalMinimumForBiasesNearPi) {
  for (double dth : {2.8, -3.0, 3.1}) {
    const Bias beta(12.0, dth);
    const auto rows = noisy_rows(40, 61, beta, kPaperNoise);
    WnlsOptions no_restart;
    no_restart.polar_restart = false;
    no_restart.mirror_restart = false;
    const BiasEstimate local = estimate_wnls(rows, kPaperNoise, no_restart);
    EXPECT_GT(std::abs(local.bias[0] - beta[0]), 1000.0) << "the trap this test is about";
    EXPECT_EQ(local.status, Status::non_physical) << dth;
    for (bool polar_restart : {false, true}) {
      WnlsOptions options;
      options.polar_restart = polar_restart;
      const BiasEstimate global = estimate_wnls(rows, kPaperNoise, options);
      EXPECT_EQ(global.status, Status::converged) << dth;
      EXPECT_NEAR(global.bias[0], beta[0], 5.0) << dth;
      EXPECT_NEAR(wrap_angle(global.bias[1] - beta[1]), 0.0, 5e-3) << dth;
    }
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

// DESIGN G8: a poor fit starts nothing.  After a gross error at step 21 every
// fit fails, and each later step starts from step 20's estimate, the last
// that passed: its solve takes the iterations of a batch solve from there,
// fewer than from the initial guess.
TEST(RecursiveWnls, APoorFitLeavesTheLastPassingEstimateAsTheStart) {
  auto rows = noisy_rows(24, 25, {15.0, 0.3}, kPaperNoise);
  rows[20].gps_m += Eigen::Vector2d(2000.0, 0.0);
  WnlsOptions batch_options;
  batch_options.polar_restart = false;
  RecursiveWnls recursive(kPaperNoise, {}, 24);
  BiasEstimate last_passing;
  for (std::size_t n = 1; n <= rows.size(); ++n) {
    const BiasEstimate r = recursive.update(rows[n - 1]);
    if (n <= 20) {
      ASSERT_EQ(r.status, Status::converged) << "n=" << n;
      last_passing = r;
      continue;
    }
    ASSERT_EQ(r.status, Status::poor_fit) << "n=" << n;
    const std::span<const Observation> upto(rows.data(), n);
    batch_options.initial = last_passing.bias;
    const BiasEstimate from_last = estimate_wnls(upto, kPaperNoise, batch_options);
    batch_options.initial = Bias::Zero();
    const BiasEstimate from_initial = estimate_wnls(upto, kPaperNoise, batch_options);
    EXPECT_EQ(r.iterations, from_last.iterations) << "n=" << n;
    EXPECT_LT(r.iterations, from_initial.iterations) << "n=" << n;
  }
}

// Two trials' steps with their solves interleaved (update_two) answer as
// each trial alone, to the bit, with every solver and with corrected
// weights (which are not interleaved): a trial whose fit fails from step 20
// on, one with a bearing bias of 3 rad (far from the start), and an
// ordinary one, each paired with each.
TEST(RecursiveWnls, TwoTrialsInterleavedAnswerAsEachAlone) {
  auto poor = noisy_rows(40, 25, {15.0, 0.3}, kPaperNoise);
  poor[20].gps_m += Eigen::Vector2d(2000.0, 0.0);
  const std::vector<std::vector<Observation>> trials = {
      poor, noisy_rows(40, 26, {15.0, 3.0}, kPaperNoise), noisy_rows(40, 27, {15.0, 0.3}, kPaperNoise)};
  auto same = [](const BiasEstimate& a, const BiasEstimate& b) {
    return a.bias == b.bias && a.covariance == b.covariance && a.status == b.status &&
           a.iterations == b.iterations &&
           std::memcmp(&a.final_cost, &b.final_cost, sizeof(double)) == 0 &&
           std::memcmp(&a.fit.cost, &b.fit.cost, sizeof(double)) == 0;
  };
  int poor_fits = 0;
  for (const SolverKind kind :
       {SolverKind::gauss_newton, SolverKind::levenberg_marquardt, SolverKind::steepest_descent}) {
    for (const Weighting weights : {Weighting::measured, Weighting::corrected}) {
      WnlsOptions options;
      options.solver.kind = kind;
      options.weights = weights;
      for (std::size_t i = 0; i < trials.size(); ++i) {
        for (std::size_t j = 0; j < trials.size(); ++j) {
          RecursiveWnls alone_a(kPaperNoise, options, 40), alone_b(kPaperNoise, options, 40);
          RecursiveWnls a(kPaperNoise, options, 40), b(kPaperNoise, options, 40);
          for (std::size_t n = 0; n < 40; ++n) {
            const BiasEstimate want_a = alone_a.update(trials[i][n]);
            const BiasEstimate want_b = alone_b.update(trials[j][n]);
            BiasEstimate got_a, got_b;
            a.update_two(b, trials[i][n], trials[j][n], got_a, got_b);
            ASSERT_TRUE(same(got_a, want_a)) << to_string(kind) << " " << i << " " << j << " " << n;
            ASSERT_TRUE(same(got_b, want_b)) << to_string(kind) << " " << i << " " << j << " " << n;
            poor_fits += want_a.status == Status::poor_fit ? 1 : 0;
          }
        }
      }
    }
  }
  EXPECT_GT(poor_fits, 0);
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

// ------------------------------------------------- Monte Carlo over the circle

// The paper's three targets (DESIGN S), 50 steps of 1 s.
std::vector<sim::TruthSample> paper_truth(int target) {
  sim::TargetMotion motion;
  if (target == 0) {
    motion.position_m = {2000.0, 2000.0};
  } else if (target == 1) {
    motion.kind = sim::MotionKind::constant_velocity;
    motion.position_m = {3000.0, 500.0};
    motion.velocity_mps = {-40.0, 20.0};
  } else {
    motion.kind = sim::MotionKind::constant_turn;
    motion.position_m = {2500.0, 2500.0};
    motion.speed_mps = 30.0;
    motion.heading_rad = std::numbers::pi;
    motion.turn_rate_radps = 0.05;
  }
  return sim::make_truth(motion, 50, 1.0);
}

std::vector<Observation> trial_rows(const std::vector<sim::TruthSample>& truth, const Bias& beta,
                                    std::uint64_t trial) {
  sim::RadarParams radar{beta[0], beta[1], kPaperNoise.sigma_range_m,
                         kPaperNoise.sigma_bearing_rad};
  std::vector<sim::SensorSample> samples(truth.size());
  sim::generate_trial(truth, radar, {kPaperNoise.sigma_gps_m}, 2016, 0, trial, samples);
  std::vector<Observation> rows;
  for (std::size_t k = 0; k < truth.size(); ++k) {
    rows.push_back({truth[k].time_s, samples[k].range_m, samples[k].bearing_rad, samples[k].gps_m});
  }
  return rows;
}

Eigen::Vector2d crlb_sqrt(const std::vector<sim::TruthSample>& truth) {
  std::vector<double> ranges;
  for (const sim::TruthSample& t : truth) ranges.push_back(t.range_m);
  return crlb_variance(ranges, kPaperNoise).cwiseSqrt();
}

// The recursive estimator (warm start from (0, 0), DESIGN 3) ends every step
// at the physical optimum (converged, or a poor fit, DESIGN G8) for any
// bearing bias (DESIGN E3, the mirror), on all
// three targets, and stays at the bound.  M = 40 trials per cell: for an
// efficient estimator RMSE^2 / CRLB ~ chi2(40) / 40, whose 1 - 1e-5 quantile
// is 1.95 (z = 4.26), so RMSE <= 1.40 sqrt(CRLB); the `measured` weights lose
// up to 25 % of efficiency on the moving targets at 1 rad (README), so they
// get 1.40 x 1.25.  A mirror solution is ~2r = 5000 m off, 3500 sigma.
TEST(RecursiveWnls, StaysPhysicalAndAtTheBoundOverTheWholeCircle) {
  constexpr int kTrials = 40;
  struct Variant {
    Conversion conversion;
    Weighting weights;
    double efficiency_bound;
  };
  const Variant variants[] = {{Conversion::conditional, Weighting::measured, 1.40 * 1.25},
                              {Conversion::conditional, Weighting::corrected, 1.40},
                              {Conversion::posterior, Weighting::corrected, 1.40}};
  for (int target = 0; target < 3; ++target) {
    const auto truth = paper_truth(target);
    const Eigen::Vector2d bound = crlb_sqrt(truth);
    for (int i = 0; i <= 31; ++i) {
      const double dth = -3.1 + 0.2 * i;
      const Bias beta(15.0, dth);
      for (const Variant& v : variants) {
        WnlsOptions options;
        options.conversion = v.conversion;
        options.weights = v.weights;
        RecursiveWnls recursive(kPaperNoise, options, 50);
        Eigen::Vector2d squared = Eigen::Vector2d::Zero();
        int not_converged = 0, poor_fit = 0, not_physical = 0;
        for (int trial = 0; trial < kTrials; ++trial) {
          const auto rows = trial_rows(truth, beta, static_cast<std::uint64_t>(trial));
          recursive.reset();
          double min_range_m = rows[0].range_m;
          BiasEstimate r;
          for (const Observation& obs : rows) {
            min_range_m = std::min(min_range_m, obs.range_m);
            r = recursive.update(obs);
            poor_fit += r.status == Status::poor_fit;
            not_converged += r.status != Status::converged && r.status != Status::poor_fit;
            not_physical += min_range_m - r.bias[0] <= 0.0;
          }
          const Eigen::Vector2d error(r.bias[0] - beta[0], wrap_angle(r.bias[1] - beta[1]));
          squared += error.cwiseProduct(error);
        }
        const Eigen::Vector2d efficiency = (squared / kTrials).cwiseSqrt().cwiseQuotient(bound);
        const std::string where = "target " + std::to_string(target) + " dth " +
                                  std::to_string(dth) + " " + std::string(to_string(v.conversion)) +
                                  "/" + std::string(to_string(v.weights));
        EXPECT_EQ(not_physical, 0) << where;
        EXPECT_EQ(not_converged, 0) << where;
        // DESIGN G8: the `measured` weights misdescribe the residual once the
        // bias turns the beam (DESIGN E2's known flaw): their fit fails at
        // large angles, by design of the test.  The other weights fail it at
        // its false-alarm rate, 1e-4 per solve: 2000 solves a cell, so at most
        // 4 (Poisson(0.2) exceeds 4 with probability 3e-6).
        if (v.weights != Weighting::measured) {
          EXPECT_LE(poor_fit, 4) << where;
        }
        EXPECT_LE(efficiency[0], v.efficiency_bound) << where;
        EXPECT_LE(efficiency[1], v.efficiency_bound) << where;
      }
    }
  }
}

// Without the mirror restart the recursion from (0, 0) walks into the mirror
// for |dth| > ~1.6 rad, and then says so: never `converged`.
TEST(RecursiveWnls, ASolveForcedIntoTheMirrorIsNotConverged) {
  WnlsOptions options;
  options.mirror_restart = false;
  const auto truth = paper_truth(0);
  RecursiveWnls recursive(kPaperNoise, options, 50);
  BiasEstimate r;
  for (const Observation& obs : trial_rows(truth, Bias(15.0, 3.0), 0)) r = recursive.update(obs);
  EXPECT_GT(r.bias[0], 4000.0) << "the trap this test is about";
  EXPECT_EQ(r.status, Status::non_physical);
  EXPECT_EQ(to_string(r.status), "non-physical");
}

// At 50 km with s_th = 0.01 the conditional residual's radial mean on the beam,
// (1 - lambda^2) rho cos dth ~ r s_th^2 = 5 m, biases the range estimate; the
// posterior conversion (DESIGN E5) has none, and with E4 weights its NEES is 2.
// M = 200 trials: the standard error of the mean range error is
// sqrt(CRLB)/sqrt(200) = 0.10 m; the mean NEES has sd sqrt(4/200) = 0.14, so
// its 1e-4 two-sided band is 2 +- 3.9 x 0.14; RMSE^2/CRLB ~ chi2(200)/200 has
// its 1 - 1e-4 quantile at 1.39, and E5 predicts an efficiency of 1.06 here.
TEST(Wnls, PosteriorConversionRemovesTheLongRangeBias) {
  constexpr int kTrials = 200;
  sim::TargetMotion motion;
  motion.position_m = 50000.0 * unit(0.785);
  const auto truth = sim::make_truth(motion, 50, 1.0);
  const Eigen::Vector2d bound = crlb_sqrt(truth);
  const Bias beta(15.0, 0.3);
  WnlsOptions conditional, posterior;
  conditional.weights = Weighting::corrected;
  posterior.conversion = Conversion::posterior;
  posterior.weights = Weighting::corrected;
  double mean_conditional = 0.0, mean_posterior = 0.0, squared = 0.0, nees = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const auto rows = trial_rows(truth, beta, static_cast<std::uint64_t>(trial));
    const BiasEstimate c = estimate_wnls(rows, kPaperNoise, conditional);
    const BiasEstimate p = estimate_wnls(rows, kPaperNoise, posterior);
    ASSERT_EQ(p.status, Status::converged);
    const Eigen::Vector2d error(p.bias[0] - beta[0], wrap_angle(p.bias[1] - beta[1]));
    mean_conditional += (c.bias[0] - beta[0]) / kTrials;
    mean_posterior += error[0] / kTrials;
    squared += error[0] * error[0] / kTrials;
    nees += error.dot(p.covariance.inverse() * error) / kTrials;
  }
  const double standard_error = bound[0] / std::sqrt(double(kTrials));
  EXPECT_GT(mean_conditional, 20.0 * standard_error) << "the bias this test is about";
  EXPECT_LT(std::abs(mean_posterior), 5.0 * standard_error);
  EXPECT_LE(std::sqrt(squared) / bound[0], 1.06 * std::sqrt(1.39));
  EXPECT_NEAR(nees, 2.0, 3.9 * std::sqrt(4.0 / kTrials));
}

// The running-sum form at 50 km carries rounding of ~eps r^2 sum W in J and its
// gradient; the solver must still stop (not wander to max_iterations) and agree
// with the batch solve.
TEST(RecursiveWnls, ConvergesAtLongRange) {
  sim::TargetMotion motion;
  motion.position_m = 50000.0 * unit(0.785);
  const auto truth = sim::make_truth(motion, 50, 1.0);
  RecursiveWnls recursive(kPaperNoise, {}, 50);
  for (std::uint64_t trial : {10u, 21u, 142u}) {  // trials that used to hit max_iterations
    const auto rows = trial_rows(truth, Bias(15.0, 0.3), trial);
    recursive.reset();
    for (std::size_t n = 1; n <= rows.size(); ++n) {
      const BiasEstimate r = recursive.update(rows[n - 1]);
      // The solve stops (at 50 km the conversion's bias may fail its fit, DESIGN G8).
      ASSERT_TRUE(r.status == Status::converged || r.status == Status::poor_fit)
          << "trial " << trial << " n=" << n << ": " << to_string(r.status);
      EXPECT_LT(r.iterations, 50) << "trial " << trial << " n=" << n;
    }
  }
}

}  // namespace
}  // namespace biasreg::est

namespace biasreg::est {
namespace {

// DESIGN E3 when the mirror does not help: the fixes lie within 20 m of the
// radar while it measures ~3 km, but for one plot at 58 m, so the least-
// squares offset (~2.9 km) exceeds the smallest measured range, and its
// reflection through the mean range solves back to the same non-physical
// answer.  Both solves non-physical: the estimate says `non-physical`,
// whichever restarts are on, never converged.
TEST(Wnls, BothSolvesNonPhysicalIsNonPhysical) {
  std::vector<Observation> rows;
  for (int k = 0; k < 20; ++k) {
    Observation o;
    o.time_s = k;
    o.range_m = k == 7 ? 58.0 : 3000.0 + 0.5 * std::sin(1.3 * k);
    o.bearing_rad = 0.3 + 0.01 * std::cos(0.7 * k);
    o.gps_m = Eigen::Vector2d(10.0 * std::cos(0.4 * k), 10.0 * std::sin(0.4 * k));
    rows.push_back(o);
  }
  for (bool polar_restart : {false, true}) {
    WnlsOptions options;
    options.polar_restart = polar_restart;
    const BiasEstimate r = estimate_wnls(rows, kPaperNoise, options);
    EXPECT_GT(r.bias[0], 58.0) << "the case this test is about";
    EXPECT_EQ(r.status, Status::non_physical) << polar_restart;
  }
}

}  // namespace
}  // namespace biasreg::est
