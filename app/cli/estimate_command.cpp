#include "app/cli/estimate_command.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <utility>

#include "app/config/general_config.hpp"
#include "app/config/observability.hpp"
#include "app/config/toml_path.hpp"
#include "app/io/input_error.hpp"
#include "app/io/provenance.hpp"
#include "app/io/observation_csv.hpp"
#include "app/io/recording.hpp"
#include "app/io/report_csv.hpp"
#include "app/io/staged_directory.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "estimators/flat_earth.hpp"
#include "estimators/registration_bound.hpp"
#include "estimators/trajectory_ml.hpp"

namespace biasreg::app {
namespace {

// DESIGN G8's test of a fit: its cost, degrees of freedom and threshold
// (null where there is nothing to test).
nlohmann::ordered_json fit_json(const est::FitTest& fit) {
  auto number = [](double x) {
    return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr);
  };
  nlohmann::ordered_json j;
  j["cost"] = number(fit.cost);
  j["degrees_of_freedom"] = fit.degrees_of_freedom;
  j["threshold"] = number(fit.threshold);
  return j;
}

// The paper's rows as its case of the general model (DESIGN 8, last point;
// app/config/run_config's general_form for configs): radar "radar" at the
// origin estimating its two offsets, a reference "gps" fixing the target at
// each of its stamps; row k is the radar's report 2k and the fix 2k + 1.
struct PaperCase {
  model::RegistrationSetup setup;
  std::vector<model::Report> reports;
};
PaperCase paper_case(std::span<const est::Observation> rows, const est::SensorNoise& noise) {
  PaperCase paper;
  model::RadarSetup radar;
  radar.name = "radar";
  radar.sigma_range_m = noise.sigma_range_m;
  radar.sigma_bearing_rad = noise.sigma_bearing_rad;
  paper.setup.radars.push_back(radar);
  paper.setup.references.push_back({"gps", 1.0, 0.0, noise.sigma_gps_m, {0}});
  paper.setup.targets.push_back({"target"});
  paper.reports.reserve(2 * rows.size());
  for (const est::Observation& row : rows) {
    model::Report r;
    r.time_s = row.time_s;
    r.target = 0;
    r.sensor = paper.setup.radar_sensor(0);
    r.value = Eigen::Vector2d(row.range_m, row.bearing_rad);
    paper.reports.push_back(r);
    r.sensor = paper.setup.reference_sensor(0);
    r.value = row.gps_m;
    paper.reports.push_back(std::move(r));
  }
  return paper;
}

// DESIGN 8, last point: a paper-model estimator on the radar's reports
// paired with the reference's fixes, its two biases the answer; refused
// (naming `what`) where the setup is not the paper's case.
est::RegistrationEstimate paired_estimate(const EstimatorSpec& spec,
                                          const model::RegistrationSetup& setup,
                                          std::span<const model::Report> reports,
                                          const std::string& what) {
  PaperPairs pairs;
  const std::string why = paper_pairs(setup, reports, pairs);
  if (!why.empty()) {
    throw InputError("command line", 0, "--estimator",
                     fmt::format("'{}' solves the paper model only: {} is not its case (it needs {})",
                                 spec.kind(), what, why));
  }
  const Eigen::Vector2d site = setup.radars[0].site_m;
  std::vector<est::Observation> observations;
  observations.reserve(pairs.pairs.size());
  for (const auto& [radar, fix] : pairs.pairs) {
    const model::Report& r = reports[radar];
    observations.push_back({r.time_s, r.value[0], r.value[1], reports[fix].value - site});
  }
  const est::SensorNoise noise{setup.radars[0].sigma_range_m, setup.radars[0].sigma_bearing_rad,
                               pairs.sigma_reference_m};
  const est::BiasEstimate b = estimate_batch(spec, observations, noise);
  est::RegistrationEstimate r;
  r.x = b.bias;
  r.bias_covariance = b.covariance;
  r.summary.status = b.status;
  r.summary.iterations = b.iterations;
  r.summary.final_cost = b.final_cost;
  r.summary.fit = b.fit;
  return r;
}

}  // namespace

std::string estimate_document(const EstimateRequest& request) {
  return estimate_document(request, read_observations(request.input_path));
}

std::string estimate_document(const EstimateRequest& request,
                              std::span<const est::Observation> rows) {
  // The shorthand of the general form's paired estimate (DESIGN 8, last point).
  const PaperCase paper = paper_case(rows, request.noise);
  const est::RegistrationEstimate r =
      paired_estimate(request.estimator, paper.setup, paper.reports, "the paper's rows");
  if (!r.x.allFinite() || !r.bias_covariance.allFinite() ||
      !std::isfinite(r.summary.final_cost)) {
    throw InputError(request.input_path, 0, "",
                     fmt::format("the {} estimate is not finite (status {}): these data overflow "
                                 "its arithmetic",
                                 request.estimator.name, est::to_string(r.summary.status)));
  }
  const auto& c = r.bias_covariance;
  nlohmann::ordered_json doc;
  doc["estimator"] = request.estimator.name;
  doc["range_bias_m"] = r.x[0];
  doc["bearing_bias_rad"] = r.x[1];  // wrapped to (-pi, pi] by every estimator
  doc["covariance"] = {{c(0, 0), c(0, 1)}, {c(1, 0), c(1, 1)}};
  doc["iterations"] = r.summary.iterations;
  doc["converged"] = r.summary.status == est::Status::converged;
  doc["status"] = est::to_string(r.summary.status);
  doc["final_cost"] = r.summary.final_cost;
  doc["fit"] = fit_json(r.summary.fit);
  doc["steps"] = rows.size();
  for (const auto& [key, value] : request.estimator.estimator->settings()) doc[key] = value;
  if (r.segments > 0) doc["segments"] = r.segments;  // DESIGN T5: after the cuts
  ProvenanceInputs provenance;
  provenance.input_path = request.input_path;
  doc["provenance"] = provenance_json(provenance);
  return doc.dump(2);
}

void run_estimate(const EstimateRequest& request, std::ostream& out) {
  out << estimate_document(request) << '\n';
}

namespace {

// DESIGN G5 and G9 from the directions below G9's threshold: an
// unobservable bias is bad input; the weak directions are returned for the
// document.
nlohmann::ordered_json weak_directions(const GeneralEstimateRequest& request,
                                       const model::RegistrationSetup& setup,
                                       const std::vector<est::UnobservableDirection>& weak_or_worse,
                                       const std::vector<long>& radar_lines) {
  const model::ParameterLayout layout(setup);
  std::vector<est::UnobservableDirection> below;
  for (const est::UnobservableDirection& d : weak_or_worse) {
    if (!(d.eigenvalue >= est::kUnobservableEigenvalue)) below.push_back(d);  // NaN too
  }
  int radar = 0;
  const std::string unobservable = observability_problem(setup, below, radar);
  if (!unobservable.empty() && radar < 0) {
    throw InputError(request.config_path, 1, "target", unobservable);
  }
  if (!unobservable.empty()) {
    throw InputError(request.config_path, radar_lines[static_cast<std::size_t>(radar)],
                     fmt::format("radar[{}].estimate", radar), unobservable);
  }
  nlohmann::ordered_json weak = nlohmann::ordered_json::array();
  for (const est::UnobservableDirection& d : weak_or_worse) {
    std::vector<std::string> names;
    for (int i : d.parameters) names.push_back(layout.name(i));
    weak.push_back({{"eigenvalue", d.eigenvalue}, {"parameters", names}});
  }
  return weak;
}

// DESIGN G5 at the start (the information depends on the geometry, which the
// start already has), one eigen-decomposition for G5 and G9 (the weak
// directions begin with those below G5's threshold).
nlohmann::ordered_json check_observability(const GeneralEstimateRequest& request,
                                           const est::RegistrationProblem& problem,
                                           const std::vector<long>& radar_lines) {
  const model::ParameterLayout& layout = problem.layout();
  const Eigen::VectorXd start = est::initial_guess(problem);
  model::RegistrationSetup at_start = problem.setup();
  for (std::size_t i = 0; i < at_start.radars.size(); ++i) {
    at_start.radars[i].biases = layout.radar_biases(static_cast<int>(i), start);
  }
  for (std::size_t j = 0; j < at_start.targets.size(); ++j) {
    at_start.targets[j].theta = layout.target_parameters(static_cast<int>(j), start);
  }
  return weak_directions(
      request, at_start,
      est::unobservable_directions(at_start, problem.reports(), kWeakEigenvalue), radar_lines);
}

// The estimator's refusal of a setup it does not apply to, if any.
void check_applies(const GeneralEstimateRequest& request, const model::RegistrationSetup& setup) {
  if (const auto unsupported = request.estimator.entry->unsupported) {
    const std::string why =
        unsupported(request.flat_earth ? est::flat_earth_setup(setup) : setup);
    if (!why.empty()) {
      throw InputError("command line", 0, "--estimator",
                       fmt::format("'{}' does not apply to {}: {}", request.estimator.kind(),
                                   request.config_path, why));
    }
  }
}

// The estimate, refused where the estimator does not apply.
est::RegistrationEstimate checked_estimate(const GeneralEstimateRequest& request,
                                           const model::RegistrationSetup& setup,
                                           std::span<const model::Report> reports) {
  check_applies(request, setup);
  const auto estimator = request.flat_earth ? est::on_flat_earth(request.estimator.estimator)
                                            : request.estimator.estimator;
  return estimator->general()->estimate_general(setup, reports);
}

// The biases with their sigmas, and their covariance.
void add_biases(const model::ParameterLayout& layout, const model::RegistrationSetup& setup,
                const est::RegistrationEstimate& r, nlohmann::ordered_json& doc) {
  doc["parameters"] = nlohmann::ordered_json::array();
  const int nb = layout.bias_count();
  const bool with_covariance = r.bias_covariance.rows() == nb;
  for (int i = 0; i < nb; ++i) {
    const model::BiasParameter& b = layout.biases()[static_cast<std::size_t>(i)];
    nlohmann::ordered_json p;
    p["radar"] = setup.radars[static_cast<std::size_t>(b.radar)].name;
    p["parameter"] = setup.bias_name(b.kind);
    p["estimate"] = r.x[i];
    p["sigma"] = with_covariance ? nlohmann::ordered_json(std::sqrt(r.bias_covariance(i, i)))
                                 : nlohmann::ordered_json(nullptr);
    doc["parameters"].push_back(std::move(p));
  }
  nlohmann::ordered_json covariance = nlohmann::ordered_json::array();
  for (int i = 0; i < nb && with_covariance; ++i) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array();
    for (int k = 0; k < nb; ++k) row.push_back(r.bias_covariance(i, k));
    covariance.push_back(std::move(row));
  }
  doc["covariance"] = std::move(covariance);
}

// Each target's estimated motion parameters.
nlohmann::ordered_json targets_json(const model::ParameterLayout& layout,
                                    const model::RegistrationSetup& setup,
                                    const est::RegistrationEstimate& r) {
  nlohmann::ordered_json targets = nlohmann::ordered_json::array();
  for (std::size_t j = 0; j < setup.targets.size() && r.x.size() == layout.size(); ++j) {
    nlohmann::ordered_json t;
    t["name"] = setup.targets[j].name;
    t["motion"] = model::to_string(setup.targets[j].kind);
    const auto names = model::parameter_names(setup.targets[j].kind);
    int k = 0;
    for (const std::string_view name : names) {
      t[std::string(name)] = r.x[layout.target_offset(static_cast<int>(j)) + k++];
    }
    if (setup.world.earth) {  // DESIGN A2: then its height (and climb)
      for (const std::string_view name : model::vertical_parameter_names(setup.targets[j].kind)) {
        t[std::string(name)] = r.x[layout.target_offset(static_cast<int>(j)) + k++];
      }
    }
    targets.push_back(std::move(t));
  }
  return targets;
}

// DESIGN D5: what the association kept and dropped, and the time origin.
// What made a general estimate: its sensors file (or the sensors Python gave,
// as TOML) and its data.
nlohmann::ordered_json estimate_provenance(const GeneralEstimateRequest& request) {
  ProvenanceInputs provenance;
  provenance.config_path = request.config_path;
  if (request.sensors) {
    provenance.config_text = toml_text(*request.sensors);
  } else {
    provenance.config_text = config_bytes(request.config_path);
  }
  provenance.input_path = request.input_path;
  return provenance_json(provenance);
}

nlohmann::ordered_json recording_json(const Association& a, const RecordingCounts& c) {
  nlohmann::ordered_json j;
  j["time_origin_s"] = a.time_origin_s;
  j["midnights"] = a.midnights;
  j["plots"] = a.plots;
  j["fixes"] = a.fixes;
  j["used_plots"] = a.used_plots;
  j["used_fixes"] = a.used_fixes;
  nlohmann::ordered_json dropped;
  dropped["unknown_source"] = a.unknown_source;
  dropped["without_time"] = a.without_time;
  dropped["without_address"] = a.without_address;
  dropped["unknown_address"] = a.unknown_address;
  dropped["without_position"] = a.without_position;
  dropped["without_altitude"] = a.without_altitude;
  dropped["without_height"] = a.without_height;
  dropped["nacp_unknown"] = a.without_sigma;
  dropped["simulated"] = c.decode.dropped_simulated;
  dropped["test"] = c.decode.dropped_test;
  j["dropped"] = std::move(dropped);
  j["damaged_blocks"] = c.decode.damaged_blocks;
  long skipped = 0;
  for (const auto& [category, n] : c.decode.skipped_blocks) skipped += n;
  j["other_category_blocks"] = skipped;
  return j;
}

}  // namespace

namespace {

// The sensors and their reports: in the simulator's order whatever the
// file's, so the rows' order never changes an answer, not even in its last
// digit.  An ASTERIX recording's plots and fixes are associated by address
// first (DESIGN D5).  A report table in that order already, read for an
// estimator that streams, is read twice instead and not held: once for
// what the setup takes from it, once into the estimator.
struct GeneralInput {
  std::vector<long> radar_lines;
  model::RegistrationSetup setup;
  bool recording = false;
  Association association;
  RecordingCounts counts;
  std::vector<model::Report> reports;
  bool streamed = false;  ///< `reports` left empty, the table to be read again
  std::size_t report_count = 0;
  std::pair<std::uintmax_t, std::filesystem::file_time_type> file_stamp;  ///< when streamed
};

// A file's size and time, to tell whether it changed.
std::pair<std::uintmax_t, std::filesystem::file_time_type> file_stamp(const std::string& path) {
  std::error_code error;
  return {std::filesystem::file_size(path, error), std::filesystem::last_write_time(path, error)};
}

// The first reading of a table to stream: what the setup takes from it,
// whether its rows are in stamp order, and read_reports's checks.
bool first_reading(const std::string& path, GeneralInput& in) {
  in.file_stamp = file_stamp(path);
  SetupFromReports from(in.setup);
  std::vector<long> counts(in.setup.targets.size(), 0);
  bool ordered = true;
  model::Report last;  // the previous row's stamp, sensor and target
  last.time_s = -std::numeric_limits<double>::infinity();
  const long last_line = for_each_report(path, in.setup, false, [&](const model::Report& r) {
    ordered = ordered && model::stamp_order(last, r);
    last.time_s = r.time_s;
    last.sensor = r.sensor;
    last.target = r.target;
    ++counts[static_cast<std::size_t>(r.target)];
    if (ordered) from.add(r);
  });
  if (!ordered) return false;  // read whole, sorted, and checked as such
  check_report_counts(path, last_line, in.setup, counts);
  from.apply(in.setup);
  for (const long n : counts) in.report_count += static_cast<std::size_t>(n);
  return true;
}

void load_general_setup(const GeneralEstimateRequest& request, GeneralInput& in) {
  in.setup = request.sensors
                 ? load_sensors_config(request.config_path, *request.sensors, in.radar_lines)
                 : load_sensors_config(request.config_path, in.radar_lines);
  in.recording = !request.reports && is_recording(request.input_path);
}

// The reports, streamed (`stream_table`: a report table in stamp order) or
// held, and what the setup takes from them.
void read_general_reports(const GeneralEstimateRequest& request, bool stream_table,
                          GeneralInput& in) {
  // (A pipe or FIFO cannot be read twice: held.)
  std::error_code error;
  if (stream_table && !request.reports && !in.recording &&
      std::filesystem::is_regular_file(request.input_path, error)) {
    in.streamed = first_reading(request.input_path, in);
    if (in.streamed) return;
  }
  in.reports = model::sorted_by_stamp(
      request.reports ? request.reports(in.setup)
      : in.recording  ? read_recording_reports(request.input_path, request.config_path, in.setup,
                                               in.association, in.counts)
                      : read_reports(request.input_path, in.setup));
  in.report_count = in.reports.size();
  SetupFromReports from(in.setup);
  for (const model::Report& r : in.reports) from.add(r);
  from.apply(in.setup);
}

// A streamed estimate (GeneralModelForms::stream): the reports held, or the
// table read a second time, into the estimator.
est::RegistrationEstimate streamed_estimate(const GeneralEstimateRequest& request,
                                            const GeneralInput& in, est::ReportStream& stream) {
  if (!in.streamed) {
    for (const model::Report& r : in.reports) stream.add(r);
    return stream.estimate();
  }
  // The second reading gives what the first did, or the file changed in
  // between: its size and time, its rows' order and count are checked.
  const auto changed = [&](const std::string& how) {
    return InputError(request.input_path, 0, "",
                      fmt::format("the file changed while it was read ({})", how));
  };
  std::size_t count = 0;
  model::Report last;
  last.time_s = -std::numeric_limits<double>::infinity();
  for_each_report(request.input_path, in.setup, true, [&](const model::Report& r) {
    if (++count > in.report_count) throw changed("more rows");
    if (!model::stamp_order(last, r)) throw changed("its rows out of order");
    last.time_s = r.time_s;
    last.sensor = r.sensor;
    last.target = r.target;
    stream.add(r);
  });
  if (count != in.report_count) throw changed("fewer rows");
  if (file_stamp(request.input_path) != in.file_stamp) throw changed("its size or time");
  return stream.estimate();
}

}  // namespace

std::string general_estimate_document(const GeneralEstimateRequest& request,
                                      std::string* residual_csv) {
  // A paper-model estimator runs on the pairs where the setup is the paper's
  // case (DESIGN 8, last point), as in `run`; the paper's model has neither
  // motions nor G5's question.
  const bool paired = !request.estimator.entry->solves_general_model();
  GeneralInput in;
  load_general_setup(request, in);
  if (request.flat_earth && !in.setup.world.earth) {
    throw InputError("command line", 0, "--earth",
                     fmt::format("'flat' is the earth's naive flat view: {} is not in wgs84",
                                 request.config_path));
  }
  // An estimator that streams (asked with the setup as loaded) answers G5
  // and G9 from its own information, and reads a table in stamp order
  // without holding it unless the residuals need the reports; the flat
  // view's wrapper does not stream.
  const bool streams = !paired && !request.flat_earth &&
                       request.estimator.estimator->general()->stream(in.setup) != nullptr;
  read_general_reports(request, streams && residual_csv == nullptr, in);
  const model::RegistrationSetup& setup = in.setup;
  const std::unique_ptr<est::ReportStream> stream =
      streams ? request.estimator.estimator->general()->stream(setup) : nullptr;
  const std::vector<model::Report>& reports = in.reports;
  const model::ParameterLayout layout(setup);
  nlohmann::ordered_json weak = nlohmann::ordered_json::array();
  est::RegistrationEstimate r;
  if (paired) {
    r = paired_estimate(request.estimator, setup, reports, request.config_path);
  } else if (stream) {
    check_applies(request, setup);
    r = streamed_estimate(request, in, *stream);
    // (An estimate that is not finite is refused below as such, not as G5's.)
    if (r.x.allFinite() && r.bias_covariance.allFinite() && r.bias_information.allFinite()) {
      weak = weak_directions(
          request, setup,
          est::information_directions(r.bias_information, layout, kWeakEigenvalue),
          in.radar_lines);
    }
  } else {
    // DESIGN G9: weak directions, listed in the document (and warned of by the command).
    weak = check_observability(request, est::RegistrationProblem(setup, reports), in.radar_lines);
    r = checked_estimate(request, setup, reports);
  }
  if (!r.x.allFinite() || !r.bias_covariance.allFinite() || !r.bias_information.allFinite()) {
    throw InputError(request.input_path, 0, "",
                     fmt::format("the {} estimate is not finite (status {}): these reports "
                                 "overflow its arithmetic",
                                 request.estimator.kind(), est::to_string(r.summary.status)));
  }
  est::Status status = r.summary.status;
  if (!weak.empty() && !request.estimator.entry->trusted_on_weak_geometry &&
      status == est::Status::converged) {
    status = est::Status::weak_geometry;  // DESIGN G9
  }
  nlohmann::ordered_json doc;
  doc["estimator"] = request.estimator.kind();
  add_biases(layout, setup, r, doc);
  doc["converged"] = status == est::Status::converged;
  doc["status"] = est::to_string(status);
  doc["iterations"] = r.summary.iterations;
  doc["final_cost"] = std::isfinite(r.summary.final_cost)
                          ? nlohmann::ordered_json(r.summary.final_cost)
                          : nlohmann::ordered_json(nullptr);
  doc["fit"] = fit_json(r.summary.fit);
  doc["dropped_residuals"] = r.summary.dropped;  // DESIGN D6: beyond the gate
  doc["weak_directions"] = std::move(weak);
  doc["reports"] = in.report_count;
  for (const auto& [key, value] : request.estimator.estimator->settings()) doc[key] = value;
  if (r.segments > 0) doc["segments"] = r.segments;  // DESIGN T5: after the cuts
  if (request.flat_earth) doc["earth"] = "flat";  // DESIGN A6
  if (in.recording) doc["recording"] = recording_json(in.association, in.counts);
  doc["targets"] = targets_json(layout, setup, r);
  if (residual_csv) {  // DESIGN D6: the residuals after this registration
    est::RegistrationEstimate registered = r;
    // The flat view's motions are not the earth's: fitted again on the model.
    if (request.flat_earth) registered.x = r.x.head(layout.bias_count()).eval();
    *residual_csv = residual_csv_text(setup, reports, registered, request.residuals);
  }
  doc["provenance"] = estimate_provenance(request);
  return doc.dump(2);
}

void run_general_estimate(const GeneralEstimateRequest& request, std::ostream& out) {
  namespace fs = std::filesystem;
  const bool residuals = !request.residuals_path.empty();
  if (residuals) {  // checked before any work
    std::error_code error;
    const fs::path path = request.residuals_path;
    if (fs::exists(path, error) && !fs::is_regular_file(path, error)) {
      throw InputError("command line", 0, "--residuals",
                       fmt::format("'{}' exists and is not a regular file", path.string()));
    }
    const fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    if (!fs::is_directory(parent, error)) {
      throw InputError("command line", 0, "--residuals",
                       fmt::format("'{}' is not a directory", parent.string()));
    }
    for (const std::string& input : {request.input_path, request.config_path}) {
      if (fs::exists(path, error) && fs::equivalent(path, input, error)) {
        throw InputError("command line", 0, "--residuals",
                         fmt::format("'{}' is also an input", input));
      }
    }
  }
  std::string csv;
  const std::string document = general_estimate_document(request, residuals ? &csv : nullptr);
  if (residuals) {  // the whole table, renamed into place: never a partial one
    const fs::path path = request.residuals_path;
    const fs::path temporary = path.string() + ".partial";
    try {
      write_text(temporary, csv);
    } catch (...) {
      std::error_code ignored;
      fs::remove(temporary, ignored);
      throw;
    }
    std::error_code error;
    fs::rename(temporary, path, error);
    if (error) {
      fs::remove(temporary, error);
      throw std::runtime_error(fmt::format("cannot write {}: {}", path.string(), error.message()));
    }
  }
  const nlohmann::ordered_json parsed = nlohmann::ordered_json::parse(document);
  for (const auto& d : parsed["weak_directions"]) {
    std::string names;
    for (const auto& name : d["parameters"]) {
      names += (names.empty() ? "" : ", ") + name.get<std::string>();
    }
    std::fprintf(stderr,
                 "biasreg: warning: a weak direction (DESIGN G9: scaled information eigenvalue "
                 "%.1e, below %.0e): %s; estimates along it rest on little information\n",
                 d["eigenvalue"].get<double>(), kWeakEigenvalue, names.c_str());
  }
  out << document << '\n';
}

}  // namespace biasreg::app
