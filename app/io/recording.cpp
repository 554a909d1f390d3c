// DESIGN D4, D5.
#include "app/io/recording.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <utility>
#include <vector>

#include "app/io/input_error.hpp"

namespace biasreg::app {

namespace {

std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) {
    throw InputError(path, 0, "", "a directory, not a recording");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "", "cannot open the recording");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path, 0, "", "cannot read the recording");
  if (bytes.empty()) throw InputError(path, 0, "", "the file is empty");
  return bytes;
}

// Decodes `data` in runs of about a megabyte of blocks (cut at block
// boundaries while the lengths hold; a damaged rest goes whole, for
// decode_blocks to count).
void decode_in_runs(std::span<const std::uint8_t> data, asterix::DecodeCounts& counts,
                    std::vector<asterix::TargetReport>& reports,
                    const std::function<void(std::span<const asterix::TargetReport>)>& run) {
  std::size_t at = 0;
  while (at < data.size()) {
    std::size_t end = at;
    while (end - at < (1u << 20) && data.size() - end >= 3) {
      const std::size_t length = (std::size_t{data[end + 1]} << 8) | data[end + 2];
      if (length < 3 || length > data.size() - end) {
        end = data.size();
        break;
      }
      end += length;
    }
    if (end == at) end = data.size();
    reports.clear();
    asterix::decode_blocks(data.subspan(at, end - at), reports, counts);
    run(reports);
    at = end;
  }
}

// A time of day (s) taken on across midnights: the day that puts it nearest
// the latest time so far.
class Unwrap {
 public:
  double operator()(double time_of_day, int& midnights) {
    if (!started_) {
      started_ = true;
      latest_ = time_of_day;
      return time_of_day;
    }
    const double day = std::nearbyint((latest_ - time_of_day) / 86400.0);
    const double t = time_of_day + 86400.0 * day;
    if (t > latest_) {
      if (std::floor(t / 86400.0) > std::floor(latest_ / 86400.0)) ++midnights;
      latest_ = t;
    }
    return t;
  }

 private:
  bool started_ = false;
  double latest_ = 0.0;
};

}  // namespace

std::string RecordingCounts::summary(const std::string& path, long reports) const {
  const asterix::DecodeCounts& c = decode;
  std::string s = fmt::format("{}: {} target reports", path, reports);
  if (capture) {
    s += fmt::format(
        "; {} packets, {} UDP datagrams ({} not ASTERIX), {} other packets, {} IP fragments, {} "
        "cut short",
        packets.packets, packets.udp_datagrams, other_datagrams, packets.other_packets,
        packets.fragments, packets.truncated);
  }
  for (const auto& [category, n] : c.records) s += fmt::format("; CAT{:03} records {}", category, n);
  for (const auto& [source, n] : c.records_by_source) {
    s += source.first < 0 ? fmt::format("; without SAC/SIC: {}", n)
                          : fmt::format("; SAC/SIC {}/{}: {}", source.first, source.second, n);
  }
  for (const auto& [category, n] : c.skipped_blocks) {
    s += fmt::format("; CAT{:03} blocks skipped {}", category, n);
  }
  s += fmt::format("; damaged blocks {}; dropped {} simulated, {} test", c.damaged_blocks,
                   c.dropped_simulated, c.dropped_test);
  if (c.trailing_bytes > 0) s += fmt::format("; {} bytes after the last whole block", c.trailing_bytes);
  return s;
}

bool is_recording(const std::string& path) {
  const std::string extension = std::filesystem::path(path).extension().string();
  if (extension == ".ast" || extension == ".raw" || extension == ".pcap" || extension == ".pcapng") {
    return true;
  }
  std::error_code error;
  if (extension == ".csv" || !std::filesystem::is_regular_file(path, error)) return false;
  std::ifstream in(path, std::ios::binary);  // a regular file: sniffing it loses nothing
  char head[9] = {};
  in.read(head, sizeof head);
  const std::string text(head, static_cast<std::size_t>(in.gcount()));
  const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(head),
                                            static_cast<std::size_t>(in.gcount()));
  if (is_capture(bytes)) return true;
  const std::size_t start = text.rfind("\xEF\xBB\xBF", 0) == 0 ? 3 : 0;  // a UTF-8 BOM
  return !text.empty() && text.compare(start, 6, "time_s") != 0;
}

void for_each_report_run(const std::string& path,
                         const std::function<void(std::span<const asterix::TargetReport>)>& run,
                         RecordingCounts& counts) {
  std::vector<asterix::TargetReport> reports;
  std::vector<std::uint8_t> bytes = read_bytes(path);
  counts.capture = is_capture(bytes);
  if (!counts.capture) {
    decode_in_runs(bytes, counts.decode, reports, run);
    return;
  }
  for_each_udp_datagram(
      path, bytes,
      [&](std::span<const std::uint8_t> datagram) {
        if (asterix::is_block_stream(datagram)) {
          decode_in_runs(datagram, counts.decode, reports, run);
        } else {
          ++counts.other_datagrams;
        }
      },
      counts.packets);
}

namespace {

constexpr double kNauticalMile = 1852.0, kFoot = 0.3048;
constexpr double kDegree = std::numbers::pi / 180.0;

// DESIGN D5, one report at a time: each plot and fix associated by its
// source and address with a sensor and a target of the setup, or counted
// where it is dropped.
class Associator {
 public:
  Associator(const std::string& sensors_path, model::RegistrationSetup& setup,
             Association& association)
      : setup_(setup), association_(association), frame_(setup.world.frame()),
        radar_plots_(setup.radars.size(), 0) {
    map_sources(sensors_path);
  }

  void take(const asterix::TargetReport& r) {
    Stamped s{0.0, -1, -1, -1, Eigen::Vector3d::Zero()};
    if (associate(r, s)) stamped_.push_back(s);
  }

  // A radar whose biases are sought needs plots: say which sources there were.
  void check_plots(const std::string& path, const std::string& sensors_path) const {
    std::string sources;
    for (const auto& [sac, sic] : seen_) {
      sources += (sources.empty() ? "" : ", ") +
                 (sac < 0 ? std::string("none") : fmt::format("{}/{}", sac, sic));
    }
    for (std::size_t i = 0; i < setup_.radars.size(); ++i) {
      const model::RadarSetup& radar = setup_.radars[i];
      const bool estimated =
          std::any_of(radar.estimated.begin(), radar.estimated.end(), [](bool e) { return e; });
      if (!estimated || radar_plots_[i] > 0) continue;
      throw InputError(
          sensors_path, 0, fmt::format("radar[{}].sac_sic", i),
          fmt::format("radar '{}' (SAC/SIC {}/{}) has no plot in {} of an aircraft the sensors "
                      "file lists ({} plots and {} fixes read; the plots' SAC/SICs: {}; {} of "
                      "an unknown address, {} without one)",
                      radar.name, radar.source.sac, radar.source.sic, path, association_.plots,
                      association_.fixes, sources.empty() ? "none" : sources,
                      association_.unknown_address, association_.without_address));
    }
  }

  // The reports, stamped from the first one's time.
  std::vector<model::Report> reports() const {
    std::vector<model::Report> reports;
    reports.reserve(stamped_.size());
    double origin = 0.0;
    for (std::size_t k = 0; k < stamped_.size(); ++k) {
      origin = k == 0 ? stamped_[k].time_s : std::min(origin, stamped_[k].time_s);
    }
    association_.time_origin_s = std::fmod(origin, 86400.0);
    for (const Stamped& s : stamped_) {
      model::Report report;
      report.time_s = s.time_s - origin;
      report.target = s.target;
      if (s.radar >= 0) {
        report.sensor = setup_.radar_sensor(s.radar);
        const bool altitude = setup_.radars[static_cast<std::size_t>(s.radar)].reports_altitude;
        report.value =
            altitude ? model::Measurement(s.value) : model::Measurement(s.value.head<2>());
      } else {
        report.sensor = setup_.reference_sensor(s.reference);
        report.value = s.value;
      }
      reports.push_back(report);
    }
    return reports;
  }

 private:
  struct Stamped {
    double time_s;
    int radar;      // or -1
    int reference;  // or -1
    int target;
    Eigen::Vector3d value;
  };

  // Counts a report dropped.
  static bool drop(long& count) {
    ++count;
    return false;
  }

  bool associate(const asterix::TargetReport& r, Stamped& s) {
    const bool plot = r.category == 48;
    ++(plot ? association_.plots : association_.fixes);
    if (plot) seen_.insert({r.sac, r.sic});
    const auto& sources = plot ? radars_ : references_;
    const auto source = sources.find({r.sac, r.sic});
    if (source == sources.end()) return drop(association_.unknown_source);
    if (!r.time_of_day_s) return drop(association_.without_time);
    if (!r.aircraft_address) return drop(association_.without_address);
    const auto target = targets_.find(*r.aircraft_address);
    if (target == targets_.end()) return drop(association_.unknown_address);
    s.target = target->second;
    if (!(plot ? take_plot(r, source->second, s) : take_fix(r, source->second, s))) return false;
    s.time_s = unwrap_(*r.time_of_day_s, association_.midnights);
    return true;
  }

  // Every sensor and target must say who it is in the recording.
  void map_sources(const std::string& sensors_path) {
    auto source_of = [&](const model::SourceId& s, const char* kind, std::size_t i,
                         const std::string& name) {
      if (!s.given()) {
        throw InputError(sensors_path, 0, fmt::format("{}[{}].sac_sic", kind, i),
                         fmt::format("{} '{}' needs its sac_sic in the sensors file to be "
                                     "found in a recording",
                                     kind, name));
      }
      return std::pair{s.sac, s.sic};
    };
    for (std::size_t i = 0; i < setup_.radars.size(); ++i) {
      radars_[source_of(setup_.radars[i].source, "radar", i, setup_.radars[i].name)] =
          static_cast<int>(i);
    }
    for (std::size_t l = 0; l < setup_.references.size(); ++l) {
      references_[source_of(setup_.references[l].source, "reference", l,
                            setup_.references[l].name)] = static_cast<int>(l);
    }
    for (std::size_t j = 0; j < setup_.targets.size(); ++j) {
      if (setup_.targets[j].address < 0) {
        throw InputError(sensors_path, 0, fmt::format("target[{}].address", j),
                         fmt::format("target '{}' needs its address in the sensors file to be "
                                     "found in a recording",
                                     setup_.targets[j].name));
      }
      targets_[static_cast<std::uint32_t>(setup_.targets[j].address)] = static_cast<int>(j);
    }
  }

  // A plot: slant range, azimuth and an SSR's flight level as its altitude.
  bool take_plot(const asterix::TargetReport& r, int radar, Stamped& s) {
    if (!r.range_nm) return drop(association_.without_position);
    if (setup_.radars[static_cast<std::size_t>(radar)].reports_altitude && !r.flight_level) {
      return drop(association_.without_altitude);
    }
    s.radar = radar;
    ++radar_plots_[static_cast<std::size_t>(radar)];
    s.value << *r.range_nm * kNauticalMile, *r.azimuth_deg * kDegree,
        r.flight_level.value_or(0.0) * 100.0 * kFoot;
    ++association_.used_plots;
    return true;
  }

  // A fix: its point on the centre's plane and its geometric height, from
  // the reference of its NACp (D3).
  bool take_fix(const asterix::TargetReport& r, int reference, Stamped& s) {
    if (!r.lat_deg) return drop(association_.without_position);
    if (!r.geometric_height_ft) return drop(association_.without_height);
    if (r.nacp) {
      const std::optional<double> sigma = asterix::sigma_of_nacp(*r.nacp);
      if (!sigma) return drop(association_.without_sigma);
      reference = reference_of_nacp(reference, *r.nacp, *sigma);
    }
    s.reference = reference;
    s.value << frame_.plane_of(*r.lat_deg, *r.lon_deg), *r.geometric_height_ft * kFoot;
    ++association_.used_fixes;
    return true;
  }

  // The reference's fixes of one NACp: a reference of their own, `NAME/nacpN`.
  int reference_of_nacp(int reference, int nacp, double sigma_m) {
    const auto [at, fresh] = by_nacp_.emplace(std::pair{reference, nacp},
                                              static_cast<int>(setup_.references.size()));
    if (fresh) {
      model::ReferenceSetup own = setup_.references[static_cast<std::size_t>(reference)];
      own.name = fmt::format("{}/nacp{}", own.name, nacp);
      own.sigma_m = sigma_m;
      own.targets.clear();
      setup_.references.push_back(std::move(own));
    }
    return at->second;
  }

  model::RegistrationSetup& setup_;
  Association& association_;
  model::EarthFrame frame_;
  std::map<std::pair<int, int>, int> radars_, references_;  // SAC/SIC -> sensor
  std::map<std::uint32_t, int> targets_;                    // address -> target
  std::map<std::pair<int, int>, int> by_nacp_;  // (reference, NACp) -> its own reference
  std::vector<long> radar_plots_;
  std::set<std::pair<int, int>> seen_;  // the SAC/SICs of the plots
  Unwrap unwrap_;
  std::vector<Stamped> stamped_;
};

}  // namespace

std::vector<model::Report> read_recording_reports(const std::string& path,
                                                  const std::string& sensors_path,
                                                  model::RegistrationSetup& setup,
                                                  Association& association,
                                                  RecordingCounts& counts) {
  if (!setup.world.earth) {
    throw InputError(sensors_path, 0, "world.frame",
                     fmt::format("{} is an ASTERIX recording, which is on the earth: the sensors "
                                 "file needs [world] frame = \"wgs84\"",
                                 path));
  }
  Associator associator(sensors_path, setup, association);
  for_each_report_run(
      path,
      [&](std::span<const asterix::TargetReport> run) {
        for (const asterix::TargetReport& r : run) associator.take(r);
      },
      counts);
  associator.check_plots(path, sensors_path);
  return associator.reports();
}

}  // namespace biasreg::app
