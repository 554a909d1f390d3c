#include "app/io/run_output.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "app/io/staged_directory.hpp"
#include "app/io/html_report.hpp"
#include "sim/vector_math.hpp"

namespace biasreg::app {
namespace {

// Shortest round-trip text of a double: exact, and the same on every run.
std::string num(double x) { return fmt::format("{}", x); }
// A statistic that may have no value (no trial had a usable covariance, a
// bound not yet finite): an empty field rather than nan.
std::string maybe(double x) { return std::isnan(x) ? std::string() : fmt::format("{}", x); }

std::vector<double> pair(const Eigen::Vector2d& v) { return {v[0], v[1]}; }

nlohmann::ordered_json number_or_null(double x) {
  return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr);
}

// One estimated parameter's final numbers (summary.json "parameters").
nlohmann::ordered_json parameter_json(const std::string& radar, std::string_view parameter,
                                      double truth, double rmse, double mean_error,
                                      double crlb_sqrt) {
  nlohmann::ordered_json p;
  p["radar"] = radar;
  p["parameter"] = parameter;
  p["truth"] = truth;
  p["final_rmse"] = rmse;
  p["final_mean_error"] = mean_error;
  p["final_crlb_sqrt"] = number_or_null(crlb_sqrt);
  p["final_efficiency"] =
      std::isfinite(crlb_sqrt) ? number_or_null(rmse / crlb_sqrt) : nlohmann::ordered_json(nullptr);
  return p;
}

constexpr const char* kErrorsHeader =
    "time_s,estimator,radar,parameter,rmse,mean_error,crlb_sqrt\n";
constexpr const char* kNeesHeader = "time_s,estimator,nees\n";

}  // namespace

PaperStep paper_step(const GeneralEvaluationStats& st) {
  PaperStep p;
  for (int i = 0; i < 2; ++i) {
    const RunningMoments<1>& m = st.error[static_cast<std::size_t>(i)];
    p.rmse[i] = std::sqrt(m.mean_square()[0]);
    p.mean_error[i] = m.mean()[0];
    p.sd[i] = std::sqrt(m.covariance()(0, 0));
  }
  p.nees = st.nees.count() > 0 ? st.nees.mean()[0] : std::nan("");
  return p;
}

FinalMetrics final_metrics(const GeneralScenarioResult& scenario,
                           const GeneralEstimatorResult& estimator) {
  const GeneralEvaluationStats& last = estimator.evaluations.back();
  const PaperStep step = paper_step(last);
  FinalMetrics m;
  m.rmse = step.rmse;
  m.mean_error = step.mean_error;
  m.crlb_sqrt = scenario.steps->crlb_variance.back().cwiseSqrt();
  m.efficiency = m.rmse.cwiseQuotient(m.crlb_sqrt);
  m.nees = step.nees;
  const double trials = static_cast<double>(last.error[0].count());
  m.converged_fraction = static_cast<double>(last.converged) / trials;
  m.mean_iterations = last.iterations / trials;
  return m;
}

namespace {

// A statistic that overflowed is a failed run, not a `nan` in a CSV.
void check_finite(const std::vector<GeneralScenarioResult>& results) {
  for (const GeneralScenarioResult& s : results) {
    for (const GeneralEstimatorResult& e : s.estimators) {
      for (std::size_t k = 0; k < e.evaluations.size(); ++k) {
        const PaperStep step = paper_step(e.evaluations[k]);
        if (!step.rmse.allFinite()) {
          throw std::runtime_error(fmt::format(
              "the errors of '{}' in scenario '{}' are not finite at step {}: the run overflowed",
              e.name, s.name, k + 1));
        }
      }
    }
  }
}

void write_trajectory(const std::filesystem::path& sdir, const StepMoments& s) {
  std::string trajectory = "step,time_s,x_m,y_m\n";
  for (std::size_t k = 0; k < s.truth.size(); ++k) {
    trajectory += fmt::format("{},{},{},{}\n", k + 1, num(s.truth[k].time_s),
                              num(s.truth[k].position_m.x()), num(s.truth[k].position_m.y()));
  }
  write_text(sdir / "trajectory.csv", trajectory);
}

// DESIGN M1-M4: Monte-Carlo, model and conditional moments per step.
void write_moments(const std::filesystem::path& sdir, const StepMoments& s) {
  std::string moments =
      "step,mc_mean_x,mc_mean_y,model_mean_x,model_mean_y,cond_mean_x,cond_mean_y,"
      "mc_cov_xx,mc_cov_xy,mc_cov_yy,model_cov_xx,model_cov_xy,model_cov_yy,"
      "cond_cov_xx,cond_cov_xy,cond_cov_yy\n";
  for (std::size_t k = 0; k < s.truth.size(); ++k) {
    const MomentStepStats& m = s.moments[k];
    const Eigen::Matrix2d mc = m.error.covariance();
    const Eigen::Matrix2d& model = s.model_covariance[k];
    const Eigen::Vector3d cond = m.cond_covariance.mean();
    moments += fmt::format(
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", k + 1, num(m.error.mean().x()),
        num(m.error.mean().y()), num(s.model_mean[k].x()), num(s.model_mean[k].y()),
        num(m.cond_mean.mean().x()), num(m.cond_mean.mean().y()), num(mc(0, 0)), num(mc(0, 1)),
        num(mc(1, 1)), num(model(0, 0)), num(model(0, 1)), num(model(1, 1)), num(cond[0]),
        num(cond[1]), num(cond[2]));
  }
  write_text(sdir / "moments.csv", moments);
}

// The step tables of every estimator: rmse.csv and estimates.csv by step,
// errors.csv and nees.csv by time as the general form writes them.
struct StepTables {
  std::string rmse =
      "step,estimator,rmse_range_m,rmse_bearing_rad,mean_err_range_m,mean_err_bearing_rad,"
      "crlb_sqrt_range_m,crlb_sqrt_bearing_rad,nees\n";
  std::string estimates =
      "step,estimator,mean_range_bias_m,std_range_bias_m,mean_bearing_bias_rad,"
      "std_bearing_bias_rad\n";
  std::string errors = kErrorsHeader, nees = kNeesHeader;
};

void add_step_rows(const GeneralConfig& config, const GeneralScenarioResult& s,
                   const GeneralEstimatorResult& e, StepTables& t) {
  const std::vector<sim::TruthSample>& truth = s.steps->truth;
  const std::size_t steps = truth.size();
  for (std::size_t k = 0; k < steps; ++k) {
    const PaperStep st = paper_step(e.evaluations[k]);
    const Eigen::Vector2d r = st.rmse;
    const Eigen::Vector2d mean = st.mean_error;
    const Eigen::Vector2d bound = s.bound_variance[k].cwiseSqrt();  // DESIGN G4
    const std::string time = num(truth[k].time_s);
    t.errors += fmt::format("{},{},radar,range_bias,{},{},{}\n", time, e.name, num(r[0]),
                            num(mean[0]), num(bound[0]));
    t.errors += fmt::format("{},{},radar,bearing_bias,{},{},{}\n", time, e.name, num(r[1]),
                            num(mean[1]), num(bound[1]));
    t.nees += fmt::format("{},{},{}\n", time, e.name, num(st.nees));
  }
  for (std::size_t k = 0; k < steps; ++k) {
    const PaperStep st = paper_step(e.evaluations[k]);
    const Eigen::Vector2d r = st.rmse;
    const Eigen::Vector2d mean = st.mean_error;
    const Eigen::Vector2d bound = s.steps->crlb_variance[k].cwiseSqrt();
    const double nees = st.nees;
    t.rmse += fmt::format("{},{},{},{},{},{},{},{},{}\n", k + 1, e.name, num(r[0]), num(r[1]),
                          num(mean[0]), num(mean[1]), num(bound[0]), num(bound[1]), num(nees));
    const Eigen::Vector2d sd = st.sd;
    t.estimates += fmt::format("{},{},{},{},{},{}\n", k + 1, e.name,
                               num(config.radars[0].biases[0] + mean[0]), num(sd[0]),
                               num(config.radars[0].biases[1] + mean[1]), num(sd[1]));
  }
}

// summary.json's entry of one paper-model estimator.
nlohmann::ordered_json estimator_json(const GeneralConfig& config, const GeneralScenarioResult& s,
                                      const GeneralEstimatorResult& e) {
  const FinalMetrics f = final_metrics(s, e);
  nlohmann::ordered_json ej;
  const Eigen::Vector2d g4 = s.bound_variance.back().cwiseSqrt();
  ej["parameters"] = {parameter_json("radar", "range_bias", config.radars[0].biases[0], f.rmse[0],
                                     f.mean_error[0], g4[0]),
                      parameter_json("radar", "bearing_bias", config.radars[0].biases[1],
                                     f.rmse[1], f.mean_error[1], g4[1])};
  ej["final_rmse"] = pair(f.rmse);
  ej["final_mean_error"] = pair(f.mean_error);
  ej["final_crlb_sqrt"] = pair(f.crlb_sqrt);
  ej["final_efficiency"] = pair(f.efficiency);
  ej["final_nees"] = std::isfinite(f.nees) ? nlohmann::ordered_json(f.nees) : nullptr;
  ej["converged_fraction"] = f.converged_fraction;
  ej["mean_iterations"] = f.mean_iterations;
  ej["seconds"] = e.seconds;
  return ej;
}

// One scenario's folder.
void write_scenario_files(const std::filesystem::path& dir, const GeneralConfig& config,
                          const GeneralScenarioResult& s) {
  const std::filesystem::path sdir = dir / s.name;
  std::filesystem::create_directories(sdir);
  write_trajectory(sdir, *s.steps);
  write_moments(sdir, *s.steps);
  StepTables tables;
  for (const GeneralEstimatorResult& e : s.estimators) add_step_rows(config, s, e, tables);
  write_text(sdir / "rmse.csv", tables.rmse);
  write_text(sdir / "estimates.csv", tables.estimates);
  write_text(sdir / "errors.csv", tables.errors);
  write_text(sdir / "nees.csv", tables.nees);
}

// One scenario's summary.json entry.
nlohmann::ordered_json scenario_json(const GeneralConfig& config, const GeneralScenarioResult& s) {
  nlohmann::ordered_json estimators_json = nlohmann::ordered_json::object();
  for (const GeneralEstimatorResult& e : s.estimators) {
    estimators_json[e.name] = estimator_json(config, s, e);
  }
  nlohmann::ordered_json sj;
  sj["name"] = s.name;
  sj["trials"] = s.trials;
  sj["block_trials"] = s.block_trials;
  sj["steps"] = s.steps->truth.size();
  sj["seconds"] = s.seconds;
  sj["estimators"] = std::move(estimators_json);
  return sj;
}

}  // namespace

nlohmann::ordered_json run_summary(const GeneralConfig& config,
                                   const std::vector<GeneralScenarioResult>& results,
                                   double wall_seconds) {
  check_finite(results);
  nlohmann::ordered_json summary;
  summary["config"] = config.path;
  summary["seed"] = config.seed;
  summary["vector_math"] = sim::to_string(sim::vector_math_in_use());  // DESIGN 5
  summary["true_bias"] = {config.radars[0].biases[0], config.radars[0].biases[1]};
  if (!config.sweep_values.empty()) {
    summary["sweep"] = {{"parameter", config.sweep_parameter}, {"values", config.sweep_values}};
  }
  summary["scenarios"] = nlohmann::ordered_json::array();
  long trials_run = 0;
  for (const GeneralScenarioResult& s : results) {
    summary["scenarios"].push_back(scenario_json(config, s));
    trials_run += s.trials;
  }
  summary["seconds"] = wall_seconds;
  summary["trials_per_second"] =
      wall_seconds > 0.0 ? static_cast<double>(trials_run) / wall_seconds : 0.0;
  return summary;
}

namespace {

// The summary with "provenance" after "config" (what the run was, then how
// it was made), in both forms.
nlohmann::ordered_json with_provenance(const nlohmann::ordered_json& summary,
                                       const ProvenanceInputs& provenance) {
  nlohmann::ordered_json out;
  for (const auto& [key, value] : summary.items()) {
    out[key] = value;
    if (key == "config") out["provenance"] = provenance_json(provenance);
  }
  return out;
}

// What both forms write beside their tables: summary.json, the config's text
// and the report.
void write_beside(const std::filesystem::path& dir, const nlohmann::ordered_json& summary,
                  const std::vector<GeneralScenarioResult>& results,
                  const ProvenanceInputs& provenance) {
  write_text(dir / "config.toml", provenance.config_text);
  write_text(dir / "summary.json", summary.dump(2) + "\n");
  write_text(dir / "report.html", html_report(summary, results));
}

}  // namespace

void write_run(const std::filesystem::path& dir, const GeneralConfig& config,
               const std::vector<GeneralScenarioResult>& results, double wall_seconds,
               const ProvenanceInputs& provenance) {
  const nlohmann::ordered_json summary =
      with_provenance(run_summary(config, results, wall_seconds), provenance);
  for (const GeneralScenarioResult& s : results) write_scenario_files(dir, config, s);
  write_beside(dir, summary, results, provenance);
}

namespace {

nlohmann::ordered_json radars_json(const GeneralConfig& config) {
  nlohmann::ordered_json radars = nlohmann::ordered_json::array();
  for (const model::RadarSetup& r : config.radars) {
    nlohmann::ordered_json rj;
    rj["name"] = r.name;
    rj["site_m"] = {r.site_m.x(), r.site_m.y()};  // on the earth: on the centre's plane
    if (config.world.earth) {
      rj["kind"] = r.reports_altitude ? "ssr" : "psr";
      rj["site_deg"] = {r.site.lat_deg, r.site.lon_deg};
      rj["height_m"] = r.site.height_m;
    }
    if (std::isfinite(r.max_range_m)) rj["max_range_m"] = r.max_range_m;  // T1, when limited
    nlohmann::ordered_json estimate = nlohmann::ordered_json::array();
    for (int k = 0; k < model::kBiasKinds; ++k) {
      if (r.estimated[static_cast<std::size_t>(k)]) {
        estimate.push_back(model::bias_name(static_cast<model::BiasKind>(k), config.world.earth));
      }
    }
    rj["estimate"] = std::move(estimate);
    nlohmann::ordered_json neglect = nlohmann::ordered_json::array();
    for (int k = 0; k < model::kBiasKinds; ++k) {
      if (r.neglected[static_cast<std::size_t>(k)]) {
        neglect.push_back(model::bias_name(static_cast<model::BiasKind>(k), config.world.earth));
      }
    }
    if (!neglect.empty()) rj["neglect"] = std::move(neglect);
    radars.push_back(std::move(rj));
  }
  return radars;
}

// Each target's path, sampled 200 times over the run while it exists (the
// figures' map; a replayed one on its recorded path, T6).
void write_geometry(const std::filesystem::path& sdir, const GeneralConfig& config,
                    const GeneralScenarioResult& s) {
  std::string geometry = "time_s,target,x_m,y_m\n";
  constexpr int kSamples = 200;
  for (const model::TargetSetup& target : s.truth.targets) {
    for (int i = 0; i <= kSamples; ++i) {
      const double t = config.duration_s * i / kSamples;
      if (!target.exists_at(t)) continue;
      const model::TruthMotion m = model::truth_motion(s.truth.world, target, t);
      const Eigen::Vector2d p = model::motion_position(m.kind, m.theta, t);
      geometry += fmt::format("{},{},{},{}\n", num(t), target.name, num(p.x()), num(p.y()));
    }
  }
  write_text(sdir / "geometry.csv", geometry);
}

// errors.csv and nees.csv rows of one estimator, at every evaluation time.
void add_evaluation_rows(const model::ParameterLayout& layout, const GeneralScenarioResult& s,
                         const GeneralEstimatorResult& e, std::string& errors,
                         std::string& nees_csv) {
  for (std::size_t k = 0; k < s.times_s.size(); ++k) {
    const GeneralEvaluationStats& st = e.evaluations[k];
    for (int b = 0; b < layout.bias_count(); ++b) {
      const model::BiasParameter& p = layout.biases()[static_cast<std::size_t>(b)];
      const RunningMoments<1>& m = st.error[static_cast<std::size_t>(b)];
      // Before the data can tell the biases (an infinite bound, e.g. a
      // radar that has not reported yet) an estimate has no value (DESIGN G9).
      const double bound = std::sqrt(s.bound_variance[k][b]);
      const bool valued = std::isfinite(bound);
      errors += fmt::format("{},{},{},{},{},{},{}\n", num(s.times_s[k]), e.name,
                            s.truth.radars[static_cast<std::size_t>(p.radar)].name,
                            s.truth.bias_name(p.kind),
                            maybe(valued ? std::sqrt(m.mean_square()[0]) : std::nan("")),
                            maybe(valued ? m.mean()[0] : std::nan("")), num(bound));
    }
    nees_csv += fmt::format("{},{},{}\n", num(s.times_s[k]), e.name,
                            maybe(st.nees.count() > 0 ? st.nees.mean()[0] : std::nan("")));
  }
}

// summary.json's entry of one estimator, at the last evaluation.
nlohmann::ordered_json general_estimator_json(const model::ParameterLayout& layout,
                                              const Eigen::VectorXd& truth,
                                              const GeneralScenarioResult& s,
                                              const GeneralEstimatorResult& e) {
  const GeneralEvaluationStats& last = e.evaluations.back();
  nlohmann::ordered_json ej;
  ej["parameters"] = nlohmann::ordered_json::array();
  for (int b = 0; b < layout.bias_count(); ++b) {
    const model::BiasParameter& p = layout.biases()[static_cast<std::size_t>(b)];
    const RunningMoments<1>& m = last.error[static_cast<std::size_t>(b)];
    const double bound = std::sqrt(s.bound_variance.back()[b]);
    nlohmann::ordered_json pj =
        parameter_json(s.truth.radars[static_cast<std::size_t>(p.radar)].name,
                       s.truth.bias_name(p.kind), truth[b],
                       std::sqrt(m.mean_square()[0]), m.mean()[0], bound);
    // DESIGN G8: over the converged trials alone (null when none).
    const RunningMoments<1>& c = last.error_converged[static_cast<std::size_t>(b)];
    const double rmse_converged = c.count() > 0 ? std::sqrt(c.mean_square()[0]) : std::nan("");
    pj["final_rmse_converged"] = number_or_null(rmse_converged);
    pj["final_efficiency_converged"] =
        number_or_null(std::isfinite(bound) ? rmse_converged / bound : std::nan(""));
    ej["parameters"].push_back(std::move(pj));
  }
  ej["final_nees"] = number_or_null(last.nees.count() > 0 ? last.nees.mean()[0] : std::nan(""));
  // DESIGN G8: the same over the converged trials alone (null when none).
  ej["final_nees_converged"] = number_or_null(
      last.nees_converged.count() > 0 ? last.nees_converged.mean()[0] : std::nan(""));
  ej["converged_fraction"] =
      static_cast<double>(last.converged) / static_cast<double>(s.trials);
  ej["mean_iterations"] = last.iterations / static_cast<double>(s.trials);
  ej["seconds"] = e.seconds;
  ej["us_per_report"] =
      number_or_null(1e6 * e.seconds / static_cast<double>(s.trials) /
                     static_cast<double>(std::max<std::size_t>(s.reports, 1)));
  return ej;
}

// One scenario's folder.
void write_general_scenario_files(const std::filesystem::path& dir, const GeneralConfig& config,
                                  const GeneralScenarioResult& s) {
  const std::filesystem::path sdir = dir / s.name;
  std::filesystem::create_directories(sdir);
  const model::ParameterLayout layout(s.truth);
  write_geometry(sdir, config, s);
  std::string errors = kErrorsHeader, nees_csv = kNeesHeader;
  for (const GeneralEstimatorResult& e : s.estimators) {
    add_evaluation_rows(layout, s, e, errors, nees_csv);
  }
  write_text(sdir / "errors.csv", errors);
  write_text(sdir / "nees.csv", nees_csv);
}

// One scenario's summary.json entry.
nlohmann::ordered_json general_scenario_json(const GeneralScenarioResult& s) {
  const model::ParameterLayout layout(s.truth);
  const Eigen::VectorXd truth = layout.pack(s.truth);
  nlohmann::ordered_json estimators_json = nlohmann::ordered_json::object();
  for (const GeneralEstimatorResult& e : s.estimators) {
    estimators_json[e.name] = general_estimator_json(layout, truth, s, e);
  }
  nlohmann::ordered_json sj;
  sj["name"] = s.name;
  sj["trials"] = s.trials;
  sj["block_trials"] = s.block_trials;
  sj["evaluations"] = s.times_s.size();
  sj["reports_per_trial"] = s.reports;
  sj["seconds"] = s.seconds;
  sj["targets"] = nlohmann::ordered_json::array();
  for (const model::TargetSetup& target : s.truth.targets) {
    sj["targets"].push_back({{"name", target.name}, {"motion", model::to_string(target.kind)}});
  }
  sj["weak_directions"] = nlohmann::ordered_json::array();  // DESIGN G9
  for (const WeakDirection& d : s.weak) {
    sj["weak_directions"].push_back({{"eigenvalue", d.eigenvalue}, {"parameters", d.parameters}});
  }
  sj["estimators"] = std::move(estimators_json);
  return sj;
}

}  // namespace

nlohmann::ordered_json general_run_summary(const GeneralConfig& config,
                                           const std::vector<GeneralScenarioResult>& results,
                                           double wall_seconds) {
  nlohmann::ordered_json summary;
  summary["config"] = config.path;
  summary["form"] = "general";
  summary["seed"] = config.seed;
  summary["vector_math"] = sim::to_string(sim::vector_math_in_use());  // DESIGN 5
  summary["duration_s"] = config.duration_s;
  summary["report_period_s"] = config.report_period_s;
  if (config.world.earth) {  // a plane config's summary is as before
    summary["world"] = {{"frame", "wgs84"},
                        {"centre_deg", {config.world.centre_lat_deg, config.world.centre_lon_deg}}};
  }
  summary["radars"] = radars_json(config);
  summary["references"] = nlohmann::ordered_json::array();
  for (std::size_t l = 0; l < config.references.size(); ++l) {
    summary["references"].push_back({{"name", config.references[l].name},
                                     {"period_s", config.references[l].period_s},
                                     {"targets", config.reference_targets[l]}});
  }
  summary["scenarios"] = nlohmann::ordered_json::array();
  long trials_run = 0;
  for (const GeneralScenarioResult& s : results) {
    summary["scenarios"].push_back(general_scenario_json(s));
    trials_run += s.trials;
  }
  if (!config.sweep_values.empty()) {
    summary["sweep"] = {{"parameter", config.sweep_parameter}, {"values", config.sweep_values}};
  }
  summary["seconds"] = wall_seconds;
  summary["trials_per_second"] =
      wall_seconds > 0.0 ? static_cast<double>(trials_run) / wall_seconds : 0.0;
  return summary;
}

void write_general_run(const std::filesystem::path& dir, const GeneralConfig& config,
                       const std::vector<GeneralScenarioResult>& results, double wall_seconds,
                       const ProvenanceInputs& provenance) {
  const nlohmann::ordered_json summary =
      with_provenance(general_run_summary(config, results, wall_seconds), provenance);
  for (const GeneralScenarioResult& s : results) write_general_scenario_files(dir, config, s);
  write_beside(dir, summary, results, provenance);
}

void write_sweep(const std::filesystem::path& dir, const std::vector<SweepPoint>& points) {
  std::string text =
      "value,scenario,estimator,final_rmse_range_m,final_rmse_bearing_rad,efficiency_range,"
      "efficiency_bearing,final_nees,converged_fraction,seconds\n";
  for (const SweepPoint& p : points) {
    for (const GeneralScenarioResult& s : p.results) {
      for (const GeneralEstimatorResult& e : s.estimators) {
        const FinalMetrics f = final_metrics(s, e);
        text +=
            fmt::format("{},{},{},{},{},{},{},{},{},{}\n", num(p.value), s.name, e.name,
                        num(f.rmse[0]), num(f.rmse[1]), num(f.efficiency[0]), num(f.efficiency[1]),
                        num(f.nees), num(f.converged_fraction), num(e.seconds));
      }
    }
  }
  write_text(dir / "sweep.csv", text);
}

void write_general_sweep(const std::filesystem::path& dir,
                         const std::vector<SweepPoint>& points) {
  // The last three columns over the converged trials alone (DESIGN G8).
  std::string text =
      "value,scenario,estimator,radar,parameter,final_rmse,final_crlb_sqrt,efficiency,final_nees,"
      "seconds,converged_fraction,efficiency_converged,final_nees_converged\n";
  for (const SweepPoint& point : points) {
    for (const GeneralScenarioResult& s : point.results) {
      const model::ParameterLayout layout(s.truth);
      for (const GeneralEstimatorResult& e : s.estimators) {
        const GeneralEvaluationStats& last = e.evaluations.back();
        const double nees = last.nees.count() > 0 ? last.nees.mean()[0] : std::nan("");
        const double nees_converged =
            last.nees_converged.count() > 0 ? last.nees_converged.mean()[0] : std::nan("");
        const double converged =
            static_cast<double>(last.converged) / static_cast<double>(s.trials);
        for (int b = 0; b < layout.bias_count(); ++b) {
          const model::BiasParameter& p = layout.biases()[static_cast<std::size_t>(b)];
          const double rmse = std::sqrt(last.error[static_cast<std::size_t>(b)].mean_square()[0]);
          const RunningMoments<1>& c = last.error_converged[static_cast<std::size_t>(b)];
          const double rmse_converged =
              c.count() > 0 ? std::sqrt(c.mean_square()[0]) : std::nan("");
          const double bound = std::sqrt(s.bound_variance.back()[b]);
          const bool bounded = std::isfinite(bound);
          text += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{}\n", num(point.value), s.name,
                              e.name, s.truth.radars[static_cast<std::size_t>(p.radar)].name,
                              s.truth.bias_name(p.kind), num(rmse),
                              num(bound), maybe(bounded ? rmse / bound : std::nan("")), maybe(nees),
                              num(e.seconds), num(converged),
                              maybe(bounded ? rmse_converged / bound : std::nan("")),
                              maybe(nees_converged));
        }
      }
    }
  }
  write_text(dir / "sweep.csv", text);
}

}  // namespace biasreg::app
