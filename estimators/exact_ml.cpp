// DESIGN X1.
#include "estimators/exact_ml.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "estimators/error_model.hpp"
#include "estimators/polar_wls.hpp"

namespace biasreg::est {
namespace {

constexpr double kEpsilon = std::numeric_limits<double>::epsilon();

struct StepResidual {
  Eigen::Vector4d f;                  // whitened residual
  Eigen::Matrix<double, 4, 2> J_f_p;  // d f / d p_k
  Eigen::Matrix<double, 4, 2> J_f_b;  // d f / d beta
};

StepResidual step_residual(const Observation& obs, const Eigen::Vector2d& p, const Bias& beta,
                           const SensorNoise& noise) {
  const double range = p.norm();
  const Eigen::Vector2d u = p / range;
  const Eigen::Vector2d u_perp(-u.y(), u.x());
  const double bearing = std::atan2(p.y(), p.x());
  StepResidual s;
  s.f << (obs.range_m - range - beta[0]) / noise.sigma_range_m,
      wrap_angle(obs.bearing_rad - bearing - beta[1]) / noise.sigma_bearing_rad,
      (obs.gps_m - p) / noise.sigma_gps_m;
  s.J_f_p.row(0) = -u.transpose() / noise.sigma_range_m;
  s.J_f_p.row(1) = -u_perp.transpose() / (range * noise.sigma_bearing_rad);
  s.J_f_p.bottomRows<2>() = -Eigen::Matrix2d::Identity() / noise.sigma_gps_m;
  s.J_f_b.setZero();
  s.J_f_b(0, 0) = -1.0 / noise.sigma_range_m;
  s.J_f_b(1, 1) = -1.0 / noise.sigma_bearing_rad;
  return s;
}

bool small(const Eigen::Vector2d& delta, const Eigen::Vector2d& value, double tolerance) {
  return detail::step_is_small(delta, value, tolerance);
}

}  // namespace

ExactMlProblem::ExactMlProblem(const SensorNoise& noise, const ExactMlOptions& options)
    : noise_(noise), options_(options) {}

void ExactMlProblem::reserve(std::size_t steps) {
  observations_.reserve(steps);
  positions_.reserve(steps);
  trial_positions_.reserve(steps);
  a_inv_b_.reserve(steps);
  a_inv_g_.reserve(steps);
}

void ExactMlProblem::clear() {
  observations_.clear();
  positions_.clear();
  trial_positions_.clear();
  a_inv_b_.clear();
  a_inv_g_.clear();
}

void ExactMlProblem::add(const Observation& observation, const Bias& beta) {
  const double range = observation.range_m - beta[0];
  const double bearing = observation.bearing_rad - beta[1];
  const Eigen::Vector2d radar_point = range * unit(bearing);
  const Eigen::Matrix2d radar_information =
      first_order_covariance(range, bearing, noise_.sigma_range_m, noise_.sigma_bearing_rad)
          .inverse();
  const double gps_information = 1.0 / (noise_.sigma_gps_m * noise_.sigma_gps_m);
  const Eigen::Matrix2d information =
      radar_information + gps_information * Eigen::Matrix2d::Identity();
  observations_.push_back(observation);
  positions_.push_back(information.inverse() *
                       (radar_information * radar_point + gps_information * observation.gps_m));
  trial_positions_.push_back(positions_.back());
  a_inv_b_.emplace_back();
  a_inv_g_.emplace_back();
}

double ExactMlProblem::cost(const Bias& beta, std::span<const Eigen::Vector2d> positions) const {
  double cost = 0.0;
  for (std::size_t k = 0; k < observations_.size(); ++k) {
    const Observation& obs = observations_[k];
    const Eigen::Vector2d& p = positions[k];
    const double fr = (obs.range_m - p.norm() - beta[0]) / noise_.sigma_range_m;
    const double fb =
        wrap_angle(obs.bearing_rad - std::atan2(p.y(), p.x()) - beta[1]) / noise_.sigma_bearing_rad;
    cost += fr * fr + fb * fb +
            (obs.gps_m - p).squaredNorm() / (noise_.sigma_gps_m * noise_.sigma_gps_m);
  }
  return cost;
}

Eigen::VectorXd ExactMlProblem::residuals(const Bias& beta,
                                          std::span<const Eigen::Vector2d> positions) const {
  Eigen::VectorXd f(4 * static_cast<Eigen::Index>(observations_.size()));
  for (std::size_t k = 0; k < observations_.size(); ++k) {
    f.segment<4>(4 * static_cast<Eigen::Index>(k)) =
        step_residual(observations_[k], positions[k], beta, noise_).f;
  }
  return f;
}

ExactMlProblem::Step ExactMlProblem::gauss_newton_step(const Bias& beta) {
  const Linearization lin = linearize(beta, 0.0);
  Step step;
  step.delta_beta = lin.schur.inverse() * lin.rhs;
  for (std::size_t k = 0; k < positions_.size(); ++k) {
    step.delta_positions.push_back(-(a_inv_g_[k] + a_inv_b_[k] * step.delta_beta));
  }
  return step;
}

ExactMlProblem::Linearization ExactMlProblem::linearize(const Bias& beta, double mu) {
  Linearization lin{Eigen::Matrix2d::Zero(), Eigen::Vector2d::Zero(), 0.0, 0.0};
  Eigen::Vector2d g_beta = Eigen::Vector2d::Zero();
  double magnitude = 0.0;
  for (std::size_t k = 0; k < observations_.size(); ++k) {
    const StepResidual s = step_residual(observations_[k], positions_[k], beta, noise_);
    Eigen::Matrix2d A = s.J_f_p.transpose() * s.J_f_p;
    const Eigen::Matrix2d B = s.J_f_p.transpose() * s.J_f_b;
    const Eigen::Vector2d g = s.J_f_p.transpose() * s.f;
    A += mu * Eigen::Matrix2d(A.diagonal().asDiagonal());
    const Eigen::Matrix2d A_inv = A.inverse();
    a_inv_b_[k] = A_inv * B;
    a_inv_g_[k] = A_inv * g;
    lin.schur += s.J_f_b.transpose() * s.J_f_b - B.transpose() * a_inv_b_[k];
    g_beta += s.J_f_b.transpose() * s.f;
    lin.rhs += B.transpose() * a_inv_g_[k];
    lin.cost += s.f.squaredNorm();
    magnitude += std::abs(s.f[0]) * observations_[k].range_m / noise_.sigma_range_m +
                 s.f.tail<2>().norm() * observations_[k].gps_m.norm() / noise_.sigma_gps_m;
  }
  lin.schur += mu * Eigen::Matrix2d(lin.schur.diagonal().asDiagonal());
  lin.rhs -= g_beta;
  lin.cost_noise = 8.0 * kEpsilon * (magnitude + lin.cost);
  return lin;
}

BiasEstimate ExactMlProblem::solve(const Bias& initial) {
  BiasEstimate result;
  result.status = Status::max_iterations;
  Bias beta = initial;
  double mu = options_.solver == SolverKind::levenberg_marquardt ? 1e-3 : 0.0;
  int iteration = 0;
  double cost = 0.0;
  while (iteration < options_.max_iterations) {
    ++iteration;
    const Linearization lin = linearize(beta, mu);
    cost = lin.cost;
    if (!detail::invertible(lin.schur) || !std::isfinite(lin.cost)) {
      result.status = Status::singular;
      break;
    }
    const Eigen::Vector2d delta_beta = lin.schur.inverse() * lin.rhs;
    const double bound = lin.cost + lin.cost_noise;
    // Gauss-Newton: halve the step until the cost does not rise.  LM: a failed
    // step raises mu and relinearises on the next iteration.
    double scale = 1.0;
    bool accepted = false;
    for (int halving = 0; halving < (mu > 0.0 ? 1 : 60); ++halving, scale *= 0.5) {
      for (std::size_t k = 0; k < positions_.size(); ++k) {
        trial_positions_[k] = positions_[k] - scale * (a_inv_g_[k] + a_inv_b_[k] * delta_beta);
      }
      const double trial = this->cost(beta + scale * delta_beta, trial_positions_);
      if (trial <= bound) {
        accepted = true;
        cost = trial;
        break;
      }
    }
    if (!accepted) {
      if (mu > 0.0) {
        mu *= 10.0;
        continue;
      }
      result.status = Status::converged;
      break;
    }
    if (mu > 0.0) mu = std::max(mu * 0.1, 1e-12);
    bool converged = small(scale * delta_beta, beta + scale * delta_beta, options_.step_tolerance);
    for (std::size_t k = 0; k < positions_.size(); ++k) {
      converged = converged && small(trial_positions_[k] - positions_[k], trial_positions_[k],
                                     options_.step_tolerance);
    }
    beta += scale * delta_beta;
    std::swap(positions_, trial_positions_);
    if (converged) {
      result.status = Status::converged;
      break;
    }
  }
  result.bias = beta;
  result.iterations = iteration;
  result.final_cost = cost;
  if (result.status != Status::singular) {
    result.covariance = linearize(beta, 0.0).schur.inverse();  // Fisher, positions eliminated
  }
  return result;
}

BiasEstimate estimate_exact_ml(std::span<const Observation> observations, const SensorNoise& noise,
                               const ExactMlOptions& options) {
  const Bias start = estimate_polar_wls(observations, noise).bias;  // DESIGN X1: from P1
  ExactMlProblem problem(noise, options);
  problem.reserve(observations.size());
  for (const Observation& obs : observations) problem.add(obs, start);
  BiasEstimate result = problem.solve(start);
  result.bias[1] = wrap_angle(result.bias[1]);
  return result;
}

RecursiveExactMl::RecursiveExactMl(const SensorNoise& noise, const ExactMlOptions& options,
                                   int capacity)
    : noise_(noise), problem_(noise, options) {
  problem_.reserve(static_cast<std::size_t>(capacity));
}

void RecursiveExactMl::reset() {
  problem_.clear();
  first_ = true;
}

BiasEstimate RecursiveExactMl::update(const Observation& observation) {
  if (first_) {  // step 1: start from P1 on that step alone
    previous_ = estimate_polar_wls(std::span(&observation, 1), noise_).bias;
    first_ = false;
  }
  problem_.add(observation, previous_);
  BiasEstimate result = problem_.solve(previous_);
  previous_ = result.bias;
  result.bias[1] = wrap_angle(result.bias[1]);
  return result;
}

namespace {

constexpr OptionHelp kExactMlOptions[] = {
    {"solver", "gauss-newton", "or levenberg-marquardt"},
    {"max_iterations", "200", "normal-equation evaluations per solve"},
    {"step_tolerance", "1e-10", "relative step on every unknown"},
};

bool parse_model_solver(std::string_view name, SolverKind& kind) {
  return parse_solver_kind(name, kind) && kind != SolverKind::steepest_descent;
}

class ConfiguredExactMl final : public ConfiguredEstimator {
 public:
  explicit ConfiguredExactMl(const ExactMlOptions& options) : options_(options) {}
  BiasEstimate estimate(std::span<const Observation> observations,
                        const SensorNoise& noise) const override {
    return estimate_exact_ml(observations, noise, options_);
  }
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise,
                                                int steps) const override {
    return std::make_unique<RecursiveExactMl>(noise, options_, steps);
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    return {{"solver", std::string(to_string(options_.solver))}};
  }

 private:
  ExactMlOptions options_;
};

std::unique_ptr<ConfiguredEstimator> configure_exact_ml(OptionReader& reader) {
  ExactMlOptions o;
  o.solver =
      reader.choice("solver", o.solver, parse_model_solver, "gauss-newton, levenberg-marquardt");
  o.max_iterations = reader.integer_in("max_iterations", o.max_iterations, 1, 1000000);
  o.step_tolerance = reader.positive("step_tolerance", o.step_tolerance);
  return std::make_unique<ConfiguredExactMl>(o);
}

}  // namespace

const EstimatorEntry kExactMlEstimator{
    "exact-ml", "exact maximum likelihood, positions eliminated by Schur complement (DESIGN X1)",
    kExactMlOptions, configure_exact_ml};

}  // namespace biasreg::est
