#include "model/earth.hpp"

#include <cmath>
#include <numbers>

#include "model/angles.hpp"
#include "test_helpers.hpp"
#include "textbook_earth.hpp"

namespace biasreg::model {
namespace {

using test::textbook_ecef;
using test::textbook_enu_axes;
constexpr double kA = test::kWgs84A;
constexpr double kF = test::kWgs84F;
constexpr double kDeg = test::kDegree;

// Vincenty's inverse formula (1975): the geodesic distance and the azimuth at
// the first point (clockwise from north), to well under a millimetre below
// a few thousand kilometres.
std::pair<double, double> vincenty_inverse(double lat1, double lon1, double lat2, double lon2) {
  const double b = kA * (1.0 - kF);
  const double U1 = std::atan((1.0 - kF) * std::tan(lat1 * kDeg));
  const double U2 = std::atan((1.0 - kF) * std::tan(lat2 * kDeg));
  const double L = (lon2 - lon1) * kDeg;
  double lambda = L, sin_sigma = 0, cos_sigma = 0, sigma = 0, cos2_alpha = 0, cos_2sm = 0;
  for (int i = 0; i < 200; ++i) {
    const double sin_l = std::sin(lambda), cos_l = std::cos(lambda);
    sin_sigma = std::hypot(std::cos(U2) * sin_l,
                           std::cos(U1) * std::sin(U2) - std::sin(U1) * std::cos(U2) * cos_l);
    cos_sigma = std::sin(U1) * std::sin(U2) + std::cos(U1) * std::cos(U2) * cos_l;
    sigma = std::atan2(sin_sigma, cos_sigma);
    const double sin_alpha = std::cos(U1) * std::cos(U2) * sin_l / sin_sigma;
    cos2_alpha = 1.0 - sin_alpha * sin_alpha;
    cos_2sm = cos_sigma - 2.0 * std::sin(U1) * std::sin(U2) / cos2_alpha;
    const double C = kF / 16.0 * cos2_alpha * (4.0 + kF * (4.0 - 3.0 * cos2_alpha));
    const double next =
        L + (1.0 - C) * kF * sin_alpha *
                (sigma + C * sin_sigma * (cos_2sm + C * cos_sigma * (-1.0 + 2.0 * cos_2sm * cos_2sm)));
    if (std::abs(next - lambda) < 1e-14) {
      lambda = next;
      break;
    }
    lambda = next;
  }
  const double u2 = cos2_alpha * (kA * kA - b * b) / (b * b);
  const double A = 1.0 + u2 / 16384.0 * (4096.0 + u2 * (-768.0 + u2 * (320.0 - 175.0 * u2)));
  const double B = u2 / 1024.0 * (256.0 + u2 * (-128.0 + u2 * (74.0 - 47.0 * u2)));
  const double delta_sigma =
      B * sin_sigma *
      (cos_2sm + B / 4.0 *
                     (cos_sigma * (-1.0 + 2.0 * cos_2sm * cos_2sm) -
                      B / 6.0 * cos_2sm * (-3.0 + 4.0 * sin_sigma * sin_sigma) *
                          (-3.0 + 4.0 * cos_2sm * cos_2sm)));
  const double s = b * A * (sigma - delta_sigma);
  const double alpha1 =
      std::atan2(std::cos(U2) * std::sin(lambda),
                 std::cos(U1) * std::sin(U2) - std::sin(U1) * std::cos(U2) * std::cos(lambda));
  return {s, alpha1};
}

struct Point {
  double lat, lon, h;
};
const Point kPoints[] = {{45.8, 16.0, 0.0},   {45.8, 16.0, 10668.0}, {-33.9, 151.2, 350.0},
                         {0.0, 0.0, 0.0},     {0.0, -179.5, 120.0},  {89.0, 40.0, 9000.0},
                         {-70.2, -60.0, -30.0}, {52.3, 4.76, 12500.0}};

TEST(Earth, EcefMatchesTheTextbookFormula) {
  for (const Point& p : kPoints) {
    EXPECT_VEC_NEAR(ecef_of({p.lat, p.lon, p.h}), textbook_ecef(p.lat, p.lon, p.h), 1e-6)
        << p.lat << " " << p.lon;
    const Geodetic back = geodetic_of(textbook_ecef(p.lat, p.lon, p.h));
    EXPECT_NEAR(back.lat_deg, p.lat, 1e-11);
    EXPECT_NEAR(back.lon_deg, p.lon, 1e-11);
    EXPECT_NEAR(back.height_m, p.h, 1e-6);
  }
}

TEST(Earth, EnuAxesMatchTheTextbookFormula) {
  for (const Point& p : kPoints) {
    const Eigen::Matrix3d R = enu_axes_in_ecef(p.lat, p.lon);
    EXPECT_VEC_NEAR(R, textbook_enu_axes(p.lat, p.lon), 1e-15);
    EXPECT_VEC_NEAR(R.transpose() * R, Eigen::Matrix3d::Identity(), 1e-15);
  }
}

// DESIGN A2: the plane is azimuthal equidistant about the centre: |(x, y)| is
// the geodesic distance from it and atan2(x, y) the geodesic's azimuth there.
TEST(Earth, PlaneIsAzimuthalEquidistantAboutTheCentre) {
  const EarthFrame frame(45.8, 16.0);
  const Eigen::Vector2d points[] = {{0.0, 0.0},         {1000.0, 0.0},    {0.0, -250000.0},
                                    {-180000.0, 90000.0}, {300000.0, 300000.0}, {5.0, 7.0}};
  for (const Eigen::Vector2d& xy : points) {
    const Geodetic g = frame.geodetic_at(xy, 11000.0);
    EXPECT_EQ(g.height_m, 11000.0);
    EXPECT_VEC_NEAR(frame.plane_of(g.lat_deg, g.lon_deg), xy, 1e-6);
    if (xy.norm() < 1.0) continue;  // Vincenty's azimuth is ill-conditioned there
    const auto [s, alpha] = vincenty_inverse(45.8, 16.0, g.lat_deg, g.lon_deg);
    EXPECT_NEAR(s, xy.norm(), 1e-4) << xy.transpose();
    EXPECT_NEAR(wrap_angle(alpha - std::atan2(xy.x(), xy.y())), 0.0, 1e-9);
    EXPECT_VEC_NEAR(frame.ecef_at(xy, 11000.0), textbook_ecef(g.lat_deg, g.lon_deg, 11000.0),
                    1e-6);
  }
  EXPECT_THROW(EarthFrame(91.0, 0.0), std::invalid_argument);
}

// d ECEF / d (x, y, h) against central differences of 1 m (ECEF coordinates
// are 6.4e6 m: smaller steps lose the derivative to rounding, DESIGN A2).
TEST(Earth, PlaneJacobianMatchesCentralDifferences) {
  for (const auto& [lat0, lon0] : {std::pair{45.8, 16.0}, {-33.9, 151.2}, {0.0, 179.9}}) {
    const EarthFrame frame(lat0, lon0);
    for (const Eigen::Vector3d& xyh :
         {Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(40000.0, -25000.0, 9000.0),
          Eigen::Vector3d(-310000.0, 120000.0, 12000.0), Eigen::Vector3d(0.0, 2.0e6, 500.0)}) {
      Eigen::Matrix3d J;
      frame.ecef_at(xyh.head<2>(), xyh.z(), &J);
      const auto f = [&](const Eigen::VectorXd& v) -> Eigen::VectorXd {
        return frame.ecef_at(v.head<2>(), v[2]);
      };
      const Eigen::MatrixXd numeric =
          test::central_difference(f, xyh, Eigen::Vector3d::Constant(1.0));
      EXPECT_VEC_NEAR(J, numeric, 2e-8) << lat0 << " " << xyh.transpose();
    }
  }
}

// DESIGN A3 against the textbook ENU of both points.
TEST(Earth, SlantRangeAndAzimuthMatchTheTextbook) {
  const Geodetic site{45.7, 16.1, 350.0};
  const SiteFrame frame(site);
  const Eigen::Vector3d s = textbook_ecef(site.lat_deg, site.lon_deg, site.height_m);
  const Eigen::Matrix3d R = textbook_enu_axes(site.lat_deg, site.lon_deg);
  for (const Point& p : {Point{46.1, 16.5, 10000.0}, Point{45.2, 15.3, 6000.0},
                         Point{45.7, 15.2, 11000.0}, Point{47.5, 16.1, 3000.0}}) {
    const Eigen::Vector3d target = textbook_ecef(p.lat, p.lon, p.h);
    const Eigen::Vector3d q = R.transpose() * (target - s);
    double azimuth = std::atan2(q.x(), q.y());
    if (azimuth < 0.0) azimuth += 2.0 * std::numbers::pi;
    const Eigen::Vector2d za = frame.slant_azimuth(ecef_of({p.lat, p.lon, p.h}));
    EXPECT_NEAR(za[0], q.norm(), 1e-6);
    EXPECT_NEAR(za[1], azimuth, 1e-12);
    EXPECT_GE(za[1], 0.0);
    EXPECT_LT(za[1], 2.0 * std::numbers::pi);
  }
}

TEST(Earth, SlantJacobianMatchesCentralDifferences) {
  const SiteFrame frame({45.7, 16.1, 350.0});
  for (const Point& p : {Point{46.1, 16.5, 10000.0}, Point{45.2, 15.3, 6000.0}}) {
    const Eigen::Vector3d target = ecef_of({p.lat, p.lon, p.h});
    Eigen::Matrix<double, 2, 3> J;
    frame.slant_azimuth(target, &J);
    const auto f = [&](const Eigen::VectorXd& v) -> Eigen::VectorXd {
      return frame.slant_azimuth(v);
    };
    const Eigen::MatrixXd numeric =
        test::central_difference(f, target, Eigen::Vector3d::Constant(0.5));
    EXPECT_VEC_NEAR(J.row(0), numeric.row(0), 1e-8);
    EXPECT_VEC_NEAR(J.row(1), numeric.row(1), 1e-12);
  }
}

// The size of what a flat model misses (DESIGN 9's opening): 50 km out and
// 10 km up, the slant range exceeds the ground distance by about 1 km.
TEST(Earth, SlantRangeExceedsGroundRangeAtAltitude) {
  const EarthFrame frame(45.8, 16.0);
  const SiteFrame site(frame.geodetic_at(Eigen::Vector2d::Zero(), 0.0));
  const Eigen::Vector2d za = site.slant_azimuth(frame.ecef_at({0.0, 50000.0}, 10000.0));
  EXPECT_GT(za[0] - 50000.0, 950.0);
  EXPECT_LT(za[0] - 50000.0, 1100.0);
  EXPECT_NEAR(wrap_angle(za[1]), 0.0, 1e-9);  // due north
}

}  // namespace
}  // namespace biasreg::model
