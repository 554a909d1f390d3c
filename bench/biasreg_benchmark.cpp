// Speed of the estimators, the trial generator and the Monte-Carlo runner.
//
//   build/release/bench/biasreg_benchmark [--benchmark_format=json]
//
// Batch solves over n = 1..1000 steps, one full recursive trial per estimator,
// and the paper's run (configs/paper.toml) at 1 and 2 threads in real time with
// process CPU time and a trials-per-second counter.  Data are generated once,
// outside the timed loops.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <string>
#include <vector>

#include "app/config/estimator_spec.hpp"
#include "app/config/general_config.hpp"
#include "app/config/run_config.hpp"
#include "app/io/asterix.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "estimators/polar_regression.hpp"
#include "estimators/trajectory_ml.hpp"
#include "model/earth_radar_model.hpp"
#include "sim/registration_world.hpp"
#include "sim/traffic.hpp"
#include "sim/trial_generator.hpp"

namespace {

using namespace biasreg;

const est::SensorNoise kNoise{1.0, 0.01, 10.0};

sim::TargetMotion cv_motion() {
  return {sim::MotionKind::constant_velocity, {3000.0, 500.0}, {-40.0, 20.0}, 0.0, 0.0, 0.0};
}

// n steps of the paper's constant-velocity target (sample time scaled so that
// long runs stay in front of the radar).
std::vector<est::Observation> observations(int n, std::uint64_t trial = 1) {
  const double sample_time = 50.0 / std::max(n, 50);
  const auto truth = sim::make_truth(cv_motion(), n, sample_time);
  std::vector<sim::SensorSample> samples(truth.size());
  sim::generate_trial(truth, {}, {}, 2016, trial, 0, samples);
  std::vector<est::Observation> rows;
  for (std::size_t k = 0; k < truth.size(); ++k) {
    rows.push_back({truth[k].time_s, samples[k].range_m, samples[k].bearing_rad, samples[k].gps_m});
  }
  return rows;
}

// Every registered paper-model estimator with its defaults, and the reweighted WNLS.
std::vector<app::EstimatorSpec> benchmarked_estimators() {
  std::vector<app::EstimatorSpec> specs;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (entry->solves_paper_model()) specs.push_back(app::make_estimator(entry->name));
  }
  specs.push_back(app::make_estimator("wnls", "wnls_corrected", {{"weights", "corrected"}}));
  return specs;
}

void batch(benchmark::State& state, const app::EstimatorSpec& spec) {
  const auto rows = observations(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(app::estimate_batch(spec, rows, kNoise));
  }
  state.SetComplexityN(state.range(0));
}

// One recursive trial of n steps (the estimate at every step, warm-started).
void recursive_trial(benchmark::State& state, const app::EstimatorSpec& spec) {
  const int steps = static_cast<int>(state.range(0));
  const auto rows = observations(steps);
  const auto estimator = app::make_recursive(spec, kNoise, steps);
  for (auto _ : state) {
    estimator->reset();
    for (const auto& row : rows) benchmark::DoNotOptimize(estimator->update(row));
  }
}

// Two recursive trials of 50 steps of WNLS, one after the other (0) or with
// their steps' solves interleaved (1, RecursiveEstimator::update_two).
void recursive_two_trials(benchmark::State& state) {
  const auto a = observations(50, 1), b = observations(50, 2);
  const app::EstimatorSpec spec = app::make_estimator("wnls");
  const auto ea = app::make_recursive(spec, kNoise, 50), eb = app::make_recursive(spec, kNoise, 50);
  est::BiasEstimate ra, rb;
  for (auto _ : state) {
    ea->reset();
    eb->reset();
    for (std::size_t k = 0; k < a.size(); ++k) {
      if (state.range(0) == 0) {
        ra = ea->update(a[k]);
        rb = eb->update(b[k]);
      } else {
        ea->update_two(*eb, a[k], b[k], ra, rb);
      }
      benchmark::DoNotOptimize(ra);
      benchmark::DoNotOptimize(rb);
    }
  }
}
BENCHMARK(recursive_two_trials)->Arg(0)->Arg(1);

// configs/atc.toml's first trial over its first `seconds`, and what its
// estimators know (every estimated bias zeroed).
struct AtcTrial {
  model::RegistrationSetup known;
  std::vector<model::Report> reports;
  explicit AtcTrial(double seconds) {
    const app::GeneralConfig config =
        app::load_run_config(BIASREG_SOURCE_DIR "/configs/atc.toml");
    const model::RegistrationSetup truth = config.truth(0);
    const auto schedule = sim::report_schedule(truth, seconds);
    reports.resize(schedule.size());
    sim::generate_reports(truth, schedule, config.seed, 0, 0, reports);
    known = truth;
    for (model::RadarSetup& radar : known.radars) radar.biases.setZero();
  }
};

void per_report_counters(benchmark::State& state, std::size_t reports) {
  state.counters["reports"] = static_cast<double>(reports);
  state.counters["us_per_report"] = benchmark::Counter(
      static_cast<double>(reports) * 1e-6,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

// A general-model estimator (DESIGN 8) over every report of the first
// `range(0)` seconds at once.
void general_batch(benchmark::State& state, const app::EstimatorSpec& spec) {
  const AtcTrial trial(static_cast<double>(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(spec.estimator->general()->estimate_general(trial.known, trial.reports));
  }
  per_report_counters(state, trial.reports.size());
}

// One trial of the general runner as `biasreg run configs/atc.toml` does it:
// 240 s, evaluated every 40 s on the reports so far.
void general_trial(benchmark::State& state, const app::EstimatorSpec& spec) {
  const AtcTrial trial(240.0);
  auto runner = spec.estimator->general()->runner(trial.known, trial.reports.size());
  std::vector<std::size_t> prefix;
  for (int k = 1; k <= 6; ++k) {
    std::size_t n = 0;
    while (n < trial.reports.size() && trial.reports[n].time_s <= 40.0 * k + 1e-9) ++n;
    prefix.push_back(n);
  }
  for (auto _ : state) {
    runner->reset();
    for (std::size_t n : prefix) {
      benchmark::DoNotOptimize(runner->update(std::span(trial.reports.data(), n)));
    }
  }
  per_report_counters(state, trial.reports.size());
}

// Registered at start-up from the registry: batch/<name>/n and
// recursive_trial/<name> for the paper model, general_batch/<name>/seconds and
// general_trial/<name> for the general model.
void register_estimator_benchmarks() {
  static const std::vector<app::EstimatorSpec> specs = benchmarked_estimators();
  auto label = [](std::string name) {
    for (char& c : name) {
      if (c == '-') c = '_';
    }
    return name;
  };
  for (const app::EstimatorSpec& spec : specs) {
    const std::string name = label(spec.name);
    benchmark::RegisterBenchmark(("batch/" + name).c_str(), batch, spec)
        ->Arg(1)
        ->Arg(10)
        ->Arg(50)
        ->Arg(200)
        ->Arg(1000);
    benchmark::RegisterBenchmark(("recursive_trial/" + name).c_str(), recursive_trial, spec)
        ->Arg(50)
        ->Arg(200)
        ->Arg(1000)
        ->Unit(benchmark::kMicrosecond);
  }
  static std::vector<app::EstimatorSpec> general;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (entry->solves_general_model()) general.push_back(app::make_estimator(entry->name));
  }
  for (const app::EstimatorSpec& spec : general) {
    const std::string name = label(spec.name);
    benchmark::RegisterBenchmark(("general_batch/" + name).c_str(), general_batch, spec)
        ->Arg(60)
        ->Arg(240)
        ->Arg(960)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("general_trial/" + name).c_str(), general_trial, spec)
        ->Unit(benchmark::kMillisecond);
  }
}

// One trajectory-ML iteration (DESIGN G3: normal equations by scattering every
// report into the arrowhead, then the Schur solve) against the number of
// targets: two radars with all four biases, ADS-B on every target, 120 s, so
// reports grow with targets.  Linear in reports: us_per_report stays flat.
// The earth's variant (DESIGN A5) is the same traffic about 45.8 N 16.0 E,
// the radars SSRs (three rows a plot), the aircraft at 9-12 km climbing.
void trajectory_ml_iteration_in(benchmark::State& state, bool earth) {
  const int targets = static_cast<int>(state.range(0));
  model::RegistrationSetup truth;
  truth.world = {earth, 45.8, 16.0};
  model::RadarSetup west;
  west.name = "west";
  west.site_m = {-20000.0, 0.0};
  west.scan_period_s = 4.0;
  west.sigma_range_m = 25.0;
  west.sigma_bearing_rad = 1e-3;
  west.biases << 40.0, 0.004, 3e-4, 0.8;
  west.estimated = {true, true, true, true};
  model::RadarSetup east = west;
  east.name = "east";
  east.site_m = {20000.0, -3000.0};
  east.scan_period_s = 5.0;
  if (earth) {
    west.site = truth.world.frame().geodetic_at(west.site_m, 400.0);
    east.site = truth.world.frame().geodetic_at(east.site_m, 250.0);
    for (model::RadarSetup* r : {&west, &east}) {
      r->reports_altitude = true;
      r->sigma_altitude_m = 10.0;
    }
  }
  truth.radars = {west, east};
  model::ReferenceSetup adsb{"adsb", 1.0, 0.0, 12.0, {}};
  for (int j = 0; j < targets; ++j) {
    const double a = 2.0 * 3.141592653589793 * j / targets;
    model::MotionParameters theta = model::MotionParameters::Zero();
    theta.head<5>() << 30000.0 * std::cos(a), 30000.0 * std::sin(a), -150.0 * std::sin(a + 0.3),
        150.0 * std::cos(a + 0.3), 0.0;
    if (earth) theta.segment<2>(4) << 9000.0 + 200.0 * j, 3.0;  // height, climb
    truth.targets.push_back({fmt::format("t{}", j), model::MotionKind::constant_velocity, theta});
    adsb.targets.push_back(j);
  }
  truth.references = {adsb};
  const auto schedule = sim::report_schedule(truth, 120.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 1, 0, 0, reports);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  est::TrajectoryMlSolver solver(known, {});
  const est::RegistrationEstimate start = solver.solve(reports, nullptr);  // at the optimum
  Eigen::VectorXd x = start.x, delta = Eigen::VectorXd::Zero(x.size());
  for (auto _ : state) {
    benchmark::DoNotOptimize(solver.linearize(x));
    benchmark::DoNotOptimize(solver.step(0.0, delta));
  }
  per_report_counters(state, reports.size());
}
void trajectory_ml_iteration(benchmark::State& state) { trajectory_ml_iteration_in(state, false); }
void trajectory_ml_iteration_earth(benchmark::State& state) {
  trajectory_ml_iteration_in(state, true);
}
BENCHMARK(trajectory_ml_iteration)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMicrosecond);
BENCHMARK(trajectory_ml_iteration_earth)->Arg(4)->Arg(16)->Unit(benchmark::kMicrosecond);

// One radar report's prediction with every Jacobian, in the plane (DESIGN G1)
// and on the earth (DESIGN A2-A3: the projection, ECEF, the site's ENU): the
// earth's cost per report against the plane's.
void report_prediction_plane(benchmark::State& state) {
  model::MotionParameters theta = model::MotionParameters::Zero();
  theta.head<5>() << 42000.0, 18000.0, 210.0, 2.1, 0.02;
  const model::RadarBiases b(35.0, 0.002, 2e-4, 0.8);
  double stamp = 0.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(model::predict_report(Eigen::Vector2d(-30000.0, 20000.0),
                                                   model::MotionKind::constant_turn, theta,
                                                   stamp, b));
    stamp += 1e-3;
  }
}
BENCHMARK(report_prediction_plane);

void report_prediction_earth(benchmark::State& state) {
  const model::EarthFrame frame(45.8, 16.0);
  const model::SiteFrame site({45.55, 15.7, 420.0});
  model::EarthTrack track;
  track.kind = model::MotionKind::constant_turn;
  track.theta.head<5>() << 42000.0, 18000.0, 210.0, 2.1, 0.02;
  track.height_m = 9500.0;
  track.climb_mps = 7.5;
  const model::RadarBiases b(35.0, 0.002, 2e-4, 0.8);
  double stamp = 0.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(model::predict_earth_report(frame, site, track, stamp, b));
    stamp += 1e-3;
  }
}
BENCHMARK(report_prediction_earth);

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

// A block of 64 trials of the paper's run through the one runner (the
// constant-velocity target): generation, pairs, moments, wnls and taylor over
// 50 recursive steps, the fold; per trial.
void paper_trial(benchmark::State& state) {
  app::RunConfig config = app::load_paper_config(BIASREG_SOURCE_DIR "/configs/paper.toml");
  config.trials = 64;
  config.block_trials = 64;
  app::GeneralRun run(app::general_form(config), 1, nullptr);
  std::vector<double> statistics;
  for (auto _ : state) {
    run.compute(1, statistics);  // scenario 1: cv
    benchmark::DoNotOptimize(statistics.data());
  }
  state.SetItemsProcessed(state.iterations() * config.trials);
  state.counters["us_per_trial"] = benchmark::Counter(
      static_cast<double>(config.trials),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(paper_trial)->Unit(benchmark::kMicrosecond);

// The paper's run (3 targets x trials x 50 steps, wnls + taylor, moments, CRLB).
void paper_run(benchmark::State& state) {
  app::RunConfig config = app::load_paper_config(BIASREG_SOURCE_DIR "/configs/paper.toml");
  config.trials = 1000;
  app::RunOptions options;
  options.threads = static_cast<int>(state.range(0));
  const app::GeneralConfig general = app::general_form(config);
  for (auto _ : state) {
    benchmark::DoNotOptimize(app::run_general_monte_carlo(general, options));
  }
  const double trials = static_cast<double>(config.trials * 3);
  state.counters["trials_per_s"] =
      benchmark::Counter(trials, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(paper_run)->Arg(1)->Arg(2)->UseRealTime()->MeasureProcessCPUTime()->Unit(
    benchmark::kMillisecond);

// What the first process spends on one block of another's (DESIGN 5): the
// merge of its statistics into the totals; and the block's size on the wire.
// With the per-block compute time they are the scaling model's inputs
// (scripts/scaling.sh).
template <class Run, class Config>
void block_merge(benchmark::State& state, const Config& config) {
  Run run(config, 1, nullptr);
  std::vector<double> statistics;
  run.compute(0, statistics);
  for (auto _ : state) {
    run.merge(0, statistics);
    benchmark::ClobberMemory();
  }
  state.counters["bytes_per_block"] = static_cast<double>(statistics.size() * sizeof(double));
  state.counters["trials_per_block"] = static_cast<double>(run.trials_in(0));
}

void block_merge_paper(benchmark::State& state) {
  block_merge<app::GeneralRun>(
      state, app::general_form(app::load_paper_config(BIASREG_SOURCE_DIR "/configs/paper.toml")));
}
BENCHMARK(block_merge_paper);

void block_merge_general(benchmark::State& state) {
  app::GeneralConfig config = app::load_run_config(BIASREG_SOURCE_DIR "/configs/atc.toml");
  config.trials = 16;
  block_merge<app::GeneralRun>(state, config);
}
BENCHMARK(block_merge_general)->Unit(benchmark::kMicrosecond);

// DESIGN D1-D3: decoding ASTERIX data blocks, in MB/s of recording: 64 MB
// of CAT048 Mode S plots as radars send them, I048/010, /140, /020, /040,
// /070, /090, /130 (two subfields), /220, /240, /250 (two registers), /161,
// /042, /200, /170 and /230 (66 bytes a record, 15 records a block), the
// time, position and address varied.
void asterix_decode(benchmark::State& state) {
  const std::uint8_t plot[] = {
      0xFF, 0xFF, 0x02,                                // FSPEC: FRN 1-14, 21
      0x19, 0xC9,                                      // 010
      0x46, 0x50, 0x00,                                // 140
      0xA0,                                            // 020: Mode S roll-call
      0x3A, 0x10, 0x40, 0x00,                          // 040
      0x0A, 0x1B,                                      // 070
      0x05, 0x78,                                      // 090
      0xA0, 0x3C, 0x41,                                // 130: SRL, SAM
      0x4C, 0xA2, 0xF1,                                // 220
      0x0C, 0x31, 0xD3, 0x4D, 0x78, 0x20,              // 240
      0x02, 0x80, 0x00, 0x4A, 0xB3, 0x00, 0x00, 0x00, 0x40,  // 250: BDS 4,0
      0xC0, 0x00, 0x00, 0x20, 0x00, 0x00, 0x00, 0x50,        //      BDS 5,0
      0x01, 0x23,                                      // 161
      0x12, 0x34, 0xF0, 0x00,                          // 042
      0x08, 0x00, 0x40, 0x00,                          // 200
      0x40,                                            // 170
      0x20, 0x00};                                     // 230
  std::vector<std::uint8_t> recording;
  for (int b = 0; recording.size() < (64u << 20); ++b) {
    const std::size_t start = recording.size();
    recording.insert(recording.end(), {48, 0, 0});
    for (int k = 0; k < 15; ++k) {
      const std::size_t at = recording.size();
      recording.insert(recording.end(), std::begin(plot), std::end(plot));
      const int n = 15 * b + k;
      recording[at + 7] = static_cast<std::uint8_t>(n);        // time of day
      recording[at + 10] = static_cast<std::uint8_t>(n >> 3);  // RHO
      recording[at + 12] = static_cast<std::uint8_t>(n * 7);   // THETA
      recording[at + 22] = static_cast<std::uint8_t>(n % 251);  // address
    }
    const std::size_t length = recording.size() - start;
    recording[start + 1] = static_cast<std::uint8_t>(length >> 8);
    recording[start + 2] = static_cast<std::uint8_t>(length & 0xFF);
  }
  std::vector<app::asterix::TargetReport> reports;
  reports.reserve(recording.size() / 59 + 1);  // the decoder's work, not the vector's growth
  for (auto _ : state) {
    reports.clear();
    app::asterix::DecodeCounts counts;
    app::asterix::decode_blocks(recording, reports, counts);
    benchmark::DoNotOptimize(reports.data());
    if (counts.damaged_blocks != 0) state.SkipWithError("damaged blocks in the generated recording");
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(recording.size()));
  state.counters["records"] = static_cast<double>(reports.size());
}
BENCHMARK(asterix_decode)->Unit(benchmark::kMillisecond);

// An hour of traffic at network size (docs/DESIGN.md T7): the aircraft of
// configs/network_hour.toml drawn (about 600 paths of 4 s fixes), then the
// hour's noise-free schedule of its ten radars and ADS-B (coverage, P_d aside).
void traffic_draw(benchmark::State& state) {
  sim::TrafficSpec spec;
  spec.name = "ac";
  spec.seed = 17;
  spec.aircraft_per_hour = 300.0;
  spec.centre_lat_deg = 49.5;
  spec.centre_lon_deg = 10.5;
  spec.width_m = spec.height_m = 800e3;
  spec.min_speed_mps = 150.0;
  spec.adsb_fraction = 0.6;
  std::size_t aircraft = 0;
  for (auto _ : state) {
    const auto traffic = sim::draw_traffic(spec, 3600.0);
    aircraft = traffic.size();
    benchmark::DoNotOptimize(traffic.data());
  }
  state.counters["aircraft"] = static_cast<double>(aircraft);
}
BENCHMARK(traffic_draw)->Unit(benchmark::kMillisecond);

void network_hour_schedule(benchmark::State& state) {
  const app::GeneralConfig config =
      app::load_run_config(BIASREG_SOURCE_DIR "/configs/network_hour.toml");
  const model::RegistrationSetup truth = config.truth(0);
  std::size_t reports = 0;
  for (auto _ : state) {
    const auto schedule = sim::report_schedule(truth, config.duration_s);
    reports = schedule.size();
    benchmark::DoNotOptimize(schedule.data());
  }
  state.counters["reports"] = static_cast<double>(reports);
  state.counters["reports_per_s"] = benchmark::Counter(
      static_cast<double>(reports), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(network_hour_schedule)->Unit(benchmark::kMillisecond);

// polar-regression streamed over trial 0 of configs/network_hour.toml run
// for state.range(0) minutes of its traffic (DESIGN G6): reports a second,
// and the most fixes, reports and buffer bytes it held at once, which do not
// grow with the length (in memory, after the draw: no CSV, no G5).
void network_polar_regression(benchmark::State& state) {
  toml::table root = toml::parse_file(BIASREG_SOURCE_DIR "/configs/network_hour.toml");
  const double duration_s = 60.0 * static_cast<double>(state.range(0));
  root["run"].as_table()->insert_or_assign("duration_s", duration_s);
  root["run"].as_table()->insert_or_assign("report_period_s", duration_s);
  const app::GeneralConfig config = app::load_run_config("network_hour.toml", root);
  const model::RegistrationSetup truth = config.truth(0);
  const auto schedule = sim::report_schedule(truth, duration_s);
  const std::vector<model::Report> reports =
      sim::trial_reports(truth, schedule, config.seed, 0, 0);
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  std::size_t most_fixes = 0, most_reports = 0, most_bytes = 0;
  for (auto _ : state) {
    est::PolarRegression estimator(known, reports.size());
    for (std::size_t k = 0; k < reports.size(); ++k) {
      estimator.add(reports[k]);
      if (k % 1024 == 0) {
        most_fixes = std::max(most_fixes, estimator.held_fixes());
        most_reports = std::max(most_reports, estimator.held_reports());
        most_bytes = std::max(most_bytes, estimator.buffer_bytes());
      }
    }
    const est::RegistrationEstimate& e = estimator.estimate();
    if (e.summary.status != est::Status::converged) state.SkipWithError("not converged");
    benchmark::DoNotOptimize(e.x.data());
  }
  state.counters["reports"] = static_cast<double>(reports.size());
  state.counters["reports_per_s"] = benchmark::Counter(
      static_cast<double>(reports.size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["most_fixes_held"] = static_cast<double>(most_fixes);
  state.counters["most_reports_held"] = static_cast<double>(most_reports);
  state.counters["most_buffer_MB"] = static_cast<double>(most_bytes) / 1e6;
}
BENCHMARK(network_polar_regression)->Arg(30)->Arg(60)->Arg(120)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  register_estimator_benchmarks();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
