#include "estimators/error_model.hpp"

#include <quadmath.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "sim/random_stream.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

// M1-M2 against a Monte Carlo of e = p_m - p at one truth.  Tolerances: 5
// standard errors, each estimated from the sample itself (sqrt(var/N) for a
// mean, sqrt(var((x-m)(y-m))/N) for a covariance entry).
struct MonteCarloCase {
  double range_m, bearing_rad, sigma_range_m, sigma_bearing_rad;
  Bias bias;
};

void PrintTo(const MonteCarloCase& c, std::ostream* os) {
  *os << "r=" << c.range_m << " th=" << c.bearing_rad << " s_th=" << c.sigma_bearing_rad;
}

class ErrorModelMonteCarlo : public ::testing::TestWithParam<MonteCarloCase> {};

TEST_P(ErrorModelMonteCarlo, TrueMomentsMatchSampleMoments) {
  const MonteCarloCase c = GetParam();
  const BearingNoiseFactors f(c.sigma_bearing_rad);
  constexpr int N = 200000;
  sim::RandomStream stream(5, 0, 0);
  std::vector<Eigen::Vector2d> e(N);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int i = 0; i < N; ++i) {
    double z[4];
    stream.normals4(z);
    const double r_m = c.range_m + c.bias[0] + c.sigma_range_m * z[0];
    const double th_m = c.bearing_rad + c.bias[1] + c.sigma_bearing_rad * z[1];
    e[i] = r_m * unit(th_m) - c.range_m * unit(c.bearing_rad);
    mean += e[i] / N;
  }
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& x : e) cov += (x - mean) * (x - mean).transpose() / (N - 1);
  Eigen::Matrix2d cov_se = Eigen::Matrix2d::Zero();
  for (const auto& x : e) {
    const Eigen::Matrix2d d = (x - mean) * (x - mean).transpose() - cov;
    cov_se += d.cwiseProduct(d) / N;
  }
  cov_se = (cov_se / N).cwiseSqrt();
  const Eigen::Vector2d mean_se = (cov.diagonal() / N).cwiseSqrt();

  const Eigen::Vector2d model_mean = true_error_mean(c.range_m, c.bearing_rad, c.bias, f);
  const Eigen::Matrix2d model_cov =
      true_error_covariance(c.range_m + c.bias[0], c.bearing_rad + c.bias[1], c.sigma_range_m, f);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(mean[i], model_mean[i], 5.0 * mean_se[i]) << "mean " << i;
    for (int j = 0; j < 2; ++j) {
      EXPECT_NEAR(cov(i, j), model_cov(i, j), 5.0 * cov_se(i, j)) << "cov " << i << j;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Geometries, ErrorModelMonteCarlo,
                         ::testing::Values(MonteCarloCase{3000.0, 0.7, 1.0, 0.01, {15.0, 0.3}},
                                           MonteCarloCase{500.0, -2.9, 5.0, 0.05, {-3.0, 0.1}},
                                           MonteCarloCase{20000.0, 3.1, 1.0, 0.2, {0.0, 0.0}}));

// M3 is M1 averaged over the truth given the measurement.  Averaged back over
// the measurement noise given the truth it is lambda^2 M1 (each average brings
// one factor lambda): E[p_m] = lambda rho u(phi), E[(r_m - dr) u(th_m - dth)] =
// lambda r u(th).  5 standard errors.
TEST(ErrorModel, ConditionalMeanAveragesToLambdaSquaredTrueMean) {
  const double r = 3000.0, th = 0.7, sr = 1.0, sth = 0.02;
  const Bias beta(15.0, 0.3);
  const BearingNoiseFactors f(sth);
  constexpr int N = 200000;
  sim::RandomStream stream(6, 0, 0);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero(), sum2 = Eigen::Vector2d::Zero();
  for (int i = 0; i < N; ++i) {
    double z[4];
    stream.normals4(z);
    const Eigen::Vector2d mu =
        conditional_error_mean(r + beta[0] + sr * z[0], th + beta[1] + sth * z[1], beta, f);
    sum += mu;
    sum2 += mu.cwiseProduct(mu);
  }
  const Eigen::Vector2d mean = sum / N;
  const Eigen::Vector2d se = ((sum2 / N - mean.cwiseProduct(mean)) / N).cwiseSqrt();
  const Eigen::Vector2d expected = f.lambda2 * true_error_mean(r, th, beta, f);
  EXPECT_NEAR(mean[0], expected[0], 5.0 * se[0]);
  EXPECT_NEAR(mean[1], expected[1], 5.0 * se[1]);
}

// Lerro & Bar-Shalom (1993), additive debiasing, in its textbook cosh/sinh form.
TEST(ErrorModel, ReducesToLerroBarShalomAtZeroBias) {
  for (auto [r, th, sr, sth] :
       {std::tuple{3000.0, 0.7, 1.0, 0.01}, std::tuple{8000.0, 3.0, 3.0, 0.02},
        std::tuple{150.0, -1.2, 10.0, 0.3}}) {
    const BearingNoiseFactors f(sth);
    const double s = sth * sth;
    const double c = std::cos(th), sn = std::sin(th), r2 = r * r, sr2 = sr * sr;
    const Eigen::Vector2d mu_lbs = r * Eigen::Vector2d(c, sn) * (std::exp(-s) - std::exp(-s / 2));
    Eigen::Matrix2d P_lbs;
    P_lbs(0, 0) = r2 * std::exp(-2 * s) *
                      (c * c * (std::cosh(2 * s) - std::cosh(s)) +
                       sn * sn * (std::sinh(2 * s) - std::sinh(s))) +
                  sr2 * std::exp(-2 * s) *
                      (c * c * (2 * std::cosh(2 * s) - std::cosh(s)) +
                       sn * sn * (2 * std::sinh(2 * s) - std::sinh(s)));
    P_lbs(1, 1) = r2 * std::exp(-2 * s) *
                      (sn * sn * (std::cosh(2 * s) - std::cosh(s)) +
                       c * c * (std::sinh(2 * s) - std::sinh(s))) +
                  sr2 * std::exp(-2 * s) *
                      (sn * sn * (2 * std::cosh(2 * s) - std::cosh(s)) +
                       c * c * (2 * std::sinh(2 * s) - std::sinh(s)));
    P_lbs(0, 1) = P_lbs(1, 0) = sn * c * std::exp(-4 * s) * (sr2 + (r2 + sr2) * (1 - std::exp(s)));
    const Eigen::Vector2d mu = conditional_error_mean(r, th, Bias::Zero(), f);
    const Eigen::Matrix2d P = conditional_error_covariance(r, th, sr, f);
    EXPECT_VEC_NEAR(mu, mu_lbs, 1e-12 * r);
    EXPECT_VEC_NEAR(P, P_lbs, 1e-9 * P_lbs.cwiseAbs().maxCoeff());
  }
}

TEST(ErrorModel, MatchesIndependentConversionReference) {
  std::ifstream in(test::data_path("conversion_reference.json"));
  ASSERT_TRUE(in) << "tests/data/conversion_reference.json";
  const auto doc = nlohmann::json::parse(in);
  for (const auto& p : doc["points"]) {
    const double r = p["r_m"], th = p["theta_m"];
    const BearingNoiseFactors f(p["sigma_theta"].get<double>());
    const Eigen::Vector2d p_m = r * unit(th);
    const Eigen::Vector2d debiased = p_m - conditional_error_mean(r, th, Bias::Zero(), f);
    const Eigen::Vector2d ref_mean(p["tcl_mean"][0], p["tcl_mean"][1]);
    EXPECT_VEC_NEAR(debiased, ref_mean, 1e-11 * r);
    const Eigen::Matrix2d P = conditional_error_covariance(r, th, p["sigma_r"], f);
    Eigen::Matrix2d ref_cov;
    ref_cov << p["tcl_cov"][0][0], p["tcl_cov"][0][1], p["tcl_cov"][1][0], p["tcl_cov"][1][1];
    EXPECT_VEC_NEAR(P, ref_cov, 1e-11 * ref_cov.cwiseAbs().maxCoeff());
  }
}

// M2 and M4 evaluated naively in quad precision (113-bit mantissa, so the r^2
// cancellation at s_th = 1e-6 still leaves ~20 good digits) against the
// cancellation-free doubles.  A naive double evaluation would be off by ~1e-4
// relative here.
TEST(ErrorModel, CovariancesStayAccurateAtTinyBearingNoise) {
  for (double sth : {1e-6, 1e-4}) {
    const double r = 30000.0, th = 0.9, sr = 1e-3, dr = 15.0, dth = 0.3;
    const BearingNoiseFactors f(sth);
    using Q = __float128;
    const Q s = Q(sth) * Q(sth), lam2 = expq(-s), e2 = expq(-2 * s);
    // M2 at rho, phi.
    const Q rho = Q(r) + Q(dr), phi = Q(th) + Q(dth), A = rho * rho + Q(sr) * Q(sr);
    const Q c2p = cosq(2 * phi), s2p = sinq(2 * phi), cp = cosq(phi), sp = sinq(phi);
    const Q m2xx = A / 2 * (1 + e2 * c2p) - lam2 * rho * rho * cp * cp;
    const Q m2yy = A / 2 * (1 - e2 * c2p) - lam2 * rho * rho * sp * sp;
    const Q m2xy = A / 2 * e2 * s2p - lam2 * rho * rho * sp * cp;
    const Eigen::Matrix2d m2 = true_error_covariance(r + dr, th + dth, sr, f);
    // M4 at r_m = r, th_m = th.
    const Q a = Q(r) * Q(r) + 2 * Q(sr) * Q(sr), b = Q(r) * Q(r) + Q(sr) * Q(sr);
    const Q c2 = cosq(2 * Q(th)), s2 = sinq(2 * Q(th)), e4 = expq(-4 * s), e3 = expq(-3 * s);
    const Q p4xx = a / 2 * (1 + e4 * c2) - lam2 * b / 2 * (1 + e2 * c2);
    const Q p4yy = a / 2 * (1 - e4 * c2) - lam2 * b / 2 * (1 - e2 * c2);
    const Q p4xy = s2 / 2 * (e4 * a - e3 * b);
    const Eigen::Matrix2d m4 = conditional_error_covariance(r, th, sr, f);
    const double scale2 = static_cast<double>(fabsq(m2xx) + fabsq(m2yy));
    const double scale4 = static_cast<double>(fabsq(p4xx) + fabsq(p4yy));
    EXPECT_NEAR(m2(0, 0), static_cast<double>(m2xx), 1e-12 * scale2) << sth;
    EXPECT_NEAR(m2(1, 1), static_cast<double>(m2yy), 1e-12 * scale2) << sth;
    EXPECT_NEAR(m2(0, 1), static_cast<double>(m2xy), 1e-12 * scale2) << sth;
    EXPECT_NEAR(m4(0, 0), static_cast<double>(p4xx), 1e-12 * scale4) << sth;
    EXPECT_NEAR(m4(1, 1), static_cast<double>(p4yy), 1e-12 * scale4) << sth;
    EXPECT_NEAR(m4(0, 1), static_cast<double>(p4xy), 1e-12 * scale4) << sth;
  }
}

TEST(ErrorModel, FirstOrderCovarianceIsGRGt) {
  const double r = 2000.0, th = 1.1, sr = 2.0, sth = 0.01;
  Eigen::Matrix2d G;
  G << std::cos(th), -r * std::sin(th), std::sin(th), r * std::cos(th);
  const Eigen::Matrix2d R = Eigen::Vector2d(sr * sr, sth * sth).asDiagonal();
  EXPECT_VEC_NEAR(first_order_covariance(r, th, sr, sth), Eigen::Matrix2d(G * R * G.transpose()),
                  1e-9);
}

TEST(ErrorModel, ZeroBiasZeroNoiseMeanVanishes) {
  const BearingNoiseFactors f(1e-9);
  EXPECT_VEC_NEAR(true_error_mean(1000.0, 0.5, Bias::Zero(), f), Eigen::Vector2d::Zero(), 1e-9);
}

}  // namespace
}  // namespace biasreg::est
