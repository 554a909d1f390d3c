// DESIGN 4, 5; moments DESIGN M1-M4; bound DESIGN C1; NEES DESIGN R2.
#include "app/run/monte_carlo.hpp"

#include <omp.h>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <memory>

#include "app/config/estimator_spec.hpp"
#include "app/run/blocked_run.hpp"
#include "app/run/nees.hpp"
#include "estimators/crlb.hpp"
#include "estimators/error_model.hpp"
#include "estimators/registration_bound.hpp"
#include "sim/vector_math.hpp"

namespace biasreg::app {
namespace {

using Clock = std::chrono::steady_clock;

// A paper trial costs tens of microseconds: blocks of 16 to 4096 trials (about
// 256 KiB of records, which stay in a core's L2 cache from the trials to the
// fold) amortise a block's fork, barriers and message.
constexpr long kMinBlockTrials = 16, kMaxBlockTrials = 4096;

// C += a a^T on the upper triangle; the lower is mirrored once the sum is
// done (the same bits as the full product, at two thirds of its work in 3-D).
template <int N>
void add_outer_upper(Eigen::Matrix<double, N, N>& c, const Eigen::Matrix<double, N, 1>& a) {
  for (int j = 0; j < N; ++j) {
    for (int i = 0; i <= j; ++i) c(i, j) += a[i] * a[j];
  }
}
template <int N>
Eigen::Matrix<double, N, N> mirrored(Eigen::Matrix<double, N, N> c) {
  for (int j = 0; j < N; ++j) {
    for (int i = j + 1; i < N; ++i) c(i, j) = c(j, i);
  }
  return c;
}

// Folds step k of trials [0, count) of a block into the block's (empty)
// statistics: the sums, then the co-moments about the means, in trial order
// (two passes, one division per mean, instead of a Welford update with its
// divisions per sample).  Steps are independent, so threads may fold
// different steps.
void fold_step(const TrialRecords& records, long count, int k, ScenarioResult& block) {
  if (count == 0) return;
  const double n = static_cast<double>(count);
  {
    Eigen::Vector2d error = Eigen::Vector2d::Zero(), cond_mean = Eigen::Vector2d::Zero();
    Eigen::Vector3d cond_covariance = Eigen::Vector3d::Zero();
    for (long i = 0; i < count; ++i) {
      const MomentRecord& m = records.moment(i, k);
      error += m.error;
      cond_mean += m.cond_mean;
      cond_covariance += m.cond_covariance;
    }
    error /= n;
    cond_mean /= n;
    cond_covariance /= n;
    Eigen::Matrix2d error_c = Eigen::Matrix2d::Zero(), cond_mean_c = Eigen::Matrix2d::Zero();
    Eigen::Matrix3d cond_covariance_c = Eigen::Matrix3d::Zero();
    for (long i = 0; i < count; ++i) {
      const MomentRecord& m = records.moment(i, k);
      const Eigen::Vector2d a = m.error - error, b = m.cond_mean - cond_mean;
      const Eigen::Vector3d c = m.cond_covariance - cond_covariance;
      add_outer_upper(error_c, a);
      add_outer_upper(cond_mean_c, b);
      add_outer_upper(cond_covariance_c, c);
    }
    MomentStepStats& ms = block.moments[static_cast<std::size_t>(k)];
    ms.error = RunningMoments<2>::of(count, error, mirrored(error_c));
    ms.cond_mean = RunningMoments<2>::of(count, cond_mean, mirrored(cond_mean_c));
    ms.cond_covariance =
        RunningMoments<3>::of(count, cond_covariance, mirrored(cond_covariance_c));
  }
  for (std::size_t j = 0; j < block.estimators.size(); ++j) {
    const int e = static_cast<int>(j);
    Eigen::Vector2d error = Eigen::Vector2d::Zero();
    double nees = 0.0;
    long nees_count = 0, converged = 0;
    double iterations = 0.0;
    for (long i = 0; i < count; ++i) {
      const EstimateRecord& r = records.estimate(i, e, k);
      error += r.error;
      if (std::isfinite(r.nees)) {  // DESIGN R2: over trials with a usable covariance
        nees += r.nees;
        ++nees_count;
      }
      converged += r.converged ? 1 : 0;
      iterations += r.iterations;
    }
    error /= n;
    if (nees_count > 0) nees /= static_cast<double>(nees_count);
    Eigen::Matrix2d error_c = Eigen::Matrix2d::Zero();
    double nees_c = 0.0;
    for (long i = 0; i < count; ++i) {
      const EstimateRecord& r = records.estimate(i, e, k);
      const Eigen::Vector2d a = r.error - error;
      add_outer_upper(error_c, a);
      if (std::isfinite(r.nees)) nees_c += (r.nees - nees) * (r.nees - nees);
    }
    EstimatorStepStats& st = block.estimators[j].steps[static_cast<std::size_t>(k)];
    st.error = RunningMoments<2>::of(count, error, mirrored(error_c));
    st.nees = RunningMoments<1>::of(nees_count, Eigen::Matrix<double, 1, 1>(nees),
                                    Eigen::Matrix<double, 1, 1>(nees_c));
    st.converged = converged;
    st.iterations = iterations;
  }
}

// A scenario's statistics as numbers (a block's, or the totals), and back.
void save_statistics(const ScenarioResult& r, FlatWriter& out) {
  for (const MomentStepStats& m : r.moments) {
    m.error.save(out);
    m.cond_mean.save(out);
    m.cond_covariance.save(out);
  }
  for (const EstimatorResult& e : r.estimators) {
    for (const EstimatorStepStats& st : e.steps) {
      st.error.save(out);
      st.nees.save(out);
      out(static_cast<double>(st.converged));
      out(st.iterations);
    }
    out(e.seconds);
  }
  out(r.seconds);
}

void load_statistics(ScenarioResult& r, FlatReader& in) {
  for (MomentStepStats& m : r.moments) {
    m.error.load(in);
    m.cond_mean.load(in);
    m.cond_covariance.load(in);
  }
  for (EstimatorResult& e : r.estimators) {
    for (EstimatorStepStats& st : e.steps) {
      st.error.load(in);
      st.nees.load(in);
      st.converged = static_cast<long>(in());
      st.iterations = in();
    }
    e.seconds = in();
  }
  r.seconds = in();
}

// The statistics of a block that comes after those already in `into`.
void merge_statistics(ScenarioResult& into, const ScenarioResult& block) {
  for (std::size_t k = 0; k < into.moments.size(); ++k) {
    into.moments[k].error.merge(block.moments[k].error);
    into.moments[k].cond_mean.merge(block.moments[k].cond_mean);
    into.moments[k].cond_covariance.merge(block.moments[k].cond_covariance);
  }
  for (std::size_t j = 0; j < into.estimators.size(); ++j) {
    for (std::size_t k = 0; k < into.moments.size(); ++k) {
      EstimatorStepStats& st = into.estimators[j].steps[k];
      const EstimatorStepStats& b = block.estimators[j].steps[k];
      st.error.merge(b.error);
      st.nees.merge(b.nees);
      st.converged += b.converged;
      st.iterations += b.iterations;
    }
    into.estimators[j].seconds += block.estimators[j].seconds;
  }
  into.seconds += block.seconds;
}

// Empty statistics shaped like `shape`'s (steps, estimators).
void clear_statistics(ScenarioResult& r) {
  for (MomentStepStats& m : r.moments) m = {};
  for (EstimatorResult& e : r.estimators) {
    for (EstimatorStepStats& st : e.steps) st = {};
    e.seconds = 0.0;
  }
  r.seconds = 0.0;
}

ScenarioResult prepare(const RunConfig& config, const ScenarioConfig& scenario) {
  ScenarioResult result;
  result.name = scenario.name;
  result.trials = config.trials;
  result.truth = sim::make_truth(scenario.motion, config.steps, config.sample_time_s);
  const est::Bias beta(config.radar.range_bias_m, config.radar.bearing_bias_rad);
  const est::BearingNoiseFactors factors(config.radar.sigma_bearing_rad);
  est::CrlbAccumulator crlb(config.noise());
  for (const sim::TruthSample& t : result.truth) {
    crlb.add(t.range_m);
    result.crlb_variance.push_back(crlb.variance());
    result.model_mean.push_back(est::true_error_mean(t.range_m, t.bearing_rad, beta, factors));
    result.model_covariance.push_back(est::true_error_covariance(
        t.range_m + beta[0], t.bearing_rad + beta[1], config.radar.sigma_range_m, factors));
  }
  // DESIGN G4 on the paper's case: one radar at the origin, a GPS fix at
  // every radar step.
  model::RegistrationSetup setup;
  model::RadarSetup radar;
  radar.name = "radar";
  radar.sigma_range_m = config.radar.sigma_range_m;
  radar.sigma_bearing_rad = config.radar.sigma_bearing_rad;
  radar.biases << beta[0], beta[1], 0.0, 0.0;
  setup.radars.push_back(radar);
  setup.references.push_back({"gps", config.sample_time_s, 0.0, config.gps.sigma_m, {0}});
  setup.targets.push_back({scenario.name, scenario.motion.kind, scenario.motion.parameters()});
  est::RegistrationBoundAccumulator bound(setup);
  for (const sim::TruthSample& t : result.truth) {
    // The values are unused by the bound.
    bound.add({t.time_s, setup.radar_sensor(0), 0, Eigen::Vector2d::Zero()});
    bound.add({t.time_s, setup.reference_sensor(0), 0, Eigen::Vector2d::Zero()});
    const Eigen::MatrixXd b = bound.bound();
    result.bound_variance.push_back(b.rows() == 2 ? Eigen::Vector2d(b.diagonal())
                                                  : Eigen::Vector2d::Constant(INFINITY));
  }
  result.moments.resize(static_cast<std::size_t>(config.steps));
  for (const EstimatorSpec& spec : config.estimators) {
    result.estimators.push_back(
        {spec.name, std::vector<EstimatorStepStats>(static_cast<std::size_t>(config.steps)), 0.0});
  }
  return result;
}

}  // namespace

TrialRecords::TrialRecords(int steps, int estimators, long trials)
    : steps_(static_cast<std::size_t>(steps)),
      estimators_(static_cast<std::size_t>(estimators)),
      moments_(static_cast<std::size_t>(trials) * steps_),
      estimates_(static_cast<std::size_t>(trials) * steps_ * estimators_),
      seconds_(static_cast<std::size_t>(trials) * estimators_) {}

TrialRecord TrialRecords::trial(long i) {
  const std::size_t t = static_cast<std::size_t>(i);
  return {std::span(moments_).subspan(t * steps_, steps_),
          std::span(estimates_).subspan(t * steps_ * estimators_, steps_ * estimators_),
          std::span(seconds_).subspan(t * estimators_, estimators_)};
}

std::size_t TrialRecords::bytes_per_trial(int steps, int estimators) {
  const std::size_t n = static_cast<std::size_t>(steps), e = static_cast<std::size_t>(estimators);
  return n * sizeof(MomentRecord) + n * e * sizeof(EstimateRecord) + e * sizeof(double);
}

std::vector<ScenarioResult> scenario_bounds(const RunConfig& config) {
  std::vector<ScenarioResult> out;
  for (const ScenarioConfig& scenario : config.scenarios) out.push_back(prepare(config, scenario));
  return out;
}

double estimated_memory_bytes(const RunConfig& config, int threads) {
  const int estimator_count = static_cast<int>(config.estimators.size());
  const double steps = config.steps, estimators = static_cast<double>(config.estimators.size());
  const double statistics = static_cast<double>(config.scenarios.size()) * steps *
                            (sizeof(sim::TruthSample) + sizeof(MomentStepStats) + 96.0 +
                             estimators * sizeof(EstimatorStepStats));
  const std::size_t record_bytes = TrialRecords::bytes_per_trial(config.steps, estimator_count);
  const double records =
      static_cast<double>(trials_per_block(config.block_trials, record_bytes, config.trials,
                                           kMinBlockTrials, kMaxBlockTrials)) *
      static_cast<double>(record_bytes);
  (void)threads;  // one block of records whatever the threads
  const double text = steps * (700.0 + 600.0 * estimators);  // one scenario's CSVs
  return statistics + records + text;
}

struct TrialRunner::Impl {
  RunConfig config;
  est::BearingNoiseFactors factors;
  Eigen::Vector2d u_bias;  // u(true bearing bias)
  std::vector<sim::SensorSample> samples;
  std::vector<est::Observation> observations;
  std::vector<double> bearings, bearing_sin, bearing_cos;
  std::vector<std::unique_ptr<est::RecursiveEstimator>> estimators;
  const std::atomic<int>* stop = nullptr;
};

TrialRunner::TrialRunner(const RunConfig& config)
    : impl_(new Impl{config,
                     est::BearingNoiseFactors(config.radar.sigma_bearing_rad),
                     est::unit(config.radar.bearing_bias_rad),
                     {},
                     {},
                     {},
                     {},
                     {},
                     {}}) {
  impl_->samples.resize(static_cast<std::size_t>(config.steps));
  impl_->observations.resize(static_cast<std::size_t>(config.steps));
  impl_->bearings.resize(static_cast<std::size_t>(config.steps));
  impl_->bearing_sin.resize(static_cast<std::size_t>(config.steps));
  impl_->bearing_cos.resize(static_cast<std::size_t>(config.steps));
  for (const EstimatorSpec& spec : config.estimators) {
    impl_->estimators.push_back(make_recursive(spec, config.noise(), config.steps));
  }
}
TrialRunner::~TrialRunner() = default;
TrialRunner::TrialRunner(TrialRunner&&) noexcept = default;

void TrialRunner::set_stop(const std::atomic<int>* stop) { impl_->stop = stop; }

void TrialRunner::run(std::size_t scenario_index, std::span<const sim::TruthSample> truth,
                      long trial, const TrialRecord& record) {
  const RunConfig& config = impl_->config;
  Impl& ws = *impl_;
  const int steps = config.steps;
  const est::Bias beta_true(config.radar.range_bias_m, config.radar.bearing_bias_rad);
  const est::BearingNoiseFactors& factors = impl_->factors;
  sim::generate_trial(truth, config.radar, config.gps, config.seed, scenario_index,
                      static_cast<std::uint64_t>(trial), ws.samples);
  // u(th_m) once for the moments and every estimator of the step, the whole
  // trial's together.
  for (int k = 0; k < steps; ++k) {
    ws.bearings[static_cast<std::size_t>(k)] = ws.samples[static_cast<std::size_t>(k)].bearing_rad;
  }
  sim::sincos_each(ws.bearings, ws.bearing_sin, ws.bearing_cos);
  for (int k = 0; k < steps; ++k) {
    const sim::SensorSample& s = ws.samples[static_cast<std::size_t>(k)];
    const Eigen::Vector2d u(ws.bearing_cos[static_cast<std::size_t>(k)],
                            ws.bearing_sin[static_cast<std::size_t>(k)]);
    ws.observations[static_cast<std::size_t>(k)] = {truth[static_cast<std::size_t>(k)].time_s,
                                                    s.range_m, s.bearing_rad, s.gps_m, u};
    // Systematic error and its conditional model (DESIGN M3-M4 at the true beta).
    MomentRecord& m = record.moments[static_cast<std::size_t>(k)];
    const Eigen::Vector2d e = s.range_m * u - truth[static_cast<std::size_t>(k)].position_m;
    const Eigen::Vector2d mu =
        est::conditional_error_mean(s.range_m, u, beta_true[0], impl_->u_bias, factors);
    const Eigen::Matrix2d P =
        est::conditional_error_covariance(s.range_m, u, config.radar.sigma_range_m, factors);
    m.error = e;
    m.cond_mean = mu;
    m.cond_covariance << P(0, 0), P(0, 1), P(1, 1);
  }
  for (int j = 0; j < static_cast<int>(ws.estimators.size()); ++j) {
    const auto start = Clock::now();
    est::RecursiveEstimator& estimator = *ws.estimators[static_cast<std::size_t>(j)];
    estimator.reset();
    for (int k = 0; k < steps; ++k) {
      if (ws.stop && ws.stop->load(std::memory_order_relaxed) != 0) return;  // results discarded
      const est::BiasEstimate r = estimator.update(ws.observations[static_cast<std::size_t>(k)]);
      const Eigen::Vector2d error(r.bias[0] - beta_true[0],
                                  est::wrap_angle(r.bias[1] - beta_true[1]));
      record.estimate(j, k) = {error, nees(error, r.covariance),
                               r.status == est::Status::converged, r.iterations};
    }
    record.seconds[static_cast<std::size_t>(j)] =
        std::chrono::duration<double>(Clock::now() - start).count();
  }
}

PaperRun::PaperRun(const RunConfig& config, int threads, const std::atomic<int>* stop)
    : config_(config),
      threads_(threads > 0 ? threads : omp_get_max_threads()),
      stop_(stop),
      plan_(config.scenarios.size(), config.trials,
            trials_per_block(config.block_trials,
                             TrialRecords::bytes_per_trial(
                                 config.steps, static_cast<int>(config.estimators.size())),
                             config.trials, kMinBlockTrials, kMaxBlockTrials)),
      results_(scenario_bounds(config)) {
  for (ScenarioResult& r : results_) r.block_trials = plan_.trials_per_block();
  block_result_ = results_.front();  // the shape; only its statistics are used
}

PaperRun::~PaperRun() = default;


void PaperRun::compute(std::size_t block, std::vector<double>& statistics) {
  if (runners_.empty()) {
    records_ = std::make_unique<TrialRecords>(
        config_.steps, static_cast<int>(config_.estimators.size()), plan_.trials_per_block());
    // Each thread builds its own runner, so its buffers come from that thread's
    // malloc arena and never share a cache line with another thread's.
    runners_.resize(static_cast<std::size_t>(threads_));
    RegionErrors errors;
#pragma omp parallel num_threads(threads_)
    errors.run([&] {
      auto runner = std::make_unique<TrialRunner>(config_);
      runner->set_stop(stop_);
      runners_[static_cast<std::size_t>(omp_get_thread_num())] = std::move(runner);
    });
    if (std::any_of(runners_.begin(), runners_.end(), [](const auto& r) { return !r; })) {
      runners_.clear();
      errors.rethrow();
    }
  }
  const auto start = Clock::now();
  const std::size_t s = plan_.scenario(block);
  const long first = plan_.first_trial(block);
  const long count = trials_in(block);
  const std::vector<sim::TruthSample>& truth = results_[s].truth;
  ScenarioResult& out = block_result_;
  clear_statistics(out);
  TrialRecords& records = *records_;
  RegionErrors errors;
#pragma omp parallel num_threads(threads_)
  {
#pragma omp for schedule(dynamic, 1)
    for (long i = 0; i < count; ++i) {
      errors.run([&] {
        runners_[static_cast<std::size_t>(omp_get_thread_num())]->run(s, truth, first + i,
                                                                      records.trial(i));
      });
    }
#pragma omp for schedule(static)
    for (int k = 0; k < config_.steps; ++k) fold_step(records, count, k, out);
  }
  errors.rethrow();
  for (long i = 0; i < count; ++i) {  // trial order
    for (std::size_t j = 0; j < out.estimators.size(); ++j) {
      out.estimators[j].seconds += records.trial(i).seconds[j];
    }
  }
  out.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  FlatWriter writer(statistics);
  save_statistics(out, writer);
}

void PaperRun::merge(std::size_t block, std::span<const double> statistics) {
  FlatReader reader(statistics);
  load_statistics(block_result_, reader);
  reader.finish();
  merge_statistics(results_[plan_.scenario(block)], block_result_);
}

void PaperRun::save(std::vector<double>& totals) const {
  FlatWriter writer(totals);
  for (const ScenarioResult& r : results_) save_statistics(r, writer);
}

void PaperRun::restore(std::span<const double> totals) {
  FlatReader reader(totals);
  for (ScenarioResult& r : results_) load_statistics(r, reader);
  reader.finish();
}

void PaperRun::idle() {
  runners_.clear();
  records_.reset();
}

std::vector<ScenarioResult> run_monte_carlo(const RunConfig& config, const RunOptions& options) {
  PaperRun run(config, options.threads, options.stop);
  ExecuteOptions execute_options;
  execute_options.on_progress = options.on_progress;
  execute_options.stop = options.stop;
  execute(run, execute_options);
  return std::move(run.results());
}

}  // namespace biasreg::app
