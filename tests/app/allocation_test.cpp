// Proves the per-trial loop allocates nothing: the global operator new is
// replaced by a counting one, and trials after the first must not call it.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "app/monte_carlo.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

// None of them inlined: GCC would pair an inlined malloc() or free() with
// the other side's operator (-Wmismatched-new-delete), though all three are
// these replacements.
[[gnu::noinline]] void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace biasreg::app {
namespace {

TEST(PerTrialLoop, AllocatesNothingAfterTheFirstTrial) {
  RunConfig config;
  config.steps = 50;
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
    config.estimators.push_back(make_estimator(entry->name));
  }
  config.estimators.push_back(make_estimator("wnls", "wnls-corrected", {{"weights", "corrected"}}));
  config.estimators.push_back(make_estimator("ekf", "ukf", {{"update", "unscented"}}));

  const auto truth = sim::make_truth(config.scenarios[0].motion, config.steps, 1.0);
  TrialRunner runner(config);
  std::vector<double> record(runner.record_size());
  runner.run(0, truth, 0, record.data());  // warm-up: buffers reach their capacity
  const long before = g_allocations.load();
  for (long trial = 1; trial <= 20; ++trial) runner.run(0, truth, trial, record.data());
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(before, 0);  // the counter does count
}

}  // namespace
}  // namespace biasreg::app

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
