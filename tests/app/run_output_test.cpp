// summary.json's final statistics (app/io/run_output) against a recomputation
// from the trials themselves: the same trials drawn here (sim::generate_trial),
// each estimator run step by step on them, and the RMSE, mean error and
// efficiency of its last step computed in this file.
#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "app/config/estimator_spec.hpp"
#include "app/config/run_config.hpp"
#include "model/angles.hpp"
#include "sim/trial_generator.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

// The last row of a scenario's rmse.csv as numbers, for `estimator`.
std::vector<double> last_rmse_row(const std::string& csv, const std::string& estimator) {
  std::istringstream lines(csv);
  std::string line, last;
  while (std::getline(lines, line)) {
    if (line.find("," + estimator + ",") != std::string::npos) last = line;
  }
  std::vector<double> values;
  std::istringstream cells(last);
  std::string cell;
  int column = 0;
  while (std::getline(cells, cell, ',')) {
    if (column++ >= 2) values.push_back(std::stod(cell));
  }
  return values;
}

TEST(RunOutput, FinalStatisticsAreTheTrialsOwn) {
  constexpr long kTrials = 40;
  TempDir dir;
  const std::string path = config_path("paper.toml");
  const ProgramResult r = run_biasreg(
      "run '" + path + "' --out out --trials " + std::to_string(kTrials) + " --threads 2", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  const app::RunConfig config = app::load_paper_config(path);
  const Eigen::Vector2d truth(config.radar.range_bias_m, config.radar.bearing_bias_rad);
  for (std::size_t s = 0; s < config.scenarios.size(); ++s) {
    const auto steps =
        sim::make_truth(config.scenarios[s].motion, config.steps, config.sample_time_s);
    const std::string rmse_csv =
        read_file(dir.path() / "out" / config.scenarios[s].name / "rmse.csv");
    for (const app::EstimatorSpec& spec : config.estimators) {
      Eigen::Vector2d sum = Eigen::Vector2d::Zero(), squares = Eigen::Vector2d::Zero();
      auto estimator = app::make_recursive(spec, config.noise(), config.steps);
      std::vector<sim::SensorSample> samples(steps.size());
      for (long trial = 0; trial < kTrials; ++trial) {
        sim::generate_trial(steps, config.radar, config.gps, config.seed, s,
                            static_cast<std::uint64_t>(trial), samples);
        estimator->reset();
        est::BiasEstimate last;
        for (std::size_t k = 0; k < steps.size(); ++k) {
          last = estimator->update({steps[k].time_s, samples[k].range_m, samples[k].bearing_rad,
                                    samples[k].gps_m});
        }
        const Eigen::Vector2d error(last.bias[0] - truth[0],
                                    model::wrap_angle(last.bias[1] - truth[1]));
        sum += error;
        squares += error.cwiseProduct(error);
      }
      const Eigen::Vector2d mean = sum / kTrials;
      const Eigen::Vector2d rmse = (squares / kTrials).cwiseSqrt();
      const auto& e = summary["scenarios"][s]["estimators"][spec.name];
      const std::vector<double> row = last_rmse_row(rmse_csv, spec.name);
      ASSERT_EQ(row.size(), 7u) << spec.name;
      for (int i = 0; i < 2; ++i) {
        const double final_rmse = e["final_rmse"][i].get<double>();
        EXPECT_NEAR(final_rmse, rmse[i], 1e-7 * rmse[i]) << spec.name << " " << i;
        EXPECT_NEAR(e["final_mean_error"][i].get<double>(), mean[i], 1e-7 * rmse[i])
            << spec.name << " " << i;
        EXPECT_DOUBLE_EQ(e["final_efficiency"][i].get<double>(),
                         final_rmse / e["final_crlb_sqrt"][i].get<double>());
        EXPECT_DOUBLE_EQ(row[static_cast<std::size_t>(i)], final_rmse) << "rmse.csv's last step";
        EXPECT_DOUBLE_EQ(row[static_cast<std::size_t>(2 + i)], e["final_mean_error"][i].get<double>());
        EXPECT_DOUBLE_EQ(row[static_cast<std::size_t>(4 + i)], e["final_crlb_sqrt"][i].get<double>());
      }
    }
  }
}

}  // namespace
}  // namespace biasreg::test
