// The runner's per-trial hook (RunOptions::observer): each scenario, trial,
// estimator and evaluation seen once, the same values for any thread count,
// and their errors folding to the run's own RMSE.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <tuple>
#include <string>
#include <vector>

#include "app/config/run_config.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::app {
namespace {

// Keeps each point's count and range-bias estimate at its own index: no two
// calls write the same element, so the threads need no lock.
class Keeping final : public TrialObserver {
 public:
  explicit Keeping(const GeneralConfig& c)
      : trials_(static_cast<std::size_t>(c.trials)),
        estimators_(c.estimators.size()),
        evaluations_(static_cast<std::size_t>(c.evaluations())),
        seen(c.scenarios.size() * trials_ * estimators_ * evaluations_, 0),
        range(seen.size(), std::nan("")) {}
  std::size_t index(std::size_t s, std::size_t t, std::size_t e, std::size_t k) const {
    return ((s * trials_ + t) * estimators_ + e) * evaluations_ + k;
  }
  void estimated(const TrialPoint& at, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Eigen::Ref<const Eigen::MatrixXd>& covariance, est::Status,
                 double) override {
    const std::size_t i =
        index(at.scenario, static_cast<std::size_t>(at.trial),
              static_cast<std::size_t>(at.estimator), static_cast<std::size_t>(at.evaluation));
    ++seen[i];
    range[i] = x[0];
    if (x.size() != 2 || covariance.rows() != 2 || covariance.cols() != 2) range[i] = -1.0;
  }

  std::size_t trials_, estimators_, evaluations_;
  std::vector<int> seen;
  std::vector<double> range;
};

GeneralConfig quick(long trials) {
  RunConfig paper = load_paper_config(std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml");
  paper.trials = trials;
  paper.steps = 12;
  return general_form(paper);
}

TEST(TrialObserver, SeesEveryPointOnceWithTheValuesTheRunFolds) {
  const GeneralConfig c = quick(37);  // 37: not a multiple of a block
  Keeping kept(c);
  RunOptions options;
  options.threads = 2;
  options.observer = &kept;
  const std::vector<GeneralScenarioResult> results = run_general_monte_carlo(c, options);
  for (int n : kept.seen) ASSERT_EQ(n, 1);
  for (std::size_t s = 0; s < c.scenarios.size(); ++s) {
    const model::RegistrationSetup truth = c.truth(s);
    const double beta = model::ParameterLayout(truth).pack(truth)[0];
    for (std::size_t e = 0; e < c.estimators.size(); ++e) {
      for (std::size_t k = 0; k < kept.evaluations_; ++k) {
        double sum = 0.0;
        for (std::size_t t = 0; t < kept.trials_; ++t) {
          const double d = kept.range[kept.index(s, t, e, k)] - beta;
          sum += d * d;
        }
        const double mine = std::sqrt(sum / static_cast<double>(kept.trials_));
        const GeneralEvaluationStats& st = results[s].estimators[e].evaluations[k];
        const double run = std::sqrt(st.error[0].mean_square()[0]);
        EXPECT_NEAR(mine, run, 1e-9 * run) << s << " " << e << " " << k;
      }
    }
  }
}

// Trials with a paper-model estimator run two at a time, their steps
// interleaved: each trial's estimates are those it gives alone.  Blocks of
// one trial run every trial alone; blocks of 7 pair trials 0-1, 2-3, 4-5
// and leave 6 alone.  Every point's estimate, bias by bias, and NEES.
TEST(TrialObserver, TrialsRunTwoAtATimeGiveTheirOwnEstimates) {
  class Everything final : public TrialObserver {
   public:
    void estimated(const TrialPoint& at, const Eigen::Ref<const Eigen::VectorXd>& x,
                   const Eigen::Ref<const Eigen::MatrixXd>&, est::Status status,
                   double nees) override {
      const std::lock_guard<std::mutex> lock(mutex_);
      seen[{at.scenario, at.trial, at.estimator, at.evaluation}] = {
          x[0], x[1], nees, static_cast<double>(status)};
    }
    std::map<std::tuple<std::size_t, long, int, int>, std::array<double, 4>> seen;

   private:
    std::mutex mutex_;
  };
  auto run = [](long block_trials) {
    GeneralConfig c = quick(7);
    c.block_trials = block_trials;
    Everything kept;
    RunOptions options;
    options.threads = 2;
    options.observer = &kept;
    run_general_monte_carlo(c, options);
    return kept.seen;
  };
  const auto alone = run(1), paired = run(7);
  ASSERT_EQ(alone.size(), paired.size());
  ASSERT_GT(alone.size(), 0u);
  for (const auto& [point, values] : alone) {
    const auto at = paired.find(point);
    ASSERT_NE(at, paired.end());
    for (std::size_t v = 0; v < values.size(); ++v) {
      EXPECT_EQ(std::memcmp(&values[v], &at->second[v], sizeof(double)), 0)
          << "trial " << std::get<1>(point) << " estimator " << std::get<2>(point)
          << " evaluation " << std::get<3>(point) << " value " << v;
    }
  }
}

TEST(TrialObserver, TheSameValuesForOneAndThreeThreads) {
  const GeneralConfig c = quick(21);
  Keeping one(c), three(c);
  RunOptions options;
  options.threads = 1;
  options.observer = &one;
  static_cast<void>(run_general_monte_carlo(c, options));
  options.threads = 3;
  options.observer = &three;
  static_cast<void>(run_general_monte_carlo(c, options));
  EXPECT_EQ(one.range, three.range);
}

}  // namespace
}  // namespace biasreg::app
