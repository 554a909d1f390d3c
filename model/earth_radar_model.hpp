// The radar measurement on the earth and its Jacobians.  DESIGN A2-A3:
// a target's horizontal track (x(t), y(t)) is S1's motion on the centre's
// azimuthal equidistant plane, its height h(t) = h0 + climb t above the
// ellipsoid; a report stamped t is measured at t' = t - tau, where the target
// is p = ECEF(AE^-1(x(t'), y(t')), h(t')).  With q = R^T (p - s) in the
// site's east, north, up:
//   rho_m   = (1 + g) |q| + dr,
//   theta_m = atan2(q_e, q_n) + dth, wrapped to [0, 2 pi) (clockwise from north),
//   h_m     = h(t')                     (an SSR's altitude; a PSR has none),
// noise-free, with the radar's biases b = (dr, dth, g, tau) in section 8's
// order (dth is the azimuth bias).  One function for the simulator, the
// estimators, the bound and the tests.
#pragma once

#include <Eigen/Core>

#include "model/earth.hpp"
#include "model/motion_model.hpp"
#include "model/radar_model.hpp"

namespace biasreg::model {

/// A target on the earth (DESIGN A2): its plane track and its height.
struct EarthTrack {
  MotionKind kind = MotionKind::stationary;
  MotionParameters theta = MotionParameters::Zero();  ///< S1, on the centre's plane
  double height_m = 0.0;   ///< h0, above the ellipsoid at t = 0
  double climb_mps = 0.0;  ///< dh / dt
};

/// The report and its Jacobians: z = (slant range m, azimuth rad, altitude m).
struct EarthReportPrediction {
  Eigen::Vector3d z;
  Eigen::Matrix<double, 3, kMaxPlaneParameters> J_z_theta;  ///< columns past the kind's zero
  Eigen::Matrix<double, 3, 2> J_z_vertical;                  ///< d z / d (h0, climb)
  Eigen::Matrix<double, 3, kBiasKinds> J_z_b;
};

/// DESIGN A3 for a report stamped `stamp_s` by the radar at `site`.
EarthReportPrediction predict_earth_report(const EarthFrame& frame, const SiteFrame& site,
                                           const EarthTrack& track, double stamp_s,
                                           const RadarBiases& biases);

}  // namespace biasreg::model
