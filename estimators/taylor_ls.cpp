// DESIGN B1-B2.
#include "estimators/taylor_ls.hpp"

#include "estimators/goodness_of_fit.hpp"

namespace biasreg::est {

void TaylorSums::add(const Observation& observation, const SensorNoise& noise) {
  const double r = observation.range_m;
  const Eigen::Vector2d u = bearing_unit(observation);
  const Eigen::Vector2d u_perp(-u.y(), u.x());  // unit_normal(), from the same cosine and sine
  // d = p_m - p_g with p_m = r u, so u^T d = r - u^T p_g and u'^T d = -u'^T p_g.
  const double along = r - u.dot(observation.gps_m), across = -u_perp.dot(observation.gps_m);
  along_ += along;
  across_ += r * across;
  range2_ += r * r;
  const double gps_var = noise.sigma_gps_m * noise.sigma_gps_m;
  const double bearing_var = noise.sigma_bearing_rad * noise.sigma_bearing_rad;
  across_var_ += r * r * (r * r * bearing_var + gps_var);
  along2_ += along * along;
  const double w = 1.0 / (r * r * bearing_var + gps_var);
  across_w_ += w * r * r;
  across_wd_ += w * r * across;
  across_wdd_ += w * across * across;
  if (count_ == 0) {  // (one noise for every report of a sum)
    range_var_ = noise.sigma_range_m * noise.sigma_range_m + gps_var;
    range_weight_ = 1.0 / range_var_;
  }
  ++count_;
}

BiasEstimate TaylorSums::estimate() const {
  BiasEstimate result;
  const double n = static_cast<double>(count_);
  const double dr = along_ / n, dth = across_ / range2_;
  result.bias << dr, wrap_angle(dth);  // DESIGN B2
  result.covariance << range_var_ / n, 0.0, 0.0, across_var_ / (range2_ * range2_);
  result.iterations = 0;  // closed form
  result.final_cost = (along2_ - 2.0 * dr * along_ + dr * dr * n) * range_weight_ + across_wdd_ -
                      2.0 * dth * across_wd_ + dth * dth * across_w_;
  result.fit = fit_test(result.final_cost, 2.0 * n - 2.0);
  result.status =
      count_ > 0 && range2_ > 0.0 ? judged(Status::converged, result.fit) : Status::singular;
  return result;
}

BiasEstimate estimate_taylor(std::span<const Observation> observations, const SensorNoise& noise) {
  TaylorSums sums;
  for (const Observation& obs : observations) sums.add(obs, noise);
  return sums.estimate();
}

BiasEstimate RecursiveTaylor::update(const Observation& observation) {
  sums_.add(observation, noise_);
  return sums_.estimate();
}

namespace {

class ConfiguredTaylor final : public EstimatorForms<PaperModelForms> {
 public:
  BiasEstimate estimate(std::span<const Observation> observations,
                        const SensorNoise& noise) const override {
    return estimate_taylor(observations, noise);
  }
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise, int) const override {
    return std::make_unique<RecursiveTaylor>(noise);
  }
};

std::unique_ptr<ConfiguredEstimator> configure_taylor(OptionReader&) {
  return std::make_unique<ConfiguredTaylor>();
}

}  // namespace

const EstimatorEntry kTaylorEstimator{
    "taylor",
    "Taylor-linearised least squares, the paper's baseline (DESIGN B1-B2)",
    {},
    configure_taylor, ConfiguredTaylor::kModels};
BIASREG_REGISTER_ESTIMATOR(kTaylorEstimator, 20);

}  // namespace biasreg::est
