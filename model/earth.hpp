// The WGS-84 earth of DESIGN A1-A3: geodetic <-> ECEF, a site's east-north-up
// axes, the system centre's azimuthal equidistant plane (x east, y north, m)
// that carries the targets' horizontal tracks, and a radar's slant range and
// azimuth clockwise from north.  Every geodetic computation is GeographicLib's
// (Geocentric, AzimuthalEquidistant, Ellipsoid); nothing here restates an
// ellipsoid formula.  The Jacobians come from the same calls: the projection's
// radial scale 1 and its azimuthal scale 1 / rk (rk = m12 / s12, from the
// reduced length m12 that AzimuthalEquidistant computes), the radii of
// curvature for the height, and the ENU rotation Geocentric returns.
#pragma once

#include <Eigen/Core>

namespace biasreg::model {

/// A point by latitude and longitude (degrees) and height above the
/// ellipsoid (m).
struct Geodetic {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double height_m = 0.0;
};

/// Earth-centred, earth-fixed coordinates (m) of a geodetic point.
Eigen::Vector3d ecef_of(const Geodetic& point);
/// The geodetic point of ECEF coordinates.
Geodetic geodetic_of(const Eigen::Vector3d& ecef_m);
/// The rotation whose columns are the local east, north and up at a latitude
/// and longitude, in ECEF (v_ecef = R v_enu).
Eigen::Matrix3d enu_axes_in_ecef(double lat_deg, double lon_deg);

/// The point at `distance_m` along the geodesic that leaves (lat, lon) at
/// `azimuth_deg` (clockwise from north), with the geodesic's azimuth there.
struct GeodesicPoint {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double azimuth_deg = 0.0;
};
GeodesicPoint geodesic_direct(double lat_deg, double lon_deg, double azimuth_deg,
                              double distance_m);
/// The geodesic from one point to another: its length (m) and its azimuths
/// at the first and at the second point.
struct GeodesicLeg {
  double distance_m = 0.0;
  double azimuth_deg = 0.0;
  double arriving_azimuth_deg = 0.0;
};
GeodesicLeg geodesic_inverse(double lat1_deg, double lon1_deg, double lat2_deg, double lon2_deg);

/// DESIGN A1-A2: the system centre and its azimuthal equidistant plane.
class EarthFrame {
 public:
  /// Throws std::invalid_argument unless |lat| <= 90 and |lon| <= 540.
  EarthFrame(double centre_lat_deg, double centre_lon_deg);
  double centre_lat_deg() const { return lat0_; }
  double centre_lon_deg() const { return lon0_; }

  /// The plane point (x east, y north) of a latitude and longitude.
  Eigen::Vector2d plane_of(double lat_deg, double lon_deg) const;
  /// The geodetic point at plane point `plane_m` and height `height_m`.
  Geodetic geodetic_at(const Eigen::Vector2d& plane_m, double height_m) const;
  /// Its ECEF coordinates and, when asked, J_p_xyh = d ECEF / d (x, y, h).
  Eigen::Vector3d ecef_at(const Eigen::Vector2d& plane_m, double height_m,
                          Eigen::Matrix3d* J_p_xyh = nullptr) const;

 private:
  double lat0_, lon0_;
};

/// DESIGN A3: a radar's site, its antenna's ECEF position and its ENU axes.
class SiteFrame {
 public:
  explicit SiteFrame(const Geodetic& site);
  const Eigen::Vector3d& ecef_m() const { return s_; }
  /// q = R^T (p - s): an ECEF point in the site's east, north, up.
  Eigen::Vector3d enu_of(const Eigen::Vector3d& ecef_m) const;
  /// s + R q: the ECEF point of the site's east, north, up q.
  Eigen::Vector3d ecef_of_enu(const Eigen::Vector3d& enu_m) const { return s_ + R_ * enu_m; }
  /// Slant range |q| (m) and azimuth atan2(q_e, q_n) (rad, clockwise from
  /// north, in [0, 2 pi)) of an ECEF point; J_za_p = d (range, azimuth) /
  /// d ECEF when asked.  The azimuth is undefined straight above the site.
  Eigen::Vector2d slant_azimuth(const Eigen::Vector3d& ecef_m,
                                Eigen::Matrix<double, 2, 3>* J_za_p = nullptr) const;

 private:
  Eigen::Vector3d s_;
  Eigen::Matrix3d R_;  ///< enu_axes_in_ecef at the site
};

}  // namespace biasreg::model
