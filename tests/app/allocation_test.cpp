// Proves the per-trial loop allocates nothing: the global operator new is
// replaced by a counting one, and trials after the first must not call it.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "app/config/general_config.hpp"
#include "app/config/run_config.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "sim/registration_world.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

// Every form replaced, so that no allocation of the sanitizer's own is freed
// here; none of them inlined: GCC would pair an inlined malloc() or free()
// with the other side's operator (-Wmismatched-new-delete), though all are
// these replacements.
[[gnu::noinline]] void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  ++g_allocations;  // e.g. std::stable_sort's buffer
  return std::malloc(size ? size : 1);
}
[[gnu::noinline]] void* operator new[](std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(size ? size : 1);
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace biasreg::app {
namespace {

// The paper form's trials through the one runner (its step view on), every
// paper-model estimator on the pairs: blocks after the first allocate nothing.
TEST(PerTrialLoop, AllocatesNothingAfterTheFirstBlock) {
  RunConfig config;
  config.steps = 50;
  config.trials = 64;
  config.block_trials = 16;
  ScenarioConfig ct;
  ct.name = "ct";
  ct.motion = {sim::MotionKind::constant_turn,
               {2500.0, 2500.0},
               Eigen::Vector2d::Zero(),
               30.0,
               3.14159,
               0.05};
  config.scenarios.push_back(ct);
  // Every registered estimator, and the variants with their own buffers.
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (!entry->solves_paper_model()) continue;
    config.estimators.push_back(make_estimator(entry->name));
  }
  config.estimators.push_back(make_estimator("wnls", "wnls-corrected", {{"weights", "corrected"}}));
  config.estimators.push_back(make_estimator("ekf", "ukf", {{"update", "unscented"}}));

  GeneralRun run(general_form(config), 1, nullptr);
  ASSERT_EQ(run.blocks(), 4u);
  std::vector<double> statistics;
  run.compute(0, statistics);  // warm-up: buffers reach their capacity
  const long before = g_allocations.load();
  for (std::size_t block = 1; block < run.blocks(); ++block) run.compute(block, statistics);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(before, 0);  // the counter does count
}

// Every general-model estimator's runner over trials of configs/atc.toml (two
// radars, all four biases, five aircraft, ADS-B on three), evaluated every
// 40 s as `biasreg run` does: trials after the first allocate nothing.
TEST(GeneralRunner, AllocatesNothingAfterTheFirstTrial) {
  const GeneralConfig config = load_run_config(BIASREG_SOURCE_DIR "/configs/atc.toml");
  const model::RegistrationSetup truth = config.truth(0);
  model::RegistrationSetup known = truth;
  for (model::RadarSetup& radar : known.radars) radar.biases.setZero();
  const auto schedule = sim::report_schedule(truth, config.duration_s);
  std::vector<std::size_t> prefix;
  for (int k = 1; k <= config.evaluations(); ++k) {
    std::size_t n = 0;
    while (n < schedule.size() && schedule[n].time_s <= config.evaluation_time(k) + 1e-9) ++n;
    prefix.push_back(n);
  }
  std::vector<model::Report> reports(schedule.size());
  const model::Sensors sensors(truth);
  int runners = 0;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (!entry->solves_general_model()) continue;
    ++runners;
    const long start = g_allocations.load();
    const EstimatorSpec spec = make_estimator(entry->name);
    auto runner = spec.estimator->general()->runner(known, schedule.size());
    long before = 0;
    for (long trial = 0; trial <= 3; ++trial) {
      if (trial == 1) before = g_allocations.load();  // trial 0 sizes the buffers
      sim::generate_reports(sensors, schedule, config.seed, 0, static_cast<std::uint64_t>(trial),
                            reports);
      runner->reset();
      for (std::size_t n : prefix) {
        const est::RegistrationEstimate& r = runner->update(std::span(reports.data(), n));
        ASSERT_EQ(r.summary.status, est::Status::converged) << entry->name;
      }
    }
    EXPECT_EQ(g_allocations.load() - before, 0) << entry->name;
    EXPECT_GT(before - start, 0) << "the counter does count";
  }
  EXPECT_GT(runners, 0);
}

}  // namespace
}  // namespace biasreg::app

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
