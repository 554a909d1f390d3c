// DESIGN 4, 5; moments DESIGN M1-M4; bound DESIGN C1; NEES DESIGN R2.
#include "app/monte_carlo.hpp"

#include <omp.h>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <memory>

#include "app/estimator_spec.hpp"
#include "estimators/crlb.hpp"
#include "estimators/error_model.hpp"
#include "estimators/registration_bound.hpp"

namespace biasreg::app {
namespace {

using Clock = std::chrono::steady_clock;

double nees_of(const Eigen::Vector2d& error, const Eigen::Matrix2d& covariance) {
  const double det = covariance.determinant();
  if (!(det > 0.0) || !std::isfinite(det)) return std::numeric_limits<double>::quiet_NaN();
  return error.dot(covariance.inverse() * error);  // DESIGN R2
}

// Folds step k of trials [0, count) of a block into the statistics, in trial
// order.  Steps are independent, so threads may fold different steps.
void fold_step(TrialRecords& records, long count, int k, ScenarioResult& result) {
  MomentStepStats& ms = result.moments[static_cast<std::size_t>(k)];
  for (long i = 0; i < count; ++i) {
    const MomentRecord& m = records.trial(i).moments[static_cast<std::size_t>(k)];
    ms.error.add(m.error);
    ms.cond_mean.add(m.cond_mean);
    ms.cond_covariance.add(m.cond_covariance);
  }
  for (std::size_t j = 0; j < result.estimators.size(); ++j) {
    EstimatorStepStats& st = result.estimators[j].steps[static_cast<std::size_t>(k)];
    for (long i = 0; i < count; ++i) {
      const EstimateRecord& r = records.trial(i).estimate(static_cast<int>(j), k);
      st.error.add(r.error);
      if (std::isfinite(r.nees)) st.nees.add(Eigen::Matrix<double, 1, 1>(r.nees));
      st.converged += r.converged ? 1 : 0;
      st.iterations += r.iterations;
    }
  }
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
    bound.add({t.time_s, true, 0, 0, Eigen::Vector2d::Zero()});  // values unused by the bound
    bound.add({t.time_s, false, 0, 0, Eigen::Vector2d::Zero()});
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

// Trials per block: about 1 MiB of records (each block costs a fork and two
// barriers), at least 8 per thread while records are small, at least one per
// thread when a record alone is large (long runs), at most the run.
long block_trials(int steps, int estimators, int threads, long trials) {
  const std::size_t record_bytes = TrialRecords::bytes_per_trial(steps, estimators);
  const long by_size = static_cast<long>((1u << 20) / record_bytes);
  const long minimum = by_size >= 8L * threads ? 8L * threads : static_cast<long>(threads);
  return std::min(std::clamp<long>(by_size, minimum, 4096L), std::max(trials, 1L));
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
  const double records =
      static_cast<double>(block_trials(config.steps, estimator_count, threads, config.trials)) *
      static_cast<double>(TrialRecords::bytes_per_trial(config.steps, estimator_count));
  const double text = steps * (700.0 + 600.0 * estimators);  // one scenario's CSVs
  return statistics + records + text;
}

struct TrialRunner::Impl {
  RunConfig config;
  est::BearingNoiseFactors factors;
  Eigen::Vector2d u_bias;  // u(true bearing bias)
  std::vector<sim::SensorSample> samples;
  std::vector<est::Observation> observations;
  std::vector<std::unique_ptr<est::RecursiveEstimator>> estimators;
  const std::atomic<int>* stop = nullptr;
};

TrialRunner::TrialRunner(const RunConfig& config)
    : impl_(new Impl{config,
                     est::BearingNoiseFactors(config.radar.sigma_bearing_rad),
                     est::unit(config.radar.bearing_bias_rad),
                     {},
                     {},
                     {}}) {
  impl_->samples.resize(static_cast<std::size_t>(config.steps));
  impl_->observations.resize(static_cast<std::size_t>(config.steps));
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
  for (int k = 0; k < steps; ++k) {
    const sim::SensorSample& s = ws.samples[static_cast<std::size_t>(k)];
    ws.observations[static_cast<std::size_t>(k)] = {truth[static_cast<std::size_t>(k)].time_s,
                                                    s.range_m, s.bearing_rad, s.gps_m};
    // Systematic error and its conditional model (DESIGN M3-M4 at the true beta).
    MomentRecord& m = record.moments[static_cast<std::size_t>(k)];
    const Eigen::Vector2d u = est::unit(s.bearing_rad);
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
      record.estimate(j, k) = {error, nees_of(error, r.covariance),
                               r.status == est::Status::converged, r.iterations};
    }
    record.seconds[static_cast<std::size_t>(j)] =
        std::chrono::duration<double>(Clock::now() - start).count();
  }
}

std::vector<ScenarioResult> run_monte_carlo(const RunConfig& config, const RunOptions& options) {
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const int estimator_count = static_cast<int>(config.estimators.size());
  // Block size: about 1 MiB of records (each block costs a fork and two
  // barriers), at least 8 trials per thread, at most the run.
  const long block = block_trials(config.steps, estimator_count, threads, config.trials);
  TrialRecords records(config.steps, estimator_count, block);

  // Each thread builds its own runner, so its buffers come from that thread's
  // malloc arena and never share a cache line with another thread's.
  std::vector<std::unique_ptr<TrialRunner>> runners(static_cast<std::size_t>(threads));
#pragma omp parallel num_threads(threads)
  {
    auto runner = std::make_unique<TrialRunner>(config);
    runner->set_stop(options.stop);
    runners[static_cast<std::size_t>(omp_get_thread_num())] = std::move(runner);
  }

  const long total = config.trials * static_cast<long>(config.scenarios.size());
  long done = 0;
  std::vector<ScenarioResult> results;
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    const auto start = Clock::now();
    ScenarioResult result = prepare(config, config.scenarios[s]);
    for (long first = 0; first < config.trials; first += block) {
      const long count = std::min(block, config.trials - first);
#pragma omp parallel num_threads(threads)
      {
#pragma omp for schedule(dynamic, 1)
        for (long i = 0; i < count; ++i) {
          runners[static_cast<std::size_t>(omp_get_thread_num())]->run(s, result.truth, first + i,
                                                                       records.trial(i));
        }
#pragma omp for schedule(static)
        for (int k = 0; k < config.steps; ++k) fold_step(records, count, k, result);
      }
      for (long i = 0; i < count; ++i) {  // trial order
        for (std::size_t j = 0; j < result.estimators.size(); ++j) {
          result.estimators[j].seconds += records.trial(i).seconds[j];
        }
      }
      done += count;
      if (options.on_progress) options.on_progress(done, total);
    }
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    results.push_back(std::move(result));
  }
  return results;
}

}  // namespace biasreg::app
