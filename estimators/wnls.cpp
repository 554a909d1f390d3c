// DESIGN E1-E5: residual, Jacobian, batch and running-sum forms of J_n(beta).
#include "estimators/wnls.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "estimators/goodness_of_fit.hpp"
#include "estimators/polar_wls.hpp"

namespace biasreg::est {
namespace {

constexpr double kEpsilon = std::numeric_limits<double>::epsilon();

// v = u(th_m - dth) = C u - S u' and w = d v / d dth = -(C u' + S u).
struct Rotated {
  Eigen::Vector2d v;
  Eigen::Vector2d w;
};
Rotated rotate(const WnlsRow& row, double cos_dth, double sin_dth) {
  return {cos_dth * row.u - sin_dth * row.u_perp, -(cos_dth * row.u_perp + sin_dth * row.u)};
}

}  // namespace

WnlsModel::WnlsModel(const SensorNoise& noise, Conversion conversion, Weighting weighting)
    : noise_(noise),
      factors_(noise.sigma_bearing_rad),
      conversion_(conversion),
      weighting_(weighting) {
  switch (conversion) {
    case Conversion::conditional:
      kappa_ = factors_.lambda;
      break;
    case Conversion::classical:
      kappa_ = 1.0;
      break;
    case Conversion::unbiased:
      kappa_ = 1.0 / factors_.lambda;
      break;
    case Conversion::posterior:  // DESIGN E5
      kappa_ = factors_.lambda;
      break;
  }
}

WnlsRow WnlsModel::make_row(const Observation& observation, const Bias& beta) const {
  WnlsRow row;
  row.range_m = observation.range_m;
  row.bearing_rad = observation.bearing_rad;
  row.u = bearing_unit(observation);
  row.u_perp << -row.u.y(), row.u.x();  // unit_normal(), from the same cosine and sine
  row.offset = -observation.gps_m;
  if (conversion_ == Conversion::conditional) {  // DESIGN E1
    row.offset += factors_.one_m_lambda2 * observation.range_m * row.u;
  }
  if (weighting_ == Weighting::corrected) {
    row.weight = corrected_weight(row, beta);
    return row;
  }
  // DESIGN E2 (and the classical variant's first-order P).
  const Eigen::Matrix2d p =
      conversion_ == Conversion::classical
          ? first_order_covariance(observation.range_m, observation.bearing_rad,
                                   noise_.sigma_range_m, noise_.sigma_bearing_rad)
          : conditional_error_covariance(observation.range_m, row.u, noise_.sigma_range_m,
                                         factors_);
  const double gps_variance = noise_.sigma_gps_m * noise_.sigma_gps_m;
  row.weight = (p + gps_variance * Eigen::Matrix2d::Identity()).inverse();
  return row;
}

Eigen::Matrix2d WnlsModel::corrected_weight(const WnlsRow& row, const Bias& beta) const {
  // DESIGN E4: M2 with rho -> r_m - dr, phi -> th_m - dth.
  const Eigen::Matrix2d q = true_error_covariance(row.range_m - beta[0], row.bearing_rad - beta[1],
                                                  noise_.sigma_range_m, factors_);
  const double gps_variance = noise_.sigma_gps_m * noise_.sigma_gps_m;
  return (q + gps_variance * Eigen::Matrix2d::Identity()).inverse();
}

Eigen::Vector2d wnls_residual(const WnlsRow& row, double kappa, const Bias& beta) {
  const Rotated rot = rotate(row, std::cos(beta[1]), std::sin(beta[1]));
  return row.offset + kappa * (row.range_m - beta[0]) * rot.v;  // DESIGN E1
}

Eigen::Matrix2d wnls_jacobian(const WnlsRow& row, double kappa, const Bias& beta) {
  const Rotated rot = rotate(row, std::cos(beta[1]), std::sin(beta[1]));
  Eigen::Matrix2d J_eps_beta;
  J_eps_beta.col(0) = -kappa * rot.v;                           // d eps / d dr
  J_eps_beta.col(1) = kappa * (row.range_m - beta[0]) * rot.w;  // d eps / d dth
  return J_eps_beta;
}

// ---------------------------------------------------------------- batch form

void WnlsBatchProblem::relinearize(const Bias& beta) {
  if (model_.weighting() != Weighting::corrected) return;
  for (WnlsRow& row : rows_) row.weight = model_.corrected_weight(row, beta);  // DESIGN E4
}

NormalEquations WnlsBatchProblem::normal(const Bias& beta) const {
  const double kappa = model_.kappa();
  const double cos_dth = std::cos(beta[1]);
  const double sin_dth = std::sin(beta[1]);
  NormalEquations ne{Eigen::Matrix2d::Zero(), Eigen::Vector2d::Zero(), 0.0, 0.0};
  double magnitude = 0.0;
  for (const WnlsRow& row : rows_) {
    const Rotated rot = rotate(row, cos_dth, sin_dth);
    const double arm = kappa * (row.range_m - beta[0]);
    const Eigen::Vector2d eps = row.offset + arm * rot.v;
    Eigen::Matrix2d J_eps_beta;
    J_eps_beta << -kappa * rot.v, arm * rot.w;
    const Eigen::Matrix2d JtW = J_eps_beta.transpose() * row.weight;
    ne.hessian += JtW * J_eps_beta;
    ne.gradient += JtW * eps;
    ne.cost += eps.dot(row.weight * eps);
    const double scale = row.offset.norm() + std::abs(arm);
    magnitude += row.weight.trace() * scale * scale;
  }
  ne.cost_noise = 8.0 * kEpsilon * magnitude;
  return ne;
}

double WnlsBatchProblem::cost(const Bias& beta) const {
  const double kappa = model_.kappa();
  const double cos_dth = std::cos(beta[1]);
  const double sin_dth = std::sin(beta[1]);
  double cost = 0.0;
  for (const WnlsRow& row : rows_) {
    const Eigen::Vector2d eps =
        row.offset + kappa * (row.range_m - beta[0]) * rotate(row, cos_dth, sin_dth).v;
    cost += eps.dot(row.weight * eps);  // DESIGN E3
  }
  return cost;
}

// ----------------------------------------------------------- running-sum form

// Resets the trigonometry cache too, so a trial's numbers never depend on the
// trial that ran before it on the same thread.
void WnlsSums::clear() { *this = WnlsSums(kappa_); }

void WnlsSums::add(const WnlsRow& row) {
  const Eigen::Vector2d Wc = row.weight * row.offset;
  const Eigen::Vector2d Wu = row.weight * row.u;
  const double r = row.range_m;
  const double powers[3] = {1.0, r, r * r};
  const double cu = row.u.dot(Wc);
  const double cp = row.u_perp.dot(Wc);
  const double uu = row.u.dot(Wu);
  const double up = row.u_perp.dot(Wu);
  const double pp = row.u_perp.dot(row.weight * row.u_perp);
  offset_offset_ += row.offset.dot(Wc);
  for (int j = 0; j < 2; ++j) {
    offset_u_[j] += powers[j] * cu;
    offset_perp_[j] += powers[j] * cp;
  }
  for (int j = 0; j < 3; ++j) {
    u_u_[j] += powers[j] * uu;
    u_perp_[j] += powers[j] * up;
    perp_perp_[j] += powers[j] * pp;
  }
}

double WnlsSums::cost(const Bias& beta) const {
  const Shifted s = shifted(beta);
  const Eigen::Vector2d cs = trig(beta[1]);
  const double C = cs.x();
  const double S = cs.y();
  const double cWv1 = C * s.offset_u[1] - S * s.offset_perp[1];
  const double vWv2 = C * C * s.u_u[2] - 2.0 * C * S * s.u_perp[2] + S * S * s.perp_perp[2];
  return offset_offset_ + 2.0 * kappa_ * cWv1 + kappa_ * kappa_ * vWv2;
}

// ------------------------------------------------------------ estimators

namespace {

// Wraps the bearing and applies DESIGN G8 over the 2 n residuals of n steps
// (2 unknowns).
void finish(BiasEstimate& result, std::size_t steps) {
  result.bias[1] = wrap_angle(result.bias[1]);
  result.fit = fit_test(result.final_cost, 2.0 * static_cast<double>(steps) - 2.0);
  result.status = judged(result.status, result.fit);
}

// DESIGN E3, the mirror: a solution is physical when every r_m - dr > 0.
bool physical(const Bias& beta, double min_range_m) { return min_range_m - beta[0] > 0.0; }

// The mirror map (dr, dth) -> (2 r - dr, dth + pi) through the mean measured range.
Bias reflected(const Bias& beta, double mean_range_m) {
  return {2.0 * mean_range_m - beta[0], beta[1] + std::numbers::pi};
}

// Solves from `start`; a non-physical answer is solved again from its
// reflection, and one that stays non-physical is marked so (never converged).
// (A solve's answer, `result`, made physical.)
template <class Problem>
BiasEstimate made_physical(Problem& problem, BiasEstimate result, const SolverOptions& solver,
                           double min_range_m, double mean_range_m, bool mirror_restart) {
  if (result.status == Status::singular || physical(result.bias, min_range_m)) return result;
  if (mirror_restart) {
    BiasEstimate other = solve_bias(problem, reflected(result.bias, mean_range_m), solver);
    other.iterations += result.iterations;  // the work of both solves
    if (other.status != Status::singular && physical(other.bias, min_range_m)) return other;
  }
  result.status = Status::non_physical;
  return result;
}

template <class Problem>
BiasEstimate solve_physical(Problem& problem, const Bias& start, const SolverOptions& solver,
                            double min_range_m, double mean_range_m, bool mirror_restart) {
  return made_physical(problem, solve_bias(problem, start, solver), solver, min_range_m,
                       mean_range_m, mirror_restart);
}

}  // namespace

BiasEstimate estimate_wnls(std::span<const Observation> observations, const SensorNoise& noise,
                           const WnlsOptions& options) {
  const WnlsModel model(noise, options.conversion, options.weights);
  std::vector<WnlsRow> rows;
  rows.reserve(observations.size());
  double min_range_m = std::numeric_limits<double>::infinity(), range_sum_m = 0.0;
  for (const Observation& obs : observations) {
    rows.push_back(model.make_row(obs, options.initial));
    min_range_m = std::min(min_range_m, obs.range_m);
    range_sum_m += obs.range_m;
  }
  const double mean_range_m =
      range_sum_m / static_cast<double>(std::max<std::size_t>(rows.size(), 1));
  WnlsBatchProblem problem(model, rows);
  BiasEstimate best = solve_physical(problem, options.initial, options.solver, min_range_m,
                                     mean_range_m, options.mirror_restart);
  if (options.polar_restart) {
    const Bias start = estimate_polar_wls(observations, noise).bias;
    const bool same_basin = best.status == Status::converged &&
                            std::abs(best.bias[0] - start[0]) < 1.0 + 0.1 * std::abs(start[0]) &&
                            std::abs(wrap_angle(best.bias[1] - start[1])) < 0.1;
    if (!same_basin) {
      if (options.weights == Weighting::corrected) problem.relinearize(start);
      const BiasEstimate other = solve_physical(problem, start, options.solver, min_range_m,
                                                mean_range_m, options.mirror_restart);
      // A physical solution first (non_physical and singular are not), then the
      // lower cost between two of the same kind.
      auto usable = [](const BiasEstimate& r) {
        return r.status != Status::singular && r.status != Status::non_physical;
      };
      const bool better = other.status != Status::singular &&
                          (best.status == Status::singular || (usable(other) && !usable(best)) ||
                           (usable(other) == usable(best) && other.final_cost < best.final_cost));
      if (better) {
        best = other;
      } else if (options.weights == Weighting::corrected) {
        problem.relinearize(best.bias);  // leave the rows' weights at the answer
      }
    }
  }
  finish(best, rows.size());
  return best;
}

RecursiveWnls::RecursiveWnls(const SensorNoise& noise, const WnlsOptions& options, int capacity)
    : options_(options),
      model_(noise, options.conversion, options.weights),
      sums_(model_.kappa()),
      previous_(options.initial),
      min_range_m_(std::numeric_limits<double>::infinity()) {
  if (options.weights == Weighting::corrected) rows_.reserve(static_cast<std::size_t>(capacity));
}

void RecursiveWnls::reset() {
  sums_.clear();
  rows_.clear();
  previous_ = options_.initial;
  min_range_m_ = std::numeric_limits<double>::infinity();
  range_sum_m_ = 0.0;
  steps_ = 0;
}

double RecursiveWnls::begin_step(const Observation& observation) {
  min_range_m_ = std::min(min_range_m_, observation.range_m);
  range_sum_m_ += observation.range_m;
  ++steps_;
  if (options_.weights == Weighting::measured) {
    sums_.add(model_.make_row(observation, previous_));
  } else {
    rows_.push_back(model_.make_row(observation, previous_));
  }
  return range_sum_m_ / steps_;
}

void RecursiveWnls::end_step(BiasEstimate& result) {
  const Bias unwrapped = result.bias;
  // Warm start from the unwrapped estimate, report it wrapped.  A poor fit
  // (DESIGN G8) starts nothing: the next step starts where this one did, from
  // the last estimate whose fit passed (the initial guess before any).
  finish(result, static_cast<std::size_t>(steps_));
  if (result.status != Status::poor_fit) previous_ = unwrapped;
}

BiasEstimate RecursiveWnls::update(const Observation& observation) {
  const double mean_range_m = begin_step(observation);
  BiasEstimate result;
  if (options_.weights == Weighting::measured) {
    result = solve_physical(sums_, previous_, options_.solver, min_range_m_, mean_range_m,
                            options_.mirror_restart);
  } else {
    WnlsBatchProblem problem(model_, rows_);
    result = solve_physical(problem, previous_, options_.solver, min_range_m_, mean_range_m,
                            options_.mirror_restart);
  }
  end_step(result);
  return result;
}

void RecursiveWnls::update_two(RecursiveEstimator& other, const Observation& mine,
                               const Observation& theirs, BiasEstimate& out_mine,
                               BiasEstimate& out_theirs) {
  auto* that = dynamic_cast<RecursiveWnls*>(&other);
  const auto same_solve = [&] {
    const SolverOptions &a = options_.solver, &b = that->options_.solver;
    return a.kind == b.kind && a.max_iterations == b.max_iterations &&
           a.step_tolerance == b.step_tolerance && a.initial_damping == b.initial_damping &&
           options_.mirror_restart == that->options_.mirror_restart;
  };
  if (that == nullptr || options_.weights != Weighting::measured ||
      that->options_.weights != Weighting::measured || !same_solve()) {
    RecursiveEstimator::update_two(other, mine, theirs, out_mine, out_theirs);
    return;
  }
  const double mean_mine = begin_step(mine), mean_theirs = that->begin_step(theirs);
  solve_bias_two(sums_, previous_, that->sums_, that->previous_, options_.solver, out_mine,
                 out_theirs);
  out_mine = made_physical(sums_, out_mine, options_.solver, min_range_m_, mean_mine,
                           options_.mirror_restart);
  out_theirs = made_physical(that->sums_, out_theirs, options_.solver, that->min_range_m_,
                             mean_theirs, options_.mirror_restart);
  end_step(out_mine);
  that->end_step(out_theirs);
}

// ------------------------------------------------------------ registry entry

namespace {

constexpr OptionHelp kWnlsOptions[] = {
    {"solver", "gauss-newton", "levenberg-marquardt, steepest-descent (DESIGN 3)"},
    {"conversion", "conditional", "classical, unbiased, posterior (DESIGN E1, E5)"},
    {"weights", "measured", "corrected (DESIGN E2, E4)"},
    {"initial", "[0, 0]", "beta_hat_0, the recursion's first start"},
    {"max_iterations", "500", "normal-equation evaluations per solve"},
    {"step_tolerance", "1e-10", "|delta_i| <= tol max(1, |beta_i|)"},
};

class ConfiguredWnls final : public EstimatorForms<PaperModelForms> {
 public:
  explicit ConfiguredWnls(const WnlsOptions& options) : options_(options) {}
  BiasEstimate estimate(std::span<const Observation> observations,
                        const SensorNoise& noise) const override {
    return estimate_wnls(observations, noise, options_);
  }
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise,
                                                int steps) const override {
    return std::make_unique<RecursiveWnls>(noise, options_, steps);
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    return {{"solver", std::string(to_string(options_.solver.kind))},
            {"conversion", std::string(to_string(options_.conversion))},
            {"weights", std::string(to_string(options_.weights))}};
  }

 private:
  WnlsOptions options_;
};

std::unique_ptr<ConfiguredEstimator> configure_wnls(OptionReader& reader) {
  WnlsOptions o;
  o.solver = read_solver_options(reader, o.solver, true);
  o.conversion = reader.choice("conversion", o.conversion, parse_conversion, conversion_names());
  o.weights = reader.choice("weights", o.weights, parse_weighting, "measured, corrected");
  o.initial = reader.vector2("initial").value_or(Bias::Zero());
  return std::make_unique<ConfiguredWnls>(o);
}

}  // namespace

const EstimatorEntry kWnlsEstimator{"wnls",
                                    "the paper's weighted nonlinear least squares (DESIGN E1-E5)",
                                    kWnlsOptions, configure_wnls, ConfiguredWnls::kModels};
BIASREG_REGISTER_ESTIMATOR(kWnlsEstimator, 10);

}  // namespace biasreg::est
