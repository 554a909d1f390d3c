// DESIGN X1.
#include "estimators/exact_ml.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "estimators/bias_solver.hpp"
#include "estimators/error_model.hpp"
#include "estimators/goodness_of_fit.hpp"
#include "estimators/polar_wls.hpp"
#include "model/radar_model.hpp"

namespace biasreg::est {
namespace {

constexpr double kEpsilon = std::numeric_limits<double>::epsilon();

struct StepResidual {
  Eigen::Vector4d f;                  // whitened residual
  Eigen::Matrix<double, 4, 2> J_f_p;  // d f / d p_k
  Eigen::Matrix<double, 4, 2> J_f_b;  // d f / d beta
};

// The paper's radar is the general one (DESIGN G1) at the origin with offsets
// only; its GPS fix is a reference report of the target (G2).
StepResidual step_residual(const Observation& obs, const Eigen::Vector2d& p, const Bias& beta,
                           const SensorNoise& noise) {
  const model::RadarPrediction h =
      model::predict_radar(Eigen::Vector2d::Zero(), p, Eigen::Vector2d::Zero(),
                           model::RadarBiases(beta[0], beta[1], 0, 0));
  const Eigen::Vector2d whiten(1.0 / noise.sigma_range_m, 1.0 / noise.sigma_bearing_rad);
  StepResidual s;
  s.f << (obs.range_m - h.z[0]) * whiten[0], wrap_angle(obs.bearing_rad - h.z[1]) * whiten[1],
      (obs.gps_m - p) / noise.sigma_gps_m;
  s.J_f_p.topRows<2>() = -(whiten.asDiagonal() * h.J_z_p);
  s.J_f_p.bottomRows<2>() = -Eigen::Matrix2d::Identity() / noise.sigma_gps_m;
  s.J_f_b.topRows<2>() = -(whiten.asDiagonal() * h.J_z_b.leftCols<2>());
  s.J_f_b.bottomRows<2>().setZero();
  return s;
}

// |f_k|^2 alone, to the bits of step_residual's.
double step_cost(const Observation& obs, const Eigen::Vector2d& p, const Bias& beta,
                 const SensorNoise& noise) {
  const Eigen::Vector2d z = model::radar_measurement(Eigen::Vector2d::Zero(), p,
                                                     model::RadarBiases(beta[0], beta[1], 0, 0));
  const Eigen::Vector2d whiten(1.0 / noise.sigma_range_m, 1.0 / noise.sigma_bearing_rad);
  Eigen::Vector4d f;
  f << (obs.range_m - z[0]) * whiten[0], wrap_angle(obs.bearing_rad - z[1]) * whiten[1],
      (obs.gps_m - p) / noise.sigma_gps_m;
  return f.squaredNorm();
}

Eigen::Vector2d position(const Eigen::Map<Eigen::VectorXd>& x, std::size_t k) {
  return x.segment<2>(2 + 2 * static_cast<Eigen::Index>(k));
}

}  // namespace

ExactMlProblem::ExactMlProblem(const SensorNoise& noise, const ExactMlOptions& options)
    : noise_(noise), options_(options), x_(2, 0.0), delta_(2, 0.0), trial_(2, 0.0) {}

void ExactMlProblem::reserve(std::size_t steps) {
  observations_.reserve(steps);
  blocks_.reserve(steps);
  for (std::vector<double>* v : {&x_, &delta_, &trial_}) v->reserve(2 + 2 * steps);
}

void ExactMlProblem::clear() {
  observations_.clear();
  blocks_.clear();
  for (std::vector<double>* v : {&x_, &delta_, &trial_}) v->resize(2);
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
  const Eigen::Vector2d start = information.inverse() * (radar_information * radar_point +
                                                         gps_information * observation.gps_m);
  observations_.push_back(observation);
  blocks_.emplace_back();
  const std::size_t size = x_.size() + 2;
  for (std::vector<double>* v : {&x_, &delta_, &trial_}) v->resize(size);
  x_[x_.size() - 2] = start.x();
  x_[x_.size() - 1] = start.y();
}

std::vector<Eigen::Vector2d> ExactMlProblem::positions() const {
  std::vector<Eigen::Vector2d> p;
  for (std::size_t k = 0; k < observations_.size(); ++k)
    p.emplace_back(x_[2 + 2 * k], x_[3 + 2 * k]);
  return p;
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

double ExactMlProblem::linearize(const Vector& x) {
  const Bias beta = x.head<2>();
  C_.setZero();
  g_beta_.setZero();
  double cost = 0.0, magnitude = 0.0;
  for (std::size_t k = 0; k < observations_.size(); ++k) {
    const StepResidual s = step_residual(observations_[k], position(x, k), beta, noise_);
    Block& b = blocks_[k];
    b.A = s.J_f_p.transpose() * s.J_f_p;
    b.B = s.J_f_p.transpose() * s.J_f_b;
    b.g = s.J_f_p.transpose() * s.f;
    C_ += s.J_f_b.transpose() * s.J_f_b;
    g_beta_ += s.J_f_b.transpose() * s.f;
    cost += s.f.squaredNorm();
    magnitude += std::abs(s.f[0]) * observations_[k].range_m / noise_.sigma_range_m +
                 s.f.tail<2>().norm() * observations_[k].gps_m.norm() / noise_.sigma_gps_m;
  }
  cost_noise_ = 8.0 * kEpsilon * (magnitude + cost);
  return cost;
}

// (H + mu diag H) delta = -g with the position blocks eliminated (DESIGN X1):
//   S = C_mu - sum B^T A_mu^-1 B,  S d_beta = -(g_beta - sum B^T A_mu^-1 g),
//   d_p_k = -A_mu^-1 (g_k + B_k d_beta).
bool ExactMlProblem::step(double damping, Vector& delta) {
  schur_ = C_ + damping * Eigen::Matrix2d(C_.diagonal().asDiagonal());
  Eigen::Vector2d rhs = -g_beta_;
  for (Block& b : blocks_) {
    const Eigen::Matrix2d A = b.A + damping * Eigen::Matrix2d(b.A.diagonal().asDiagonal());
    if (!invertible(A)) return false;
    const Eigen::Matrix2d A_inv = A.inverse();
    b.a_inv_b = A_inv * b.B;
    b.a_inv_g = A_inv * b.g;
    schur_ -= b.B.transpose() * b.a_inv_b;
    rhs += b.B.transpose() * b.a_inv_g;
  }
  if (!invertible(schur_)) return false;
  const Eigen::Vector2d delta_beta = schur_.inverse() * rhs;
  delta.head<2>() = delta_beta;
  for (std::size_t k = 0; k < blocks_.size(); ++k) {
    delta.segment<2>(2 + 2 * static_cast<Eigen::Index>(k)) =
        -(blocks_[k].a_inv_g + blocks_[k].a_inv_b * delta_beta);
  }
  return true;
}

double ExactMlProblem::trial_cost(const Vector& x) const {
  const Bias beta = x.head<2>();
  double cost = 0.0;
  for (std::size_t k = 0; k < observations_.size(); ++k) {
    cost += step_cost(observations_[k], position(x, k), beta, noise_);
  }
  return cost;
}

ExactMlProblem::Step ExactMlProblem::gauss_newton_step(const Bias& beta) {
  x_[0] = beta[0];
  x_[1] = beta[1];
  Vector x = view(x_), delta = view(delta_);
  linearize(x);
  Step step;
  if (!this->step(0.0, delta)) return step;
  step.delta_beta = delta.head<2>();
  for (std::size_t k = 0; k < observations_.size(); ++k)
    step.delta_positions.push_back(position(delta, k));
  return step;
}

BiasEstimate ExactMlProblem::solve(const Bias& initial) {
  x_[0] = initial[0];
  x_[1] = initial[1];
  Vector x = view(x_), delta = view(delta_), trial = view(trial_);
  const LeastSquaresSummary summary = solve_least_squares(*this, x, delta, trial, options_.solver);
  BiasEstimate result;
  result.bias = x.head<2>();
  result.iterations = summary.iterations;
  result.final_cost = summary.final_cost;
  result.status = summary.status;
  if (result.status != Status::singular) {  // Fisher information, positions eliminated
    linearize(x);
    if (step(0.0, delta)) {
      result.covariance = schur_.inverse();
    } else {
      result.status = Status::singular;
    }
  }
  // DESIGN G8: 4 residuals a step; unknowns beta and every step's position.
  const double n = static_cast<double>(observations_.size());
  result.fit = fit_test(result.final_cost, 2.0 * n - 2.0);
  result.status = judged(result.status, result.fit);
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
    first_start_ = previous_;
    first_ = false;
  }
  problem_.add(observation, previous_);
  BiasEstimate result = problem_.solve(previous_);
  // DESIGN G8: a poor fit does not start the next step; step 1's start does.
  previous_ = result.status == Status::poor_fit ? first_start_ : result.bias;
  result.bias[1] = wrap_angle(result.bias[1]);
  return result;
}

namespace {

constexpr OptionHelp kExactMlOptions[] = {
    {"solver", "gauss-newton", "or levenberg-marquardt"},
    {"max_iterations", "200", "normal-equation evaluations per solve"},
    {"step_tolerance", "1e-10", "relative step on every unknown"},
};

class ConfiguredExactMl final : public EstimatorForms<PaperModelForms> {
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
    return {{"solver", std::string(to_string(options_.solver.kind))}};
  }

 private:
  ExactMlOptions options_;
};

std::unique_ptr<ConfiguredEstimator> configure_exact_ml(OptionReader& reader) {
  ExactMlOptions o;
  o.solver = read_solver_options(reader, o.solver, false);
  return std::make_unique<ConfiguredExactMl>(o);
}

}  // namespace

const EstimatorEntry kExactMlEstimator{
    "exact-ml", "exact maximum likelihood, positions eliminated by Schur complement (DESIGN X1)",
    kExactMlOptions, configure_exact_ml, ConfiguredExactMl::kModels};
BIASREG_REGISTER_ESTIMATOR(kExactMlEstimator, 40);

}  // namespace biasreg::est
