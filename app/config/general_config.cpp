// DESIGN 8 (G1, G2, G5): the general form of the configuration.
#include "app/config/general_config.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <filesystem>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>

#include "app/config/observability.hpp"
#include "app/config/option_readers.hpp"
#include "app/config/toml_path.hpp"
#include "app/config/toml_reader.hpp"
#include "app/io/input_error.hpp"
#include "app/io/trajectory_csv.hpp"
#include "estimators/flat_earth.hpp"
#include "estimators/registration_bound.hpp"
#include "sim/coverage.hpp"
#include "sim/registration_world.hpp"
#include "sim/traffic.hpp"

namespace biasreg::app {
namespace {

// A trial's reports are held in memory (about 60 bytes each) with the
// estimators' work on them.
constexpr double kMaxReportsPerTrial = 1e7;

constexpr const char* kMotions = "stationary, constant-velocity, constant-turn";

constexpr double kDegree = 3.14159265358979323846 / 180.0;

// DESIGN D2, D3: `sac_sic = [SAC, SIC]`, a sensor's identity in ASTERIX
// recordings, each a whole number in [0, 255]; on the earth only.
model::SourceId read_source(TableReader& t, bool earth) {
  const toml::node* node = t.find("sac_sic");
  if (node == nullptr) return {};
  if (!earth) t.fail("sac_sic", "ASTERIX recordings are on the earth: it needs [world] frame = \"wgs84\"");
  const toml::array* pair = node->as_array();
  if (pair == nullptr || pair->size() != 2 || !(*pair)[0].is_integer() || !(*pair)[1].is_integer()) {
    t.fail("sac_sic", "expected [SAC, SIC], two whole numbers");
  }
  const long long sac = (*pair)[0].as_integer()->get(), sic = (*pair)[1].as_integer()->get();
  if (sac < 0 || sac > 255 || sic < 0 || sic > 255) t.fail("sac_sic", "SAC and SIC are in [0, 255]");
  return {static_cast<int>(sac), static_cast<int>(sic)};
}

// The sensors' SAC/SIC pairs so far, and whose.
using Sources = std::map<std::pair<int, int>, std::string>;

// Two sensors may not share one SAC/SIC.
void check_source(const std::string& path, const toml::table& table, const std::string& prefix,
                  const model::SourceId& source, const std::string& name, Sources& sources) {
  if (!source.given()) return;
  const auto [at, fresh] = sources.emplace(std::pair{source.sac, source.sic}, name);
  if (!fresh) {
    TableReader(path, table, prefix)
        .fail("sac_sic", fmt::format("the SAC/SIC of '{}' too", at->second));
  }
}

// DESIGN D5: `address = "4CA2F1"`, a target's 24-bit ICAO address in six
// hexadecimal digits; on the earth only.
void read_address(TableReader& t, bool earth, model::TargetSetup& target) {
  const std::optional<std::string> text = t.string("address");
  if (!text) return;
  if (!earth) t.fail("address", "ASTERIX recordings are on the earth: it needs [world] frame = \"wgs84\"");
  if (text->size() != 6 || text->find_first_not_of("0123456789abcdefABCDEF") != std::string::npos) {
    t.fail("address", fmt::format("expected six hexadecimal digits (\"4CA2F1\"), found \"{}\"", *text));
  }
  target.address = static_cast<std::int32_t>(std::stoul(*text, nullptr, 16));
}

// DESIGN A2: on the earth a target's height at t = 0 and, moving, its climb.
void read_height_and_climb(TableReader& t, const toml::table& table, model::TargetSetup& target) {
  const int n = model::parameter_count(target.kind);
  if (!table.get("height_m")) t.fail("height_m", "missing (required in wgs84)");
  const double height = t.number("height_m", 0.0);
  if (!(height >= -1000.0 && height <= 1e5)) t.fail("height_m", "must be in [-1000, 100000] m");
  target.theta[n] = height;
  if (target.kind == model::MotionKind::stationary) {
    if (table.get("climb_mps")) t.fail("climb_mps", "a stationary target does not climb");
  } else {
    const double climb = t.number("climb_mps", 0.0);
    if (!(std::abs(climb) <= 1000.0)) t.fail("climb_mps", "must be in [-1000, 1000] m/s");
    target.theta[n + 1] = climb;
  }
}

// docs/DESIGN.md T4: start_s and end_s, the times a target appears and
// leaves (by default it is there from before the start to after the end).
void read_lifetime(TableReader& t, const toml::table& table, model::TargetSetup& target) {
  if (table.get("start_s")) target.start_s = t.number("start_s", 0.0);
  if (table.get("end_s")) target.end_s = t.number("end_s", 0.0);
  if (!(target.start_s < target.end_s)) {
    t.fail("end_s", fmt::format("must be after start_s ({} s)", target.start_s));
  }
}

// docs/DESIGN.md T6: `motion = "replay"`, a recorded flight path from
// `trajectory_csv` (relative to the config's folder), the run's t = 0 at the
// trace's time `replay_offset_s` (0), moved so that its first fix is at
// `replay_origin_deg` when given (on the centre's plane); altitude_ft taken
// as the height above the ellipsoid.  The estimators model it as
// constant-velocity.
void read_replay(TableReader& t, const model::WorldSetup& world, const std::string& path,
                 model::TargetSetup& target) {
  if (!world.earth) t.fail("motion", "a replayed path is on the earth: it needs [world] frame = \"wgs84\"");
  const std::optional<std::string> file = t.string("trajectory_csv");
  if (!file) t.fail("trajectory_csv", "missing (required for motion = \"replay\")");
  std::filesystem::path csv = *file;
  if (csv.is_relative()) csv = std::filesystem::path(path).parent_path() / csv;
  const double offset = t.number("replay_offset_s", 0.0);
  const std::optional<Eigen::Vector2d> origin = t.vector2("replay_origin_deg");
  if (origin && (!(std::abs(origin->x()) <= 90.0) || !(std::abs(origin->y()) <= 180.0))) {
    t.fail("replay_origin_deg", "latitude must be in [-90, 90] and longitude in [-180, 180] degrees");
  }
  const std::vector<TrajectoryFix> fixes = read_trajectory_csv(csv.string());
  const model::EarthFrame frame = world.frame();
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  if (origin) {
    shift = frame.plane_of(origin->x(), origin->y()) -
            frame.plane_of(fixes.front().lat_deg, fixes.front().lon_deg);
  }
  std::vector<model::ReplayTrack::Fix> track;
  for (const TrajectoryFix& f : fixes) {
    model::Geodetic g{f.lat_deg, f.lon_deg, f.altitude_ft * 0.3048};
    if (origin) {
      const model::Geodetic moved =
          frame.geodetic_at(frame.plane_of(f.lat_deg, f.lon_deg) + shift, g.height_m);
      g.lat_deg = moved.lat_deg;
      g.lon_deg = moved.lon_deg;
    }
    track.push_back({f.time_s - offset, g});
  }
  target.kind = model::MotionKind::constant_velocity;
  try {
    target.replay = std::make_shared<const model::ReplayTrack>(track);
  } catch (const std::invalid_argument& e) {  // times equal once offset
    t.fail("replay_offset_s", fmt::format("{}: {} (in {})", e.what(),
                                          "the trace's times less the offset", csv.string()));
  }
}

// A replayed target exists only while its trace has fixes.
void clip_to_replay(TableReader& t, model::TargetSetup& target) {
  target.start_s = std::max(target.start_s, target.replay->start_s());
  target.end_s = std::min(target.end_s, target.replay->end_s());
  if (!(target.start_s < target.end_s)) {
    t.fail("start_s", fmt::format("the trace covers [{}, {}] s of the run: nothing of it is left",
                                  target.replay->start_s(), target.replay->end_s()));
  }
}

// A target's motion.  On the earth (DESIGN A2, A7) its track is on the
// centre's plane (east, north), a constant turn's heading clockwise from
// north and its turn rate positive to the right, in degrees, then its
// height and climb; in the plane a heading is counter-clockwise from +x.
model::TargetSetup read_target(TableReader& t, const toml::table& table,
                               const model::WorldSetup& world, const std::string& path) {
  const bool earth = world.earth;
  model::TargetSetup target;
  target.name = t.required_string("name");
  if (!valid_name(target.name)) t.fail("name", kNameRule);
  const std::string motion = t.required_string("motion");
  if (motion == "replay") {
    read_replay(t, world, path, target);
    read_address(t, earth, target);
    read_lifetime(t, table, target);
    clip_to_replay(t, target);
    t.finish();
    return target;
  }
  if (!model::parse_motion_kind(motion, target.kind)) {
    t.fail("motion", fmt::format("unknown motion '{}' (expected {})", motion, kMotions));
  }
  const auto position = t.vector2("position_m");
  if (!position) t.fail("position_m", "missing (required)");
  target.theta.head<2>() = *position;
  for (const char* key : {"heading_rad", "turn_rate_radps"}) {
    if (earth && table.get(key)) {
      t.fail(key, "in wgs84 a heading is heading_deg (clockwise from north) and a turn rate "
                  "turn_rate_deg_s (positive to the right)");
    }
  }
  const char* heading_key = earth ? "heading_deg" : "heading_rad";
  const char* turn_key = earth ? "turn_rate_deg_s" : "turn_rate_radps";
  switch (target.kind) {
    case model::MotionKind::stationary:
      break;
    case model::MotionKind::constant_velocity: {
      const auto velocity = t.vector2("velocity_mps");
      if (!velocity) t.fail("velocity_mps", "missing (required for constant-velocity)");
      target.theta.segment<2>(2) = *velocity;
      break;
    }
    case model::MotionKind::constant_turn:
      for (const char* key : {"speed_mps", heading_key, turn_key}) {
        if (!table.get(key)) t.fail(key, "missing (required for constant-turn)");
      }
      {
        // Each value read before any is stored: a bad one throws out of no
        // half-filled comma initializer (which asserts on unwinding).
        const double speed = t.non_negative("speed_mps", 0.0);
        const double heading = t.number(heading_key, 0.0);
        const double turn_rate = t.number(turn_key, 0.0);
        if (earth) {  // the plane's heading from east, its turn rate to the left
          target.theta.segment<3>(2) << speed, (90.0 - heading) * kDegree, -turn_rate * kDegree;
        } else {
          target.theta.segment<3>(2) << speed, heading, turn_rate;
        }
        break;
      }
  }
  if (earth) read_height_and_climb(t, table, target);
  read_address(t, earth, target);
  read_lifetime(t, table, target);
  t.finish();
  return target;
}

// DESIGN D6: `outlier_fraction` of a simulated radar or reference, in [0, 0.5].
double read_outlier_fraction(TableReader& t) {
  const double fraction = t.number("outlier_fraction", 0.0);
  if (!(fraction >= 0.0 && fraction <= 0.5)) {
    t.fail("outlier_fraction", "must be in [0, 0.5] (a fraction of the sensor's reports)");
  }
  return fraction;
}

// DESIGN A1, A3: a radar's site on the earth, its kind and its sigmas.
void read_earth_site(TableReader& t, const toml::table& table, const model::WorldSetup& world,
                     model::RadarSetup& r) {
  if (table.get("site_m")) t.fail("site_m", "in wgs84 a site is site_deg = [lat, lon] and height_m");
  const auto site = t.vector2("site_deg");
  if (!site) t.fail("site_deg", "missing (required in wgs84: [latitude, longitude] in degrees)");
  if (!(std::abs(site->x()) <= 90.0) || !(std::abs(site->y()) <= 180.0)) {
    t.fail("site_deg", "latitude must be in [-90, 90] and longitude in [-180, 180] degrees");
  }
  const double height = t.number("height_m", 0.0);
  if (!(height >= -1000.0 && height <= 1e4)) t.fail("height_m", "must be in [-1000, 10000] m");
  r.site = {site->x(), site->y(), height};
  r.site_m = world.frame().plane_of(site->x(), site->y());
  const std::string kind = t.string("kind").value_or("");
  if (kind != "ssr" && kind != "psr") {
    t.fail("kind", kind.empty() ? "missing (required in wgs84: \"ssr\" or \"psr\")"
                                : fmt::format("unknown kind '{}' (expected ssr, psr)", kind));
  }
  r.reports_altitude = kind == "ssr";
  if (table.get("sigma_bearing_rad")) {
    t.fail("sigma_bearing_rad", "in wgs84 the angle is the azimuth: sigma_azimuth_deg");
  }
  if (!table.get("sigma_range_m")) t.fail("sigma_range_m", "missing (required)");
  if (!table.get("sigma_azimuth_deg")) t.fail("sigma_azimuth_deg", "missing (required)");
  r.sigma_range_m = t.sigma("sigma_range_m", 1.0, 1e6, "1e6 m");
  r.sigma_bearing_rad = t.sigma("sigma_azimuth_deg", 0.1, 360.0, "360 deg") * kDegree;
  if (r.reports_altitude) {
    if (!table.get("sigma_altitude_m")) t.fail("sigma_altitude_m", "missing (required for an ssr)");
    r.sigma_altitude_m = t.sigma("sigma_altitude_m", 10.0, 1e5, "1e5 m");
  } else if (table.get("sigma_altitude_m")) {
    t.fail("sigma_altitude_m", "a psr reports no altitude");
  }
}

// docs/DESIGN.md T1-T3: a simulated radar's coverage, its maximum slant
// range, on the earth its lowest elevation, and its detection probability.
void read_coverage(TableReader& t, const toml::table& table, bool earth, model::RadarSetup& r) {
  if (table.get("max_range_m")) r.max_range_m = t.positive("max_range_m", 1.0);
  if (!earth && table.get("min_elevation_deg")) {
    t.fail("min_elevation_deg", "an elevation needs heights: [world] frame = \"wgs84\"");
  }
  r.min_elevation_deg = t.number("min_elevation_deg", 0.0);
  if (!(r.min_elevation_deg >= -10.0 && r.min_elevation_deg < 90.0)) {
    t.fail("min_elevation_deg", "must be in [-10, 90) degrees");
  }
  r.detection_probability = t.number("detection_probability", 1.0);
  if (!(r.detection_probability > 0.0 && r.detection_probability <= 1.0)) {
    t.fail("detection_probability", "must be in (0, 1]");
  }
}

// A radar's bias values (each kind by its key, from the bias table), the
// kinds it estimates and, in a simulation, those it neglects.
void read_biases(TableReader& t, const toml::table& table, bool earth, bool with_schedule,
                 model::RadarSetup& r) {
  for (const model::BiasKindInfo& info : model::kBiasTable) {  // each kind's value, by its key
    if (earth && info.earth_config_key != info.config_key && table.get(info.config_key)) {
      t.fail(std::string(info.config_key),
             fmt::format("in wgs84 this bias is {}", info.earth_config_key));
    }
    r.biases[static_cast<int>(info.kind)] =
        earth ? t.number(std::string(info.earth_config_key), 0.0) * info.earth_config_to_si
              : t.number(std::string(info.config_key), 0.0);
  }
  if (!(r.biases[static_cast<int>(model::BiasKind::range_gain)] > -1.0)) {
    t.fail(std::string(model::bias_info(model::BiasKind::range_gain).config_key), "must be > -1");
  }
  if (const auto names = t.string_array("estimate")) {
    r.estimated.fill(false);
    for (const std::string& name : *names) {
      model::BiasKind kind;
      if (!model::parse_bias_kind(name, kind, earth)) {
        t.fail("estimate", fmt::format("unknown parameter '{}' (expected {})", name,
                                       model::bias_names_text(earth)));
      }
      bool& flag = r.estimated[static_cast<std::size_t>(kind)];
      if (flag) t.fail("estimate", fmt::format("'{}' is listed twice", name));
      flag = true;
    }
  }
  if (with_schedule) {
    if (const auto names = t.string_array("neglect")) {
      for (const std::string& name : *names) {
        model::BiasKind kind;
        if (!model::parse_bias_kind(name, kind, earth)) {
          t.fail("neglect", fmt::format("unknown parameter '{}' (expected {})", name,
                                        model::bias_names_text(earth)));
        }
        const std::size_t k = static_cast<std::size_t>(kind);
        if (r.estimated[k]) t.fail("neglect", fmt::format("'{}' is also estimated", name));
        if (r.neglected[k]) t.fail("neglect", fmt::format("'{}' is listed twice", name));
        r.neglected[k] = true;
      }
    }
  }
}

model::RadarSetup read_radar(const std::string& file, const toml::table& table, std::size_t i,
                             const model::WorldSetup& world, bool with_schedule = true) {
  TableReader t(file, table, fmt::format("radar[{}].", i));
  model::RadarSetup r;
  r.name = t.required_string("name");
  if (!valid_name(r.name)) t.fail("name", kNameRule);
  const bool earth = world.earth;
  if (earth) {
    read_earth_site(t, table, world, r);
  } else {
    for (const char* key : {"site_deg", "kind", "sigma_azimuth_deg", "azimuth_bias_deg"}) {
      if (table.get(key)) t.fail(key, "an earth key: it needs [world] frame = \"wgs84\"");
    }
    const auto site = t.vector2("site_m");
    if (!site) t.fail("site_m", "missing (required)");
    r.site_m = *site;
  }
  if (with_schedule) {
    if (!table.get("scan_period_s")) t.fail("scan_period_s", "missing (required)");
    r.scan_period_s = t.positive("scan_period_s", 1.0);
    r.scan_phase_s = t.non_negative("scan_phase_s", 0.0);
    r.outlier_fraction = read_outlier_fraction(t);
    read_coverage(t, table, earth, r);
  } else {
    // Optional for recorded reports (0: taken from the reports' stamps).
    r.scan_period_s = table.get("scan_period_s") ? t.positive("scan_period_s", 1.0) : 0.0;
  }
  if (!earth) {
    if (!table.get("sigma_range_m")) t.fail("sigma_range_m", "missing (required)");
    if (!table.get("sigma_bearing_rad")) t.fail("sigma_bearing_rad", "missing (required)");
    r.sigma_range_m = t.sigma("sigma_range_m", 1.0, 1e6, "1e6 m");
    r.sigma_bearing_rad = t.sigma("sigma_bearing_rad", 0.01, 10.0, "10 rad");
  }
  read_biases(t, table, earth, with_schedule, r);
  r.source = read_source(t, earth);
  t.finish();
  return r;
}

// [world] (DESIGN A1): frame = "plane" (the default) or "wgs84" with
// centre_deg = [lat, lon], the system centre.
model::WorldSetup read_world(const std::string& path, const toml::table& root) {
  model::WorldSetup world;
  const toml::table* table = sub_table(path, root, "world");
  if (!table) return world;
  TableReader t(path, *table, "world.");
  const std::string frame = t.string("frame").value_or("plane");
  if (frame != "plane" && frame != "wgs84") {
    t.fail("frame", fmt::format("unknown frame '{}' (expected plane, wgs84)", frame));
  }
  world.earth = frame == "wgs84";
  if (world.earth) {
    const auto centre = t.vector2("centre_deg");
    if (!centre) t.fail("centre_deg", "missing (required in wgs84: [latitude, longitude] in degrees)");
    if (!(std::abs(centre->x()) <= 90.0) || !(std::abs(centre->y()) <= 180.0)) {
      t.fail("centre_deg", "latitude must be in [-90, 90] and longitude in [-180, 180] degrees");
    }
    world.centre_lat_deg = centre->x();
    world.centre_lon_deg = centre->y();
  } else if (table->get("centre_deg")) {
    t.fail("centre_deg", "only with frame = \"wgs84\"");
  }
  t.finish();
  return world;
}

// A reference's sigmas: sigma_m (horizontal, per axis) and on the earth
// sigma_height_m (default: sigma_m).
void read_reference_sigmas(TableReader& t, const toml::table& table, bool earth,
                           model::ReferenceSetup& ref) {
  if (!table.get("sigma_m")) t.fail("sigma_m", "missing (required)");
  ref.sigma_m = t.sigma("sigma_m", 10.0, 1e6, "1e6 m");
  if (earth) {
    ref.sigma_height_m = t.sigma("sigma_height_m", ref.sigma_m, 1e6, "1e6 m");
  } else if (table.get("sigma_height_m")) {
    t.fail("sigma_height_m", "only with [world] frame = \"wgs84\"");
  }
}

}  // namespace

int GeneralConfig::evaluations() const {
  return static_cast<int>(std::lround(duration_s / report_period_s)) + (evaluate_at_start ? 1 : 0);
}

double GeneralConfig::evaluation_time(int k) const {
  return k == evaluations() ? duration_s
                            : static_cast<double>(evaluate_at_start ? k - 1 : k) * report_period_s;
}

model::RegistrationSetup GeneralConfig::truth(std::size_t scenario) const {
  model::RegistrationSetup setup;
  setup.world = world;
  setup.radars = radars;
  setup.targets = scenarios[scenario].targets;
  for (std::size_t l = 0; l < references.size(); ++l) {
    model::ReferenceSetup reference = references[l];
    reference.targets.clear();
    const GeneralScenario& sc = scenarios[scenario];
    for (std::size_t j = 0; j < setup.targets.size(); ++j) {
      // A drawn aircraft (T7): by the reference its traffic names, when it
      // carries ADS-B, or by name.
      const int drawn = j < sc.drawn_by.size() ? sc.drawn_by[j] : -1;
      bool listed = drawn < 0 ? reference_targets[l].empty()
                              : sc.adsb[j] != 0 && sc.adsb_reference[static_cast<std::size_t>(
                                                       drawn)] == reference.name;
      for (const std::string& name : reference_targets[l]) listed |= name == setup.targets[j].name;
      if (listed) reference.targets.push_back(static_cast<int>(j));
    }
    setup.references.push_back(std::move(reference));
  }
  return setup;
}

model::RegistrationSetup load_sensors_config(const std::string& path, std::vector<long>& lines) {
  return load_sensors_config(path, parse_toml_file(path), lines);
}

model::RegistrationSetup load_sensors_config(const std::string& path, const toml::table& root,
                                             std::vector<long>& lines) {
  TableReader top(path, root, "");
  for (const char* key : {"world", "radar", "reference", "target"}) top.find(key);
  top.finish();
  model::RegistrationSetup setup;
  setup.world = read_world(path, root);
  std::set<std::string> sensors, targets;
  Sources sources;
  std::map<std::int32_t, std::string> addresses;
  const auto radars = table_array(path, root, "radar");
  if (radars.empty()) throw InputError(path, 1, "radar", "missing: at least one [[radar]]");
  for (std::size_t i = 0; i < radars.size(); ++i) {
    setup.radars.push_back(read_radar(path, *radars[i], i, setup.world, false));
    lines.push_back(TableReader(path, *radars[i], "").line("estimate"));
    check_source(path, *radars[i], fmt::format("radar[{}].", i), setup.radars.back().source,
                 setup.radars.back().name, sources);
    if (!sensors.insert(setup.radars.back().name).second) {
      throw InputError(path, line_of(*radars[i]), fmt::format("radar[{}].name", i),
                       fmt::format("duplicate sensor name '{}'", setup.radars.back().name));
    }
  }
  const auto references = table_array(path, root, "reference");
  for (std::size_t l = 0; l < references.size(); ++l) {
    TableReader t(path, *references[l], fmt::format("reference[{}].", l));
    model::ReferenceSetup ref;
    ref.name = t.required_string("name");
    if (!sensors.insert(ref.name).second) {
      t.fail("name", fmt::format("duplicate sensor name '{}'", ref.name));
    }
    read_reference_sigmas(t, *references[l], setup.world.earth, ref);
    ref.source = read_source(t, setup.world.earth);
    check_source(path, *references[l], fmt::format("reference[{}].", l), ref.source, ref.name,
                 sources);
    t.finish();
    setup.references.push_back(std::move(ref));
  }
  const auto target_tables = table_array(path, root, "target");
  if (target_tables.empty())
    throw InputError(path, 1, "target", "missing: at least one [[target]]");
  for (std::size_t j = 0; j < target_tables.size(); ++j) {
    TableReader t(path, *target_tables[j], fmt::format("target[{}].", j));
    model::TargetSetup target;
    target.name = t.required_string("name");
    if (!valid_name(target.name)) t.fail("name", kNameRule);
    if (!targets.insert(target.name).second) {
      t.fail("name", fmt::format("duplicate target name '{}'", target.name));
    }
    const std::string motion = t.required_string("motion");
    if (!model::parse_motion_kind(motion, target.kind)) {
      t.fail("motion", fmt::format("unknown motion '{}' (expected {})", motion, kMotions));
    }
    read_address(t, setup.world.earth, target);
    if (target.address >= 0 && !addresses.emplace(target.address, target.name).second) {
      t.fail("address", fmt::format("the address of '{}' too", addresses[target.address]));
    }
    t.finish();
    setup.targets.push_back(std::move(target));
  }
  return setup;
}

std::string paper_pairs(const model::RegistrationSetup& truth,
                        std::span<const model::Report> schedule, PaperPairs& out) {
  if (truth.world.earth) return "the plane (frame = \"plane\"): the paper's radar is not on the earth";
  if (truth.radars.size() != 1) return "exactly one radar";
  const model::RadarSetup& radar = truth.radars[0];
  if (radar.detection_probability < 1.0) return "every plot detected (detection_probability 1)";
  if (!radar.estimated[0] || !radar.estimated[1] || radar.estimated[2] || radar.estimated[3]) {
    return "the radar estimates range_bias and bearing_bias only";
  }
  if ((radar.biases[2] != 0.0 && !radar.neglected[2]) ||
      (radar.biases[3] != 0.0 && !radar.neglected[3])) {
    return "range_gain and time_bias_s of 0 or neglected (the paper's radar has neither)";
  }
  out.pairs.clear();
  // Each target's fixes in stamp order, each pairing with one radar report
  // (recorded rows may repeat a stamp: the n-th report there takes the n-th
  // fix); those stamped before a report's stamp are passed for good.
  std::vector<std::vector<std::size_t>> fixes(truth.targets.size());
  for (std::size_t m = 0; m < schedule.size(); ++m) {
    if (truth.reference_of(schedule[m].sensor) >= 0) {
      fixes[static_cast<std::size_t>(schedule[m].target)].push_back(m);
    }
  }
  std::vector<std::size_t> next(truth.targets.size(), 0);
  for (std::size_t k = 0; k < schedule.size(); ++k) {
    const model::Report& r = schedule[k];
    if (truth.radar_of(r.sensor) < 0) continue;
    // The fix of the same stamp, to rounding (stamps are phase + n period).
    const double tolerance = 1e-9 * std::max(1.0, std::abs(r.time_s));
    const std::vector<std::size_t>& own = fixes[static_cast<std::size_t>(r.target)];
    std::size_t& at = next[static_cast<std::size_t>(r.target)];
    while (at < own.size() && schedule[own[at]].time_s < r.time_s - tolerance) ++at;
    if (at == own.size() || schedule[own[at]].time_s > r.time_s + tolerance) {
      return fmt::format("a reference fix of target '{}' at every radar stamp (none at t = {} s)",
                         truth.targets[static_cast<std::size_t>(r.target)].name, r.time_s);
    }
    const std::size_t match = own[at++];
    const double sigma =
        truth.references[static_cast<std::size_t>(truth.reference_of(schedule[match].sensor))]
            .sigma_m;
    if (out.pairs.empty()) out.sigma_reference_m = sigma;
    if (sigma != out.sigma_reference_m) return "one reference sigma for every paired fix";
    out.pairs.emplace_back(k, match);
  }
  return {};
}

bool is_general_form(const toml::table& root) {
  const toml::node* radar = root.get("radar");
  if (radar && radar->is_array()) return true;
  if (root.get("reference")) return true;
  const toml::node* run = root.get("run");
  return run && run->is_table() && run->as_table()->get("duration_s");
}

namespace {
GeneralConfig load_general_table(const std::string& path, const toml::table& root,
                                 bool keep_schedules);
}  // namespace

void read_sweep(const std::string& path, const toml::table& root, const SweepEdit& edit,
                const std::function<GeneralConfig(const toml::table&)>& load,
                GeneralConfig& config) {
  const toml::table* sweep = sub_table(path, root, "sweep");
  if (!sweep) return;
  TableReader t(path, *sweep, "sweep.");
  config.sweep_parameter = t.required_string("parameter");
  const toml::node* values = t.find("values");
  if (!values) t.fail("values", "missing (required)");
  const toml::array* array = values->as_array();
  if (!array || array->empty()) t.fail("values", "expected a non-empty array of numbers");
  if (array->size() > 1000) t.fail("values", "at most 1000 values");
  std::vector<bool> integers;
  for (const toml::node& v : *array) {
    const std::optional<double> value = exact_number(v);
    if (!v.is_number() || !value || !std::isfinite(*value)) {
      throw InputError(path, line_of(v), "sweep.values",
                       "expected a finite number (integers up to 2^53)");
    }
    config.sweep_values.push_back(*value);
    integers.push_back(v.is_integer());
  }
  t.finish();
  for (std::size_t i = 0; i < config.sweep_values.size(); ++i) {  // each must make a valid config
    const double value = config.sweep_values[i];
    toml::table swept = root;
    swept.erase("sweep");
    const std::string error = edit(swept, config.sweep_parameter, value, integers[i]);
    if (!error.empty()) t.fail("parameter", error);
    try {
      config.sweep_configs.push_back(load(swept));
    } catch (const InputError& e) {
      t.fail("values", fmt::format("value {} makes {} wrong: {}", value,
                                   e.field().empty() ? "the config" : e.field(), e.message()));
    }
  }
}

GeneralConfig load_general_config(const std::string& path, const toml::table& root,
                                  bool keep_schedules) {
  GeneralConfig config = load_general_table(path, root, keep_schedules);
  read_sweep(
      path, root,
      [](toml::table& document, const std::string& parameter, double value, bool integer) {
        return set_numeric_key(document, parameter, value, integer);
      },
      [&](const toml::table& document) { return load_general_table(path, document, false); },
      config);
  return config;
}

namespace {

// [run]: trials, duration, report period, seed, block size.
void read_run(const std::string& path, const toml::table& root, GeneralConfig& config) {
  const toml::table* run = sub_table(path, root, "run");
  if (!run) throw InputError(path, 1, "run", "missing: the general form needs [run]");
  {
    TableReader t(path, *run, "run.");
    config.trials = static_cast<long>(t.integer_at_least("trials", config.trials, 1, 1000000000));
    if (!run->get("duration_s")) t.fail("duration_s", "missing (required)");
    if (!run->get("report_period_s")) t.fail("report_period_s", "missing (required)");
    config.duration_s = t.positive("duration_s", 1.0);
    config.report_period_s = t.positive("report_period_s", 1.0);
    const double ratio = config.duration_s / config.report_period_s;
    if (std::abs(ratio - std::round(ratio)) > 1e-9 * ratio || std::round(ratio) < 1.0 ||
        ratio > 1000.0) {
      t.fail("report_period_s",
             fmt::format("must divide duration_s ({}) into 1 to 1000 equal parts (each is a full "
                         "solve per trial)",
                         config.duration_s));
    }
    config.seed = static_cast<std::uint64_t>(t.integer_at_least(
        "seed", static_cast<long long>(config.seed), 0, std::numeric_limits<long long>::max()));
    if (run->get("block_trials")) {
      config.block_trials = static_cast<long>(t.integer_at_least("block_trials", 1, 1, 1000000000));
    }
    t.finish();
  }
}

// [[radar]]: each radar, its name a new sensor name.
void read_radars(const std::string& path, const toml::table& root, GeneralConfig& config,
                 std::set<std::string>& sensors, Sources& sources) {
  const auto radars = table_array(path, root, "radar");
  if (radars.empty()) throw InputError(path, 1, "radar", "missing: at least one [[radar]]");
  for (std::size_t i = 0; i < radars.size(); ++i) {
    config.radars.push_back(read_radar(path, *radars[i], i, config.world));
    config.estimate_lines.push_back(TableReader(path, *radars[i], "").line("estimate"));
    check_source(path, *radars[i], fmt::format("radar[{}].", i), config.radars.back().source,
                 config.radars.back().name, sources);
    if (!sensors.insert(config.radars.back().name).second) {
      throw InputError(path, line_of(*radars[i]), fmt::format("radar[{}].name", i),
                       fmt::format("duplicate sensor name '{}'", config.radars.back().name));
    }
  }
}

// [[reference]]: each reference and the targets it reports.
void read_references(const std::string& path, const toml::table& root, GeneralConfig& config,
                     std::set<std::string>& sensors, Sources& sources) {
  const auto references = table_array(path, root, "reference");
  for (std::size_t l = 0; l < references.size(); ++l) {
    TableReader t(path, *references[l], fmt::format("reference[{}].", l));
    model::ReferenceSetup ref;
    ref.name = t.required_string("name");
    if (!valid_name(ref.name)) t.fail("name", kNameRule);
    if (!sensors.insert(ref.name).second) {
      t.fail("name", fmt::format("duplicate sensor name '{}'", ref.name));
    }
    if (!references[l]->get("period_s")) t.fail("period_s", "missing (required)");
    ref.period_s = t.positive("period_s", 1.0);
    ref.phase_s = t.non_negative("phase_s", 0.0);
    ref.outlier_fraction = read_outlier_fraction(t);
    read_reference_sigmas(t, *references[l], config.world.earth, ref);
    ref.source = read_source(t, config.world.earth);
    check_source(path, *references[l], fmt::format("reference[{}].", l), ref.source, ref.name,
                 sources);
    const auto listed = t.string_array("targets");
    if (listed && listed->empty()) {
      t.fail("targets",
             "empty: list the targets it reports, or leave the key out for every target");
    }
    config.reference_targets.push_back(listed.value_or(std::vector<std::string>{}));
    config.reference_lines.push_back(t.line("targets"));
    t.finish();
    config.references.push_back(std::move(ref));
  }
}

// docs/DESIGN.md T7: `[[scenario.traffic]]`, aircraft drawn from the
// traffic's own seed over a region of the earth.
// The traffic's region: its centre (the world's by default) and its sides,
// within 1e7 m of the world's centre.
void read_traffic_region(TableReader& t, const GeneralConfig& config, sim::TrafficSpec& spec) {
  const Eigen::Vector2d centre =
      t.vector2("region_centre_deg")
          .value_or(Eigen::Vector2d(config.world.centre_lat_deg, config.world.centre_lon_deg));
  if (!(std::abs(centre.x()) <= 80.0 && std::abs(centre.y()) <= 180.0)) {
    t.fail("region_centre_deg", "latitude must be in [-80, 80] and longitude in [-180, 180] degrees");
  }
  spec.centre_lat_deg = centre.x();
  spec.centre_lon_deg = centre.y();
  const double from_centre_m =
      model::geodesic_inverse(config.world.centre_lat_deg, config.world.centre_lon_deg,
                              centre.x(), centre.y())
          .distance_m;
  const auto size = t.vector2("region_size_km");
  if (!size) t.fail("region_size_km", "missing (required): [east-west, north-south] km");
  if (!(size->minCoeff() >= 1.0 && size->maxCoeff() <= 5000.0)) {
    t.fail("region_size_km", "each side must be in [1, 5000] km");
  }
  spec.width_m = 1e3 * size->x();
  spec.height_m = 1e3 * size->y();
  if (!(from_centre_m + 0.5 * std::hypot(spec.width_m, spec.height_m) <= 1e7)) {
    t.fail("region_centre_deg", "the region must lie within 1e7 m of the centre of [world] "
                                "(the centre's plane carries the tracks)");
  }
}

// The traffic's heights, speeds, turns, legs and ADS-B (T7); returns its
// ADS-B reference's name (empty: none).
std::string read_traffic_flights(TableReader& t, const GeneralConfig& config,
                                 sim::TrafficSpec& spec) {
  auto range = [&](const char* key, double& low, double& high, double min, double max,
                   const char* unit) {
    const auto v = t.vector2(key);
    if (!v) return;
    if (!(v->x() >= min && v->y() <= max && v->x() <= v->y())) {
      t.fail(key, fmt::format("expected [lowest, highest] within [{}, {}] {}", min, max, unit));
    }
    low = v->x();
    high = v->y();
  };
  range("altitude_ft", spec.min_altitude_ft, spec.max_altitude_ft, 0.0, 60000.0, "ft");
  if (std::floor(spec.max_altitude_ft / 1000.0) < std::ceil(spec.min_altitude_ft / 1000.0)) {
    t.fail("altitude_ft", "holds no flight level (a whole thousand feet)");
  }
  range("speed_mps", spec.min_speed_mps, spec.max_speed_mps, 30.0, 700.0, "m/s");
  spec.bank_deg = t.number("bank_deg", spec.bank_deg);
  if (!(spec.bank_deg >= 5.0 && spec.bank_deg <= 60.0)) t.fail("bank_deg", "must be in [5, 60] degrees");
  spec.max_legs = static_cast<int>(t.integer_at_least("max_legs", spec.max_legs, 1, 4));
  spec.adsb_fraction = t.number("adsb_fraction", 0.0);
  if (!(spec.adsb_fraction >= 0.0 && spec.adsb_fraction <= 1.0)) {
    t.fail("adsb_fraction", "must be in [0, 1]");
  }
  std::string reference = t.string("adsb_reference").value_or("");
  if (spec.adsb_fraction > 0.0 && reference.empty()) {
    t.fail("adsb_reference", "missing: the [[reference]] that reports the aircraft with ADS-B");
  }
  if (!reference.empty() &&
      std::none_of(config.references.begin(), config.references.end(),
                   [&](const model::ReferenceSetup& r) { return r.name == reference; })) {
    t.fail("adsb_reference", fmt::format("no [[reference]] is named '{}'", reference));
  }
  return reference;
}

void read_traffic(const std::string& path, const toml::table& table, std::size_t s,
                  std::size_t b, const GeneralConfig& config, GeneralScenario& scenario) {
  TableReader t(path, table, fmt::format("scenario[{}].traffic[{}].", s, b));
  if (!config.world.earth) t.fail("name", "traffic flies on the earth: it needs [world] frame = \"wgs84\"");
  sim::TrafficSpec spec;
  spec.name = t.required_string("name");
  if (!valid_name(spec.name)) t.fail("name", kNameRule);
  spec.block = b;
  spec.seed = static_cast<std::uint64_t>(
      t.integer_at_least("seed", 1, 0, std::numeric_limits<long long>::max()));
  if (!table.get("aircraft_per_hour")) t.fail("aircraft_per_hour", "missing (required)");
  spec.aircraft_per_hour = t.number("aircraft_per_hour", 0.0);
  if (!(spec.aircraft_per_hour > 0.0 && spec.aircraft_per_hour <= 1e5)) {
    t.fail("aircraft_per_hour", "must be in (0, 1e5]");
  }
  read_traffic_region(t, config, spec);
  std::string reference = read_traffic_flights(t, config, spec);
  t.finish();
  std::vector<sim::TrafficAircraft> drawn;
  try {
    drawn = sim::draw_traffic(spec, config.duration_s);
  } catch (const std::invalid_argument& e) {
    t.fail("name", e.what());
  }
  for (sim::TrafficAircraft& aircraft : drawn) {
    scenario.targets.push_back(std::move(aircraft.target));
    scenario.drawn_by.push_back(static_cast<int>(b));
    scenario.adsb.push_back(aircraft.adsb ? 1 : 0);
  }
  scenario.adsb_reference.push_back(std::move(reference));
}

// A drawn aircraft that no sensor reports in the run (outside every
// coverage, without ADS-B) is not part of the scenario: it is left out.
void drop_unseen_traffic(GeneralConfig& config, std::size_t s) {
  GeneralScenario& scenario = config.scenarios[s];
  if (scenario.adsb_reference.empty()) return;
  const std::vector<char> reported = sim::reported_targets(config.truth(s), config.duration_s);
  std::size_t kept = 0;
  for (std::size_t j = 0; j < scenario.targets.size(); ++j) {
    if (scenario.drawn_by[j] >= 0 && reported[j] == 0) continue;
    if (kept != j) {
      scenario.targets[kept] = std::move(scenario.targets[j]);
      scenario.drawn_by[kept] = scenario.drawn_by[j];
      scenario.adsb[kept] = scenario.adsb[j];
    }
    ++kept;
  }
  scenario.targets.resize(kept);
  scenario.drawn_by.resize(kept);
  scenario.adsb.resize(kept);
}

// [[scenario]] with its [[scenario.target]]s; every reference's targets exist.
void read_scenarios(const std::string& path, const toml::table& root, GeneralConfig& config) {
  std::set<std::string> names;
  const auto scenarios = table_array(path, root, "scenario");
  if (scenarios.empty())
    throw InputError(path, 1, "scenario", "missing: at least one [[scenario]]");
  for (std::size_t s = 0; s < scenarios.size(); ++s) {
    TableReader t(path, *scenarios[s], fmt::format("scenario[{}].", s));
    GeneralScenario scenario;
    scenario.line = line_of(*scenarios[s]);
    scenario.name = t.required_string("name");
    if (!valid_name(scenario.name)) {
      t.fail("name", kNameRule);
    }
    if (!names.insert(scenario.name).second) {
      t.fail("name", fmt::format("duplicate scenario name '{}'", scenario.name));
    }
    t.find("target");
    t.find("traffic");
    const auto targets = table_array(path, *scenarios[s], "target");
    const auto traffic = table_array(path, *scenarios[s], "traffic");
    if (targets.empty() && traffic.empty()) {
      t.fail("target", "missing: at least one [[scenario.target]] or [[scenario.traffic]]");
    }
    std::set<std::string> target_names;
    std::map<std::int32_t, std::string> addresses;
    for (std::size_t j = 0; j < targets.size(); ++j) {
      TableReader tt(path, *targets[j], fmt::format("scenario[{}].target[{}].", s, j));
      scenario.targets.push_back(read_target(tt, *targets[j], config.world, path));
      const model::TargetSetup& target = scenario.targets.back();
      if (!target_names.insert(target.name).second) {
        tt.fail("name", fmt::format("duplicate target name '{}'", target.name));
      }
      if (target.address >= 0 && !addresses.emplace(target.address, target.name).second) {
        tt.fail("address", fmt::format("the address of '{}' too", addresses[target.address]));
      }
    }
    scenario.drawn_by.assign(scenario.targets.size(), -1);
    scenario.adsb.assign(scenario.targets.size(), 0);
    for (std::size_t b = 0; b < traffic.size(); ++b) {
      const std::size_t first = scenario.targets.size();
      read_traffic(path, *traffic[b], s, b, config, scenario);
      for (std::size_t j = first; j < scenario.targets.size(); ++j) {
        if (!target_names.insert(scenario.targets[j].name).second) {
          throw InputError(path, line_of(*traffic[b]), fmt::format("scenario[{}].traffic[{}].name", s, b),
                           fmt::format("drawn aircraft '{}' has the name of another target",
                                       scenario.targets[j].name));
        }
      }
    }
    t.finish();
    for (std::size_t l = 0; l < config.reference_targets.size(); ++l) {
      for (const std::string& name : config.reference_targets[l]) {
        if (!target_names.count(name)) {
          throw InputError(
              path, config.reference_lines[l], fmt::format("reference[{}].targets", l),
              fmt::format("unknown target '{}' in scenario '{}'", name, scenario.name));
        }
      }
    }
    config.scenarios.push_back(std::move(scenario));
    drop_unseen_traffic(config, s);
  }
}

// [[estimator]]: name, kind and the kind's options.
void read_estimators(const std::string& path, const toml::table& root, GeneralConfig& config) {
  std::set<std::string> names;
  const auto estimators = table_array(path, root, "estimator");
  if (estimators.empty())
    throw InputError(path, 1, "estimator", "missing: at least one [[estimator]]");
  for (std::size_t e = 0; e < estimators.size(); ++e) {
    TableReader t(path, *estimators[e], fmt::format("estimator[{}].", e));
    GeneralEstimatorSpec spec;
    const std::string name = t.required_string("name");
    if (!valid_name(name)) t.fail("name", kNameRule);
    if (!names.insert(name).second) {
      t.fail("name", fmt::format("duplicate estimator name '{}'", name));
    }
    const std::string kind = t.required_string("kind");
    spec.line = line_of(*estimators[e]);
    const est::EstimatorEntry* entry = est::find_estimator(kind);
    if (!entry) {
      t.fail("kind",
             fmt::format("unknown estimator '{}' (expected {})", kind, est::estimator_names()));
    }
    const std::string earth = t.string("earth").value_or("model");
    if (earth != "model" && earth != "flat") {
      t.fail("earth", fmt::format("unknown value '{}' (expected model, flat)", earth));
    }
    spec.flat_earth = earth == "flat";
    if (spec.flat_earth && !config.world.earth) {
      t.fail("earth", "\"flat\" is the earth's naive flat view: only with [world] frame = "
                      "\"wgs84\"");
    }
    if (spec.flat_earth && !entry->solves_general_model()) {
      t.fail("earth", fmt::format("\"flat\" is for an estimator of the general model, not '{}'",
                                  kind));
    }
    TomlOptionReader options(t);
    spec.estimator = EstimatorSpec{name, entry, entry->configure(options)};
    if (spec.flat_earth) spec.estimator.estimator = est::on_flat_earth(spec.estimator.estimator);
    spec.paired = !entry->solves_general_model();
    t.finish();
    config.estimators.push_back(std::move(spec));
  }
}

// Bounded work: the number of reports a trial holds, before making them (each
// target's stamps while it exists in the run, coverage aside).
void check_report_counts(const std::string& path, const GeneralConfig& config) {
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    const model::RegistrationSetup truth = config.truth(s);
    std::vector<double> seconds;  // of each target in [0, duration]
    for (const model::TargetSetup& target : truth.targets) {
      seconds.push_back(std::max(0.0, std::min(target.end_s, config.duration_s) -
                                           std::max(target.start_s, 0.0)));
    }
    double reports = 0.0;
    for (const model::RadarSetup& r : truth.radars) {
      for (const double t : seconds) reports += t / r.scan_period_s + 1.0;
    }
    for (const model::ReferenceSetup& l : truth.references) {
      for (const int j : l.targets) reports += seconds[static_cast<std::size_t>(j)] / l.period_s + 1.0;
    }
    if (reports > kMaxReportsPerTrial) {
      throw InputError(
          path, config.scenarios[s].line, fmt::format("scenario[{}]", s),
          fmt::format("about {:.3g} reports per trial (at most {:.0e}): lengthen the scan "
                      "or reference periods, or shorten run.duration_s",
                      reports, kMaxReportsPerTrial));
    }
  }
}

// DESIGN A2 on the earth: every target's height within [-1000, 1e5] m over
// the whole run (h0 + climb t is checked at both ends).
void check_earth_heights(const std::string& path, const GeneralConfig& config, std::size_t s,
                         const model::RegistrationSetup& truth) {
  for (std::size_t j = 0; j < truth.targets.size(); ++j) {
    const model::TargetSetup& target = truth.targets[j];
    if (target.kind == model::MotionKind::stationary || target.replay) continue;
    const int n = model::parameter_count(target.kind);
    const double end = target.theta[n] + target.theta[n + 1] * config.duration_s;
    if (!(end >= -1000.0 && end <= 1e5)) {
      throw InputError(path, config.scenarios[s].line,
                       fmt::format("scenario[{}].target[{}].climb_mps", s, j),
                       fmt::format("target '{}' would be at a height of {} m at t = {} s (heights "
                                   "must stay in [-1000, 100000] m)",
                                   target.name, end, config.duration_s));
    }
  }
}

// DESIGN A3: a report's slant range, refused where the model has no value:
// a track beyond 1e7 m on the centre's plane or a height out of range at any
// stamp; for a target the radar sees (NaN when it does not: T1, T2), one
// within 1 m horizontally of the site (no azimuth), beyond 1e7 m, or below
// the site's horizon (the line of sight more than 1 km under the ellipsoid).
// What radar report r measures: a range that recorded data may hold.
void check_measured_range(const std::string& path, const GeneralConfig& config,
                          const model::RegistrationSetup& truth, const model::Report& r,
                          double measured) {
  if (measured > 0.0 && measured <= 1e7) return;
  const int i = truth.radar_of(r.sensor);
  throw InputError(path, config.estimate_lines[static_cast<std::size_t>(i)],
                   fmt::format("radar[{}].range_bias_m", i),
                   fmt::format("radar '{}' would measure a range of {} m for target '{}' at t = {} "
                               "s ((1 + range_gain) r + range_bias must be in (0, 1e7] m)",
                               truth.sensor_name(r.sensor), measured,
                               truth.targets[static_cast<std::size_t>(r.target)].name, r.time_s));
}

// The slant range of a replayed target (T6, T7) a radar sees at stamp r,
// straight above the radar refused (no azimuth there).
double replayed_slant_range(const std::string& path, const GeneralConfig& config, std::size_t s,
                            const model::RegistrationSetup& truth, const model::SiteFrame& site,
                            const model::Report& r, double t) {
  const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
  Eigen::Vector3d p, v;
  target.replay->state(t, p, v);
  const Eigen::Vector3d q = site.enu_of(p);
  if (!(q.head<2>().norm() >= 1.0)) {
    throw InputError(path, config.scenarios[s].line,
                     fmt::format("scenario[{}].target[{}]", s, r.target),
                     fmt::format("target '{}' at t = {} s: it is straight above radar '{}' ({} m "
                                 "horizontally): the azimuth is undefined there",
                                 target.name, r.time_s, truth.sensor_name(r.sensor),
                                 q.head<2>().norm()));
  }
  return q.norm();
}

double earth_slant_range(const std::string& path, const GeneralConfig& config, std::size_t s,
                         const model::RegistrationSetup& truth, const model::EarthFrame& frame,
                         const model::SiteFrame& site, const model::Report& r,
                         const Eigen::Vector2d& track, double t, const sim::Coverage& coverage) {
  const std::size_t j = static_cast<std::size_t>(r.target);
  const model::TargetSetup& target = truth.targets[j];
  const std::string& radar = truth.sensor_name(r.sensor);
  auto fail = [&](const std::string& key, const std::string& why) {
    throw InputError(path, config.scenarios[s].line,
                     fmt::format("scenario[{}].target[{}]{}", s, j, key),
                     fmt::format("target '{}' at t = {} s: {}", target.name, r.time_s, why));
  };
  if (!(track.norm() <= 1e7)) {
    fail(".position_m", fmt::format("its track is {} m from the centre on the centre's plane "
                                    "(at most 1e7 m)",
                                    track.norm()));
  }
  const model::TruthMotion m = model::truth_motion(truth.world, target, t);  // T6
  const int n = model::parameter_count(m.kind);
  const double climb = m.kind == model::MotionKind::stationary ? 0.0 : m.theta[n + 1];
  const double height = m.theta[n] + climb * t;  // at the measured time
  if (!(height >= -1000.0 && height <= 1e5)) {
    fail(".climb_mps", fmt::format("its height when radar '{}' measures it is {} m (heights must "
                                   "stay in [-1000, 100000] m)",
                                   radar, height));
  }
  // Out of the radar's coverage (T1, T2): no report to measure.
  if (!coverage.sees(truth.radar_of(r.sensor), r.target, r.time_s)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const Eigen::Vector3d p = frame.ecef_at(track, height);
  const Eigen::Vector3d q = site.enu_of(p);
  if (!(q.head<2>().norm() >= 1.0)) {
    fail("", fmt::format("it is straight above radar '{}' ({} m horizontally): the azimuth is "
                         "undefined there",
                         radar, q.head<2>().norm()));
  }
  if (!(q.norm() <= 1e7)) {
    fail(".position_m", fmt::format("it is {} m from radar '{}' (at most 1e7 m)", q.norm(), radar));
  }
  // The line of sight's point nearest the earth's centre, and its height.
  const Eigen::Vector3d d = p - site.ecef_m();
  const double f = std::clamp(-site.ecef_m().dot(d) / d.squaredNorm(), 0.0, 1.0);
  const double lowest = model::geodetic_of(site.ecef_m() + f * d).height_m;
  if (!(lowest >= -1000.0)) {
    fail(".position_m", fmt::format("it is below radar '{}''s horizon (the line of sight passes "
                                    "{:.0f} m under the ellipsoid)",
                                    radar, -lowest));
  }
  return q.norm();
}

// One scenario before any trial:// One scenario before any trial: every target 1 m to 1e7 m from every
// radar, every estimator applicable, and DESIGN G5 at the last evaluation.
// Every stamp a radar could see a target at: its track must be valid there;
// what the radar sees (T1, T2) must be measurable.  A target at a radar's
// site has no bearing (G1 divides by |q|); on the earth also none straight
// above it, none below its horizon (A3).
void check_tracks(const std::string& path, const GeneralConfig& config, std::size_t s,
                  const model::RegistrationSetup& truth,
                  const std::vector<model::SiteFrame>& sites) {
  // A recorded or drawn path (T6, T7) on the earth has its heights checked as
  // it was read, and what a radar sees of it on the schedule (check_reported):
  // with only such paths, no stamp is left to walk.
  const auto replayed = [](const model::TargetSetup& target) { return target.replay; };
  if (truth.world.earth && std::all_of(truth.targets.begin(), truth.targets.end(), replayed)) {
    return;
  }
  const model::EarthFrame frame = truth.world.frame();
  const sim::Coverage coverage(truth);
  for (const model::Report& r : sim::schedule_stamps(truth, config.duration_s, false)) {
    const int i = truth.radar_of(r.sensor);
    if (i < 0) continue;
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
    const model::RadarSetup& radar = truth.radars[static_cast<std::size_t>(i)];
    const double t = r.time_s - radar.biases[3];
    // A recorded or drawn path (T6, T7) has its heights checked as it was
    // read: what a radar sees of it is checked on the schedule (check_replayed).
    if (target.replay && truth.world.earth) continue;
    const Eigen::Vector2d track = model::motion_position(target.kind, target.theta, t);
    double range = (track - radar.site_m).norm();
    if (truth.world.earth) {
      range = earth_slant_range(path, config, s, truth, frame, sites[static_cast<std::size_t>(i)],
                                r, track, t, coverage);
      if (std::isnan(range)) continue;
    } else if (!coverage.sees(i, r.target, r.time_s)) {
      continue;
    }
    if (!truth.world.earth && !(range >= 1.0 && range <= 1e7)) {
      throw InputError(path, config.scenarios[s].line, fmt::format("scenario[{}].target", s),
                       fmt::format("target '{}' is {} m from radar '{}' at t = {} s: the model "
                                   "needs 1 m to 1e7 m",
                                   target.name, range, radar.name, r.time_s));
    }
    check_measured_range(path, config, truth, r, (1.0 + radar.biases[2]) * range + radar.biases[0]);
  }
}

// The plots of replayed targets, measurable; a target nothing reports in the
// run (its lifetime or trace outside it, or never in coverage without a
// reference) is a mistake in the config.
void check_reported(const std::string& path, const GeneralConfig& config, std::size_t s,
                    const model::RegistrationSetup& truth,
                    const std::vector<model::SiteFrame>& sites,
                    std::span<const model::Report> full) {
  for (const model::Report& r : full) {
    const int i = truth.radar_of(r.sensor);
    if (i < 0 || !truth.targets[static_cast<std::size_t>(r.target)].replay) continue;
    const model::RadarSetup& radar = truth.radars[static_cast<std::size_t>(i)];
    replayed_slant_range(path, config, s, truth, sites[static_cast<std::size_t>(i)], r,
                         r.time_s - radar.biases[3]);
    check_measured_range(path, config, truth, r, r.value[0]);
  }
  std::vector<char> reported(truth.targets.size(), 0);
  for (const model::Report& r : full) reported[static_cast<std::size_t>(r.target)] = 1;
  for (std::size_t j = 0; j < truth.targets.size(); ++j) {
    if (reported[j] != 0) continue;
    throw InputError(path, config.scenarios[s].line, fmt::format("scenario[{}].target[{}]", s, j),
                     fmt::format("target '{}' has no report in [0, {}] s: its lifetime{} lies "
                                 "outside the run, or no radar sees it and no reference reports it",
                                 truth.targets[j].name, config.duration_s,
                                 truth.targets[j].replay ? " (its trace's times)" : ""));
  }
}

// Each estimator applies to the scenario: the paper's only where their model holds.
void check_estimators(const std::string& path, const GeneralConfig& config, std::size_t s,
                      const model::RegistrationSetup& truth, std::span<const model::Report> full) {
  for (std::size_t e = 0; e < config.estimators.size(); ++e) {
    const GeneralEstimatorSpec& spec = config.estimators[e];
    std::string why;
    if (spec.paired) {
      PaperPairs pairs;
      why = paper_pairs(truth, full, pairs);
      if (!why.empty()) why = fmt::format("needs the paper's case (DESIGN 8): {}", why);
    } else if (const auto unsupported = spec.estimator.entry->unsupported) {
      why = unsupported(spec.flat_earth ? est::flat_earth_setup(truth) : truth);
      if (!why.empty()) why = fmt::format("does not apply: {}", why);
    }
    if (!why.empty()) {
      throw InputError(path, spec.line, fmt::format("estimator[{}].kind", e),
                       fmt::format("'{}' {} (scenario '{}')", spec.estimator.kind(), why,
                                   config.scenarios[s].name));
    }
  }
}

// DESIGN G5 at the last evaluation (the duration: the whole schedule): a
// radar that reports late is observable there, and its earlier evaluations
// have no value.
void check_observable(const std::string& path, const GeneralConfig& config, std::size_t s,
                      const model::RegistrationSetup& truth, std::span<const model::Report> full) {
  const double last = config.evaluation_time(config.evaluations());
  const model::Segmentation linear = model::linearized_truth(truth, full);  // T6
  int radar = 0;
  const std::string problem = observability_problem(linear.setup, linear.reports, radar);
  if (problem.empty()) return;
  const std::string text = fmt::format("{} (scenario '{}', last estimate at t = {} s)", problem,
                                       config.scenarios[s].name, last);
  if (radar < 0) {
    throw InputError(path, config.scenarios[s].line, fmt::format("scenario[{}].target", s), text);
  }
  throw InputError(path, config.estimate_lines[static_cast<std::size_t>(radar)],
                   fmt::format("radar[{}].estimate", radar), text);
}

void check_scenario(const std::string& path, GeneralConfig& config, std::size_t s,
                    bool keep_schedule) {
  const model::RegistrationSetup truth = config.truth(s);
  std::vector<model::SiteFrame> sites;
  if (truth.world.earth) {
    for (const model::RadarSetup& radar : truth.radars) sites.emplace_back(radar.site);
    check_earth_heights(path, config, s, truth);
  }
  check_tracks(path, config, s, truth, sites);
  // A wrong address (DESIGN D6) names another target.
  for (std::size_t l = 0; l < truth.references.size(); ++l) {
    if (truth.references[l].outlier_fraction > 0.0 && truth.targets.size() < 2) {
      throw InputError(path, config.reference_lines[l], fmt::format("reference[{}].outlier_fraction", l),
                       fmt::format("a fix with a wrong address names another target: scenario "
                                   "'{}' has one",
                                   config.scenarios[s].name));
    }
  }
  auto full = sim::report_schedule(truth, config.duration_s);
  check_reported(path, config, s, truth, sites, full);
  check_estimators(path, config, s, truth, full);
  check_observable(path, config, s, truth, full);
  if (keep_schedule) {
    config.scenarios[s].schedule =
        std::make_shared<const std::vector<model::Report>>(std::move(full));
  }
}

GeneralConfig load_general_table(const std::string& path, const toml::table& root,
                                 bool keep_schedules) {
  GeneralConfig config;
  config.path = path;
  TableReader top(path, root, "");
  for (const char* key : {"run", "world", "radar", "reference", "scenario", "estimator", "sweep"}) {
    top.find(key);
  }
  if (root.get("gps")) top.fail("gps", "[gps] belongs to the paper form; use [[reference]] here");
  top.finish();

  read_run(path, root, config);
  config.world = read_world(path, root);
  std::set<std::string> sensors;
  Sources sources;
  read_radars(path, root, config, sensors, sources);
  read_references(path, root, config, sensors, sources);
  read_scenarios(path, root, config);
  read_estimators(path, root, config);
  check_report_counts(path, config);
  // DESIGN G5 before any trial, on the reports up to the last evaluation
  // (information only grows until then).
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    check_scenario(path, config, s, keep_schedules);
  }
  return config;
}

}  // namespace

}  // namespace biasreg::app
