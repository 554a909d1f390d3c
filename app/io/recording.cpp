// DESIGN D4, D5.
#include "app/io/recording.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <numbers>
#include <set>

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
  // Every sensor and target must say who it is in the recording.
  std::map<std::pair<int, int>, int> radars, references;
  for (std::size_t i = 0; i < setup.radars.size(); ++i) {
    const model::SourceId& s = setup.radars[i].source;
    if (!s.given()) {
      throw InputError(sensors_path, 0, fmt::format("radar[{}].sac_sic", i),
                       fmt::format("radar '{}' needs its sac_sic in the sensors file to be found "
                                   "in a recording",
                                   setup.radars[i].name));
    }
    radars[{s.sac, s.sic}] = static_cast<int>(i);
  }
  for (std::size_t l = 0; l < setup.references.size(); ++l) {
    const model::SourceId& s = setup.references[l].source;
    if (!s.given()) {
      throw InputError(sensors_path, 0, fmt::format("reference[{}].sac_sic", l),
                       fmt::format("reference '{}' needs its sac_sic in the sensors file to be "
                                   "found in a recording",
                                   setup.references[l].name));
    }
    references[{s.sac, s.sic}] = static_cast<int>(l);
  }
  std::map<std::uint32_t, int> targets;
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    if (setup.targets[j].address < 0) {
      throw InputError(sensors_path, 0, fmt::format("target[{}].address", j),
                       fmt::format("target '{}' needs its address in the sensors file to be "
                                   "found in a recording",
                                   setup.targets[j].name));
    }
    targets[static_cast<std::uint32_t>(setup.targets[j].address)] = static_cast<int>(j);
  }
  std::map<std::pair<int, int>, int> by_nacp;  // (reference, NACp) -> its own reference
  const model::EarthFrame frame = setup.world.frame();
  constexpr double kNauticalMile = 1852.0, kFoot = 0.3048;
  constexpr double kDegree = std::numbers::pi / 180.0;
  struct Stamped {
    double time_s;
    int radar;      // or -1
    int reference;  // or -1
    int target;
    Eigen::Vector3d value;
  };
  std::vector<Stamped> stamped;
  std::vector<long> radar_plots(setup.radars.size(), 0);
  std::set<std::pair<int, int>> seen;  // the SAC/SICs of the plots
  Unwrap unwrap;
  for_each_report_run(
      path,
      [&](std::span<const asterix::TargetReport> run) {
        for (const asterix::TargetReport& r : run) {
          const bool plot = r.category == 48;
          ++(plot ? association.plots : association.fixes);
          if (plot) seen.insert({r.sac, r.sic});
          const auto& sources = plot ? radars : references;
          const auto source = sources.find({r.sac, r.sic});
          if (source == sources.end()) {
            ++association.unknown_source;
            continue;
          }
          if (!r.time_of_day_s) {
            ++association.without_time;
            continue;
          }
          if (!r.aircraft_address) {
            ++association.without_address;
            continue;
          }
          const auto target = targets.find(*r.aircraft_address);
          if (target == targets.end()) {
            ++association.unknown_address;
            continue;
          }
          Stamped s{0.0, -1, -1, target->second, Eigen::Vector3d::Zero()};
          if (plot) {
            const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(source->second)];
            if (!r.range_nm) {
              ++association.without_position;
              continue;
            }
            if (radar.reports_altitude && !r.flight_level) {
              ++association.without_altitude;
              continue;
            }
            s.radar = source->second;
            ++radar_plots[static_cast<std::size_t>(s.radar)];
            s.value << *r.range_nm * kNauticalMile, *r.azimuth_deg * kDegree,
                r.flight_level.value_or(0.0) * 100.0 * kFoot;
            ++association.used_plots;
          } else {
            if (!r.lat_deg) {
              ++association.without_position;
              continue;
            }
            if (!r.geometric_height_ft) {
              ++association.without_height;
              continue;
            }
            int reference = source->second;
            if (r.nacp) {
              const std::optional<double> sigma = asterix::sigma_of_nacp(*r.nacp);
              if (!sigma) {
                ++association.without_sigma;
                continue;
              }
              const auto [at, fresh] = by_nacp.emplace(std::pair{reference, *r.nacp},
                                                        static_cast<int>(setup.references.size()));
              if (fresh) {
                model::ReferenceSetup own = setup.references[static_cast<std::size_t>(reference)];
                own.name = fmt::format("{}/nacp{}", own.name, *r.nacp);
                own.sigma_m = *sigma;
                own.targets.clear();
                setup.references.push_back(std::move(own));
              }
              reference = at->second;
            }
            s.reference = reference;
            s.value << frame.plane_of(*r.lat_deg, *r.lon_deg), *r.geometric_height_ft * kFoot;
            ++association.used_fixes;
          }
          s.time_s = unwrap(*r.time_of_day_s, association.midnights);
          stamped.push_back(s);
        }
      },
      counts);
  // A radar whose biases are sought needs plots: say which sources there were.
  std::string sources;
  for (const auto& [sac, sic] : seen) {
    sources += (sources.empty() ? "" : ", ") +
               (sac < 0 ? std::string("none") : fmt::format("{}/{}", sac, sic));
  }
  for (std::size_t i = 0; i < setup.radars.size(); ++i) {
    const model::RadarSetup& radar = setup.radars[i];
    bool estimated = false;
    for (bool e : radar.estimated) estimated = estimated || e;
    if (estimated && radar_plots[i] == 0) {
      throw InputError(
          sensors_path, 0, fmt::format("radar[{}].sac_sic", i),
          fmt::format("radar '{}' (SAC/SIC {}/{}) has no plot in {} of an aircraft the sensors "
                      "file lists ({} plots and {} fixes read; the plots' SAC/SICs: {}; {} of "
                      "an unknown address, {} without one)",
                      radar.name, radar.source.sac, radar.source.sic, path, association.plots,
                      association.fixes, sources.empty() ? "none" : sources,
                      association.unknown_address, association.without_address));
    }
  }
  std::vector<model::Report> reports;
  reports.reserve(stamped.size());
  double origin = 0.0;
  for (std::size_t k = 0; k < stamped.size(); ++k) {
    origin = k == 0 ? stamped[k].time_s : std::min(origin, stamped[k].time_s);
  }
  association.time_origin_s = std::fmod(origin, 86400.0);
  for (const Stamped& s : stamped) {
    model::Report report;
    report.time_s = s.time_s - origin;
    report.target = s.target;
    if (s.radar >= 0) {
      report.sensor = setup.radar_sensor(s.radar);
      const bool altitude = setup.radars[static_cast<std::size_t>(s.radar)].reports_altitude;
      report.value = altitude ? model::Measurement(s.value) : model::Measurement(s.value.head<2>());
    } else {
      report.sensor = setup.reference_sensor(s.reference);
      report.value = s.value;
    }
    reports.push_back(report);
  }
  return reports;
}

}  // namespace biasreg::app
