// Shared test helpers: matrix comparison as an AssertionResult, central
// differences, data paths.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "estimators/observation.hpp"
#include "model/radar_model.hpp"
#include "sim/random_stream.hpp"

namespace biasreg::test {

/// |a - b| <= tolerance element-wise.
template <class A, class B>
::testing::AssertionResult MatricesNear(const char* a_expr, const char* b_expr, const char*,
                                        const Eigen::MatrixBase<A>& a,
                                        const Eigen::MatrixBase<B>& b, double tolerance) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure() << a_expr << " and " << b_expr << " differ in shape";
  }
  const double error = (a - b).cwiseAbs().maxCoeff();
  if (error <= tolerance) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << a_expr << " and " << b_expr << " differ by " << error << " > " << tolerance << "\n"
         << a_expr << " =\n"
         << a << "\n"
         << b_expr << " =\n"
         << b;
}

#define EXPECT_VEC_NEAR(a, b, tol) EXPECT_PRED_FORMAT3(::biasreg::test::MatricesNear, a, b, tol)

/// Central-difference Jacobian of f: R^n -> R^m at x.
inline Eigen::MatrixXd central_difference(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
    const Eigen::VectorXd& step) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd plus = x, minus = x;
    plus[i] += step[i];
    minus[i] -= step[i];
    J.col(i) = (f(plus) - f(minus)) / (2.0 * step[i]);
  }
  return J;
}

inline std::string data_path(const std::string& name) {
  return std::string(BIASREG_TEST_DATA_DIR) + "/" + name;
}

/// Noise-free observations of a target path under the given biases.
/// The paper's radar (DESIGN S2) as the general model's: at the origin, offsets only.
inline Eigen::Vector2d paper_radar(const Eigen::Vector2d& p, const est::Bias& beta) {
  return model::predict_radar(Eigen::Vector2d::Zero(), p, Eigen::Vector2d::Zero(),
                              model::RadarBiases(beta[0], beta[1], 0.0, 0.0))
      .z;
}

inline std::vector<est::Observation> noise_free(const std::vector<Eigen::Vector2d>& path,
                                                const est::Bias& beta) {
  std::vector<est::Observation> rows;
  for (std::size_t k = 0; k < path.size(); ++k) {
    const Eigen::Vector2d z = paper_radar(path[k], beta);
    rows.push_back({static_cast<double>(k), z[0], est::wrap_angle(z[1]), path[k]});
  }
  return rows;
}

/// Noisy observations (DESIGN S2, S4) of a target path, one stream per seed.
inline std::vector<est::Observation> noisy(const std::vector<Eigen::Vector2d>& path,
                                           const est::Bias& beta, const est::SensorNoise& noise,
                                           std::uint64_t seed) {
  sim::RandomStream stream(seed, 0, 0);
  std::vector<est::Observation> rows;
  for (std::size_t k = 0; k < path.size(); ++k) {
    const Eigen::Vector2d& p = path[k];
    const Eigen::Vector2d h = paper_radar(p, beta);
    double z[4];
    stream.normals4(z);
    rows.push_back({static_cast<double>(k), h[0] + noise.sigma_range_m * z[0],
                    est::wrap_angle(h[1] + noise.sigma_bearing_rad * z[1]),
                    p + noise.sigma_gps_m * Eigen::Vector2d(z[2], z[3])});
  }
  return rows;
}

/// A straight path of n points from `start` with step `velocity` (1 s apart).
inline std::vector<Eigen::Vector2d> straight_path(const Eigen::Vector2d& start,
                                                  const Eigen::Vector2d& velocity, int n) {
  std::vector<Eigen::Vector2d> path;
  for (int k = 0; k < n; ++k) path.push_back(start + k * velocity);
  return path;
}

/// A 40-step path whose measured bearings (with a +0.25 rad bias) cross +pi:
/// th_m runs from pi - 0.2 to pi + 0.2 and is reported wrapped.
inline std::vector<Eigen::Vector2d> wrapping_path() {
  return straight_path({-3600.0, 1740.0}, {0.0, -40.0}, 40);
}
inline constexpr double kWrappingBearingBias = 0.25;

inline bool bearings_jump(const std::vector<est::Observation>& rows) {
  for (std::size_t k = 1; k < rows.size(); ++k) {
    if (std::abs(rows[k].bearing_rad - rows[k - 1].bearing_rad) > 3.0) return true;
  }
  return false;
}

}  // namespace biasreg::test
