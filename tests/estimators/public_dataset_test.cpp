// The public recorded dataset (tests/data/sample_paper_cv.csv, a copy of the
// project's shared reference data) against independently computed answers.
#include <fstream>
#include <nlohmann/json.hpp>

#include "app/config/estimator_spec.hpp"
#include "app/io/observation_csv.hpp"
#include "estimators/wnls.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

struct PublicDataset : ::testing::Test {
  void SetUp() override {
    std::ifstream in(test::data_path("answers.json"));
    ASSERT_TRUE(in);
    answers = nlohmann::json::parse(in)["sample_paper_cv"];
    rows = read_observations(test::data_path("sample_paper_cv.csv"));
    noise = {answers["sigma_range"], answers["sigma_bearing"], answers["sigma_gps"]};
  }
  est::BiasEstimate run(std::string_view kind) {
    return estimate_batch(make_estimator(kind), rows, noise);
  }
  static Eigen::Matrix2d matrix(const nlohmann::json& m) {
    Eigen::Matrix2d out;
    out << m[0][0], m[0][1], m[1][0], m[1][1];
    return out;
  }
  nlohmann::json answers;
  std::vector<est::Observation> rows;
  est::SensorNoise noise;
};

TEST_F(PublicDataset, HasFiftyRows) { EXPECT_EQ(rows.size(), answers["steps"].get<std::size_t>()); }

TEST_F(PublicDataset, WnlsMatchesAnswer) {
  const est::BiasEstimate r = run("wnls");
  EXPECT_NEAR(r.bias[0], answers["wnls"][0].get<double>(), 1e-6);
  EXPECT_NEAR(r.bias[1], answers["wnls"][1].get<double>(), 1e-9);
  EXPECT_VEC_NEAR(r.covariance, matrix(answers["wnls_cov"]), 1e-6 * r.covariance.norm());
  EXPECT_NEAR(r.final_cost, answers["wnls_cost"].get<double>(), 1e-8 * r.final_cost);
}

TEST_F(PublicDataset, TaylorMatchesAnswer) {
  const est::BiasEstimate r = run("taylor");
  EXPECT_NEAR(r.bias[0], answers["taylor"][0].get<double>(), 1e-9);
  EXPECT_NEAR(r.bias[1], answers["taylor"][1].get<double>(), 1e-12);
}

TEST_F(PublicDataset, PolarWlsMatchesAnswer) {
  const est::BiasEstimate r = run("polar-wls");
  EXPECT_NEAR(r.bias[0], answers["polar_wls"][0].get<double>(), 1e-9);
  EXPECT_NEAR(r.bias[1], answers["polar_wls"][1].get<double>(), 1e-12);
  EXPECT_VEC_NEAR(r.covariance, matrix(answers["polar_wls_cov"]), 1e-9 * r.covariance.norm());
}

TEST_F(PublicDataset, ExactMlMatchesAnswer) {
  const est::BiasEstimate r = run("exact-ml");
  EXPECT_NEAR(r.bias[0], answers["exact_ml"][0].get<double>(), 1e-5);
  EXPECT_NEAR(r.bias[1], answers["exact_ml"][1].get<double>(), 1e-8);
  EXPECT_VEC_NEAR(r.covariance, matrix(answers["exact_ml_cov"]), 1e-6 * r.covariance.norm());
}

// The O(1) running-sum recursion and a fresh batch solve over steps 1..n agree
// at every n on the recorded data (DESIGN 3, recursive use).
TEST_F(PublicDataset, RecursiveWnlsMatchesBatchAtEveryStep) {
  for (est::Conversion conversion : {est::Conversion::conditional, est::Conversion::classical,
                                     est::Conversion::unbiased, est::Conversion::posterior}) {
    est::WnlsOptions options;
    options.conversion = conversion;
    est::RecursiveWnls recursive(noise, options, static_cast<int>(rows.size()));
    for (std::size_t n = 1; n <= rows.size(); ++n) {
      const est::BiasEstimate r = recursive.update(rows[n - 1]);
      const est::BiasEstimate b = est::estimate_wnls(std::span(rows.data(), n), noise, options);
      ASSERT_EQ(r.status, est::Status::converged) << n;
      EXPECT_NEAR(r.bias[0], b.bias[0], 1e-9 * std::abs(b.bias[0])) << "n=" << n;
      EXPECT_NEAR(r.bias[1], b.bias[1], 1e-9 * std::abs(b.bias[1])) << "n=" << n;
      EXPECT_VEC_NEAR(r.covariance, b.covariance, 1e-6 * b.covariance.norm());
    }
  }
}

TEST_F(PublicDataset, EkfIsCloseToExactMl) {
  // No reference answer for the EKF: it must land within a CRLB sigma of exact ML.
  const est::BiasEstimate r = run("ekf");
  EXPECT_NEAR(r.bias[0], answers["exact_ml"][0].get<double>(), std::sqrt(2.02));
  EXPECT_NEAR(r.bias[1], answers["exact_ml"][1].get<double>(), std::sqrt(2.4e-6));
}

}  // namespace
}  // namespace biasreg::app
