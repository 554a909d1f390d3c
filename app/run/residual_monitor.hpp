// Quality monitoring after registration (DESIGN D6): each radar's residuals
// by azimuth sector and range band.
//
// The residuals are the plots' against the tracks fitted with the registered
// biases: the estimate's own target motions where it has them
// (trajectory-ml), otherwise every target's motion fitted to all its reports
// with the biases held at the estimate (trajectory-ml over the motions
// alone).  Each plot falls in the cell of its predicted azimuth (the bearing
// in the plane) and range; a plot whose whitened residual norm exceeds
// `outlier_sigma` is counted as an outlier and kept out of the cell's
// moments.  A cell's mean over its standard error, mean / (sigma / sqrt(n)),
// is N(0, 1) when the model holds: a radar whose residuals carry structure
// the model lacks (a bias that varies with azimuth, an eccentric antenna, a
// range-dependent error) shows cells many standard errors off, in a pattern.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::app {

struct ResidualOptions {
  double sector_deg = 30.0;  ///< azimuth sector width (divides 360)
  double band_m = 50e3;      ///< range band width
  double outlier_sigma = 5.0;
};

struct ResidualCell {
  int radar = 0, sector = 0, band = 0;
  long plots = 0, outliers = 0;
  double range_sum = 0.0, range_squares = 0.0;      ///< m, m^2
  double azimuth_sum = 0.0, azimuth_squares = 0.0;  ///< rad, rad^2
};

struct ResidualTable {
  ResidualOptions options;
  std::vector<ResidualCell> cells;  ///< radar, then sector, then band; only cells with plots
};

/// The table of `reports` after the registration `estimate` of `setup`
/// (known biases at their values).
ResidualTable residual_table(const model::RegistrationSetup& setup,
                             std::span<const model::Report> reports,
                             const est::RegistrationEstimate& estimate,
                             const ResidualOptions& options = {});

/// The CSV header of residual_csv.
inline constexpr const char* kResidualHeader =
    "radar,azimuth_from_deg,azimuth_to_deg,range_from_km,range_to_km,plots,outliers,"
    "range_mean_m,range_rms_m,range_mean_z,azimuth_mean_deg,azimuth_rms_deg,azimuth_mean_z";

/// The table as CSV (header, then a row per cell; z the mean over its
/// standard error with the radar's sigma).
std::string residual_csv(const ResidualTable& table, const model::RegistrationSetup& setup);
/// residual_csv(residual_table(...)).
std::string residual_csv_text(const model::RegistrationSetup& setup,
                              std::span<const model::Report> reports,
                              const est::RegistrationEstimate& estimate,
                              const ResidualOptions& options);

}  // namespace biasreg::app
