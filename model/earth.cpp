// DESIGN A1-A3.
#include "model/earth.hpp"

#include <GeographicLib/AzimuthalEquidistant.hpp>
#include <GeographicLib/Ellipsoid.hpp>
#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/Geodesic.hpp>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace biasreg::model {
namespace {

constexpr double kDegree = std::numbers::pi / 180.0;

Eigen::Matrix3d rotation_of(const std::vector<double>& M) {  // row-major, ENU -> ECEF
  Eigen::Matrix3d R;
  R << M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8];
  return R;
}

}  // namespace

Eigen::Vector3d ecef_of(const Geodetic& point) {
  Eigen::Vector3d p;
  GeographicLib::Geocentric::WGS84().Forward(point.lat_deg, point.lon_deg, point.height_m, p.x(),
                                             p.y(), p.z());
  return p;
}

Geodetic geodetic_of(const Eigen::Vector3d& ecef_m) {
  Geodetic g;
  GeographicLib::Geocentric::WGS84().Reverse(ecef_m.x(), ecef_m.y(), ecef_m.z(), g.lat_deg,
                                             g.lon_deg, g.height_m);
  return g;
}

Eigen::Matrix3d enu_axes_in_ecef(double lat_deg, double lon_deg) {
  double x = 0.0, y = 0.0, z = 0.0;
  std::vector<double> M(9);
  GeographicLib::Geocentric::WGS84().Forward(lat_deg, lon_deg, 0.0, x, y, z, M);
  return rotation_of(M);
}

GeodesicPoint geodesic_direct(double lat_deg, double lon_deg, double azimuth_deg,
                              double distance_m) {
  GeodesicPoint g;
  GeographicLib::Geodesic::WGS84().Direct(lat_deg, lon_deg, azimuth_deg, distance_m, g.lat_deg,
                                          g.lon_deg, g.azimuth_deg);
  return g;
}

GeodesicLeg geodesic_inverse(double lat1_deg, double lon1_deg, double lat2_deg,
                             double lon2_deg) {
  GeodesicLeg leg;
  GeographicLib::Geodesic::WGS84().Inverse(lat1_deg, lon1_deg, lat2_deg, lon2_deg, leg.distance_m,
                                           leg.azimuth_deg, leg.arriving_azimuth_deg);
  return leg;
}

namespace {

// The projection's object holds a copy of the ellipsoid's geodesic: made
// once (its methods are const, so threads share it), not at every point.
const GeographicLib::AzimuthalEquidistant& wgs84_projection() {
  static const GeographicLib::AzimuthalEquidistant projection(GeographicLib::Geodesic::WGS84());
  return projection;
}

}  // namespace

EarthFrame::EarthFrame(double centre_lat_deg, double centre_lon_deg)
    : lat0_(centre_lat_deg), lon0_(centre_lon_deg) {
  if (!(std::abs(lat0_) <= 90.0) || !(std::abs(lon0_) <= 540.0)) {
    throw std::invalid_argument("the centre's latitude must be in [-90, 90] degrees and its "
                                "longitude in [-540, 540]");
  }
}

Eigen::Vector2d EarthFrame::plane_of(double lat_deg, double lon_deg) const {
  Eigen::Vector2d xy;
  const GeographicLib::AzimuthalEquidistant& projection = wgs84_projection();
  projection.Forward(lat0_, lon0_, lat_deg, lon_deg, xy.x(), xy.y());
  return xy;
}

Geodetic EarthFrame::geodetic_at(const Eigen::Vector2d& plane_m, double height_m) const {
  Geodetic g;
  g.height_m = height_m;
  const GeographicLib::AzimuthalEquidistant& projection = wgs84_projection();
  projection.Reverse(lat0_, lon0_, plane_m.x(), plane_m.y(), g.lat_deg, g.lon_deg);
  return g;
}

Eigen::Vector3d EarthFrame::ecef_at(const Eigen::Vector2d& plane_m, double height_m,
                                    Eigen::Matrix3d* J_p_xyh) const {
  double lat = 0.0, lon = 0.0, azi_deg = 0.0, rk = 1.0;
  const GeographicLib::AzimuthalEquidistant& projection = wgs84_projection();
  projection.Reverse(lat0_, lon0_, plane_m.x(), plane_m.y(), lat, lon, azi_deg, rk);
  Eigen::Vector3d p;
  if (J_p_xyh == nullptr) {  // (the overload with M forms M.begin() + 9 even when M is empty)
    GeographicLib::Geocentric::WGS84().Forward(lat, lon, height_m, p.x(), p.y(), p.z());
    return p;
  }
  thread_local std::vector<double> M(9);  // kept between calls: no allocation a report
  GeographicLib::Geocentric::WGS84().Forward(lat, lon, height_m, p.x(), p.y(), p.z(), M);
  // The plane's radial direction (azimuth azi0 at the centre) maps to the
  // geodesic's direction azi at the point with scale 1, the perpendicular to
  // its perpendicular with scale rk: J_g_xy, ground (east, north) metres on
  // the ellipsoid per plane metre.
  // At the centre itself (s12 = 0) the limits: rk = 1, the two azimuths one.
  const bool centre = !(plane_m.squaredNorm() > 0.0);
  if (centre || !std::isfinite(rk)) rk = 1.0;
  const double azi = azi_deg * kDegree;
  const double azi0 = centre ? azi : std::atan2(plane_m.x(), plane_m.y());
  const Eigen::Vector2d radial0(std::sin(azi0), std::cos(azi0)), across0(std::cos(azi0),
                                                                         -std::sin(azi0));
  const Eigen::Vector2d radial(std::sin(azi), std::cos(azi)), across(std::cos(azi),
                                                                     -std::sin(azi));
  const Eigen::Matrix2d J_g_xy = radial * radial0.transpose() + rk * across * across0.transpose();
  // At height h a ground metre east moves the point (N + h) / N metres, one
  // north (M + h) / M (N, M: the transverse and meridional radii of curvature).
  const GeographicLib::Ellipsoid& ellipsoid = GeographicLib::Ellipsoid::WGS84();
  const double N = ellipsoid.TransverseCurvatureRadius(lat);
  const double Mr = ellipsoid.MeridionalCurvatureRadius(lat);
  Eigen::Matrix3d J_enu_xyh = Eigen::Matrix3d::Zero();
  J_enu_xyh.row(0).head<2>() = (N + height_m) / N * J_g_xy.row(0);
  J_enu_xyh.row(1).head<2>() = (Mr + height_m) / Mr * J_g_xy.row(1);
  J_enu_xyh(2, 2) = 1.0;
  *J_p_xyh = rotation_of(M) * J_enu_xyh;
  return p;
}

SiteFrame::SiteFrame(const Geodetic& site)
    : s_(ecef_of(site)), R_(enu_axes_in_ecef(site.lat_deg, site.lon_deg)) {}

Eigen::Vector3d SiteFrame::enu_of(const Eigen::Vector3d& ecef_m) const {
  return R_.transpose() * (ecef_m - s_);
}

Eigen::Vector2d SiteFrame::slant_azimuth(const Eigen::Vector3d& ecef_m,
                                         Eigen::Matrix<double, 2, 3>* J_za_p) const {
  const Eigen::Vector3d q = enu_of(ecef_m);
  const double range = q.norm();
  double azimuth = std::atan2(q.x(), q.y());  // clockwise from north
  if (azimuth < 0.0) azimuth += 2.0 * std::numbers::pi;
  if (azimuth >= 2.0 * std::numbers::pi) azimuth = 0.0;  // -0 rounded up
  if (J_za_p != nullptr) {
    const double horizontal2 = q.x() * q.x() + q.y() * q.y();
    Eigen::Matrix<double, 2, 3> J_za_q;
    J_za_q.row(0) = q.transpose() / range;
    J_za_q.row(1) << q.y() / horizontal2, -q.x() / horizontal2, 0.0;
    *J_za_p = J_za_q * R_.transpose();
  }
  return {range, azimuth};
}

}  // namespace biasreg::model
