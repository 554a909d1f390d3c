#include "app/run/general_monte_carlo.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "app/app_test_helpers.hpp"
#include "app/config/run_config.hpp"
#include "app/io/run_output.hpp"
#include "estimators/error_model.hpp"
#include "test_helpers.hpp"

extern char** environ;

namespace biasreg::app {
namespace {

namespace fs = std::filesystem;

// The paper form's run: its general form through the one runner.
std::vector<GeneralScenarioResult> run_monte_carlo(const RunConfig& config,
                                                   const RunOptions& options) {
  return run_general_monte_carlo(general_form(config), options);
}

RunConfig small_config(long trials, int steps) {
  RunConfig c = load_paper_config(std::string(BIASREG_SOURCE_DIR) + "/configs/paper.toml");
  c.trials = trials;
  c.steps = steps;
  return c;
}

// Every registered estimator the paper config does not already run, and the
// reweighted WNLS.
void add_all_estimators(RunConfig& c) {
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    if (!entry->solves_paper_model()) continue;
    bool present = false;
    for (const EstimatorSpec& spec : c.estimators) present |= spec.kind() == entry->name;
    if (!present) c.estimators.push_back(make_estimator(entry->name));
  }
  c.estimators.push_back(make_estimator("wnls", "wnls-corrected", {{"weights", "corrected"}}));
}

TEST(MonteCarlo, OutputIsByteIdenticalForOneTwoAndThreeThreads) {
  RunConfig config = small_config(37, 8);  // 37: not a multiple of any block size
  add_all_estimators(config);
  test::TempDir dir;
  std::vector<fs::path> outs;
  for (int threads : {1, 2, 3}) {
    const auto out = dir.path() / fmt::format("t{}", threads);
    fs::create_directories(out);
    RunOptions options;
    options.threads = threads;
    write_run(out, general_form(config), run_monte_carlo(config, options), 1.0, {});
    outs.push_back(out);
  }
  for (const char* scenario : {"stationary", "cv", "ct"}) {
    for (const char* file : {"rmse.csv", "moments.csv", "estimates.csv", "trajectory.csv"}) {
      const std::string reference = test::read_file(outs[0] / scenario / file);
      ASSERT_FALSE(reference.empty());
      for (std::size_t i = 1; i < outs.size(); ++i) {
        EXPECT_EQ(test::read_file(outs[i] / scenario / file), reference) << scenario << "/" << file;
      }
    }
  }
  const std::string summary = test::untimed_summary(test::read_file(outs[0] / "summary.json"));
  for (std::size_t i = 1; i < outs.size(); ++i) {
    EXPECT_EQ(test::untimed_summary(test::read_file(outs[i] / "summary.json")), summary);
  }
}

TEST(MonteCarlo, SeedChangesTheResults) {
  RunConfig a = small_config(20, 5), b = a;
  b.seed = 7;
  const auto ra = run_monte_carlo(a, {}), rb = run_monte_carlo(b, {});
  // Two independent samples of M = 20 trials: their means differ, by about
  // their standard error sqrt(2 C / M) (within 5 of it), never by nothing.
  for (std::size_t i = 0; i < 2; ++i) {  // range and bearing bias
    const auto& ea = ra[0].estimators[0].evaluations.back().error[i];
    const auto& eb = rb[0].estimators[0].evaluations.back().error[i];
    const double se = std::sqrt((ea.covariance()(0, 0) + eb.covariance()(0, 0)) / 20.0);
    const double difference = std::abs(ea.mean()[0] - eb.mean()[0]);
    EXPECT_GT(difference, 1e-6 * se) << i;
    EXPECT_LT(difference, 5.0 * se) << i;
  }
}

// Monte-Carlo moments of e against M1-M2.  With M trials the sample mean has
// standard error sqrt(C_ii / M) and a Gaussian sample covariance entry
// sqrt((C_ij^2 + C_ii C_jj) / M); tolerance: 5 standard errors.  The trial
// average of M3-M4 must agree with M1-M2 as well (to the same error for M3,
// to 1 % for M4, whose orientation is th_m rather than phi).
TEST(MonteCarlo, MomentsMatchTheModel) {
  const RunConfig config = small_config(4000, 6);
  const auto results = run_monte_carlo(config, {});
  const double M = static_cast<double>(config.trials);
  for (const GeneralScenarioResult& r : results) {
    const StepMoments& s = *r.steps;
    for (std::size_t k = 0; k < s.truth.size(); ++k) {
      const MomentStepStats& m = s.moments[k];
      const Eigen::Matrix2d& C = s.model_covariance[k];
      const Eigen::Matrix2d mc = m.error.covariance();
      for (int i = 0; i < 2; ++i) {
        const double se_mean = std::sqrt(C(i, i) / M);
        EXPECT_NEAR(m.error.mean()[i], s.model_mean[k][i], 5 * se_mean) << r.name << " step " << k;
        EXPECT_NEAR(m.cond_mean.mean()[i], s.model_mean[k][i], 5 * se_mean) << r.name;
        for (int j = 0; j < 2; ++j) {
          const double se_cov = std::sqrt((C(i, j) * C(i, j) + C(i, i) * C(j, j)) / M);
          EXPECT_NEAR(mc(i, j), C(i, j), 5 * se_cov) << r.name << " step " << k << " " << i << j;
        }
      }
      const Eigen::Vector3d cond = m.cond_covariance.mean();
      const double scale = C.cwiseAbs().maxCoeff();
      EXPECT_NEAR(cond[0], C(0, 0), 0.01 * scale);
      EXPECT_NEAR(cond[1], C(0, 1), 0.01 * scale);
      EXPECT_NEAR(cond[2], C(1, 1), 0.01 * scale);
    }
  }
}

// A consistent estimator's NEES averaged over M trials is chi2(2M)/M: mean 2,
// standard error 2/sqrt(M).  Tolerance: 4 standard errors.
TEST(MonteCarlo, NeesOfConsistentEstimatorsIsTwo) {
  RunConfig config = small_config(1000, 10);
  config.estimators.clear();
  add_all_estimators(config);
  const auto results = run_monte_carlo(config, {});
  const double M = static_cast<double>(config.trials);
  for (const GeneralScenarioResult& s : results) {
    for (const GeneralEstimatorResult& e : s.estimators) {
      // Inconsistent by design: the paper's measured weights (DESIGN E2) and the
      // Taylor baseline; the EKF's motion model is approximate on the ct target.
      if (e.name == "wnls" || e.name == "taylor" || e.name == "ekf") continue;
      EXPECT_NEAR(e.evaluations.back().nees.mean()[0], 2.0, 4 * 2.0 / std::sqrt(M))
          << s.name << " " << e.name;
    }
  }
}

TEST(MonteCarlo, OutputFilesHaveTheDesignColumns) {
  const RunConfig config = small_config(10, 50);
  test::TempDir dir;
  write_run(dir.path(), general_form(config), run_monte_carlo(config, {}), 1.0, {});
  const std::map<std::string, std::pair<std::string, std::size_t>> files = {
      {"rmse.csv",
       {"step,estimator,rmse_range_m,rmse_bearing_rad,mean_err_range_m,mean_err_bearing_rad,"
        "crlb_sqrt_range_m,crlb_sqrt_bearing_rad,nees",
        100}},
      {"moments.csv",
       {"step,mc_mean_x,mc_mean_y,model_mean_x,model_mean_y,cond_mean_x,cond_mean_y,"
        "mc_cov_xx,mc_cov_xy,mc_cov_yy,model_cov_xx,model_cov_xy,model_cov_yy,"
        "cond_cov_xx,cond_cov_xy,cond_cov_yy",
        50}},
      {"estimates.csv",
       {"step,estimator,mean_range_bias_m,std_range_bias_m,mean_bearing_bias_rad,"
        "std_bearing_bias_rad",
        100}},
      {"trajectory.csv", {"step,time_s,x_m,y_m", 50}}};
  for (const char* scenario : {"stationary", "cv", "ct"}) {
    for (const auto& [file, expected] : files) {
      std::istringstream in(test::read_file(dir.path() / scenario / file));
      std::string header, line;
      std::getline(in, header);
      EXPECT_EQ(header, expected.first) << file;
      const auto columns = std::count(header.begin(), header.end(), ',');
      std::size_t rows = 0;
      while (std::getline(in, line)) {
        ++rows;
        EXPECT_EQ(std::count(line.begin(), line.end(), ','), columns) << file << ": " << line;
      }
      EXPECT_EQ(rows, expected.second) << scenario << "/" << file;
    }
  }
  const auto summary = nlohmann::json::parse(test::read_file(dir.path() / "summary.json"));
  const auto& wnls = summary["scenarios"][1]["estimators"]["wnls"];
  for (const char* key : {"final_rmse", "final_mean_error", "final_crlb_sqrt", "converged_fraction",
                          "seconds", "final_nees"}) {
    EXPECT_TRUE(wnls.contains(key)) << key;
  }
  EXPECT_EQ(summary["scenarios"][1]["name"], "cv");
  EXPECT_EQ(summary["scenarios"][1]["steps"], 50);
}

TEST(MonteCarlo, SweepWritesOneRowPerValueScenarioAndEstimator) {
  test::TempDir dir;
  const std::string config =
      dir.write("sweep.toml", test::paper_config() +
                                  "\n[sweep]\nparameter = \"gps.sigma_m\"\nvalues = [1.0, 20.0]\n");
  const test::ProgramResult r =
      test::run_biasreg("run '" + config + "' --out out --trials 20", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  std::istringstream in(test::read_file(dir.path() / "out" / "sweep.csv"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "value,scenario,estimator,final_rmse_range_m,final_rmse_bearing_rad,efficiency_range,"
            "efficiency_bearing,final_nees,converged_fraction,seconds");
  int rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 2 * 3 * 2);
}

// Through the real program: a bad config exits 2 and leaves no output directory.
TEST(MonteCarlo, BadConfigWritesNothing) {
  test::TempDir dir;
  std::string text = test::paper_config();
  text.replace(text.find("sigma_m = 10.0"), 14, "sigma_m = -3.0");
  const std::string config = dir.write("bad.toml", text);
  const test::ProgramResult r = test::run_biasreg("run '" + config + "' --out out", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.toml:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("gps.sigma_m"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "out"));
  const test::ProgramResult t = test::run_biasreg("run '" + config + "' --out out --trials 0", dir);
  EXPECT_EQ(t.status, 2);
  const test::ProgramResult missing = test::run_biasreg("run missing.toml --out out", dir);
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("missing.toml: cannot open"), std::string::npos) << missing.err;
  const test::ProgramResult unknown_motion = test::run_biasreg(
      "run '" +
          dir.write("motion.toml",
                    [] {
                      std::string zigzag = test::paper_config();
                      zigzag.replace(zigzag.find("\"constant-turn\""), 15, "\"zigzag\"");
                      return zigzag;
                    }()) +
          "' --out out",
      dir);
  EXPECT_EQ(unknown_motion.status, 2);
  EXPECT_NE(unknown_motion.err.find("motion.toml:"), std::string::npos) << unknown_motion.err;
  EXPECT_NE(unknown_motion.err.find("scenario[2].motion"), std::string::npos) << unknown_motion.err;
  EXPECT_FALSE(fs::exists(dir.path() / "out"));
}

TEST(MonteCarlo, InterruptedRunLeavesNothingBehind) {
  test::TempDir dir;
  const std::string config = std::string(BIASREG_SOURCE_DIR) + "/configs/paper.toml";
  const std::string out = (dir.path() / "out").string();
  std::vector<std::string> args = {BIASREG_EXE, "run",      config,     "--out",
                                   out,         "--trials", "100000000"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, BIASREG_EXE, nullptr, nullptr, argv.data(), environ), 0);
  // Wait until the run has staged its directory, then interrupt it.
  for (int i = 0;
       i < 100 && std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) == 0;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 0)
      << "something was left in " << dir.path();
}

TEST(MonteCarlo, RerunReplacesTheOutputDirectory) {
  test::TempDir dir;
  const std::string config = std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml";
  ASSERT_EQ(test::run_biasreg("run '" + config + "' --out out --trials 5", dir).status, 0);
  std::ofstream(dir.path() / "out" / "stale.txt") << "old";
  ASSERT_EQ(test::run_biasreg("run '" + config + "' --out out --trials 5", dir).status, 0);
  EXPECT_TRUE(fs::exists(dir.path() / "out" / "summary.json"));
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "stale.txt"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);
}

}  // namespace
}  // namespace biasreg::app
