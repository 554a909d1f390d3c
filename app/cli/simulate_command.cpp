#include "app/cli/simulate_command.hpp"

#include <fmt/format.h>

#include <algorithm>

#include <cmath>
#include <iterator>
#include <nlohmann/json.hpp>
#include <set>
#include <vector>

#include "app/config/general_config.hpp"
#include "app/io/asterix.hpp"
#include "app/io/input_error.hpp"
#include "app/io/report_csv.hpp"
#include "app/io/staged_directory.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::app {
namespace {

constexpr double kDegree = 3.14159265358979323846 / 180.0;

// Shortest round-trip text of a double.
std::string num(double x) { return fmt::format("{}", x); }
// A CSV row's room, about: the tables are reserved whole, not grown.
constexpr std::size_t kRowBytes = 96;
// The same as a TOML float (a bare "1" would be an integer).
std::string toml_float(double x) {
  std::string text = num(x);
  if (text.find_first_of(".eEn") == std::string::npos) text += ".0";
  return text;
}
// An angle kept in radians, in degrees as a config gives it: 15 digits, so
// that 0.06 deg comes back as 0.06 (the radians' round trip ends in ...99),
// and read again it is the same radians.
std::string toml_degrees(double radians) {
  const double degrees = radians / kDegree;
  std::string text = fmt::format("{:.15g}", degrees);
  if (std::stod(text) * kDegree != radians) text = num(degrees);  // 15 digits would change it
  if (text.find_first_of(".eEn") == std::string::npos) text += ".0";
  return text;
}

std::size_t scenario_index(const GeneralConfig& config, const std::optional<std::string>& name) {
  if (!name) return 0;
  std::string names;
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    if (config.scenarios[s].name == *name) return s;
    names += (s == 0 ? "" : ", ") + config.scenarios[s].name;
  }
  throw InputError("command line", 0, "--scenario",
                   fmt::format("unknown scenario '{}' (the config has {})", *name, names));
}

// An azimuth in radians as degrees in [0, 360).
double azimuth_degrees(double radians) {
  double degrees = std::fmod(radians / kDegree, 360.0);
  if (degrees < 0.0) degrees += 360.0;
  return degrees >= 360.0 ? 0.0 : degrees;
}

// DESIGN A3, A4: radar rows (slant range, azimuth, an SSR's altitude),
// reference rows (latitude, longitude, height of the fix).
std::string earth_reports_csv(const model::RegistrationSetup& truth,
                              const std::vector<model::Report>& reports) {
  const model::EarthFrame frame = truth.world.frame();
  std::string csv = std::string(kEarthReportHeader) + "\n";
  csv.reserve(reports.size() * kRowBytes);
  auto out = std::back_inserter(csv);
  for (const model::Report& r : reports) {
    const std::string& target = truth.targets[static_cast<std::size_t>(r.target)].name;
    const std::string& sensor = truth.sensor_name(r.sensor);
    if (truth.radar_of(r.sensor) >= 0) {
      const double azimuth = azimuth_degrees(r.value[1]);
      if (r.value.size() > 2) {
        fmt::format_to(out, "{},{},{},{},{},{},,,\n", r.time_s, sensor, target, r.value[0],
                       azimuth, r.value[2]);
      } else {
        fmt::format_to(out, "{},{},{},{},{},,,,\n", r.time_s, sensor, target, r.value[0],
                       azimuth);
      }
    } else {
      const model::Geodetic g = frame.geodetic_at(r.value.head<2>(), r.value[2]);
      fmt::format_to(out, "{},{},{},,,,{},{},{}\n", r.time_s, sensor, target, g.lat_deg,
                     g.lon_deg, g.height_m);
    }
  }
  return csv;
}

std::string reports_csv(const model::RegistrationSetup& truth,
                        const std::vector<model::Report>& reports) {
  if (truth.world.earth) return earth_reports_csv(truth, reports);
  std::string csv = std::string(kReportHeader) + "\n";
  csv.reserve(reports.size() * kRowBytes);
  auto out = std::back_inserter(csv);
  for (const model::Report& r : reports) {
    const std::string& sensor = truth.sensor_name(r.sensor);
    const std::string& target = truth.targets[static_cast<std::size_t>(r.target)].name;
    if (truth.radar_of(r.sensor) >= 0) {
      fmt::format_to(out, "{},{},{},{},{},,\n", r.time_s, sensor, target, r.value[0], r.value[1]);
    } else {
      fmt::format_to(out, "{},{},{},,,{},{}\n", r.time_s, sensor, target, r.value[0], r.value[1]);
    }
  }
  return csv;
}

// Every sensor's SAC/SIC and every target's address: the config's, else
// SAC 0 with the next SIC no sensor has, and a 24-bit hash of the name
// (FNV-1a) moved on past any address taken.
model::RegistrationSetup with_recording_identities(model::RegistrationSetup setup) {
  std::set<std::pair<int, int>> sources;
  for (const model::RadarSetup& r : setup.radars) {
    if (r.source.given()) sources.insert({r.source.sac, r.source.sic});
  }
  for (const model::ReferenceSetup& l : setup.references) {
    if (l.source.given()) sources.insert({l.source.sac, l.source.sic});
  }
  int sic = 1;
  const auto next = [&] {
    while (sources.count({0, sic})) ++sic;
    sources.insert({0, sic});
    return model::SourceId{0, sic};
  };
  for (model::RadarSetup& r : setup.radars) {
    if (!r.source.given()) r.source = next();
  }
  for (model::ReferenceSetup& l : setup.references) {
    if (!l.source.given()) l.source = next();
  }
  std::set<std::int32_t> addresses;
  for (const model::TargetSetup& t : setup.targets) {
    if (t.address >= 0) addresses.insert(t.address);
  }
  for (model::TargetSetup& t : setup.targets) {
    if (t.address >= 0) continue;
    std::uint32_t hash = 2166136261u;
    for (const char c : t.name) hash = (hash ^ static_cast<unsigned char>(c)) * 16777619u;
    auto address = static_cast<std::int32_t>(hash & 0xFFFFFFu);
    while (address == 0 || addresses.count(address)) address = (address + 1) & 0xFFFFFF;
    addresses.insert(address);
    t.address = address;
  }
  return setup;
}

// DESIGN D: the reports as CAT048 plots (slant range in NM, azimuth, an
// SSR's altitude as its flight level, the address for an SSR, the target's
// number as the track number) and CAT021 fixes (position, geometric height
// in feet, the address, NACp).
std::vector<std::uint8_t> recording_ast(const model::RegistrationSetup& truth,
                                        const std::vector<model::Report>& reports,
                                        long long trial) {
  // What the items can hold: I048/040's 256 NM, I048/090's 14-bit flight
  // level, I021/140's 16-bit height; beyond, the trial is refused, never
  // saturated.
  const auto refuse = [&](const model::Report& r, const std::string& what) {
    throw InputError("command line", 0, "--format",
                     fmt::format("trial {}: the report of '{}' on '{}' at t = {} s {}: an ASTERIX "
                                 "recording cannot hold it",
                                 trial, truth.sensor_name(r.sensor),
                                 truth.targets[static_cast<std::size_t>(r.target)].name, r.time_s,
                                 what));
  };
  constexpr double kNauticalMile = 1852.0, kFoot = 0.3048;
  const model::EarthFrame frame = truth.world.frame();
  asterix::BlockWriter writer;
  for (const model::Report& r : reports) {
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
    asterix::TargetReport plot;
    plot.time_of_day_s = r.time_s;
    const int radar = truth.radar_of(r.sensor);
    if (radar >= 0) {
      const model::RadarSetup& setup = truth.radars[static_cast<std::size_t>(radar)];
      plot.category = 48;
      plot.sac = setup.source.sac;
      plot.sic = setup.source.sic;
      plot.range_nm = r.value[0] / kNauticalMile;
      if (*plot.range_nm * 256.0 >= 65535.5) {
        refuse(r, fmt::format("is {} NM out, beyond I048/040's 256 NM", *plot.range_nm));
      }
      plot.azimuth_deg = azimuth_degrees(r.value[1]);
      plot.track_number = r.target + 1;
      if (setup.reports_altitude) {
        plot.flight_level = r.value[2] / kFoot / 100.0;
        if (!(*plot.flight_level >= -2048.0 && *plot.flight_level < 2047.875)) {
          refuse(r, fmt::format("is at FL {}, beyond I048/090's FL -2048 to 2047.75",
                                *plot.flight_level));
        }
        plot.aircraft_address = static_cast<std::uint32_t>(target.address);
      }
    } else {
      const model::ReferenceSetup& setup =
          truth.references[static_cast<std::size_t>(truth.reference_of(r.sensor))];
      const model::Geodetic g = frame.geodetic_at(r.value.head<2>(), r.value[2]);
      plot.category = 21;
      plot.sac = setup.source.sac;
      plot.sic = setup.source.sic;
      plot.lat_deg = g.lat_deg;
      plot.lon_deg = g.lon_deg;
      plot.geometric_height_ft = g.height_m / kFoot;
      if (!(std::abs(*plot.geometric_height_ft) < 32767.0 * 6.25)) {
        refuse(r, fmt::format("is {} ft up, beyond I021/140's 204793 ft",
                              *plot.geometric_height_ft));
      }
      plot.aircraft_address = static_cast<std::uint32_t>(target.address);
      plot.nacp = asterix::nacp_of_sigma(setup.sigma_m);
    }
    writer.add(plot);
  }
  return writer.finish();
}

std::string truth_csv(const model::RegistrationSetup& truth,
                      const std::vector<model::Report>& reports) {
  const bool earth = truth.world.earth;
  const model::EarthFrame frame = truth.world.frame();
  std::string csv = earth ? "time_s,sensor,target,lat_deg,lon_deg,height_m\n"
                          : "time_s,sensor,target,x_m,y_m\n";
  csv.reserve(reports.size() * kRowBytes);
  auto out = std::back_inserter(csv);
  for (const model::Report& r : reports) {
    const int radar = truth.radar_of(r.sensor);
    const double tau =
        radar >= 0 ? truth.radars[static_cast<std::size_t>(radar)]
                         .biases[static_cast<int>(model::BiasKind::time_bias)]
                   : 0.0;
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(r.target)];
    const std::string& sensor = truth.sensor_name(r.sensor);
    const double t = r.time_s - tau;
    if (earth && target.replay) {  // T6: the recorded point itself
      Eigen::Vector3d position, velocity;
      target.replay->state(t, position, velocity);
      const model::Geodetic g = model::geodetic_of(position);
      fmt::format_to(out, "{},{},{},{},{},{}\n", r.time_s, sensor, target.name, g.lat_deg,
                     g.lon_deg, g.height_m);
      continue;
    }
    const model::TruthMotion m = model::truth_motion(truth.world, target, t);  // T6
    const Eigen::Vector2d p = model::motion_position(m.kind, m.theta, t);
    if (earth) {  // DESIGN A2: the track's point at the height h0 + climb t
      const int n = model::parameter_count(m.kind);
      const double climb = m.kind == model::MotionKind::stationary ? 0.0 : m.theta[n + 1];
      const model::Geodetic g = frame.geodetic_at(p, m.theta[n] + climb * t);
      fmt::format_to(out, "{},{},{},{},{},{}\n", r.time_s, sensor, target.name, g.lat_deg,
                     g.lon_deg, g.height_m);
      continue;
    }
    fmt::format_to(out, "{},{},{},{},{}\n", r.time_s, sensor, target.name, p.x(), p.y());
  }
  return csv;
}

// What the estimators are told (model::known_to_estimators), as SENSORS.toml.
std::string sensors_toml(const GeneralConfig& config, const model::RegistrationSetup& truth,
                         const std::string& scenario) {
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  std::string path = config.path;  // in a comment: no line break may end it
  for (char& c : path) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  }
  std::string text = fmt::format(
      "# The sensors of {}, scenario '{}', as `biasreg estimate --config` reads them\n"
      "# (written by `biasreg simulate`): the estimated biases' true values are left out.\n",
      path, scenario);
  const bool earth = known.world.earth;
  if (earth) {
    text += fmt::format("\n[world]\nframe = \"wgs84\"\ncentre_deg = [{}, {}]\n",
                        toml_float(known.world.centre_lat_deg),
                        toml_float(known.world.centre_lon_deg));
  }
  for (const model::RadarSetup& r : known.radars) {
    text += fmt::format("\n[[radar]]\nname = \"{}\"\n", r.name);
    if (earth) {
      text += fmt::format(
          "kind = \"{}\"\nsite_deg = [{}, {}]\nheight_m = {}\nscan_period_s = {}\n"
          "sigma_range_m = {}\nsigma_azimuth_deg = {}\n",
          r.reports_altitude ? "ssr" : "psr", toml_float(r.site.lat_deg),
          toml_float(r.site.lon_deg), toml_float(r.site.height_m), toml_float(r.scan_period_s),
          toml_float(r.sigma_range_m), toml_degrees(r.sigma_bearing_rad));
      if (r.reports_altitude) {
        text += fmt::format("sigma_altitude_m = {}\n", toml_float(r.sigma_altitude_m));
      }
    } else {
      text += fmt::format("site_m = [{}, {}]\nscan_period_s = {}\n", toml_float(r.site_m.x()),
                          toml_float(r.site_m.y()), toml_float(r.scan_period_s));
      text += fmt::format("sigma_range_m = {}\nsigma_bearing_rad = {}\n",
                          toml_float(r.sigma_range_m), toml_float(r.sigma_bearing_rad));
    }
    std::string estimate;
    for (const model::BiasKindInfo& info : model::kBiasTable) {
      const auto k = static_cast<std::size_t>(info.kind);
      const double value = r.biases[static_cast<int>(k)];
      if (r.estimated[k]) {
        estimate += fmt::format("{}\"{}\"", estimate.empty() ? "" : ", ",
                                model::bias_name(info.kind, earth));
      } else if (value != 0.0) {  // a known value
        text += earth ? fmt::format("{} = {}\n", info.earth_config_key,
                                    info.earth_config_to_si == 1.0
                                        ? toml_float(value)
                                        : toml_degrees(value))
                      : fmt::format("{} = {}\n", info.config_key, toml_float(value));
      }
    }
    text += fmt::format("estimate = [{}]\n", estimate);
    if (r.source.given()) text += fmt::format("sac_sic = [{}, {}]\n", r.source.sac, r.source.sic);
  }
  for (const model::ReferenceSetup& l : known.references) {
    text += fmt::format("\n[[reference]]\nname = \"{}\"\nsigma_m = {}\n", l.name,
                        toml_float(l.sigma_m));
    if (earth) text += fmt::format("sigma_height_m = {}\n", toml_float(l.sigma_height_m));
    if (l.source.given()) text += fmt::format("sac_sic = [{}, {}]\n", l.source.sac, l.source.sic);
  }
  for (const model::TargetSetup& t : known.targets) {
    text += fmt::format("\n[[target]]\nname = \"{}\"\nmotion = \"{}\"\n", t.name,
                        model::to_string(t.kind));
    if (t.address >= 0) text += fmt::format("address = \"{:06X}\"\n", t.address);
  }
  return text;
}

// The first drawn report `estimate --config` would refuse (a range drawn <= 0
// by a target near its radar with a wide sigma, say), as a message; empty
// when every report reads back.
std::string unreadable_report(const model::RegistrationSetup& truth,
                              const std::vector<model::Report>& reports, int& sensor,
                              bool& height) {
  for (const model::Report& r : reports) {
    sensor = r.sensor;
    height = false;
    const bool radar = truth.radar_of(r.sensor) >= 0;
    if (truth.world.earth) {
      // The heights recorded data may hold (report_csv.hpp): an SSR's
      // altitude, a fix's height.
      const bool heights = r.value.size() < 3 || (r.value[2] >= -2000.0 && r.value[2] <= 1e5);
      auto refused = [&](const char* what, double value, const char* limits) {
        return fmt::format("the report of '{}' on '{}' at t = {} s has a {} of {} m, which "
                           "recorded data may not hold (in {} m): a smaller sigma or a target "
                           "farther from the limits",
                           truth.sensor_name(r.sensor),
                           truth.targets[static_cast<std::size_t>(r.target)].name, r.time_s, what,
                           value, limits);
      };
      if (!heights) {
        height = true;
        return refused("height", r.value[2], "[-2000, 1e5]");
      }
      if (std::abs(r.time_s) > 1e9 || (radar && !(r.value[0] > 0.0 && r.value[0] <= 1e7))) {
        return refused("slant range", r.value[0], "(0, 1e7]");
      }
      continue;
    }
    const bool bad = std::abs(r.time_s) > 1e9 ||
                     (radar ? !(r.value[0] > 0.0) || r.value[0] > 1e7 || std::abs(r.value[1]) > 100.0
                            : std::abs(r.value[0]) > 1e7 || std::abs(r.value[1]) > 1e7);
    if (bad) {
      return fmt::format("the report of '{}' on '{}' at t = {} s is ({}, {}), which recorded data "
                         "may not hold (ranges in (0, 1e7] m, |bearings| <= 100 rad, |x|, |y| <= "
                         "1e7 m): a smaller sigma or a target farther from the radar",
                         truth.sensor_name(r.sensor),
                         truth.targets[static_cast<std::size_t>(r.target)].name, r.time_s,
                         r.value[0], r.value[1]);
    }
  }
  return {};
}

// A drawn value the reports cannot hold is refused, named at the sensor's
// noise, whose draw it is.
void check_readable(const GeneralConfig& config, const model::RegistrationSetup& truth,
                    const std::vector<model::Report>& reports, long trial) {
  int sensor = 0;
  bool height = false;
  const std::string why = unreadable_report(truth, reports, sensor, height);
  if (why.empty()) return;
  const int radar = truth.radar_of(sensor);
  const bool in_general_form = !config.step_moments;
  const long line =
      radar >= 0 && in_general_form ? config.estimate_lines[static_cast<std::size_t>(radar)]
      : radar < 0 && in_general_form
          ? config.reference_lines[static_cast<std::size_t>(truth.reference_of(sensor))]
          : 0;
  const char* sigma = radar >= 0 ? (height ? "sigma_altitude_m" : "sigma_range_m")
                                 : (height ? "sigma_height_m" : "sigma_m");
  const std::string field =
      !in_general_form ? (radar >= 0 ? "radar.sigma_range_m" : "gps.sigma_m")
      : radar >= 0     ? fmt::format("radar[{}].{}", radar, sigma)
                       : fmt::format("reference[{}].{}", truth.reference_of(sensor), sigma);
  throw InputError(config.path, line, field, fmt::format("trial {}: {}", trial, why));
}

// summary.json: what was drawn, and (T1-T3) each radar's plots in its
// coverage and how many it detected.
nlohmann::ordered_json summary_json(const SimulateRequest& request, const GeneralConfig& config,
                                    std::size_t s, const model::RegistrationSetup& truth,
                                    std::span<const model::Report> schedule,
                                    std::span<const model::Report> reports) {
  nlohmann::ordered_json summary;
  summary["config"] = config.path;
  summary["form"] = config.step_moments ? "paper" : "general";
  summary["seed"] = config.seed;
  summary["scenario"] = config.scenarios[s].name;
  summary["trial"] = request.trial;
  summary["duration_s"] = config.duration_s;
  summary["reports"] = reports.size();
  nlohmann::ordered_json radars = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < truth.radars.size(); ++i) {
    const int index = truth.radar_sensor(static_cast<int>(i));
    auto of_radar = [index](const model::Report& r) { return r.sensor == index; };
    radars.push_back(
        {{"name", truth.radars[i].name},
         {"plots_in_coverage", std::count_if(schedule.begin(), schedule.end(), of_radar)},
         {"plots_detected", std::count_if(reports.begin(), reports.end(), of_radar)},
         {"detection_probability", truth.radars[i].detection_probability}});
  }
  summary["radars"] = std::move(radars);
  summary["format"] = request.format;
  return summary;
}

}  // namespace

int run_simulate_command(const SimulateRequest& request) {
  if (request.trial < 0) {
    throw InputError("command line", 0, "--trial",
                     fmt::format("must be >= 0, found {}", request.trial));
  }
  if (request.format != "csv" && request.format != "asterix") {
    throw InputError("command line", 0, "--format",
                     fmt::format("unknown format '{}' (expected csv, asterix)", request.format));
  }
  const bool asterix = request.format == "asterix";
  const GeneralConfig config = load_run_config(request.config_path, true);
  if (asterix && !config.world.earth) {
    throw InputError("command line", 0, "--format",
                     "ASTERIX recordings are on the earth: the config needs [world] frame = "
                     "\"wgs84\"");
  }
  const std::size_t s = scenario_index(config, request.scenario);
  const std::filesystem::path target = checked_out_dir(request.out_dir, request.force);
  check_outside(target, request.out_dir, request.config_path, "the config");
  const model::RegistrationSetup truth =
      asterix ? with_recording_identities(config.truth(s)) : config.truth(s);
  // The schedule the load checked, when it kept it (the general form); the
  // recording's identities change no stamp.
  const std::shared_ptr<const std::vector<model::Report>> kept = config.scenarios[s].schedule;
  const std::vector<model::Report> made =
      kept ? std::vector<model::Report>{} : sim::report_schedule(truth, config.duration_s);
  const std::vector<model::Report>& schedule = kept ? *kept : made;
  const std::vector<model::Report> reports =
      sim::trial_reports(truth, schedule, config.seed, s, static_cast<std::uint64_t>(request.trial));
  check_readable(config, truth, reports, request.trial);
  const nlohmann::ordered_json summary =
      summary_json(request, config, s, truth, schedule, reports);
  // Refused before anything is written when an item cannot hold a report.
  const std::vector<std::uint8_t> recording =
      asterix ? recording_ast(truth, reports, request.trial) : std::vector<std::uint8_t>{};
  StagedDirectory staged(target);
  if (asterix) {
    write_text(staged.path() / "recording.ast", std::string(recording.begin(), recording.end()));
  } else {
    write_text(staged.path() / "reports.csv", reports_csv(truth, reports));
  }
  write_text(staged.path() / "truth.csv", truth_csv(truth, reports));
  write_text(staged.path() / "sensors.toml", sensors_toml(config, truth, config.scenarios[s].name));
  write_text(staged.path() / "summary.json", summary.dump(2) + "\n");
  return staged.commit() ? 0 : 1;
}

}  // namespace biasreg::app
