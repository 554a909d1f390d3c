// The general registration problem as data (DESIGN 8): radars, references,
// targets, the reports they produce, and the layout of the parameter vector
// that an estimator solves for.  The parameter vector and its names are data:
// a new bias or a second radar changes the setup, not the code.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "model/earth.hpp"
#include "model/motion_model.hpp"
#include "model/radar_model.hpp"
#include "model/replay_track.hpp"
#include "model/sensor_model.hpp"

namespace biasreg::model {

/// DESIGN A1: the plane of section 8 (the default), or the WGS-84 earth
/// with its system centre, whose azimuthal equidistant plane carries the
/// targets' horizontal tracks.
struct WorldSetup {
  bool earth = false;
  double centre_lat_deg = 0.0;
  double centre_lon_deg = 0.0;
  EarthFrame frame() const { return {centre_lat_deg, centre_lon_deg}; }
};

/// A sensor's identity in ASTERIX recordings (DESIGN D2, D3: I048/010,
/// I021/010): its SAC and SIC, each in [0, 255]; -1 when not given.
struct SourceId {
  int sac = -1;
  int sic = -1;
  bool given() const { return sac >= 0; }
  friend bool operator==(const SourceId&, const SourceId&) = default;
};

/// DESIGN G1 (A3 on the earth).  `biases` are the truth in a simulation and,
/// for an estimator, the known values of the biases it does not estimate.
/// On the earth the angle is the azimuth, clockwise from north.
struct RadarSetup {
  std::string name;
  /// In the plane, the site; on the earth, the site's point on the centre's
  /// plane (for starts and messages; the model uses `site`).
  Eigen::Vector2d site_m = Eigen::Vector2d::Zero();
  Geodetic site;  ///< on the earth: latitude, longitude, antenna height
  /// On the earth: an SSR reports the pressure altitude as a third row
  /// (sigma_altitude_m); a PSR does not.
  bool reports_altitude = false;
  double sigma_altitude_m = 0.0;
  double scan_period_s = 1.0;  ///< T_i (simulation schedule)
  double scan_phase_s = 0.0;   ///< phi_i
  double sigma_range_m = 1.0;
  double sigma_bearing_rad = 0.01;
  RadarBiases biases = RadarBiases::Zero();
  /// By default the offsets are estimated, every other kind is known.
  std::array<bool, kBiasKinds> estimated = default_estimated();
  /// Not estimated and not known either: the estimators are told 0 while the
  /// data carry `biases` (a bias they neglect).
  std::array<bool, kBiasKinds> neglected{};
  SourceId source = {};  ///< in recordings
  /// Simulation (DESIGN D6): the fraction of plots replaced by clutter, at a
  /// range uniform up to the radar's farthest report and an azimuth uniform
  /// over the turn.
  double outlier_fraction = 0.0;
  /// Simulation (docs/DESIGN.md 11, coverage): a plot only where the true
  /// slant range is at most max_range_m and, on the earth, the target is in
  /// the line of sight (above the horizon of the 4/3 effective earth, at an
  /// elevation of at least min_elevation_deg); there each plot is detected
  /// with probability detection_probability.
  double max_range_m = std::numeric_limits<double>::infinity();
  double min_elevation_deg = 0.0;
  double detection_probability = 1.0;

  static constexpr std::array<bool, kBiasKinds> default_estimated() {
    std::array<bool, kBiasKinds> flags{};
    flags[static_cast<std::size_t>(BiasKind::range_bias)] = true;
    flags[static_cast<std::size_t>(BiasKind::bearing_bias)] = true;
    return flags;
  }
};

/// DESIGN G2.
struct ReferenceSetup {
  std::string name;
  double period_s = 1.0;
  double phase_s = 0.0;
  double sigma_m = 10.0;
  std::vector<int> targets;  ///< indices of the targets it reports
  double sigma_height_m = 10.0;  ///< on the earth (DESIGN A4)
  SourceId source = {};          ///< in recordings
  /// Simulation (DESIGN D6): the fraction of fixes given another target's
  /// identity (a wrong address).
  double outlier_fraction = 0.0;
};

/// A target's parameters at t = 0: its track's (S1, on the centre's plane
/// on the earth), then on the earth its height and, moving, its climb.
struct TargetSetup {
  std::string name;
  MotionKind kind = MotionKind::stationary;
  MotionParameters theta = MotionParameters::Zero();  ///< truth in a simulation
  /// Its 24-bit ICAO aircraft address in recordings (DESIGN D5); -1 when not given.
  std::int32_t address = -1;
  /// Simulation (docs/DESIGN.md 11): it exists, and is reported, over
  /// [start_s, end_s] only (the motion's parameters stay those at t = 0).
  double start_s = -std::numeric_limits<double>::infinity();
  double end_s = std::numeric_limits<double>::infinity();
  bool exists_at(double time_s) const { return time_s >= start_s && time_s <= end_s; }
  /// Simulation (docs/DESIGN.md T6): a recorded flight path as the truth, on
  /// the earth; `kind` is then the estimators' model of it and `theta` unused.
  std::shared_ptr<const ReplayTrack> replay = nullptr;
};

/// A target's true motion about a time: its own, or for a replayed target
/// the constant-velocity motion (parameters at t = 0, on the earth with its
/// height and climb) through its recorded state at that time.
struct TruthMotion {
  MotionKind kind;
  MotionParameters theta;
};
TruthMotion truth_motion(const WorldSetup& world, const TargetSetup& target, double time_s);

struct Report;
/// The reports in stamp order, radars before references at one stamp, then by
/// sensor and target (the simulator's schedule order), for estimators that
/// take recorded reports given in any order; stable, so reports equal in all
/// three keep their order.  The second form sorts in place (nothing to do
/// for reports in that order already).
std::vector<Report> sorted_by_stamp(std::span<const Report> reports);
std::vector<Report> sorted_by_stamp(std::vector<Report>&& reports);
/// a before b in that order (stamp, sensor, target).
bool stamp_order(const Report& a, const Report& b);
/// Whether the reports are in that order (equal keys allowed).
bool in_stamp_order(std::span<const Report> reports);

struct RegistrationSetup;
/// What the estimators are told of a true setup: estimated and neglected
/// biases 0, the others at their values.
RegistrationSetup known_to_estimators(const RegistrationSetup& truth);

struct RegistrationSetup {
  WorldSetup world;
  std::vector<RadarSetup> radars;
  std::vector<ReferenceSetup> references;
  std::vector<TargetSetup> targets;

  /// Sensor indices, as reports and Sensors use them: the radars in order,
  /// then the references.
  int sensor_count() const { return static_cast<int>(radars.size() + references.size()); }
  int radar_sensor(int radar) const { return radar; }
  int reference_sensor(int reference) const { return static_cast<int>(radars.size()) + reference; }
  /// The radar a sensor index names, or -1.
  int radar_of(int sensor) const {
    return sensor >= 0 && sensor < static_cast<int>(radars.size()) ? sensor : -1;
  }
  /// The reference a sensor index names, or -1.
  int reference_of(int sensor) const {
    const int l = sensor - static_cast<int>(radars.size());
    return l >= 0 && l < static_cast<int>(references.size()) ? l : -1;
  }
  /// Its name in the config.
  const std::string& sensor_name(int sensor) const;
  /// A target's number of parameters (its track's, and on the earth its
  /// height and climb).
  int target_parameter_count(int target) const;
  /// A bias kind's name in this world (the earth's angle is azimuth_bias).
  std::string_view bias_name(BiasKind kind) const { return model::bias_name(kind, world.earth); }
};

/// One report: a sensor's measurement of a target, in the sensor's units
/// (the plane's radar: range m, bearing rad; its reference: x m, y m).
struct Report {
  double time_s = 0.0;  ///< the stamp
  int sensor = 0;       ///< RegistrationSetup::radar_sensor or reference_sensor
  int target = 0;
  Measurement value;  ///< of the sensor's dimension
};

/// docs/DESIGN.md T5: each target's track cut at the multiples of segment_s
/// (segment k of a target holds its reports stamped in [k S, (k + 1) S)),
/// each segment with a report a target of its own, of the target's motion
/// kind and named "target#k"; the reports renumbered to their segments.
struct Segmentation {
  RegistrationSetup setup;
  std::vector<Report> reports;
  std::vector<int> target_of;  ///< by segment: its target in the setup cut
};
/// With `replayed_only`, only the replayed targets are cut (the others are
/// one segment each, named as they are).
Segmentation segmented(const RegistrationSetup& setup, std::span<const Report> reports,
                       double segment_s, bool replayed_only = false);

/// docs/DESIGN.md T6: the truth as the bound (G4) and G5 see it: each
/// replayed target cut into constant-velocity segments of kBoundSegment_s,
/// each through the recorded state at the middle of its reports' stamps; a
/// setup without replayed targets as it is.
inline constexpr double kBoundSegment_s = 60.0;
Segmentation linearized_truth(const RegistrationSetup& truth, std::span<const Report> reports);

/// One estimated bias.
struct BiasParameter {
  int radar;
  BiasKind kind;
};

/// x = (every estimated bias, radar by radar in BiasKind order; then every
/// target's motion parameters, target by target).
class ParameterLayout {
 public:
  explicit ParameterLayout(const RegistrationSetup& setup);
  int size() const { return size_; }
  int bias_count() const { return static_cast<int>(biases_.size()); }
  const std::vector<BiasParameter>& biases() const { return biases_; }
  /// Index of a radar's bias in x, or -1 when it is known.
  int bias_index(int radar, BiasKind kind) const {
    return bias_index_[static_cast<std::size_t>(radar)][static_cast<std::size_t>(kind)];
  }
  int target_offset(int target) const { return target_offset_[static_cast<std::size_t>(target)]; }
  int target_size(int target) const { return target_size_[static_cast<std::size_t>(target)]; }
  /// "radar 'east' range_bias" or "target 'a1' vx_mps".
  std::string name(int index) const;
  /// x at the setup's values (the truth, in a simulation).
  Eigen::VectorXd pack(const RegistrationSetup& setup) const;
  /// Radar i's four biases: the known ones from the setup, the rest from x.
  RadarBiases radar_biases(int radar, const Eigen::VectorXd& x) const;
  /// A sensor's biases the same way (a reference has none: zero).
  RadarBiases sensor_biases(int sensor, const Eigen::VectorXd& x) const;
  /// Index in x of a sensor's bias, or -1 when it is known or it has none.
  int sensor_bias_index(int sensor, BiasKind kind) const {
    const int radar = setup_->radar_of(sensor);
    return radar < 0 ? -1 : bias_index(radar, kind);
  }
  MotionParameters target_parameters(int target, const Eigen::VectorXd& x) const;

 private:
  const RegistrationSetup* setup_;
  std::vector<BiasParameter> biases_;
  std::vector<std::array<int, kBiasKinds>> bias_index_;
  std::vector<int> target_offset_, target_size_;
  int size_ = 0;
};

}  // namespace biasreg::model
