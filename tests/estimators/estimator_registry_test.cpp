// Every registered estimator (estimators/estimator_registry.hpp), with no list
// of names: batch and recursive forms agree, the options schema matches the
// parser, unknown options are refused.  Zero allocations per trial and thread
// determinism are checked for every entry in app/allocation_test.cpp and
// app/monte_carlo_test.cpp.
#include "estimators/estimator_registry.hpp"

#include <fstream>

#include "app/estimator_spec.hpp"
#include "app/input_error.hpp"
#include "app/observation_csv.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

const est::SensorNoise kNoise{1.0, 0.01, 10.0};

std::vector<est::Observation> dataset() {
  return read_observations(test::data_path("sample_paper_cv.csv"));
}

class EveryEstimator : public ::testing::TestWithParam<const est::EstimatorEntry*> {};

// The recursive form after n steps is the batch solve over those n steps.
TEST_P(EveryEstimator, RecursiveEqualsBatchAtTheLastStep) {
  const est::EstimatorEntry& entry = *GetParam();
  const auto rows = dataset();
  const EstimatorSpec spec = make_estimator(entry.name);
  const est::BiasEstimate batch = estimate_batch(spec, rows, kNoise);
  ASSERT_EQ(batch.status, est::Status::converged) << entry.name;
  ASSERT_TRUE(batch.bias.allFinite() && batch.covariance.allFinite()) << entry.name;
  auto recursive = make_recursive(spec, kNoise, static_cast<int>(rows.size()));
  est::BiasEstimate last;
  for (const est::Observation& obs : rows) last = recursive->update(obs);
  EXPECT_NEAR(last.bias[0], batch.bias[0], 1e-6 * (1.0 + std::abs(batch.bias[0]))) << entry.name;
  EXPECT_NEAR(last.bias[1], batch.bias[1], 1e-9 * (1.0 + std::abs(batch.bias[1]))) << entry.name;
  // Resetting starts a new trial: the same data give the same answer.
  recursive->reset();
  est::BiasEstimate again;
  for (const est::Observation& obs : rows) again = recursive->update(obs);
  EXPECT_EQ(again.bias, last.bias) << entry.name;
}

// Each documented option, given its documented default, changes nothing: the
// schema and the parser agree.
TEST_P(EveryEstimator, DocumentedDefaultsAreTheDefaults) {
  const est::EstimatorEntry& entry = *GetParam();
  const auto rows = dataset();
  const est::BiasEstimate plain = estimate_batch(make_estimator(entry.name), rows, kNoise);
  for (const est::OptionHelp& option : entry.options) {
    const EstimatorSpec spec = make_estimator(
        entry.name, "", {{std::string(option.key), std::string(option.default_value)}});
    EXPECT_EQ(estimate_batch(spec, rows, kNoise).bias, plain.bias)
        << entry.name << " " << option.key;
  }
}

TEST_P(EveryEstimator, UnknownOptionIsRefused) {
  const est::EstimatorEntry& entry = *GetParam();
  try {
    make_estimator(entry.name, "", {{"no_such_option", "1"}});
    ADD_FAILURE() << entry.name << " accepted an unknown option";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("takes no option 'no_such_option'"), std::string::npos)
        << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryEstimator,
                         ::testing::ValuesIn(est::estimator_registry().begin(),
                                             est::estimator_registry().end()),
                         [](const auto& test_info) {
                           std::string name(test_info.param->name);
                           for (char& c : name) {
                             if (c == '-') c = '_';
                           }
                           return name;
                         });

TEST(EstimatorRegistry, NamesAreUniqueAndFound) {
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    EXPECT_EQ(est::find_estimator(entry->name), entry);
    EXPECT_FALSE(entry->summary.empty());
  }
  EXPECT_EQ(est::find_estimator("magic"), nullptr);
  EXPECT_EQ(est::estimator_names(), "wnls, taylor, polar-wls, exact-ml, ekf");
}

}  // namespace
}  // namespace biasreg::app
