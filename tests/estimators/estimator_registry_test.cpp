// Every registered estimator (estimators/estimator_registry.hpp), with no list
// of names: for each model it solves, batch and recursive (runner) forms
// agree, the options schema matches the parser, unknown options are refused.
// Zero allocations per trial and thread determinism are checked for every
// entry in app/allocation_test.cpp, app/monte_carlo_test.cpp and
// app/general_cli_test.cpp.
#include "estimators/estimator_registry.hpp"

#include <cmath>
#include <fstream>

#include "app/config/estimator_spec.hpp"
#include "app/io/input_error.hpp"
#include "app/io/observation_csv.hpp"
#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

const est::SensorNoise kNoise{1.0, 0.01, 10.0};

std::vector<est::Observation> dataset() {
  return read_observations(test::data_path("sample_paper_cv.csv"));
}

std::vector<const est::EstimatorEntry*> solving(unsigned models) {
  std::vector<const est::EstimatorEntry*> out;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (entry->models & models) out.push_back(entry);
  }
  return out;
}

std::string test_name(const ::testing::TestParamInfo<const est::EstimatorEntry*>& info) {
  std::string name(info.param->name);
  for (char& c : name) {
    if (c == '-') c = '_';
  }
  return name;
}

// ---------------------------------------------------------------- paper model

class EveryEstimator : public ::testing::TestWithParam<const est::EstimatorEntry*> {};

// The recursive form after n steps is the batch solve over those n steps.
TEST_P(EveryEstimator, RecursiveEqualsBatchAtTheLastStep) {
  const est::EstimatorEntry& entry = *GetParam();
  const auto rows = dataset();
  const EstimatorSpec spec = make_estimator(entry.name);
  const est::BiasEstimate batch = estimate_batch(spec, rows, kNoise);
  // The Taylor baseline's linearisation misfits a moving target (DESIGN B1): poor fit.
  ASSERT_TRUE(batch.status == est::Status::converged || batch.status == est::Status::poor_fit)
      << entry.name << ": " << est::to_string(batch.status);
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
// The options an option's documented default applies with (OptionHelp::applies_with).
std::vector<OptionText> context_of(const est::OptionHelp& option) {
  std::vector<OptionText> context;
  if (!option.applies_with.empty()) {
    const std::string with(option.applies_with);
    const std::size_t equals = with.find('=');
    EXPECT_NE(equals, std::string::npos) << option.key;
    if (equals != std::string::npos) {
      context.push_back({with.substr(0, equals), with.substr(equals + 1)});
    }
  }
  return context;
}

TEST_P(EveryEstimator, DocumentedDefaultsAreTheDefaults) {
  const est::EstimatorEntry& entry = *GetParam();
  if (entry.options.empty()) GTEST_SKIP() << entry.name << " takes no option";
  const auto rows = dataset();
  for (const est::OptionHelp& option : entry.options) {
    const auto context = context_of(option);
    const est::BiasEstimate plain = estimate_batch(make_estimator(entry.name, "", context), rows, kNoise);
    auto given = context;
    given.push_back({std::string(option.key), std::string(option.default_value)});
    EXPECT_EQ(estimate_batch(make_estimator(entry.name, "", given), rows, kNoise).bias, plain.bias)
        << entry.name << " " << option.key;
  }
}

// DESIGN G8: every estimator states its fit (2 n - 2 degrees of freedom for
// a solve over n steps, 4 n - 2 innovations for the filter), and data whose noise
// is ten times what the estimator is told fail it: `poor-fit`, never converged.
TEST_P(EveryEstimator, UnderstatedNoiseIsPoorFit) {
  const est::EstimatorEntry& entry = *GetParam();
  const auto rows = dataset();
  const double n = static_cast<double>(rows.size());
  const EstimatorSpec spec = make_estimator(entry.name);
  const est::BiasEstimate honest = estimate_batch(spec, rows, kNoise);
  // A solve: 2 n residuals, 2 unknowns (or 4 n and 2 n + 2 for exact ML); the
  // filter: a radar innovation a step and a GPS one from the second.
  EXPECT_TRUE(honest.fit.degrees_of_freedom == 2.0 * n - 2.0 ||
              honest.fit.degrees_of_freedom == 4.0 * n - 2.0)
      << entry.name << ": " << honest.fit.degrees_of_freedom;
  EXPECT_TRUE(std::isfinite(honest.fit.threshold)) << entry.name;
  EXPECT_EQ(honest.fit.cost, honest.final_cost) << entry.name;
  const est::SensorNoise understated{kNoise.sigma_range_m / 10.0, kNoise.sigma_bearing_rad / 10.0,
                                     kNoise.sigma_gps_m / 10.0};
  const est::BiasEstimate r = estimate_batch(spec, rows, understated);
  EXPECT_EQ(r.status, est::Status::poor_fit) << entry.name;
  EXPECT_GT(r.fit.cost, r.fit.threshold) << entry.name;
  // Step by step too, once there are degrees of freedom to test.
  auto recursive = make_recursive(spec, understated, static_cast<int>(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const est::BiasEstimate step = recursive->update(rows[k]);
    if (k >= 10) {
      EXPECT_NE(step.status, est::Status::converged) << entry.name << " step " << k;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryEstimator, ::testing::ValuesIn(solving(est::kPaperModel)),
                         test_name);

// -------------------------------------------------------------- general model

// The ATC case (two radars, all four biases, ADS-B on two of three aircraft)
// over 120 s, with noise.
struct GeneralCase {
  model::RegistrationSetup known = test::atc_setup();
  std::vector<model::Report> reports;
  GeneralCase() {
    const model::RegistrationSetup truth = known;
    const auto schedule = sim::report_schedule(truth, 120.0);
    reports.resize(schedule.size());
    sim::generate_reports(truth, schedule, 11, 0, 0, reports);
    for (model::RadarSetup& radar : known.radars) radar.biases.setZero();  // all estimated
  }
};

class EveryGeneralEstimator : public ::testing::TestWithParam<const est::EstimatorEntry*> {};

// The runner evaluated on growing prefixes ends where the batch solve over
// every report does, and a reset starts the same trial over.
TEST_P(EveryGeneralEstimator, RunnerEqualsBatchAtTheLastEvaluation) {
  const est::EstimatorEntry& entry = *GetParam();
  const GeneralCase c;
  const EstimatorSpec spec = make_estimator(entry.name);
  const est::RegistrationEstimate batch = spec.estimator->general()->estimate_general(c.known, c.reports);
  ASSERT_EQ(batch.summary.status, est::Status::converged) << entry.name;
  const int nb = model::ParameterLayout(c.known).bias_count();
  ASSERT_EQ(batch.bias_covariance.rows(), nb) << entry.name;
  ASSERT_TRUE(batch.x.allFinite() && batch.bias_covariance.allFinite()) << entry.name;
  auto runner = spec.estimator->general()->runner(c.known, c.reports.size());
  Eigen::VectorXd last;
  for (int pass = 0; pass < 2; ++pass) {
    runner->reset();
    for (std::size_t n : {c.reports.size() / 4, c.reports.size() / 2, c.reports.size()}) {
      const est::RegistrationEstimate& r = runner->update(std::span(c.reports.data(), n));
      ASSERT_NE(r.summary.status, est::Status::singular) << entry.name << " at " << n;
    }
    const Eigen::VectorXd x = runner->update(c.reports).x;
    for (int i = 0; i < nb; ++i) {
      const double sigma = std::sqrt(batch.bias_covariance(i, i));
      EXPECT_NEAR(x[i], batch.x[i], 1e-3 * sigma) << entry.name << " bias " << i;
    }
    if (pass == 1) {
      EXPECT_EQ(x, last) << entry.name << ": reset did not start over";
    }
    last = x;
  }
}

// (An option documented as applying with another, e.g. gate_sigma with
// loss = huber, is compared under that other.)
TEST_P(EveryGeneralEstimator, DocumentedDefaultsAreTheDefaults) {
  const est::EstimatorEntry& entry = *GetParam();
  if (entry.options.empty()) GTEST_SKIP() << entry.name << " takes no option";
  const GeneralCase c;
  for (const est::OptionHelp& option : entry.options) {
    const auto context = context_of(option);
    const Eigen::VectorXd plain = make_estimator(entry.name, "", context)
                                      .estimator->general()
                                      ->estimate_general(c.known, c.reports)
                                      .x;
    auto given = context;
    given.push_back({std::string(option.key), std::string(option.default_value)});
    const EstimatorSpec spec = make_estimator(entry.name, "", given);
    EXPECT_EQ(spec.estimator->general()->estimate_general(c.known, c.reports).x, plain)
        << entry.name << " " << option.key;
  }
}

// DESIGN G8 on the general model: honest data pass the fit test, and the
// same reports with every sigma told ten times too small fail it.
TEST_P(EveryGeneralEstimator, UnderstatedNoiseIsPoorFit) {
  const est::EstimatorEntry& entry = *GetParam();
  const GeneralCase c;
  const EstimatorSpec spec = make_estimator(entry.name);
  const est::RegistrationEstimate honest = spec.estimator->general()->estimate_general(c.known, c.reports);
  EXPECT_EQ(honest.summary.status, est::Status::converged) << entry.name;
  EXPECT_GT(honest.summary.fit.degrees_of_freedom, 0.0) << entry.name;
  EXPECT_LE(honest.summary.fit.cost, honest.summary.fit.threshold) << entry.name;
  model::RegistrationSetup understated = c.known;
  for (model::RadarSetup& radar : understated.radars) {
    radar.sigma_range_m /= 10.0;
    radar.sigma_bearing_rad /= 10.0;
  }
  for (model::ReferenceSetup& reference : understated.references) reference.sigma_m /= 10.0;
  const est::RegistrationEstimate r = spec.estimator->general()->estimate_general(understated, c.reports);
  EXPECT_EQ(r.summary.status, est::Status::poor_fit) << entry.name;
  EXPECT_GT(r.summary.fit.cost, r.summary.fit.threshold) << entry.name;
}

// DESIGN D6: every general estimator takes a robust loss.  The ATC case over
// 240 s with 5 % clutter on each radar and 2 % of the fixes given another
// aircraft: least squares fails its fit test; with loss = huber (and its
// default gate) each is converged, drops at least 90 % of the clutter, and
// puts every bias within 5 claimed sigmas of the truth.
TEST_P(EveryGeneralEstimator, RobustLossSurvivesOutliers) {
  const est::EstimatorEntry& entry = *GetParam();
  const test::OutlierCase c(0.05, 0.02, 13);
  ASSERT_GT(c.clutter, 10);
  const model::RegistrationSetup& truth = c.truth;
  const model::RegistrationSetup& known = c.known;
  const std::vector<model::Report>& reports = c.reports;
  const int clutter = c.clutter;
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());

  const est::RegistrationEstimate plain =
      make_estimator(entry.name).estimator->general()->estimate_general(known, reports);
  EXPECT_NE(plain.summary.status, est::Status::converged) << entry.name;
  const est::RegistrationEstimate r = make_estimator(entry.name, "", {{"loss", "huber"}})
                                          .estimator->general()
                                          ->estimate_general(known, reports);
  ASSERT_EQ(r.summary.status, est::Status::converged) << entry.name;
  EXPECT_GE(r.summary.dropped, clutter * 9 / 10) << entry.name;
  for (int i = 0; i < layout.bias_count(); ++i) {
    const bool angle = model::bias_info(layout.biases()[static_cast<std::size_t>(i)].kind).wraps;
    const double error = angle ? model::wrap_angle(r.x[i] - beta[i]) : r.x[i] - beta[i];
    EXPECT_NEAR(error, 0.0, 5.0 * std::sqrt(r.bias_covariance(i, i)))
        << entry.name << " " << layout.name(i);
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryGeneralEstimator,
                         ::testing::ValuesIn(solving(est::kGeneralModel)), test_name);

// ------------------------------------------------------------------ every one

class AnyEstimator : public ::testing::TestWithParam<const est::EstimatorEntry*> {};

TEST_P(AnyEstimator, UnknownOptionIsRefused) {
  const est::EstimatorEntry& entry = *GetParam();
  try {
    make_estimator(entry.name, "", {{"no_such_option", "1"}});
    ADD_FAILURE() << entry.name << " accepted an unknown option";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("takes no option 'no_such_option'"), std::string::npos)
        << e.what();
  }
}

// An entry solves some model, and only the forms of the models it names exist.
TEST_P(AnyEstimator, ImplementsTheFormsOfItsModels) {
  const est::EstimatorEntry& entry = *GetParam();
  EXPECT_TRUE(entry.solves_paper_model() || entry.solves_general_model()) << entry.name;
  const EstimatorSpec spec = make_estimator(entry.name);
  const GeneralCase c;
  const auto rows = dataset();
  // The entry's models are what its configured estimator implements.
  EXPECT_EQ(spec.estimator->paper() != nullptr, entry.solves_paper_model()) << entry.name;
  EXPECT_EQ(spec.estimator->general() != nullptr, entry.solves_general_model()) << entry.name;
  if (entry.solves_paper_model()) {
    EXPECT_NE(spec.estimator->paper()->recursive(kNoise, 10), nullptr) << entry.name;
    EXPECT_EQ(spec.estimator->paper()->estimate(rows, kNoise).bias.size(), 2) << entry.name;
  }
  if (entry.solves_general_model()) {
    EXPECT_NE(spec.estimator->general()->runner(c.known, 10), nullptr) << entry.name;
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, AnyEstimator,
                         ::testing::ValuesIn(est::estimator_registry().begin(),
                                             est::estimator_registry().end()),
                         test_name);

TEST(EstimatorRegistry, NamesAreUniqueAndFound) {
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    EXPECT_EQ(est::find_estimator(entry->name), entry);
    EXPECT_FALSE(entry->summary.empty());
  }
  EXPECT_EQ(est::find_estimator("magic"), nullptr);
  // DESIGN 6's order, then the general model's.
  EXPECT_EQ(est::estimator_names(", ", est::kPaperModel), "wnls, taylor, polar-wls, exact-ml, ekf");
  EXPECT_EQ(est::estimator_names(", ", est::kGeneralModel), "ekf, trajectory-ml, polar-regression");
  EXPECT_EQ(est::estimator_names(),
            "wnls, taylor, polar-wls, exact-ml, ekf, trajectory-ml, polar-regression");
}

}  // namespace
}  // namespace biasreg::app
