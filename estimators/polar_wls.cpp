// DESIGN P1.
#include "estimators/polar_wls.hpp"

#include <cmath>

#include "estimators/goodness_of_fit.hpp"

namespace biasreg::est {

void PolarWlsSums::add(const Observation& observation, const SensorNoise& noise) {
  const double gps_range_m = observation.gps_m.norm();
  const double gps_bearing_rad = std::atan2(observation.gps_m.y(), observation.gps_m.x());
  const double gps_var = noise.sigma_gps_m * noise.sigma_gps_m;
  const double w_range = 1.0 / (noise.sigma_range_m * noise.sigma_range_m + gps_var);
  const double w_bearing = 1.0 / (noise.sigma_bearing_rad * noise.sigma_bearing_rad +
                                  gps_var / (gps_range_m * gps_range_m));
  const double bearing_diff = wrap_angle(observation.bearing_rad - gps_bearing_rad);
  if (count_ == 0) reference_rad_ = bearing_diff;
  const double range_diff = observation.range_m - gps_range_m;
  const double bearing_offset = wrap_angle(bearing_diff - reference_rad_);
  range_weight_ += w_range;
  range_weighted_ += w_range * range_diff;
  bearing_weight_ += w_bearing;
  bearing_weighted_ += w_bearing * bearing_offset;
  range_squares_ += w_range * range_diff * range_diff;
  bearing_squares_ += w_bearing * bearing_offset * bearing_offset;
  ++count_;
}

BiasEstimate PolarWlsSums::estimate() const {
  BiasEstimate result;
  result.bias << range_weighted_ / range_weight_,
      wrap_angle(reference_rad_ + bearing_weighted_ / bearing_weight_);
  result.covariance << 1.0 / range_weight_, 0.0, 0.0, 1.0 / bearing_weight_;
  // DESIGN G8: the weighted residual sum, 2 n residuals, 2 unknowns.
  result.final_cost = range_squares_ - range_weighted_ * range_weighted_ / range_weight_ +
                      bearing_squares_ - bearing_weighted_ * bearing_weighted_ / bearing_weight_;
  result.fit = fit_test(result.final_cost, 2.0 * count_ - 2.0);
  result.status = count_ > 0 ? judged(Status::converged, result.fit) : Status::singular;
  return result;
}

BiasEstimate estimate_polar_wls(std::span<const Observation> observations,
                                const SensorNoise& noise) {
  PolarWlsSums sums;
  for (const Observation& obs : observations) sums.add(obs, noise);
  return sums.estimate();
}

BiasEstimate RecursivePolarWls::update(const Observation& observation) {
  sums_.add(observation, noise_);
  return sums_.estimate();
}

// The registry entry: the smallest there is, a closed form without options.
namespace {

class ConfiguredPolarWls final : public EstimatorForms<PaperModelForms> {
 public:
  BiasEstimate estimate(std::span<const Observation> observations,
                        const SensorNoise& noise) const override {
    return estimate_polar_wls(observations, noise);
  }
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise, int) const override {
    return std::make_unique<RecursivePolarWls>(noise);
  }
};

std::unique_ptr<ConfiguredEstimator> configure_polar_wls(OptionReader&) {
  return std::make_unique<ConfiguredPolarWls>();
}

}  // namespace

const EstimatorEntry kPolarWlsEstimator{
    "polar-wls",
    "polar-domain weighted least squares, closed form (DESIGN P1)",
    {},
    configure_polar_wls, ConfiguredPolarWls::kModels};
BIASREG_REGISTER_ESTIMATOR(kPolarWlsEstimator, 30);

}  // namespace biasreg::est
