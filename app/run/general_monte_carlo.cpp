// DESIGN 4, 5, G3, G4.
#include "app/run/general_monte_carlo.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <omp.h>
#include <unistd.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cassert>
#include <chrono>
#include <limits>
#include <optional>

#include "app/config/estimator_spec.hpp"
#include "app/io/input_error.hpp"
#include "app/run/nees.hpp"
#include "estimators/recursive_estimator.hpp"
#include "estimators/registration_bound.hpp"
#include "sim/coverage.hpp"
#include "sim/registration_world.hpp"
#include "sim/vector_math.hpp"

namespace biasreg::app {
namespace {

using Clock = std::chrono::steady_clock;

// One estimator at one evaluation of one trial; its bias errors (estimate -
// truth, bearings wrapped) are beside it in GeneralRecords.
struct EvaluationRecord {
  double nees;  // DESIGN R2 over every estimated bias; NaN without a covariance
  bool converged;
  int iterations;
};

// The records of a block of trials: per trial, estimator and evaluation an
// EvaluationRecord and `biases` errors; per trial and estimator the seconds;
// per trial and evaluation the step view's MomentRecord (when it is on).
class GeneralRecords {
 public:
  GeneralRecords(int biases, int evaluations, int estimators, bool moments, long trials)
      : biases_(static_cast<std::size_t>(biases)),
        evaluations_(static_cast<std::size_t>(evaluations)),
        estimators_(static_cast<std::size_t>(estimators)),
        records_(static_cast<std::size_t>(trials) * estimators_ * evaluations_),
        errors_(records_.size() * biases_),
        seconds_(static_cast<std::size_t>(trials) * estimators_),
        moments_(moments ? static_cast<std::size_t>(trials) * evaluations_ : 0) {}
  /// What a trial's records take, for sizing the blocks.
  static std::size_t bytes_per_trial(int biases, int evaluations, int estimators, bool moments) {
    const std::size_t e = static_cast<std::size_t>(estimators);
    const std::size_t n = static_cast<std::size_t>(evaluations);
    return e * n * (sizeof(EvaluationRecord) + static_cast<std::size_t>(biases) * sizeof(double)) +
           e * sizeof(double) + (moments ? n * sizeof(MomentRecord) : 0);
  }
  int biases() const { return static_cast<int>(biases_); }
  int evaluations() const { return static_cast<int>(evaluations_); }
  int estimators() const { return static_cast<int>(estimators_); }
  EvaluationRecord& record(long trial, int e, int k) { return records_[index(trial, e, k)]; }
  const EvaluationRecord& record(long trial, int e, int k) const {
    return records_[index(trial, e, k)];
  }
  std::span<double> errors(long trial, int e, int k) {
    return std::span(errors_).subspan(index(trial, e, k) * biases_, biases_);
  }
  const double* errors_of(long trial, int e, int k) const {
    return errors_.data() + index(trial, e, k) * biases_;
  }
  double& seconds(long trial, int e) {
    return seconds_[static_cast<std::size_t>(trial) * estimators_ + static_cast<std::size_t>(e)];
  }
  MomentRecord& moment(long trial, std::size_t k) {
    return moments_[static_cast<std::size_t>(trial) * evaluations_ + k];
  }
  const MomentRecord& moment(long trial, std::size_t k) const {
    return moments_[static_cast<std::size_t>(trial) * evaluations_ + k];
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
  std::vector<MomentRecord> moments_;
};

struct ScenarioWork {
  model::RegistrationSetup truth;
  model::RegistrationSetup known;  ///< what the estimators know: estimated biases zeroed
  std::optional<model::Sensors> sensors;  ///< the truth's, which draw the noise
  std::vector<model::Report> schedule;
  sim::OutlierPlan outliers;        ///< DESIGN D6
  std::vector<std::size_t> prefix;  ///< reports stamped <= each evaluation time
  Eigen::VectorXd beta;             ///< the true estimated biases
  std::vector<bool> is_bearing;
  bool weak = false;  ///< a weak direction (DESIGN G9) at the last evaluation
  // For the paper's estimators and the step view: the radar's reports paired
  // with the reference fixes, and how many pairs are stamped <= each
  // evaluation time.
  bool paired = false;
  PaperPairs pairs;
  std::vector<std::size_t> pair_prefix;
};

// One thread's buffers: the trial's reports, the pairs as the paper's
// observations, and per estimator its runner (a general-model one, or a
// paper-model recursive one on the pairs).
struct ThreadWork {
  std::vector<model::Report> reports;
  std::vector<std::size_t> prefix;  ///< the trial's reports stamped <= each evaluation time
  std::vector<double> bearings, bearing_sin, bearing_cos;
  std::vector<est::Observation> observations;
  std::vector<std::unique_ptr<est::RegistrationRunner>> general;
  std::vector<std::unique_ptr<est::RecursiveEstimator>> paper;
  // The NEES's work, sized by the first trial.
  Eigen::VectorXd error;
  NeesWork nees;
};

bool stopped(const std::atomic<int>* stop) {
  return stop != nullptr && stop->load(std::memory_order_relaxed) != 0;
}

// The pairs as the paper's observations (DESIGN 8, last point): the radar's
// report and the reference fix as one step, the site moved to the origin;
// u(bearing) once for every estimator and the step view, the trial's together.
void pair_observations(const ScenarioWork& w, ThreadWork& thread) {
  const std::vector<std::pair<std::size_t, std::size_t>>& pairs = w.pairs.pairs;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    thread.bearings[i] = thread.reports[pairs[i].first].value[1];
  }
  sim::sincos_each(thread.bearings, thread.bearing_sin, thread.bearing_cos);
  const Eigen::Vector2d site = w.truth.radars[0].site_m;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const model::Report& radar = thread.reports[pairs[i].first];
    const model::Report& fix = thread.reports[pairs[i].second];
    thread.observations[i] = {radar.time_s, radar.value[0], radar.value[1], fix.value - site,
                              Eigen::Vector2d(thread.bearing_cos[i], thread.bearing_sin[i])};
  }
}

// Names a trial in a message: (the config, scenario, trial).
struct TrialPlace {
  const GeneralConfig& config;
  std::size_t scenario;
  long trial;
  TrialObserver* observer;  // null: nothing kept per trial
  void tell(int estimator, int evaluation, const Eigen::Ref<const Eigen::VectorXd>& x,
            const Eigen::Ref<const Eigen::MatrixXd>& covariance, est::Status status,
            double nees_value) const {
    if (observer != nullptr) {
      observer->estimated({scenario, trial, estimator, evaluation}, x, covariance, status,
                          nees_value);
    }
  }
};

// A result without a value (an estimator's overflow, a user's NaN): the run
// stops saying whose, not later as a statistic's overflow.
[[noreturn]] void non_finite(const GeneralEstimatorSpec& spec, est::Status status,
                             const TrialPlace& where, int evaluation) {
  throw std::runtime_error(fmt::format(
      "estimator '{}' gave a non-finite estimate (status {}) in scenario '{}', trial {}, at "
      "t = {} s: nothing is written",
      spec.name(), est::to_string(status), where.config.scenarios[where.scenario].name,
      where.trial, where.config.evaluation_time(evaluation)));
}

// One trial's paper-model estimator over the pairs (its two biases, range
// and bearing, the scenario's only ones) and where its records go.
struct PaperLane {
  const TrialPlace& where;
  const ThreadWork& thread;
  est::RecursiveEstimator& estimator;
  EvaluationRecord* out;  // evaluation k at out[k]
  double* errors;         // and its errors at 2 k
  est::BiasEstimate last;  // kept for the observer only

  PaperLane(const TrialPlace& place, const ThreadWork& work, est::RecursiveEstimator& e,
            GeneralRecords& records, long slot, int estimator_index)
      : where(place),
        thread(work),
        estimator(e),
        out(&records.record(slot, estimator_index, 0)),
        errors(records.errors(slot, estimator_index, 0).data()) {
    assert(records.biases() == 2);  // paper_pairs: one radar, offsets only
  }

  void record(const ScenarioWork& w, int e, const GeneralEstimatorSpec& spec, std::size_t k,
              const est::BiasEstimate& r) {
    if (!r.bias.allFinite()) non_finite(spec, r.status, where, static_cast<int>(k) + 1);
    const double range = r.bias[0] - w.beta[0];
    const double bearing = model::wrap_angle(r.bias[1] - w.beta[1]);
    errors[2 * k] = range;
    errors[2 * k + 1] = bearing;
    out[k] = {nees(Eigen::Vector2d(range, bearing), r.covariance),
              r.status == est::Status::converged, r.iterations};
    if (where.observer != nullptr) {
      last = r;
      where.tell(e, static_cast<int>(k), r.bias, r.covariance, r.status, out[k].nees);
    }
  }

  // Evaluation k without a new pair: the estimate stands (none yet: the empty one).
  void stand(const ScenarioWork& w, int e, const GeneralEstimatorSpec& spec, std::size_t k) {
    if (k == 0) {
      record(w, e, spec, k, est::BiasEstimate{});
      return;
    }
    out[k] = out[k - 1];
    errors[2 * k] = errors[2 * k - 2];
    errors[2 * k + 1] = errors[2 * k - 1];
    where.tell(e, static_cast<int>(k), last.bias, last.covariance, last.status, out[k].nees);
  }
};

// A paper-model estimator over one trial's pairs, or over two trials' with
// their steps interleaved (RecursiveEstimator::update_two; `b` null: one).
// False when the run was stopped.
bool run_paper_estimator(const ScenarioWork& w, int e, const GeneralEstimatorSpec& spec,
                         PaperLane& a, PaperLane* b, const std::atomic<int>* stop,
                         int evaluations) {
  a.estimator.reset();
  if (b != nullptr) b->estimator.reset();
  est::BiasEstimate ra, rb;
  const auto step = [&](std::size_t at) {
    if (b == nullptr) {
      ra = a.estimator.update(a.thread.observations[at]);
    } else {
      a.estimator.update_two(b->estimator, a.thread.observations[at],
                             b->thread.observations[at], ra, rb);
    }
  };
  std::size_t done = 0;
  for (std::size_t k = 0; k < static_cast<std::size_t>(evaluations); ++k) {
    const std::size_t upto = w.pair_prefix[k];
    if (done == upto) {
      a.stand(w, e, spec, k);
      if (b != nullptr) b->stand(w, e, spec, k);
      continue;
    }
    for (; done + 1 < upto; ++done) {
      if (stopped(stop)) return false;  // results discarded
      step(done);
    }
    if (stopped(stop)) return false;
    step(done++);
    a.record(w, e, spec, k, ra);
    if (b != nullptr) b->record(w, e, spec, k, rb);
  }
  return true;
}

// A general-model estimator at every evaluation.  False when the run was stopped.

bool run_general_estimator(const ScenarioWork& w, int e, const GeneralEstimatorSpec& spec,
                           est::RegistrationRunner& runner, ThreadWork& thread,
                           const std::atomic<int>* stop, GeneralRecords& records, long slot,
                           const TrialPlace& where) {
  const int biases = records.biases();
  runner.reset();
  for (int k = 0; k < records.evaluations(); ++k) {
    if (stopped(stop)) return false;  // results discarded
    const std::span<const model::Report> upto(thread.reports.data(),
                                              thread.prefix[static_cast<std::size_t>(k)]);
    const est::RegistrationEstimate& r = runner.update(upto);
    if (!r.x.head(biases).allFinite()) non_finite(spec, r.summary.status, where, k + 1);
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
    where.tell(e, k, r.x.head(biases), r.bias_covariance, r.summary.status, nees_value);
  }
  return true;
}

// A trial's world: its reports, pairs and step view.
void make_trial(const TrialPlace& where, const ScenarioWork& w, const StepMoments* steps,
                ThreadWork& thread, GeneralRecords& records, long slot) {
  const GeneralConfig& config = where.config;
  const std::size_t scenario = where.scenario;
  const long trial = where.trial;
  sim::generate_reports(*w.sensors, w.schedule, config.seed, scenario,
                        static_cast<std::uint64_t>(trial), thread.reports);
  sim::inject_outliers(w.outliers, *w.sensors, config.seed, scenario,
                       static_cast<std::uint64_t>(trial), thread.reports);
  thread.prefix = w.prefix;  // T3: the plots this trial's radars miss left out
  sim::drop_missed_plots(w.truth, config.seed, scenario, static_cast<std::uint64_t>(trial),
                         thread.reports, thread.prefix);
  if (w.paired) pair_observations(w, thread);
  if (steps != nullptr) {  // the step view: one pair per evaluation
    for (std::size_t k = 0; k < steps->truth.size(); ++k) {
      steps->record(k, thread.observations[k], records.moment(slot, k));
    }
  }
}

// Trial `slot` (world and estimators in `thread`) alone, or with `b` trial
// `slot + 1` too (in `partner`), the paper's estimators' steps of the two
// interleaved; each trial's results are those it gives alone, to the bit,
// and each one's time is half of the two's.
void run_trials(const TrialPlace& a, const TrialPlace* b, const ScenarioWork& w,
                const StepMoments* steps, ThreadWork& thread, ThreadWork* partner,
                const std::atomic<int>* stop, GeneralRecords& records, long slot) {
  make_trial(a, w, steps, thread, records, slot);
  if (b != nullptr) make_trial(*b, w, steps, *partner, records, slot + 1);
  for (int e = 0; e < records.estimators(); ++e) {
    const auto start = Clock::now();
    const GeneralEstimatorSpec& spec = a.config.estimators[static_cast<std::size_t>(e)];
    const std::size_t at = static_cast<std::size_t>(e);
    bool done;
    if (spec.paired) {
      PaperLane first(a, thread, *thread.paper[at], records, slot, e);
      std::optional<PaperLane> second;
      if (b != nullptr) second.emplace(*b, *partner, *partner->paper[at], records, slot + 1, e);
      done = run_paper_estimator(w, e, spec, first, second ? &*second : nullptr, stop,
                                 records.evaluations());
    } else {
      done = run_general_estimator(w, e, spec, *thread.general[at], thread, stop, records, slot,
                                   a) &&
             (b == nullptr || run_general_estimator(w, e, spec, *partner->general[at], *partner,
                                                    stop, records, slot + 1, *b));
    }
    if (!done) return;
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (b == nullptr) {
      records.seconds(slot, e) = seconds;
    } else {
      records.seconds(slot, e) = records.seconds(slot + 1, e) = 0.5 * seconds;
    }
  }
}

// Two trials together (run_trials); on any error they are run again one
// after the other, so that the error is the one a trial alone gives.
void run_two_trials(const TrialPlace& a, const TrialPlace& b, const ScenarioWork& w,
                    const StepMoments* steps, ThreadWork& thread, ThreadWork& partner,
                    const std::atomic<int>* stop, GeneralRecords& records, long slot) {
  try {
    run_trials(a, &b, w, steps, thread, &partner, stop, records, slot);
  } catch (...) {
    run_trials(a, nullptr, w, steps, thread, nullptr, stop, records, slot);
    run_trials(b, nullptr, w, steps, partner, nullptr, stop, records, slot + 1);
    throw;  // (both passed one at a time: the error the two gave together)
  }
}

// Where the records of one estimator and evaluation lie, trial after trial.
struct RecordColumn {
  const EvaluationRecord* record;
  std::size_t record_stride;
  const double* errors;
  std::size_t errors_stride;
  long count;  // trials
};

// Folds N biases from `first` of one estimator and evaluation (and, with
// kNees, the NEES: DESIGN R2, over the trials with a usable covariance), in
// trial order: the means over every trial and over the `converged` ones, then
// the co-moments about them (two passes, one division per mean).  When every
// trial converged, or none did, the converged ones' moments are those of all,
// or empty: not summed again.
template <int N, bool kNees>
void fold_chunk(const RecordColumn& c, int first, long converged, GeneralEvaluationStats& st) {
  using Scalar = Eigen::Matrix<double, 1, 1>;
  constexpr int M = std::max(N, 1);  // no zero-length arrays
  const bool some = converged > 0 && converged < c.count;
  double mean[M] = {}, mean_c[M] = {}, nees = 0.0, nees_c = 0.0;
  long finite = 0, finite_c = 0;
  {
    for (long i = 0; i < c.count; ++i) {
      const EvaluationRecord* r = c.record + static_cast<std::size_t>(i) * c.record_stride;
      const double* x = c.errors + static_cast<std::size_t>(i) * c.errors_stride + first;
      for (int j = 0; j < N; ++j) mean[j] += x[j];
      if (some && r->converged) {
        for (int j = 0; j < N; ++j) mean_c[j] += x[j];
      }
      if (kNees && std::isfinite(r->nees)) {
        nees += r->nees;
        ++finite;
        if (r->converged) {
          nees_c += r->nees;
          ++finite_c;
        }
      }
    }
  }
  for (int j = 0; j < N; ++j) {
    mean[j] /= static_cast<double>(c.count);
    if (some) mean_c[j] /= static_cast<double>(converged);
  }
  if (finite > 0) nees /= static_cast<double>(finite);
  if (finite_c > 0) nees_c /= static_cast<double>(finite_c);
  double m2[M] = {}, m2_c[M] = {}, nees_m2 = 0.0, nees_m2_c = 0.0;
  {
    for (long i = 0; i < c.count; ++i) {
      const EvaluationRecord* r = c.record + static_cast<std::size_t>(i) * c.record_stride;
      const double* x = c.errors + static_cast<std::size_t>(i) * c.errors_stride + first;
      for (int j = 0; j < N; ++j) m2[j] += (x[j] - mean[j]) * (x[j] - mean[j]);
      if (some && r->converged) {
        for (int j = 0; j < N; ++j) m2_c[j] += (x[j] - mean_c[j]) * (x[j] - mean_c[j]);
      }
      if (kNees && std::isfinite(r->nees)) {
        nees_m2 += (r->nees - nees) * (r->nees - nees);
        if (r->converged) nees_m2_c += (r->nees - nees_c) * (r->nees - nees_c);
      }
    }
  }
  const RunningMoments<1> empty;
  for (int j = 0; j < N; ++j) {
    const std::size_t b = static_cast<std::size_t>(first) + static_cast<std::size_t>(j);
    st.error[b] = RunningMoments<1>::of(c.count, Scalar(mean[j]), Scalar(m2[j]));
    st.error_converged[b] =
        some ? RunningMoments<1>::of(converged, Scalar(mean_c[j]), Scalar(m2_c[j]))
             : (converged > 0 ? st.error[b] : empty);
  }
  if (kNees) {
    st.nees = RunningMoments<1>::of(finite, Scalar(nees), Scalar(nees_m2));
    st.nees_converged = RunningMoments<1>::of(finite_c, Scalar(nees_c), Scalar(nees_m2_c));
  }
}

// The chunk of n (at most 4) biases from `first`, with the NEES on the first.
void fold_biases(const RecordColumn& c, int first, int n, long converged,
                 GeneralEvaluationStats& st) {
  const bool nees = first == 0;
  switch (n) {
    case 0:  // no bias: the NEES alone
      return fold_chunk<0, true>(c, first, converged, st);
    case 1:
      return nees ? fold_chunk<1, true>(c, first, converged, st)
                  : fold_chunk<1, false>(c, first, converged, st);
    case 2:
      return nees ? fold_chunk<2, true>(c, first, converged, st)
                  : fold_chunk<2, false>(c, first, converged, st);
    case 3:
      return nees ? fold_chunk<3, true>(c, first, converged, st)
                  : fold_chunk<3, false>(c, first, converged, st);
    default:
      return nees ? fold_chunk<4, true>(c, first, converged, st)
                  : fold_chunk<4, false>(c, first, converged, st);
  }
}

// Folds evaluation k of trials [0, count) of a block into the block's (empty)
// statistics.  Evaluations are independent, so threads may fold different ones.
void fold_evaluation(const GeneralRecords& records, long count, int k,
                     GeneralScenarioResult& block) {
  if (count == 0) return;
  const int biases = records.biases();
  const std::size_t slots =
      static_cast<std::size_t>(records.estimators()) * static_cast<std::size_t>(records.evaluations());
  for (int e = 0; e < records.estimators(); ++e) {
    GeneralEvaluationStats& st =
        block.estimators[static_cast<std::size_t>(e)].evaluations[static_cast<std::size_t>(k)];
    const RecordColumn column{&records.record(0, e, k), slots, records.errors_of(0, e, k),
                              slots * static_cast<std::size_t>(biases), count};
    long converged = 0;
    double iterations = 0.0;
    for (long i = 0; i < count; ++i) {
      const EvaluationRecord& r = column.record[static_cast<std::size_t>(i) * slots];
      converged += r.converged ? 1 : 0;
      iterations += r.iterations;
    }
    st.converged = converged;
    st.iterations = iterations;
    int first = 0;  // chunks of at most four biases, each with its loops unrolled
    do {
      fold_biases(column, first, std::min(biases - first, 4), converged, st);
      first += 4;
    } while (first < biases);
  }
  if (block.steps) {
    block.steps->fold(static_cast<std::size_t>(k), count,
                      [&](long i) -> const MomentRecord& {
                        return records.moment(i, static_cast<std::size_t>(k));
                      });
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
  if (r.steps) r.steps->save(out);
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
  if (r.steps) r.steps->load(in);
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
  if (into.steps) into.steps->merge(*block.steps);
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
  if (r.steps) r.steps->clear();
  r.seconds = 0.0;
}

// The most biases a scenario estimates.
int max_biases(const GeneralConfig& config) {
  int biases = 0;
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    biases = std::max(biases, model::ParameterLayout(config.truth(s)).bias_count());
  }
  return biases;
}

std::size_t record_bytes(const GeneralConfig& config) {
  return GeneralRecords::bytes_per_trial(max_biases(config), config.evaluations(),
                                         static_cast<int>(config.estimators.size()),
                                         config.step_moments);
}

// A trial of paper-model estimators only costs tens of microseconds: blocks of
// 16 to 4096 trials (about 256 KiB of records, which stay in a core's L2 cache
// from the trials to the fold) amortise a block's fork, barriers and message.
// A trial of a general-model estimator costs milliseconds: blocks of at most
// 16 trials give a run of a few hundred trials enough blocks to spread over
// processes, at a merge cost far below a trial's.
long block_size(const GeneralConfig& config) {
  const bool cheap = std::all_of(config.estimators.begin(), config.estimators.end(),
                                 [](const GeneralEstimatorSpec& spec) { return spec.paired; });
  return trials_per_block(config.block_trials, record_bytes(config), config.trials,
                          cheap ? 16 : 1, cheap ? 4096 : 16);
}

}  // namespace

struct GeneralRun::Scenario {
  ScenarioWork work;
  int biases = 0;
};

// This process's buffers for one scenario's blocks.
struct GeneralRun::Work {
  std::vector<ThreadWork> threads;
  bool two = false;                 // trials two at a time (a paper-model estimator)
  std::vector<ThreadWork> partners;  // each thread's second trial's
  std::unique_ptr<GeneralRecords> records;
  GeneralScenarioResult block;  // one block's statistics
};

namespace {

// DESIGN G4 per evaluation, report by report, on the truth a bound can see
// (T6: a replayed target as constant-velocity segments through its states),
// and G9's weak directions at the last evaluation (G5's refusals were made
// at load); sets the evaluations' report prefixes.
void add_bounds(const GeneralConfig& config, ScenarioWork& w, GeneralScenarioResult& result,
                int biases) {
  const int evaluations = config.evaluations();
  const model::Segmentation linear = model::linearized_truth(w.truth, w.schedule);
  est::RegistrationBoundAccumulator bound_so_far(linear.setup);
  std::size_t bounded = 0;
  w.prefix = evaluation_prefixes(config, w.schedule);
  for (int k = 1; k <= evaluations; ++k) {
    result.times_s.push_back(config.evaluation_time(k));
    for (; bounded < w.prefix[static_cast<std::size_t>(k - 1)]; ++bounded) {
      bound_so_far.add(linear.reports[bounded]);
    }
    const Eigen::MatrixXd bound = bound_so_far.bound();
    result.bound_variance.push_back(
        bound.rows() == biases
            ? Eigen::VectorXd(bound.diagonal())
            : Eigen::VectorXd::Constant(biases, std::numeric_limits<double>::infinity()));
  }
  const std::span<const model::Report> all(linear.reports.data(), w.prefix.back());
  const model::ParameterLayout linear_parameters(linear.setup);
  for (const est::UnobservableDirection& d :
       est::unobservable_directions(linear.setup, all, kWeakEigenvalue)) {
    WeakDirection weak{d.eigenvalue, {}};
    for (int i : d.parameters) weak.parameters.push_back(linear_parameters.name(i));
    result.weak.push_back(std::move(weak));
  }
  w.weak = !result.weak.empty();
}

// For the paper's estimators and the step view: the pairs, and how many are
// stamped up to each evaluation time.
void pair_for_paper(ScenarioWork& w, const GeneralScenarioResult& result) {
  paper_pairs(w.truth, w.schedule, w.pairs);  // checked at load
  for (const double t : result.times_s) {
    std::size_t n = 0;
    while (n < w.pairs.pairs.size() && w.schedule[w.pairs.pairs[n].first].time_s <= t + 1e-9) {
      ++n;
    }
    w.pair_prefix.push_back(n);
  }
}

}  // namespace

GeneralRun::GeneralRun(const GeneralConfig& config, int threads, const std::atomic<int>* stop,
                       TrialObserver* observer)
    : config_(config),
      threads_(threads > 0 ? threads : omp_get_max_threads()),
      stop_(stop),
      observer_(observer),
      plan_(config.scenarios.size(), config.trials, block_size(config)) {
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    auto scenario = std::make_unique<Scenario>();
    ScenarioWork& w = scenario->work;
    w.truth = config.truth(s);
    w.known = model::known_to_estimators(w.truth);
    w.sensors.emplace(w.truth);
    w.schedule = sim::report_schedule(w.truth, config.duration_s);
    w.outliers = sim::outlier_plan(w.truth, w.schedule);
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
    add_bounds(config, w, result, biases);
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
    w.paired = config.step_moments ||
               std::any_of(config.estimators.begin(), config.estimators.end(),
                           [](const GeneralEstimatorSpec& spec) { return spec.paired; });
    if (w.paired) pair_for_paper(w, result);
    if (config.step_moments) result.steps.emplace(w.truth, result.times_s);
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

// One thread's buffers for scenario w's trials, and its estimators, made in
// place (a NeesWork is not copied: its factorisation is not yet made).
void make_thread_work(const GeneralConfig& config, const ScenarioWork& w, ThreadWork& thread) {
  thread.reports.resize(w.schedule.size());
  thread.prefix.reserve(w.prefix.size());
  const std::size_t pairs = w.pairs.pairs.size();
  thread.bearings.resize(pairs);
  thread.bearing_sin.resize(pairs);
  thread.bearing_cos.resize(pairs);
  thread.observations.resize(pairs);
  for (const GeneralEstimatorSpec& spec : config.estimators) {
    if (!spec.paired) {
      thread.general.push_back(
          spec.estimator.estimator->general()->runner(w.known, w.schedule.size()));
      thread.paper.push_back(nullptr);
      continue;
    }
    const model::RadarSetup& radar = w.truth.radars[0];
    const est::SensorNoise noise{radar.sigma_range_m, radar.sigma_bearing_rad,
                                 w.pairs.sigma_reference_m};
    thread.general.push_back(nullptr);
    thread.paper.push_back(make_recursive(spec.estimator, noise, static_cast<int>(pairs)));
  }
}

void GeneralRun::compute(std::size_t block, std::vector<double>& statistics) {
  const auto start = Clock::now();
  const std::size_t s = plan_.scenario(block);
  const ScenarioWork& w = scenarios_[s]->work;
  if (!work_ || work_for_ != s) {  // this scenario's buffers, once per process
    work_ = std::make_unique<Work>();
    // Each thread builds its own buffers, so they come from that thread's
    // malloc arena and never share a cache line with another thread's.
    work_->threads.resize(static_cast<std::size_t>(threads_));
    work_->two = std::any_of(config_.estimators.begin(), config_.estimators.end(),
                             [](const GeneralEstimatorSpec& spec) { return spec.paired; });
    if (work_->two) work_->partners.resize(static_cast<std::size_t>(threads_));
    RegionErrors thrown;
#pragma omp parallel num_threads(threads_)
    thrown.run([&] {
      const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
      make_thread_work(config_, w, work_->threads[t]);
      if (work_->two) make_thread_work(config_, w, work_->partners[t]);
    });
    try {
      thrown.rethrow();
    } catch (...) {
      work_.reset();  // no half-made buffers for the next block
      throw;
    }
    work_->records = std::make_unique<GeneralRecords>(
        scenarios_[s]->biases, config_.evaluations(), static_cast<int>(config_.estimators.size()),
        config_.step_moments, plan_.trials_per_block());
    work_->block = results_[s];  // the shape; only its statistics are used
    work_for_ = s;
  }
  GeneralRecords& records = *work_->records;
  std::vector<ThreadWork>& buffers = work_->threads;
  const long first = plan_.first_trial(block);
  const long count = trials_in(block);
  GeneralScenarioResult& out = work_->block;
  clear_statistics(out);
  const StepMoments* steps = results_[s].steps ? &*results_[s].steps : nullptr;
  const int evaluations = records.evaluations();
  RegionErrors thrown;
#pragma omp parallel num_threads(threads_)
  {
    // With a paper-model estimator, trials two at a time (run_two_trials).
    const long step = work_->two ? 2 : 1;
#pragma omp for schedule(dynamic, 1)
    for (long p = 0; p < (count + step - 1) / step; ++p) {
      const long i = p * step;
      thrown.run(
          [&] {
            const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
            const TrialPlace place{config_, s, first + i, observer_};
            if (i + 1 < count && step == 2) {
              run_two_trials(place, {config_, s, first + i + 1, observer_}, w, steps, buffers[t],
                             work_->partners[t], stop_, records, i);
            } else {
              run_trials(place, nullptr, w, steps, buffers[t], nullptr, stop_, records, i);
            }
          },
          first + i);
    }
#pragma omp for schedule(static)
    for (int k = 0; k < evaluations; ++k) fold_evaluation(records, count, k, out);
  }
  thrown.rethrow();
  for (long i = 0; i < count; ++i) {  // trial order
    for (int e = 0; e < records.estimators(); ++e) {
      out.estimators[static_cast<std::size_t>(e)].seconds += records.seconds(i, e);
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
  GeneralRun run(config, options.threads, options.stop, options.observer);
  ExecuteOptions execute_options;
  execute_options.on_progress = options.on_progress;
  execute_options.stop = options.stop;
  execute(run, execute_options);
  return std::move(run.results());
}

double estimated_memory_bytes(const GeneralConfig& config) {
  const double evaluations = config.evaluations();
  const double estimators = static_cast<double>(config.estimators.size());
  const double biases = max_biases(config);
  const double per_evaluation =
      estimators * (sizeof(GeneralEvaluationStats) + 2.0 * biases * sizeof(RunningMoments<1>)) +
      biases * sizeof(double) +
      (config.step_moments ? sizeof(sim::TruthSample) + sizeof(MomentStepStats) + 96.0 : 0.0);
  const double statistics = static_cast<double>(config.scenarios.size()) * evaluations *
                            per_evaluation;
  const double records =
      static_cast<double>(block_size(config)) * static_cast<double>(record_bytes(config));
  const double text = evaluations * (700.0 + 600.0 * estimators * std::max(1.0, biases / 2.0));
  return statistics + records + text;
}

void check_memory(const std::vector<GeneralConfig>& runs) {
  if (runs.empty()) return;
  const double memory =
      static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGESIZE));
  double needed = 0.0;
  for (const GeneralConfig& run : runs) needed = std::max(needed, estimated_memory_bytes(run));
  if (memory > 0.0 && needed > 0.5 * memory) {
    throw InputError(runs.front().path, 1, runs.front().step_moments ? "run.steps" : "run.duration_s",
                     fmt::format("the run needs about {:.1f} GB, more than half of this "
                                 "machine's {:.1f} GB: fewer steps, scenarios or estimators",
                                 needed / 1e9, memory / 1e9));
  }
}

}  // namespace biasreg::app
