// The `biasreg` program itself: estimate output, and every bad input exits 2
// with one message naming the file, line and field, and writes nothing.
#include <nlohmann/json.hpp>

#include "app/app_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

const std::string kData = data_path("sample_paper_cv.csv");

TEST(Cli, EstimatePrintsTheDesignJson) {
  TempDir dir;
  const ProgramResult r = run_biasreg("estimate --input '" + kData + "' --estimator wnls", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto doc = nlohmann::json::parse(r.out);
  for (const char* key : {"estimator", "range_bias_m", "bearing_bias_rad", "covariance",
                          "iterations", "converged", "steps"}) {
    EXPECT_TRUE(doc.contains(key)) << key;
  }
  EXPECT_EQ(doc["estimator"], "wnls");
  EXPECT_EQ(doc["steps"], 50);
  EXPECT_TRUE(doc["converged"].get<bool>());
  EXPECT_NEAR(doc["range_bias_m"].get<double>(), 16.56996276524178, 1e-6);
}

TEST(Cli, EstimateVariantsRun) {
  TempDir dir;
  for (const char* args :
       {"--estimator taylor", "--estimator polar-wls", "--estimator exact-ml", "--estimator ekf",
        "--solver levenberg-marquardt", "--solver steepest-descent", "--conversion classical",
        "--conversion unbiased", "--conversion posterior", "--weights corrected"}) {
    const ProgramResult r = run_biasreg("estimate --input '" + kData + "' " + args, dir);
    EXPECT_EQ(r.status, 0) << args << ": " << r.err;
    EXPECT_TRUE(nlohmann::json::parse(r.out)["converged"].get<bool>()) << args;
  }
}

TEST(Cli, SigmaOptionsChangeTheWeights) {
  TempDir dir;
  const auto a = nlohmann::json::parse(run_biasreg("estimate --input '" + kData + "'", dir).out);
  const auto b = nlohmann::json::parse(
      run_biasreg("estimate --input '" + kData + "' --sigma-gps 5 --sigma-bearing 0.02", dir).out);
  EXPECT_NE(a["range_bias_m"], b["range_bias_m"]);
}

struct BadEstimate {
  const char* name;
  std::string csv;  // empty: use the public dataset
  std::string args;
  std::string expect;  // text the one error line must contain
};

void PrintTo(const BadEstimate& c, std::ostream* os) { *os << c.name; }

class CliBadEstimate : public ::testing::TestWithParam<BadEstimate> {};

TEST_P(CliBadEstimate, ExitsTwoWithOneMessage) {
  TempDir dir;
  const BadEstimate& c = GetParam();
  std::string input = kData;
  if (!c.csv.empty()) input = dir.write("data.csv", c.csv);
  if (c.csv == "-") input = (dir.path() / "missing.csv").string();
  const ProgramResult r = run_biasreg("estimate --input '" + input + "' " + c.args, dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

const std::string kHeader = "time_s,range_m,bearing_rad,gps_x_m,gps_y_m\n";

INSTANTIATE_TEST_SUITE_P(
    Cases, CliBadEstimate,
    ::testing::Values(
        BadEstimate{"missing_file", "-", "", "missing.csv: cannot open"},
        BadEstimate{"column_count", kHeader + "0,1,2,3,4\n1,2,3\n", "",
                    "data.csv:3: field 'gps_x_m'"},
        BadEstimate{"non_numeric", kHeader + "0,3000,abc,3,4\n", "",
                    "data.csv:2: field 'bearing_rad'"},
        BadEstimate{"nan_field", kHeader + "0,3000,0.1,NaN,4\n", "", "data.csv:2: field 'gps_x_m'"},
        BadEstimate{"zero_sigma", "", "--sigma-range 0", "--sigma-range"},
        BadEstimate{"negative_sigma", "", "--sigma-gps -1", "--sigma-gps"},
        BadEstimate{"text_sigma", "", "--sigma-bearing abc", "--sigma-bearing"},
        BadEstimate{"unknown_estimator", "", "--estimator magic", "--estimator"},
        BadEstimate{"unknown_solver", "", "--solver newton", "--solver"},
        BadEstimate{"unknown_conversion", "", "--conversion exact", "--conversion"},
        BadEstimate{"unknown_weights", "", "--weights none", "--weights"},
        BadEstimate{"option_not_taken", "", "--estimator taylor --solver gauss-newton",
                    "estimator 'taylor' takes no option 'solver'"},
        BadEstimate{"bad_set", "", "--set step_tolerance", "expected KEY=VALUE"},
        BadEstimate{"option_twice", "", "--solver gauss-newton --set solver=steepest-descent",
                    "given twice"},
        BadEstimate{"bad_set_value", "", "--estimator ekf --set accel_sigma_mps2=x",
                    "field '--set accel_sigma_mps2'"},
        BadEstimate{"steepest_exact_ml", "", "--estimator exact-ml --solver steepest-descent",
                    "--solver"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// A write cut short by a file-size limit (as by a full disk) fails the run
// with a message naming the file, and the earlier results stay as they were.
TEST(Cli, FailedWriteKeepsTheEarlierResults) {
  TempDir dir;
  const std::string config = std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml";
  ASSERT_EQ(run_biasreg("run '" + config + "' --out prev --trials 2", dir).status, 0);
  const std::string before = read_file(dir.path() / "prev" / "stationary" / "moments.csv");
  const std::string summary = read_file(dir.path() / "prev" / "summary.json");
  ASSERT_GT(before.size(), 10240u) << "the limit below must cut this file";
  const std::string command = "cd '" + dir.path().string() + "' && bash -c \"ulimit -f 10; exec '" +
                              BIASREG_EXE + "' run '" + config +
                              "' --out prev --trials 2\" 2> err.txt";
  const int raw = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(raw));
  EXPECT_NE(WEXITSTATUS(raw), 0);
  const std::string err = read_file(dir.path() / "err.txt");
  EXPECT_NE(err.find("cannot write"), std::string::npos) << err;
  EXPECT_NE(err.find("File too large"), std::string::npos) << err;
  EXPECT_EQ(read_file(dir.path() / "prev" / "stationary" / "moments.csv"), before);
  EXPECT_EQ(read_file(dir.path() / "prev" / "summary.json"), summary);
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".prev."), std::string::npos)
        << "left behind: " << entry.path();
  }
}

TEST(Cli, EstimateIntoAFullStdoutFails) {
  TempDir dir;
  const std::string command = std::string("'") + BIASREG_EXE + "' estimate --input '" + kData +
                              "' > /dev/full 2> '" + (dir.path() / "err.txt").string() + "'";
  const int raw = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(raw));
  EXPECT_EQ(WEXITSTATUS(raw), 1);
  EXPECT_NE(read_file(dir.path() / "err.txt").find("cannot write the result"), std::string::npos);
}

TEST(Cli, UnknownSubcommandExitsTwo) {
  TempDir dir;
  EXPECT_EQ(run_biasreg("frobnicate", dir).status, 2);
}

}  // namespace
}  // namespace biasreg::test
