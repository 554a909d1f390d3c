// The sensor seam (DESIGN G1-G3): each kind of sensor is one measurement
// model behind one interface, and a report names its sensor, not its kind.
//
// A model states its dimension and its noise, predicts a report's measurement
// h(theta, b) with Jacobians filled only when asked (as a cost function's
// `jacobians == nullptr` means cost only), and maps a measurement back to a
// position (for starts).  Its noise model whitens and wraps, so no estimator
// divides by a sigma or wraps an angle itself.  The models: the plane's radar
// (G1) and reference (G2), and the earth's radar (A3: an SSR with its
// altitude, a PSR without) and geodetic reference (A4).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <memory>
#include <optional>
#include <vector>

#include "model/angles.hpp"
#include "model/earth.hpp"
#include "model/motion_model.hpp"
#include "model/radar_model.hpp"

namespace biasreg::model {

struct RegistrationSetup;

/// The largest measurement a sensor gives: 3 (an SSR's slant range, azimuth
/// and altitude; a geodetic fix).  The types below are written for any
/// value, and the solves' fixed sizes follow it.
inline constexpr int kMaxMeasurement = 3;
using Measurement = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxMeasurement, 1>;
/// Jacobians have a fixed number of rows, kJacobianRows: kMaxMeasurement
/// padded to whole SIMD packets of two doubles (a column of three would
/// straddle packets: the plane's products ran at half speed).  Rows past
/// the sensor's dimension are zero, so the products of a solve have fixed
/// sizes.
inline constexpr int kJacobianRows = (kMaxMeasurement + 1) / 2 * 2;
/// d h / d (a target's motion parameters); columns past the kind's count zero.
using MotionJacobian = Eigen::Matrix<double, kJacobianRows, kMaxMotionParameters>;
/// d h / d (the sensor's biases, in bias-table order).
using BiasJacobian = Eigen::Matrix<double, kJacobianRows, kBiasKinds>;
/// A target's place for the filters (DESIGN G7, A5): (x, y) on the plane
/// and, on the earth, its height above the ellipsoid (the plane's sensors
/// ignore it); its rate the same way.
using Place = Eigen::Vector3d;
/// d h / d (a target's place at the measured time); the plane's third column zero.
using PositionJacobian = Eigen::Matrix<double, kJacobianRows, 3>;
/// A whitened residual the same way: entries past the dimension zero.
using WhitenedResidual = Eigen::Matrix<double, kJacobianRows, 1>;

/// Independent Gaussian noise on each component; angle components wrap to
/// (-pi, pi].  It does all whitening and wrapping (DESIGN G3).
class DiagonalNoise {
 public:
  DiagonalNoise() = default;
  /// One sigma per component and whether it is an angle.
  DiagonalNoise(const Measurement& sigma, const std::array<bool, kMaxMeasurement>& wraps);
  int dimension() const { return static_cast<int>(sigma_.size()); }
  const Measurement& sigma() const { return sigma_; }
  Measurement variance() const { return sigma_.cwiseProduct(sigma_); }
  bool wraps(int component) const { return wraps_[static_cast<std::size_t>(component)]; }
  /// z - h, angles wrapped: an innovation.
  Measurement difference(const Measurement& z, const Measurement& h) const {
    // z's size is the dimension; naming it and the bound tells the compiler both.
    const int n = std::min(static_cast<int>(z.size()), kMaxMeasurement);
    Measurement d(n);
    for (int i = 0; i < n; ++i) {
      d[i] = wraps_[static_cast<std::size_t>(i)] ? wrap_angle(z[i] - h[i]) : z[i] - h[i];
    }
    return d;
  }
  /// (z - h) / sigma, angles wrapped: the whitened residual (DESIGN G3).
  WhitenedResidual whiten(const Measurement& z, const Measurement& h) const {
    WhitenedResidual r = WhitenedResidual::Zero();
    const int n = std::min(static_cast<int>(z.size()), kMaxMeasurement);
    for (int i = 0; i < n; ++i) {
      const double d = z[i] - h[i];
      r[i] = (wraps_[static_cast<std::size_t>(i)] ? wrap_angle(d) : d) * inverse_sigma_[i];
    }
    return r;
  }
  /// -J / sigma row by row: the whitened residual's Jacobian from h's.
  template <class Jacobian>
  Jacobian whitened_jacobian(const Jacobian& J_h) const {
    return -(inverse_sigma_.asDiagonal() * J_h);
  }
  /// The same for the first R rows alone (R the sensor's dimension, known
  /// where the caller has dispatched on it).
  template <int R, class Jacobian>
  Eigen::Matrix<double, R, Jacobian::ColsAtCompileTime> whitened_rows(const Jacobian& J_h) const {
    return -(inverse_sigma_.template head<R>().asDiagonal() * J_h.template topRows<R>());
  }
  /// Angles wrapped in place.
  void wrap(Measurement& z) const;
  /// z + sigma * normals, angles wrapped: a noisy measurement (the simulator).
  void perturb(Measurement& z, const double* normals) const { perturb(z, normals, z); }
  /// out = h + sigma * normals, angles wrapped (out of h's size; may be h).
  void perturb(const Measurement& h, const double* normals, Measurement& out) const {
    const int n = std::min(static_cast<int>(h.size()), kMaxMeasurement);
    if (out.size() != n) out.resize(n);
    for (int i = 0; i < n; ++i) {
      const double z = h[i] + sigma_[i] * normals[i];
      out[i] = wraps_[static_cast<std::size_t>(i)] ? wrap_angle(z) : z;
    }
  }

 private:
  Measurement sigma_;
  WhitenedResidual inverse_sigma_ = WhitenedResidual::Zero();  ///< zero past the dimension
  std::array<bool, kMaxMeasurement> wraps_{};
};

/// One sensor's measurement model.
class SensorModel {
 public:
  virtual ~SensorModel() = default;
  int dimension() const { return noise_.dimension(); }
  const DiagonalNoise& noise() const { return noise_; }
  /// Whether its reports carry biases (a radar's plots) or are taken as
  /// unbiased (a reference's fixes).
  virtual bool has_biases() const = 0;
  /// The true time of a report stamped `stamp_s` (a time bias shifts it).
  virtual double measured_time(double stamp_s, const RadarBiases& biases) const = 0;
  /// h for a target moving as (kind, theta), a report stamped `stamp_s`,
  /// angles not wrapped; the Jacobians only where not null, the value the
  /// same bits either way.
  virtual Measurement predict(MotionKind kind, const MotionParameters& theta, double stamp_s,
                              const RadarBiases& biases, MotionJacobian* J_h_theta = nullptr,
                              BiasJacobian* J_h_b = nullptr) const = 0;
  /// h for a target at `position` moving at `velocity` at the measured
  /// time, and d h / d position (a filter's state), d h / d b where not null.
  virtual Measurement measure(const Place& position, const Place& velocity,
                              const RadarBiases& biases, PositionJacobian* J_h_p = nullptr,
                              BiasJacobian* J_h_b = nullptr) const = 0;
  /// Where a measurement puts its target at the measured time, the biases
  /// taken out (noise ignored): the inverse of `measure`, for starts.
  virtual Eigen::Vector2d locate(const Measurement& z, const RadarBiases& biases) const = 0;
  /// `locate` for a target known to be at `height_m` where the measurement
  /// gives no height (a PSR's plot); the plane's sensors ignore it.
  virtual Eigen::Vector2d locate_at_height(const Measurement& z, const RadarBiases& biases,
                                           double /*height_m*/) const {
    return locate(z, biases);
  }
  /// The height a measurement gives its target (an SSR's altitude, a
  /// geodetic fix's height), for starts; none in the plane.
  virtual std::optional<double> located_height(const Measurement&) const { return std::nullopt; }
  /// h for a target at an ECEF point at the measured time, `point` its
  /// geodetic coordinates: a replayed target's truth (docs/DESIGN.md T6),
  /// without the round trip through the centre's plane.  The earth's
  /// sensors only; the plane's throw std::logic_error.
  virtual Measurement measure_point(const Eigen::Vector3d& ecef_m, const Geodetic& point,
                                    const RadarBiases& biases) const;
  /// How the angle bias turns the located picture about the site: +1
  /// counter-clockwise (the plane's bearing), -1 clockwise (the azimuth).
  virtual double angle_sense() const { return 1.0; }

 protected:
  explicit SensorModel(DiagonalNoise noise) : noise_(std::move(noise)) {}

 private:
  DiagonalNoise noise_;
};

/// DESIGN G1: (range m, bearing rad) from a site in the plane.
class PlaneRadarModel final : public SensorModel {
 public:
  PlaneRadarModel(const Eigen::Vector2d& site_m, double sigma_range_m, double sigma_bearing_rad);
  bool has_biases() const override { return true; }
  double measured_time(double stamp_s, const RadarBiases& biases) const override {
    return stamp_s - biases[static_cast<int>(BiasKind::time_bias)];
  }
  Measurement predict(MotionKind kind, const MotionParameters& theta, double stamp_s,
                      const RadarBiases& biases, MotionJacobian* J_h_theta,
                      BiasJacobian* J_h_b) const override;
  Measurement measure(const Place& position, const Place& velocity, const RadarBiases& biases,
                      PositionJacobian* J_h_p, BiasJacobian* J_h_b) const override;
  Eigen::Vector2d locate(const Measurement& z, const RadarBiases& biases) const override;

 private:
  Eigen::Vector2d site_m_;
};

/// DESIGN G2: a position fix (x m, y m) in the plane, no biases.
class PlaneReferenceModel final : public SensorModel {
 public:
  explicit PlaneReferenceModel(double sigma_m);
  bool has_biases() const override { return false; }
  double measured_time(double stamp_s, const RadarBiases&) const override { return stamp_s; }
  Measurement predict(MotionKind kind, const MotionParameters& theta, double stamp_s,
                      const RadarBiases& biases, MotionJacobian* J_h_theta,
                      BiasJacobian* J_h_b) const override;
  Measurement measure(const Place& position, const Place& velocity, const RadarBiases& biases,
                      PositionJacobian* J_h_p, BiasJacobian* J_h_b) const override;
  Eigen::Vector2d locate(const Measurement& z, const RadarBiases& biases) const override;
};

/// DESIGN A3: (slant range m, azimuth rad clockwise from north) from a
/// geodetic site, and an SSR's pressure altitude (m) as a third row; the
/// target's track on the centre's plane, its height and climb after it.
class EarthRadarModel final : public SensorModel {
 public:
  /// `sigma_altitude_m` only when `reports_altitude` (an SSR).
  EarthRadarModel(const EarthFrame& frame, const Geodetic& site, double sigma_range_m,
                  double sigma_azimuth_rad, bool reports_altitude, double sigma_altitude_m);
  bool has_biases() const override { return true; }
  double measured_time(double stamp_s, const RadarBiases& biases) const override {
    return stamp_s - biases[static_cast<int>(BiasKind::time_bias)];
  }
  Measurement predict(MotionKind kind, const MotionParameters& theta, double stamp_s,
                      const RadarBiases& biases, MotionJacobian* J_h_theta,
                      BiasJacobian* J_h_b) const override;
  Measurement measure(const Place& position, const Place& velocity, const RadarBiases& biases,
                      PositionJacobian* J_h_p, BiasJacobian* J_h_b) const override;
  /// The plot's point on the centre's plane, at its altitude (an SSR) or
  /// level with the antenna (a PSR: no elevation is measured).
  Eigen::Vector2d locate(const Measurement& z, const RadarBiases& biases) const override;
  Eigen::Vector2d locate_at_height(const Measurement& z, const RadarBiases& biases,
                                   double height_m) const override;
  std::optional<double> located_height(const Measurement& z) const override;
  double angle_sense() const override { return -1.0; }
  Measurement measure_point(const Eigen::Vector3d& ecef_m, const Geodetic& point,
                            const RadarBiases& biases) const override;

 private:
  EarthFrame frame_;
  SiteFrame site_;
  double site_height_m_;
};

/// DESIGN A4: a geodetic fix as (east m, north m) on the centre's plane and
/// the height above the ellipsoid (m), no biases.  Its horizontal sigma is
/// per axis on the plane (within the projection's scale of the local east
/// and north: 1 radially, 1 + (d / R)^2 / 6 across, 4e-4 at 300 km).
class EarthReferenceModel final : public SensorModel {
 public:
  EarthReferenceModel(const EarthFrame& frame, double sigma_m, double sigma_height_m);
  bool has_biases() const override { return false; }
  double measured_time(double stamp_s, const RadarBiases&) const override { return stamp_s; }
  Measurement predict(MotionKind kind, const MotionParameters& theta, double stamp_s,
                      const RadarBiases& biases, MotionJacobian* J_h_theta,
                      BiasJacobian* J_h_b) const override;
  Measurement measure(const Place& position, const Place& velocity, const RadarBiases& biases,
                      PositionJacobian* J_h_p, BiasJacobian* J_h_b) const override;
  Eigen::Vector2d locate(const Measurement& z, const RadarBiases& biases) const override;
  std::optional<double> located_height(const Measurement& z) const override { return z[2]; }
  Measurement measure_point(const Eigen::Vector3d& ecef_m, const Geodetic& point,
                            const RadarBiases& biases) const override;

 private:
  EarthFrame frame_;
};

/// A setup's sensors as models, indexed as reports index them: the radars
/// in order, then the references (RegistrationSetup::radar_sensor,
/// reference_sensor).  Built once per setup (it allocates); it copies what
/// it needs, so later edits of the setup do not reach it.
class Sensors {
 public:
  explicit Sensors(const RegistrationSetup& setup);
  int size() const { return static_cast<int>(models_.size()); }
  const SensorModel& operator[](int sensor) const {
    return *models_[static_cast<std::size_t>(sensor)];
  }

 private:
  std::vector<std::unique_ptr<const SensorModel>> models_;
};

}  // namespace biasreg::model
