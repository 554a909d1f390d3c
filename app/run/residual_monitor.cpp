// DESIGN D6: residuals by azimuth sector and range band.
#include "app/run/residual_monitor.hpp"

#include <fmt/format.h>

#include <cmath>
#include <map>
#include <numbers>
#include <tuple>

#include "estimators/trajectory_ml.hpp"
#include "model/angles.hpp"

namespace biasreg::app {

ResidualTable residual_table(const model::RegistrationSetup& setup,
                             std::span<const model::Report> reports,
                             const est::RegistrationEstimate& estimate,
                             const ResidualOptions& options) {
  const model::ParameterLayout layout(setup);
  // The registered setup: every estimated bias known at its estimate.
  model::RegistrationSetup registered = setup;
  for (int i = 0; i < layout.bias_count(); ++i) {
    const model::BiasParameter& b = layout.biases()[static_cast<std::size_t>(i)];
    model::RadarSetup& radar = registered.radars[static_cast<std::size_t>(b.radar)];
    radar.biases[static_cast<int>(b.kind)] = estimate.x[i];
  }
  for (model::RadarSetup& radar : registered.radars) radar.estimated.fill(false);
  const model::ParameterLayout motions(registered);
  Eigen::VectorXd x;  // the registered layout's: the motions alone
  if (estimate.x.size() == layout.size()) {
    x = estimate.x.tail(layout.size() - layout.bias_count());
  } else {  // robustly, so that clutter does not pull the tracks it is measured against
    est::TrajectoryMlOptions robust;
    robust.loss.kind = est::LossKind::huber;
    robust.loss.gate_sigma = est::kDefaultGateSigma;
    x = est::estimate_trajectory_ml(registered, reports, robust).x;
  }
  const model::Sensors sensors(registered);
  const double sector = options.sector_deg * std::numbers::pi / 180.0;
  std::map<std::tuple<int, int, int>, ResidualCell> cells;
  for (const model::Report& r : reports) {
    const int radar = registered.radar_of(r.sensor);
    if (radar < 0) continue;
    const model::TargetSetup& target = registered.targets[static_cast<std::size_t>(r.target)];
    const model::SensorModel& sensor = sensors[r.sensor];
    const model::Measurement h =
        sensor.predict(target.kind, motions.target_parameters(r.target, x), r.time_s,
                       motions.sensor_biases(r.sensor, x));
    if (!h.allFinite() || !(h[0] < 1e9)) continue;  // no track to measure it against
    double angle = std::fmod(h[1], 2.0 * std::numbers::pi);
    if (angle < 0.0) angle += 2.0 * std::numbers::pi;
    const int s = std::min(static_cast<int>(angle / sector),
                           static_cast<int>(std::lround(2.0 * std::numbers::pi / sector)) - 1);
    const int band = static_cast<int>(std::max(0.0, h[0]) / options.band_m);
    ResidualCell& cell = cells[{radar, s, band}];
    cell.radar = radar;
    cell.sector = s;
    cell.band = band;
    if (!(sensor.noise().whiten(r.value, h).squaredNorm() <=
          options.outlier_sigma * options.outlier_sigma)) {
      ++cell.outliers;
      continue;
    }
    const double range = r.value[0] - h[0], azimuth = model::wrap_angle(r.value[1] - h[1]);
    ++cell.plots;
    cell.range_sum += range;
    cell.range_squares += range * range;
    cell.azimuth_sum += azimuth;
    cell.azimuth_squares += azimuth * azimuth;
  }
  ResidualTable table{options, {}};
  for (const auto& [key, cell] : cells) table.cells.push_back(cell);
  return table;
}

std::string residual_csv(const ResidualTable& table, const model::RegistrationSetup& setup) {
  std::string out = std::string(kResidualHeader) + "\n";
  constexpr double kDegree = 180.0 / std::numbers::pi;
  for (const ResidualCell& c : table.cells) {
    const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(c.radar)];
    const double from = c.sector * table.options.sector_deg;
    const double band_km = table.options.band_m / 1e3;
    out += fmt::format("{},{},{},{},{},{},{}", radar.name, from, from + table.options.sector_deg,
                       c.band * band_km, (c.band + 1) * band_km, c.plots, c.outliers);
    if (c.plots == 0) {
      out += ",,,,,,\n";  // every plot of the cell an outlier: no moments
      continue;
    }
    const double n = static_cast<double>(c.plots);
    const double range_mean = c.range_sum / n, azimuth_mean = c.azimuth_sum / n;
    out += fmt::format(",{},{},{},{},{},{}\n", range_mean, std::sqrt(c.range_squares / n),
                       range_mean / (radar.sigma_range_m / std::sqrt(n)), azimuth_mean * kDegree,
                       std::sqrt(c.azimuth_squares / n) * kDegree,
                       azimuth_mean / (radar.sigma_bearing_rad / std::sqrt(n)));
  }
  return out;
}

std::string residual_csv_text(const model::RegistrationSetup& setup,
                              std::span<const model::Report> reports,
                              const est::RegistrationEstimate& estimate,
                              const ResidualOptions& options) {
  return residual_csv(residual_table(setup, reports, estimate, options), setup);
}

}  // namespace biasreg::app
