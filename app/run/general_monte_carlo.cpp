// DESIGN 4, 5, G3, G4.
#include "app/run/general_monte_carlo.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <omp.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <limits>
#include <optional>

#include "app/run/nees.hpp"
#include "estimators/registration_bound.hpp"
#include "sim/registration_world.hpp"

namespace biasreg::app {
namespace {

using Clock = std::chrono::steady_clock;

// A general trial costs milliseconds: blocks of at most 16 trials give a run of
// a few hundred trials enough blocks to spread over processes, at a merge cost
// far below a trial's.
constexpr long kMaxBlockTrials = 16;

// One estimator at one evaluation of one trial; its bias errors (estimate -
// truth, bearings wrapped) are beside it in GeneralRecords.
struct EvaluationRecord {
  double nees;  // DESIGN R2 over every estimated bias; NaN without a covariance
  bool converged;
  int iterations;
};

// The records of a block of trials: per trial, estimator and evaluation an
// EvaluationRecord and `biases` errors; per trial and estimator the seconds.
class GeneralRecords {
 public:
  GeneralRecords(int biases, int evaluations, int estimators, long trials)
      : biases_(static_cast<std::size_t>(biases)),
        evaluations_(static_cast<std::size_t>(evaluations)),
        estimators_(static_cast<std::size_t>(estimators)),
        records_(static_cast<std::size_t>(trials) * estimators_ * evaluations_),
        errors_(records_.size() * biases_),
        seconds_(static_cast<std::size_t>(trials) * estimators_) {}
  int biases() const { return static_cast<int>(biases_); }
  int evaluations() const { return static_cast<int>(evaluations_); }
  int estimators() const { return static_cast<int>(estimators_); }
  EvaluationRecord& record(long trial, int e, int k) { return records_[index(trial, e, k)]; }
  std::span<double> errors(long trial, int e, int k) {
    return std::span(errors_).subspan(index(trial, e, k) * biases_, biases_);
  }
  double& seconds(long trial, int e) {
    return seconds_[static_cast<std::size_t>(trial) * estimators_ + static_cast<std::size_t>(e)];
  }

 private:
  std::size_t index(long trial, int e, int k) const {
    return (static_cast<std::size_t>(trial) * estimators_ + static_cast<std::size_t>(e)) *
               evaluations_ +
           static_cast<std::size_t>(k);
  }
  std::size_t biases_, evaluations_, estimators_;
  std::vector<EvaluationRecord> records_;
  std::vector<double> errors_;
  std::vector<double> seconds_;
};

struct ScenarioWork {
  model::RegistrationSetup truth;
  model::RegistrationSetup known;  ///< what the estimators know: estimated biases zeroed
  std::optional<model::Sensors> sensors;  ///< the truth's, which draw the noise
  std::vector<model::Report> schedule;
  std::vector<std::size_t> prefix;  ///< reports stamped <= each evaluation time
  Eigen::VectorXd beta;             ///< the true estimated biases
  std::vector<bool> is_bearing;
  bool weak = false;  ///< a weak direction (DESIGN G9) at the last evaluation
  // Per estimator, for the paper's estimators: the paired reports and how
  // many pairs are stamped <= each evaluation time.
  std::vector<PaperPairs> pairs;
  std::vector<std::vector<std::size_t>> pair_prefix;
};

// One thread's buffers: the trial's reports, and per estimator its runner (a
// general-model one, or a paper-model recursive one on the paired reports).
struct ThreadWork {
  std::vector<model::Report> reports;
  std::vector<std::unique_ptr<est::RegistrationRunner>> general;
  std::vector<std::unique_ptr<est::RecursiveEstimator>> paper;
  // The NEES's work, sized by the first trial.
  Eigen::VectorXd error;
  NeesWork nees;
};

// A paper-model estimator over the paired reports (DESIGN 8, last point): the
// radar's report and the reference fix as one step, the site moved to the origin.
void run_paper_estimator(const ScenarioWork& w, int e, const std::vector<model::Report>& reports,
                         est::RecursiveEstimator& estimator, GeneralRecords& records, long slot) {
  const PaperPairs& pairs = w.pairs[static_cast<std::size_t>(e)];
  const Eigen::Vector2d site = w.truth.radars[0].site_m;
  estimator.reset();
  std::size_t done = 0;
  est::BiasEstimate r;
  for (int k = 0; k < records.evaluations(); ++k) {
    const std::size_t upto =
        w.pair_prefix[static_cast<std::size_t>(e)][static_cast<std::size_t>(k)];
    for (; done < upto; ++done) {
      const model::Report& radar = reports[pairs.pairs[done].first];
      const model::Report& fix = reports[pairs.pairs[done].second];
      r = estimator.update({radar.time_s, radar.value[0], radar.value[1], fix.value - site});
    }
    const Eigen::Vector2d error(r.bias[0] - w.beta[0], model::wrap_angle(r.bias[1] - w.beta[1]));
    const std::span<double> errors = records.errors(slot, e, k);
    errors[0] = error[0];
    errors[1] = error[1];
    records.record(slot, e, k) = {nees(error, r.covariance), r.status == est::Status::converged,
                                  r.iterations};
  }
}

void run_trial(const GeneralConfig& config, const ScenarioWork& w, std::size_t scenario, long trial,
               ThreadWork& thread, const std::atomic<int>* stop, GeneralRecords& records,
               long slot) {
  std::vector<model::Report>& reports = thread.reports;
  sim::generate_reports(*w.sensors, w.schedule, config.seed, scenario,
                        static_cast<std::uint64_t>(trial), reports);
  const int biases = records.biases();
  for (int e = 0; e < records.estimators(); ++e) {
    const auto start = Clock::now();
    const GeneralEstimatorSpec& spec = config.estimators[static_cast<std::size_t>(e)];
    if (spec.paired) {
      run_paper_estimator(w, e, reports, *thread.paper[static_cast<std::size_t>(e)], records, slot);
      records.seconds(slot, e) = std::chrono::duration<double>(Clock::now() - start).count();
      continue;
    }
    est::RegistrationRunner& runner = *thread.general[static_cast<std::size_t>(e)];
    runner.reset();
    for (int k = 0; k < records.evaluations(); ++k) {
      if (stop && stop->load(std::memory_order_relaxed) != 0) return;  // results discarded
      const std::span<const model::Report> upto(reports.data(),
                                                w.prefix[static_cast<std::size_t>(k)]);
      const est::RegistrationEstimate& r = runner.update(upto);
      const bool usable = r.summary.status != est::Status::singular && r.x.allFinite();
      const std::span<double> errors = records.errors(slot, e, k);
      Eigen::VectorXd& error = thread.error;
      error = r.x.head(biases) - w.beta;
      for (int i = 0; i < biases; ++i) {
        if (w.is_bearing[static_cast<std::size_t>(i)]) error[i] = model::wrap_angle(error[i]);
        errors[static_cast<std::size_t>(i)] = error[i];
      }
      const double nees_value = usable ? nees(error, r.bias_covariance, thread.nees)
                                       : std::numeric_limits<double>::quiet_NaN();
      // An estimator not trusted along a weak direction is not counted there.
      const bool trusted = !w.weak || spec.estimator.entry->trusted_on_weak_geometry;
      records.record(slot, e, k) = {nees_value, trusted && r.summary.status == est::Status::converged,
                                    r.summary.iterations};
    }
    records.seconds(slot, e) = std::chrono::duration<double>(Clock::now() - start).count();
  }
}

void save_statistics(const GeneralScenarioResult& r, FlatWriter& out) {
  for (const GeneralEstimatorResult& e : r.estimators) {
    for (const GeneralEvaluationStats& st : e.evaluations) {
      for (const RunningMoments<1>& m : st.error) m.save(out);
      st.nees.save(out);
      for (const RunningMoments<1>& m : st.error_converged) m.save(out);
      st.nees_converged.save(out);
      out(static_cast<double>(st.converged));
      out(st.iterations);
    }
    out(e.seconds);
  }
  out(r.seconds);
}

void load_statistics(GeneralScenarioResult& r, FlatReader& in) {
  for (GeneralEstimatorResult& e : r.estimators) {
    for (GeneralEvaluationStats& st : e.evaluations) {
      for (RunningMoments<1>& m : st.error) m.load(in);
      st.nees.load(in);
      for (RunningMoments<1>& m : st.error_converged) m.load(in);
      st.nees_converged.load(in);
      st.converged = static_cast<long>(in());
      st.iterations = in();
    }
    e.seconds = in();
  }
  r.seconds = in();
}

void merge_statistics(GeneralScenarioResult& into, const GeneralScenarioResult& block) {
  for (std::size_t e = 0; e < into.estimators.size(); ++e) {
    for (std::size_t k = 0; k < into.estimators[e].evaluations.size(); ++k) {
      GeneralEvaluationStats& st = into.estimators[e].evaluations[k];
      const GeneralEvaluationStats& b = block.estimators[e].evaluations[k];
      for (std::size_t i = 0; i < st.error.size(); ++i) st.error[i].merge(b.error[i]);
      st.nees.merge(b.nees);
      for (std::size_t i = 0; i < st.error_converged.size(); ++i) {
        st.error_converged[i].merge(b.error_converged[i]);
      }
      st.nees_converged.merge(b.nees_converged);
      st.converged += b.converged;
      st.iterations += b.iterations;
    }
    into.estimators[e].seconds += block.estimators[e].seconds;
  }
  into.seconds += block.seconds;
}

void clear_statistics(GeneralScenarioResult& r) {
  for (GeneralEstimatorResult& e : r.estimators) {
    for (GeneralEvaluationStats& st : e.evaluations) {
      for (RunningMoments<1>& m : st.error) m = {};
      st.nees = {};
      for (RunningMoments<1>& m : st.error_converged) m = {};
      st.nees_converged = {};
      st.converged = 0;
      st.iterations = 0.0;
    }
    e.seconds = 0.0;
  }
  r.seconds = 0.0;
}

std::size_t record_bytes(const GeneralConfig& config) {
  std::size_t biases = 0;
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    biases = std::max<std::size_t>(
        biases, static_cast<std::size_t>(model::ParameterLayout(config.truth(s)).bias_count()));
  }
  return config.estimators.size() * static_cast<std::size_t>(config.evaluations()) *
             (sizeof(EvaluationRecord) + biases * sizeof(double)) +
         config.estimators.size() * sizeof(double);
}

}  // namespace

struct GeneralRun::Scenario {
  ScenarioWork work;
  int biases = 0;
};

// This process's buffers for one scenario's blocks.
struct GeneralRun::Work {
  std::vector<ThreadWork> threads;
  std::unique_ptr<GeneralRecords> records;
  GeneralScenarioResult block;  // one block's statistics
};

GeneralRun::GeneralRun(const GeneralConfig& config, int threads, const std::atomic<int>* stop)
    : config_(config),
      threads_(threads > 0 ? threads : omp_get_max_threads()),
      stop_(stop),
      plan_(config.scenarios.size(), config.trials,
            trials_per_block(config.block_trials, record_bytes(config), config.trials, 1,
                             kMaxBlockTrials)) {
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    auto scenario = std::make_unique<Scenario>();
    ScenarioWork& w = scenario->work;
    w.truth = config.truth(s);
    w.known = model::known_to_estimators(w.truth);
    w.sensors.emplace(w.truth);
    w.schedule = sim::report_schedule(w.truth, config.duration_s);
    const model::ParameterLayout parameters(w.truth);
    w.beta = parameters.pack(w.truth).head(parameters.bias_count());
    for (const model::BiasParameter& b : parameters.biases()) {
      w.is_bearing.push_back(model::bias_info(b.kind).wraps);
    }

    GeneralScenarioResult result;
    result.name = config.scenarios[s].name;
    result.trials = config.trials;
    result.block_trials = plan_.trials_per_block();
    result.truth = w.truth;
    result.reports = w.schedule.size();
    const int biases = parameters.bias_count(), evaluations = config.evaluations();
    scenario->biases = biases;
    est::RegistrationBoundAccumulator bound_so_far(w.truth);  // DESIGN G4, report by report
    std::size_t bounded = 0;
    w.prefix = evaluation_prefixes(config, w.schedule);
    for (int k = 1; k <= evaluations; ++k) {
      result.times_s.push_back(config.evaluation_time(k));
      for (; bounded < w.prefix[static_cast<std::size_t>(k - 1)]; ++bounded) {
        bound_so_far.add(w.schedule[bounded]);
      }
      const Eigen::MatrixXd bound = bound_so_far.bound();
      result.bound_variance.push_back(
          bound.rows() == biases
              ? Eigen::VectorXd(bound.diagonal())
              : Eigen::VectorXd::Constant(biases, std::numeric_limits<double>::infinity()));
    }
    // DESIGN G9 at the last evaluation (G5's refusals were made at load).
    const std::span<const model::Report> all(w.schedule.data(), w.prefix.back());
    for (const est::UnobservableDirection& d :
         est::unobservable_directions(w.truth, all, kWeakEigenvalue)) {
      WeakDirection weak{d.eigenvalue, {}};
      for (int i : d.parameters) weak.parameters.push_back(parameters.name(i));
      result.weak.push_back(std::move(weak));
    }
    w.weak = !result.weak.empty();
    for (const GeneralEstimatorSpec& spec : config.estimators) {
      GeneralEstimatorResult er;
      er.name = spec.name();
      er.evaluations.resize(static_cast<std::size_t>(evaluations));
      for (GeneralEvaluationStats& st : er.evaluations) {
        st.error.resize(static_cast<std::size_t>(biases));
        st.error_converged.resize(static_cast<std::size_t>(biases));
      }
      result.estimators.push_back(std::move(er));
    }
    for (const GeneralEstimatorSpec& spec : config.estimators) {
      w.pairs.emplace_back();
      w.pair_prefix.emplace_back();
      if (!spec.paired) continue;
      paper_pairs(w.truth, w.schedule, w.pairs.back());  // checked at load
      for (const double t : result.times_s) {
        std::size_t n = 0;
        while (n < w.pairs.back().pairs.size() &&
               w.schedule[w.pairs.back().pairs[n].first].time_s <= t + 1e-9) {
          ++n;
        }
        w.pair_prefix.back().push_back(n);
      }
    }
    results_.push_back(std::move(result));
    scenarios_.push_back(std::move(scenario));
  }
}

GeneralRun::~GeneralRun() = default;

std::vector<GeneralScenarioResult> general_scenario_bounds(const GeneralConfig& config) {
  GeneralRun run(config, 1, nullptr);  // buffers for trials are made only by compute()
  return std::move(run.results());
}

std::string weak_direction_warning(const GeneralScenarioResult& scenario) {
  if (scenario.weak.empty()) return {};
  std::string text = fmt::format(
      "warning: scenario '{}': {} weak direction(s) (DESIGN G9: scaled information eigenvalue "
      "below {:.0e} at t = {} s)",
      scenario.name, scenario.weak.size(), kWeakEigenvalue,
      scenario.times_s.empty() ? 0.0 : scenario.times_s.back());
  for (const WeakDirection& d : scenario.weak) {
    text += fmt::format("; {:.1e}: {}", d.eigenvalue, fmt::join(d.parameters, ", "));
  }
  return text + "; estimates along it rest on little information";
}

std::vector<std::size_t> evaluation_prefixes(const GeneralConfig& config,
                                             std::span<const model::Report> schedule) {
  std::vector<std::size_t> prefix;
  for (int k = 1; k <= config.evaluations(); ++k) {
    const double t = config.evaluation_time(k);
    const auto end =
        std::upper_bound(schedule.begin(), schedule.end(), t + 1e-9,
                         [](double time, const model::Report& r) { return time < r.time_s; });
    prefix.push_back(static_cast<std::size_t>(end - schedule.begin()));
  }
  return prefix;
}

void GeneralRun::compute(std::size_t block, std::vector<double>& statistics) {
  const auto start = Clock::now();
  const std::size_t s = plan_.scenario(block);
  const ScenarioWork& w = scenarios_[s]->work;
  const int biases = scenarios_[s]->biases;
  if (!work_ || work_for_ != s) {  // this scenario's buffers, once per process
    work_ = std::make_unique<Work>();
    work_->threads.resize(static_cast<std::size_t>(threads_));
    for (ThreadWork& thread : work_->threads) {
      thread.reports.resize(w.schedule.size());
      for (std::size_t e = 0; e < config_.estimators.size(); ++e) {
        const auto& spec = config_.estimators[e];
        if (!spec.paired) {
          thread.general.push_back(spec.estimator.estimator->general()->runner(w.known, w.schedule.size()));
          thread.paper.push_back(nullptr);
          continue;
        }
        const est::SensorNoise noise{w.truth.radars[0].sigma_range_m,
                                     w.truth.radars[0].sigma_bearing_rad,
                                     w.pairs[e].sigma_reference_m};
        thread.general.push_back(nullptr);
        thread.paper.push_back(
            make_recursive(spec.estimator, noise, static_cast<int>(w.pairs[e].pairs.size())));
      }
    }
    work_->records = std::make_unique<GeneralRecords>(biases, config_.evaluations(),
                                                      static_cast<int>(config_.estimators.size()),
                                                      plan_.trials_per_block());
    work_->block = results_[s];  // the shape; only its statistics are used
    work_for_ = s;
  }
  GeneralRecords& records = *work_->records;
  std::vector<ThreadWork>& buffers = work_->threads;
  const long first = plan_.first_trial(block);
  const long count = trials_in(block);
  RegionErrors thrown;
#pragma omp parallel for num_threads(threads_) schedule(dynamic, 1)
  for (long i = 0; i < count; ++i) {
    thrown.run([&] {
      run_trial(config_, w, s, first + i, buffers[static_cast<std::size_t>(omp_get_thread_num())],
                stop_, records, i);
    });
  }
  thrown.rethrow();
  GeneralScenarioResult& out = work_->block;
  clear_statistics(out);
  const int evaluations = records.evaluations();
  for (long i = 0; i < count; ++i) {  // trial order
    for (int e = 0; e < records.estimators(); ++e) {
      GeneralEstimatorResult& er = out.estimators[static_cast<std::size_t>(e)];
      for (int k = 0; k < evaluations; ++k) {
        const EvaluationRecord& rec = records.record(i, e, k);
        const std::span<const double> errors = records.errors(i, e, k);
        GeneralEvaluationStats& st = er.evaluations[static_cast<std::size_t>(k)];
        for (int b = 0; b < biases; ++b) {
          const Eigen::Matrix<double, 1, 1> error(errors[static_cast<std::size_t>(b)]);
          st.error[static_cast<std::size_t>(b)].add(error);
          if (rec.converged) st.error_converged[static_cast<std::size_t>(b)].add(error);
        }
        if (std::isfinite(rec.nees)) {
          st.nees.add(Eigen::Matrix<double, 1, 1>(rec.nees));
          if (rec.converged) st.nees_converged.add(Eigen::Matrix<double, 1, 1>(rec.nees));
        }
        st.converged += rec.converged ? 1 : 0;
        st.iterations += rec.iterations;
      }
      er.seconds += records.seconds(i, e);
    }
  }
  out.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  FlatWriter writer(statistics);
  save_statistics(out, writer);
}

void GeneralRun::merge(std::size_t block, std::span<const double> statistics) {
  const std::size_t s = plan_.scenario(block);
  GeneralScenarioResult& shape = merged_block_;
  if (merged_for_ != s || shape.estimators.empty()) {
    shape = results_[s];
    merged_for_ = s;
  }
  FlatReader reader(statistics);
  load_statistics(shape, reader);
  reader.finish();
  merge_statistics(results_[s], shape);
}

void GeneralRun::save(std::vector<double>& totals) const {
  FlatWriter writer(totals);
  for (const GeneralScenarioResult& r : results_) save_statistics(r, writer);
}

void GeneralRun::restore(std::span<const double> totals) {
  FlatReader reader(totals);
  for (GeneralScenarioResult& r : results_) load_statistics(r, reader);
  reader.finish();
}

void GeneralRun::idle() { work_.reset(); }

std::vector<GeneralScenarioResult> run_general_monte_carlo(const GeneralConfig& config,
                                                           const RunOptions& options) {
  GeneralRun run(config, options.threads, options.stop);
  ExecuteOptions execute_options;
  execute_options.on_progress = options.on_progress;
  execute_options.stop = options.stop;
  execute(run, execute_options);
  return std::move(run.results());
}

}  // namespace biasreg::app
