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
  const RegistrationProblem problem(truth, reports);
  ArrowheadSystem system;
  problem.linearize(problem.layout().pack(truth), system);
  Eigen::VectorXd delta;
  Eigen::MatrixXd bound;
  if (!solve_arrowhead(system, problem.layout(), 0.0, delta, &bound)) return {};
  return bound;
}

RegistrationBoundAccumulator::RegistrationBoundAccumulator(const model::RegistrationSetup& truth)
    : truth_(truth),
      problem_(std::make_unique<RegistrationProblem>(truth_, std::span<const model::Report>())) {
  x_ = problem_->layout().pack(truth_);
  problem_->clear(system_);
}

void RegistrationBoundAccumulator::add(const model::Report& report) {
  problem_->accumulate(report, x_, system_);
}

Eigen::MatrixXd RegistrationBoundAccumulator::bound() const {
  Eigen::VectorXd delta;
  Eigen::MatrixXd bound;
  if (!solve_arrowhead(system_, problem_->layout(), 0.0, delta, &bound)) return {};
  return bound;
}

std::vector<UnobservableDirection> unobservable_directions(const model::RegistrationSetup& setup,
                                                           std::span<const model::Report> reports,
                                                           double threshold) {
  const RegistrationProblem problem(setup, reports);
  ArrowheadSystem system;
  problem.linearize(problem.layout().pack(setup), system);
  Eigen::MatrixXd J;
  Eigen::VectorXd g;
  problem.dense(system, J, g);
  std::vector<UnobservableDirection> found;
  const Eigen::Index n = J.rows();
  // A parameter that no report depends on has a zero diagonal.
  const double largest = n > 0 ? J.diagonal().maxCoeff() : 0.0;
  Eigen::VectorXd scale(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(J(i, i) > 1e-300 * std::max(largest, 1.0))) {
      found.push_back({0.0, {static_cast<int>(i)}, Eigen::VectorXd::Unit(n, i)});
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
    const Eigen::VectorXd v = eigen.eigenvectors().col(k).cwiseAbs();
    std::vector<int> order(static_cast<std::size_t>(n));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return v[a] > v[b]; });
    UnobservableDirection direction{eigen.eigenvalues()[k], {}, eigen.eigenvectors().col(k)};
    for (int i : order) {
      if (v[i] < 0.5 * v[order.front()]) break;
      direction.parameters.push_back(i);
    }
    found.push_back(direction);
  }
  return found;
}

}  // namespace biasreg::est
