// DESIGN G4, G5.
#include "estimators/registration_bound.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "estimators/registration_problem.hpp"

namespace biasreg::est {

Eigen::MatrixXd registration_bound(const model::RegistrationSetup& truth,
                                   std::span<const model::Report> reports) {
  RegistrationBoundAccumulator bound(truth);
  for (const model::Report& r : reports) bound.add(r);
  return bound.bound();
}

RegistrationBoundAccumulator::RegistrationBoundAccumulator(const model::RegistrationSetup& truth)
    : truth_(truth),
      problem_(std::make_unique<RegistrationProblem>(truth_, std::span<const model::Report>())) {
  x_ = problem_->layout().pack(truth_);
  problem_->clear(system_);
  detection_.assign(static_cast<std::size_t>(truth_.sensor_count()), 1.0);
  for (std::size_t i = 0; i < truth_.radars.size(); ++i) {
    detection_[static_cast<std::size_t>(truth_.radar_sensor(static_cast<int>(i)))] =
        truth_.radars[i].detection_probability;
  }
}

void RegistrationBoundAccumulator::add(const model::Report& report) {
  problem_->accumulate(report, x_, system_, detection_[static_cast<std::size_t>(report.sensor)]);
}

Eigen::MatrixXd RegistrationBoundAccumulator::bound() const {
  Eigen::VectorXd delta;
  Eigen::MatrixXd bound;
  if (!solve_arrowhead(system_, problem_->layout(), 0.0, delta, &bound)) return {};
  return bound;
}

namespace {

// The directions of S (the biases' information, or their Schur complement)
// scaled by `diagonal` (the biases' own information) below the threshold,
// or, first, the biases without any information; `unknown` when the
// eigenvalues are not finite.
std::vector<UnobservableDirection> scaled_directions(const Eigen::MatrixXd& S,
                                                     const Eigen::VectorXd& diagonal,
                                                     const model::ParameterLayout& layout,
                                                     double threshold) {
  const int nb = layout.bias_count();
  std::vector<UnobservableDirection> found;
  if (nb == 0) return found;
  const double largest = diagonal.maxCoeff();
  for (int i = 0; i < nb; ++i) {
    if (!(diagonal[i] > 1e-300 * std::max(largest, 1.0))) {
      found.push_back({0.0, {i}, Eigen::VectorXd::Unit(layout.size(), i)});
    }
  }
  if (!found.empty()) return found;
  const Eigen::VectorXd scale = diagonal.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd C = scale.asDiagonal() * S * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(C);
  if (eigen.info() != Eigen::Success || !eigen.eigenvalues().allFinite()) {
    return {{0.0, {0}, Eigen::VectorXd::Unit(layout.size(), 0)}};
  }
  for (Eigen::Index k = 0; k < nb; ++k) {
    if (!(eigen.eigenvalues()[k] < threshold)) break;  // ascending
    const Eigen::VectorXd v = eigen.eigenvectors().col(k).cwiseAbs();
    std::vector<int> order(static_cast<std::size_t>(nb));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return v[a] > v[b]; });
    UnobservableDirection direction{eigen.eigenvalues()[k], {},
                                    Eigen::VectorXd::Zero(layout.size())};
    direction.direction.head(nb) = eigen.eigenvectors().col(k);
    for (int i : order) {
      if (v[i] < 0.5 * v[order.front()]) break;
      direction.parameters.push_back(i);
    }
    found.push_back(direction);
  }
  return found;
}

}  // namespace

// The directions of the largest problems, through the biases' Schur complement.
std::vector<UnobservableDirection> bias_directions(const ArrowheadSystem& system,
                                                   const model::ParameterLayout& layout,
                                                   double threshold) {
  if (layout.bias_count() == 0) return {};
  const Eigen::VectorXd diagonal = system.bias_bias.diagonal();
  const double largest = diagonal.maxCoeff();
  for (Eigen::Index i = 0; i < diagonal.size(); ++i) {  // (no elimination needed)
    if (!(diagonal[i] > 1e-300 * std::max(largest, 1.0))) {
      return scaled_directions(system.bias_bias, diagonal, layout, threshold);
    }
  }
  ArrowheadWorkspace work;
  Eigen::VectorXd delta = Eigen::VectorXd::Zero(layout.size());
  // S, whether or not it is singular; but a target block the solve could not
  // invert leaves S without the targets after it, and nothing can be said.
  solve_arrowhead(system, layout, 0.0, delta, nullptr, work);
  if (!work.schur_complete) return {{0.0, {0}, Eigen::VectorXd::Unit(layout.size(), 0)}};
  return scaled_directions(work.schur, diagonal, layout, threshold);
}

std::vector<UnobservableDirection> information_directions(const Eigen::MatrixXd& information,
                                                          const model::ParameterLayout& layout,
                                                          double threshold) {
  if (information.rows() != layout.bias_count()) {
    return {{0.0, {0}, Eigen::VectorXd::Unit(layout.size(), 0)}};
  }
  return scaled_directions(information, information.diagonal(), layout, threshold);
}

std::vector<UnobservableDirection> unobservable_directions(const model::RegistrationSetup& setup,
                                                           std::span<const model::Report> reports,
                                                           double threshold) {
  const RegistrationProblem problem(setup, reports);
  ArrowheadSystem system;
  problem.linearize(problem.layout().pack(setup), system);
  // The unknowns in question: every bias, and the parameters of each target
  // some report is of (one without any, not there or out of coverage, is
  // not an unknown: T1-T4).
  const model::ParameterLayout& layout = problem.layout();
  std::vector<int> kept(static_cast<std::size_t>(layout.bias_count()));
  std::iota(kept.begin(), kept.end(), 0);
  for (std::size_t j = 0; j < system.target_target.size(); ++j) {
    if (system.target_target[j].isZero(0.0)) continue;
    const int o = layout.target_offset(static_cast<int>(j));
    for (int i = 0; i < layout.target_size(static_cast<int>(j)); ++i) kept.push_back(o + i);
  }
  const Eigen::Index n = static_cast<Eigen::Index>(kept.size());
  if (n > kDenseObservability) return bias_directions(system, layout, threshold);
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  problem.dense(system, H, g);
  Eigen::MatrixXd J(n, n);
  for (Eigen::Index a = 0; a < n; ++a) {
    for (Eigen::Index b = 0; b < n; ++b) {
      J(a, b) = H(kept[static_cast<std::size_t>(a)], kept[static_cast<std::size_t>(b)]);
    }
  }
  // A direction in the layout's coordinates from one in the kept ones.
  auto in_layout = [&](const Eigen::VectorXd& v) {
    Eigen::VectorXd full = Eigen::VectorXd::Zero(layout.size());
    for (Eigen::Index a = 0; a < n; ++a) full[kept[static_cast<std::size_t>(a)]] = v[a];
    return full;
  };
  std::vector<UnobservableDirection> found;
  // A parameter that no report depends on has a zero diagonal.
  const double largest = n > 0 ? J.diagonal().maxCoeff() : 0.0;
  Eigen::VectorXd scale(n);
  const int nb = layout.bias_count();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(J(i, i) > 1e-300 * std::max(largest, 1.0))) {
      const int at = kept[static_cast<std::size_t>(i)];
      if (at < nb) found.push_back({0.0, {at}, Eigen::VectorXd::Unit(layout.size(), at)});
      scale[i] = 0.0;
    } else {
      scale[i] = 1.0 / std::sqrt(J(i, i));
    }
  }
  if (!found.empty()) return found;
  const Eigen::MatrixXd C = scale.asDiagonal() * J * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(C);
  for (Eigen::Index k = 0; k < n; ++k) {
    if (eigen.eigenvalues()[k] >= threshold) break;  // ascending
    // A direction of the targets' motion (a target seen too briefly to fix
    // all of its parameters, T1-T6), with less than 1 % of its weight on the
    // biases, leaves the biases as they are: the solvers take a generalized
    // inverse of such a block.
    if (eigen.eigenvectors().col(k).head(nb).norm() < 0.1) continue;
    const Eigen::VectorXd v = eigen.eigenvectors().col(k).cwiseAbs();
    std::vector<int> order(static_cast<std::size_t>(n));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return v[a] > v[b]; });
    UnobservableDirection direction{eigen.eigenvalues()[k], {},
                                    in_layout(eigen.eigenvectors().col(k))};
    for (int i : order) {
      if (v[i] < 0.5 * v[order.front()]) break;
      direction.parameters.push_back(kept[static_cast<std::size_t>(i)]);
    }
    found.push_back(direction);
  }
  return found;
}

}  // namespace biasreg::est
