// Speed of the estimators, the trial generator and the Monte-Carlo runner.
//
//   build/release/bench/biasreg_benchmark [--benchmark_format=json]
//
// Batch solves over n = 1..1000 steps, one full recursive trial per estimator,
// and the paper's run (configs/paper.toml) at 1 and 2 threads in real time with
// process CPU time and a trials-per-second counter.  Data are generated once,
// outside the timed loops.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "app/estimator_spec.hpp"
#include "app/monte_carlo.hpp"
#include "app/run_config.hpp"
#include "sim/trial_generator.hpp"

namespace {

using namespace biasreg;

const est::SensorNoise kNoise{1.0, 0.01, 10.0};

sim::TargetMotion cv_motion() {
  return {sim::MotionKind::constant_velocity, {3000.0, 500.0}, {-40.0, 20.0}, 0.0, 0.0, 0.0};
}

// n steps of the paper's constant-velocity target (sample time scaled so that
// long runs stay in front of the radar).
std::vector<est::Observation> observations(int n) {
  const double sample_time = 50.0 / std::max(n, 50);
  const auto truth = sim::make_truth(cv_motion(), n, sample_time);
  std::vector<sim::SensorSample> samples(truth.size());
  sim::generate_trial(truth, {}, {}, 2016, 1, 0, samples);
  std::vector<est::Observation> rows;
  for (std::size_t k = 0; k < truth.size(); ++k) {
    rows.push_back({truth[k].time_s, samples[k].range_m, samples[k].bearing_rad, samples[k].gps_m});
  }
  return rows;
}

app::EstimatorSpec spec_of(app::EstimatorKind kind, bool corrected = false) {
  app::EstimatorSpec spec;
  spec.kind = kind;
  spec.name = std::string(app::to_string(kind));
  if (corrected) spec.wnls.weights = est::Weighting::corrected;
  return spec;
}

void batch(benchmark::State& state, app::EstimatorKind kind, bool corrected) {
  const auto rows = observations(static_cast<int>(state.range(0)));
  const app::EstimatorSpec spec = spec_of(kind, corrected);
  for (auto _ : state) {
    benchmark::DoNotOptimize(app::estimate_batch(spec, rows, kNoise));
  }
  state.SetComplexityN(state.range(0));
}

void recursive_trial(benchmark::State& state, app::EstimatorKind kind, bool corrected) {
  const auto rows = observations(50);
  const auto estimator = app::make_recursive(spec_of(kind, corrected), kNoise, 50);
  for (auto _ : state) {
    estimator->reset();
    for (const auto& obs : rows) benchmark::DoNotOptimize(estimator->update(obs));
  }
}

#define BIASREG_BATCH(name, kind, corrected)      \
  BENCHMARK_CAPTURE(batch, name, kind, corrected) \
      ->RangeMultiplier(10)                       \
      ->Arg(1)                                    \
      ->Arg(10)                                   \
      ->Arg(50)                                   \
      ->Arg(200)                                  \
      ->Arg(1000)                                 \
      ->Complexity()
BIASREG_BATCH(wnls, app::EstimatorKind::wnls, false);
BIASREG_BATCH(wnls_corrected, app::EstimatorKind::wnls, true);
BIASREG_BATCH(taylor, app::EstimatorKind::taylor, false);
BIASREG_BATCH(polar_wls, app::EstimatorKind::polar_wls, false);
BIASREG_BATCH(exact_ml, app::EstimatorKind::exact_ml, false);
BIASREG_BATCH(ekf, app::EstimatorKind::ekf, false);

BENCHMARK_CAPTURE(recursive_trial, wnls, app::EstimatorKind::wnls, false);
BENCHMARK_CAPTURE(recursive_trial, wnls_corrected, app::EstimatorKind::wnls, true);
BENCHMARK_CAPTURE(recursive_trial, taylor, app::EstimatorKind::taylor, false);
BENCHMARK_CAPTURE(recursive_trial, polar_wls, app::EstimatorKind::polar_wls, false);
BENCHMARK_CAPTURE(recursive_trial, exact_ml, app::EstimatorKind::exact_ml, false);
BENCHMARK_CAPTURE(recursive_trial, ekf, app::EstimatorKind::ekf, false);

void trial_generator(benchmark::State& state) {
  const auto truth = sim::make_truth(cv_motion(), 50, 1.0);
  std::vector<sim::SensorSample> samples(truth.size());
  std::uint64_t trial = 0;
  for (auto _ : state) {
    sim::generate_trial(truth, {}, {}, 2016, 1, trial++, samples);
    benchmark::DoNotOptimize(samples.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(trial_generator);

// One whole trial of the paper's runner (all three targets' work is the same
// shape): generation, moments, wnls and taylor over 50 recursive steps.
void paper_trial(benchmark::State& state) {
  const app::RunConfig config = app::load_config(BIASREG_SOURCE_DIR "/configs/paper.toml");
  const auto truth =
      sim::make_truth(config.scenarios[1].motion, config.steps, config.sample_time_s);
  app::TrialRunner runner(config);
  std::vector<double> record(runner.record_size());
  long trial = 0;
  for (auto _ : state) {
    runner.run(1, truth, trial++, record.data());
    benchmark::DoNotOptimize(record.data());
  }
}
BENCHMARK(paper_trial);

// The paper's run (3 targets x trials x 50 steps, wnls + taylor, moments, CRLB).
void paper_run(benchmark::State& state) {
  app::RunConfig config = app::load_config(BIASREG_SOURCE_DIR "/configs/paper.toml");
  config.trials = 1000;
  app::RunOptions options;
  options.threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    benchmark::DoNotOptimize(app::run_monte_carlo(config, options));
  }
  const double trials = static_cast<double>(config.trials * 3);
  state.counters["trials_per_s"] =
      benchmark::Counter(trials, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(paper_run)->Arg(1)->Arg(2)->UseRealTime()->MeasureProcessCPUTime()->Unit(
    benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
