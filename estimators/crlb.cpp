// DESIGN C1.
#include "estimators/crlb.hpp"

namespace biasreg::est {

void CrlbAccumulator::add(double true_range_m) {
  const double gps_var = noise_.sigma_gps_m * noise_.sigma_gps_m;
  const double bearing_var = noise_.sigma_bearing_rad * noise_.sigma_bearing_rad;
  bearing_information_ += 1.0 / (bearing_var + gps_var / (true_range_m * true_range_m));
  ++count_;
}

Eigen::Vector2d CrlbAccumulator::variance() const {
  const double range_var =
      noise_.sigma_range_m * noise_.sigma_range_m + noise_.sigma_gps_m * noise_.sigma_gps_m;
  return {range_var / static_cast<double>(count_), 1.0 / bearing_information_};
}

Eigen::Vector2d crlb_variance(std::span<const double> true_ranges_m, const SensorNoise& noise) {
  CrlbAccumulator acc(noise);
  for (double r : true_ranges_m) acc.add(r);
  return acc.variance();
}

}  // namespace biasreg::est
