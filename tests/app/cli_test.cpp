// The `biasreg` program itself: estimate output, and every bad input exits 2
// with one message naming the file, line and field, and writes nothing.
#include <fcntl.h>
#include <linux/fs.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "app/app_test_helpers.hpp"
#include "app/cli/estimate_command.hpp"
#include "app/config/estimator_spec.hpp"
#include "app/io/observation_csv.hpp"
#include "estimators/estimator_registry.hpp"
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
    const auto doc = nlohmann::json::parse(r.out);
    // The Taylor baseline's linearisation misfits the moving target (DESIGN
    // B1): its fit fails G8, and the document says so with the numbers.
    const bool taylor = std::string(args) == "--estimator taylor";
    EXPECT_EQ(doc["converged"].get<bool>(), !taylor) << args;
    EXPECT_EQ(doc["status"], taylor ? "poor-fit" : "converged") << args;
    EXPECT_EQ(doc["fit"]["cost"].get<double>() > doc["fit"]["threshold"].get<double>(), taylor)
        << args;
  }
}

// Every key of every estimator's options schema is a flag of `estimate`
// (the key with '-' for '_'), and a flag sets the option as `--set` does.
TEST(Cli, EveryOptionsSchemaKeyIsAFlag) {
  TempDir dir;
  const ProgramResult help = run_biasreg("estimate --help", dir);
  ASSERT_EQ(help.status, 0) << help.err;
  int keys = 0;
  for (const est::EstimatorEntry* entry : est::estimator_registry()) {
    for (const est::OptionHelp& o : entry->options) {
      ++keys;
      EXPECT_NE(help.out.find(app::option_flag(o.key) + " "), std::string::npos)
          << entry->name << " " << o.key;
    }
  }
  EXPECT_GT(keys, 10);
  const auto by_flag = nlohmann::json::parse(
      run_biasreg("estimate --input '" + kData + "' --estimator ekf --accel-sigma-mps2 3", dir)
          .out);
  const auto by_set = nlohmann::json::parse(
      run_biasreg("estimate --input '" + kData + "' --estimator ekf --set accel_sigma_mps2=3", dir)
          .out);
  const auto plain = nlohmann::json::parse(
      run_biasreg("estimate --input '" + kData + "' --estimator ekf", dir).out);
  EXPECT_EQ(by_flag["range_bias_m"], by_set["range_bias_m"]);
  EXPECT_NE(by_flag["range_bias_m"], plain["range_bias_m"]);
}

// The sigma options are the weights' sigmas: the command's estimate and
// covariance with --sigma-gps 5 --sigma-bearing 0.02 are, to the bit, the
// library's WNLS with those sigmas (and the range's default), and differ
// from the defaults' by more than rounding.
TEST(Cli, SigmaOptionsChangeTheWeights) {
  TempDir dir;
  const auto a = nlohmann::json::parse(run_biasreg("estimate --input '" + kData + "'", dir).out);
  const auto b = nlohmann::json::parse(
      run_biasreg("estimate --input '" + kData + "' --sigma-gps 5 --sigma-bearing 0.02", dir).out);
  est::SensorNoise noise = app::EstimateRequest{}.noise;
  noise.sigma_gps_m = 5.0;
  noise.sigma_bearing_rad = 0.02;
  const est::BiasEstimate expected =
      app::estimate_batch(app::make_estimator("wnls"), app::read_observations(kData), noise);
  EXPECT_EQ(b["range_bias_m"].get<double>(), expected.bias[0]);
  EXPECT_EQ(b["bearing_bias_rad"].get<double>(), expected.bias[1]);
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) EXPECT_EQ(b["covariance"][i][j].get<double>(), expected.covariance(i, j));
  }
  const double sigma = std::sqrt(expected.covariance(0, 0));
  EXPECT_GT(std::abs(a["range_bias_m"].get<double>() - b["range_bias_m"].get<double>()), 1e-6 * sigma);
  EXPECT_NE(a["covariance"][0][0].get<double>(), expected.covariance(0, 0));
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
        BadEstimate{"decreasing_time", kHeader + "0,3000,0.1,3,4\n-1,3000,0.1,3,4\n", "",
                    "data.csv:3: field 'time_s': times must not decrease"},
        BadEstimate{"huge_time", kHeader + "1e300,3000,0.1,3,4\n", "--estimator ekf",
                    "field 'time_s': |time| must be at most 1e9 s"},
        BadEstimate{"huge_range", kHeader + "0,1e200,0.1,3,4\n", "--estimator taylor",
                    "field 'range_m': range must be in (0, 1e7]"},
        BadEstimate{"huge_gps", kHeader + "0,3000,0.1,1e200,4\n", "--estimator polar-wls",
                    "field 'gps_x_m'"},
        BadEstimate{"non_finite_result", kHeader + "0,3000,0.1,0,0\n", "--estimator ekf",
                    "estimate is not finite"},
        BadEstimate{"huge_sigma", "", "--sigma-gps 1e300", "--sigma-gps"},
        // A sigma whose square or inverse is not finite ran and said "not finite".
        BadEstimate{"tiny_sigma", "", "--sigma-range 1e-320", "--sigma-range"},
        BadEstimate{"huge_option_sigma", "", "--estimator ekf --set accel_sigma_mps2=1e300",
                    "field '--set accel_sigma_mps2': must be 0 or between 1e-9 and 1e6"},
        BadEstimate{"nul_byte", kHeader + std::string("0,3000,0.1,3,\0", 15) + "\n", "",
                    "field 'gps_y_m': not a number: '?"},
        BadEstimate{"bad_set_value", "", "--estimator ekf --set accel_sigma_mps2=x",
                    "field '--set accel_sigma_mps2'"},
        BadEstimate{"steepest_exact_ml", "", "--estimator exact-ml --solver steepest-descent",
                    "--solver"},
        BadEstimate{"bad_schema_flag", "", "--estimator ekf --accel-sigma-mps2 x",
                    "field '--accel-sigma-mps2'"},
        BadEstimate{"schema_flag_not_taken", "", "--estimator wnls --accel-sigma-mps2 1",
                    "estimator 'wnls' takes no option 'accel_sigma_mps2'"}),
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

struct BadRun {
  const char* name;
  std::string args;
  std::string expect;
};
void PrintTo(const BadRun& c, std::ostream* os) { *os << c.name; }
class CliBadRun : public ::testing::TestWithParam<BadRun> {};

// Checked before any work: exit 2, one message, nothing written.
TEST_P(CliBadRun, ExitsTwoBeforeAnyWork) {
  TempDir dir;
  const std::string config = std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml";
  const ProgramResult r = run_biasreg("run '" + config + "' " + GetParam().args, dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find(GetParam().expect), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "left something behind";
}

INSTANTIATE_TEST_SUITE_P(
    Cases, CliBadRun,
    ::testing::Values(
        BadRun{"out_dot", "--out .", "'.' is the working directory or holds it"},
        BadRun{"out_parent", "--out ..", "is the working directory or holds it"},
        BadRun{"out_root", "--out /", "cannot be replaced"},
        BadRun{"threads_huge", "--out o --threads 100000", "must be between 1 and"},
        BadRun{"threads_wrapping", "--out o --threads 4294967297", "must be between 1 and"},
        BadRun{"seed_negative", "--out o --seed -1", "field '--seed': must be >= 0"},
        BadRun{"seed_too_big", "--out o --seed 99999999999999999999999", "expected a whole number"},
        BadRun{"trials_too_many", "--out o --trials 1000000000000",
               "must be between 1 and 1000000000"},
        BadRun{"trials_text", "--out o --trials many", "expected a whole number"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// A run the machine cannot hold is refused up front, not after minutes.
TEST(Cli, RunTooLargeForMemoryIsRefused) {
  TempDir dir;
  std::string text = read_file(std::filesystem::path(BIASREG_SOURCE_DIR) / "configs/quick.toml");
  text.replace(text.find("steps = 50"), 10, "steps = 10000000");
  // 1e7 steps of 1 us: the targets stay where the model holds (within 1e7 m).
  text.replace(text.find("sample_time_s = 1.0"), 19, "sample_time_s = 1e-6");
  const ProgramResult r =
      run_biasreg("run '" + dir.write("big.toml", text) + "' --out out --trials 1", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("field 'run.steps': the run needs about"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
}

// A folder of someone else's files is never replaced without --force.
TEST(Cli, ForeignFolderNeedsForce) {
  TempDir dir;
  const std::string config = std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml";
  std::filesystem::create_directory(dir.path() / "precious");
  dir.write("precious/thesis.tex", "t");
  ProgramResult r = run_biasreg("run '" + config + "' --trials 2 --out precious", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("not a biasreg output; give --force"), std::string::npos) << r.err;
  EXPECT_EQ(read_file(dir.path() / "precious" / "thesis.tex"), "t");
  r = run_biasreg("run '" + config + "' --trials 2 --out precious --force", dir);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "precious" / "summary.json"));
  // Parents made for --out go away with a run whose writes fail.
  const std::string command = "cd '" + dir.path().string() + "' && bash -c \"ulimit -f 10; exec '" +
                              BIASREG_EXE + "' run '" + config +
                              "' --trials 2 --out new/deep/out\" 2> /dev/null";
  const int raw = std::system(command.c_str());
  EXPECT_TRUE(WIFEXITED(raw) && WEXITSTATUS(raw) != 0);
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "new"));
}

// What replacing --out would wrongly take: a folder whose summary.json is not
// biasreg's (`{}` beside a user's files), the folder a planted link points
// to, the config itself.  Each refused with exit 2, nothing touched.
TEST(Cli, OutNeverReplacesWhatIsNotItsOwn) {
  TempDir dir;
  const std::string quick = std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml";
  std::filesystem::create_directory(dir.path() / "mine");
  dir.write("mine/summary.json", "{}");
  dir.write("mine/notes.txt", "n");
  ProgramResult r = run_biasreg("run '" + quick + "' --trials 2 --out mine", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("not a biasreg output; give --force"), std::string::npos) << r.err;
  EXPECT_EQ(read_file(dir.path() / "mine" / "notes.txt"), "n");

  std::filesystem::create_directory(dir.path() / "victim");
  dir.write("victim/results.csv", "r");
  std::filesystem::create_directory_symlink(dir.path() / "victim", dir.path() / "shared");
  for (const char* force : {"", " --force", "/ --force"}) {
    r = run_biasreg("run '" + quick + "' --trials 2 --out shared" + force, dir);
    EXPECT_EQ(r.status, 2) << force;
    EXPECT_NE(r.err.find("field '--out': 'shared"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("is a symbolic link"), std::string::npos) << r.err;
    EXPECT_EQ(read_file(dir.path() / "victim" / "results.csv"), "r");
    EXPECT_TRUE(std::filesystem::is_symlink(dir.path() / "shared"));
  }
  // Up out of the link: written "here", on the disk beside the victim.
  std::filesystem::create_directory(dir.path() / "here");
  std::filesystem::create_directory(dir.path() / "deep");
  std::filesystem::create_directory_symlink(dir.path() / "victim", dir.path() / "deep" / "link");
  std::filesystem::create_directory(dir.path() / "victim" / "sub");
  for (const char* out : {"deep/link/../here", "deep/link/./../here", "deep/link/sub/../../here"}) {
    r = run_biasreg("run '" + quick + "' --trials 2 --out " + out, dir);
    EXPECT_EQ(r.status, 2) << out;
    EXPECT_NE(r.err.find("goes up ('..') after the symbolic link"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "deep" / "here"));
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "here" / "summary.json")) << out;
  }

  // A link planted as the lock beside --out: refused, its target not made.
  std::filesystem::create_symlink(dir.path() / "made-by-the-lock", dir.path() / ".locked.lock");
  r = run_biasreg("run '" + quick + "' --trials 2 --out locked", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("cannot create the lock"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "made-by-the-lock"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "locked"));

  std::filesystem::create_directory(dir.path() / "res");
  const std::string own = dir.write("res/my.toml", read_file(quick));
  for (const std::string command : {"run res/my.toml --trials 2 --out res --force",
                                    "simulate res/my.toml --out res --force"}) {
    r = run_biasreg(command, dir);
    EXPECT_EQ(r.status, 2) << command;
    EXPECT_NE(r.err.find("the config 'res/my.toml' is inside --out 'res'"), std::string::npos)
        << r.err;
    EXPECT_EQ(read_file(own), read_file(quick));
  }
}

// A config's control characters never reach the terminal: an escape
// sequence in a value the message quotes is shown as '?'.
TEST(Cli, MessagesShowNoControlCharacters) {
  TempDir dir;
  std::string text = read_file(std::filesystem::path(BIASREG_SOURCE_DIR) / "configs/quick.toml");
  text.replace(text.find("kind = \"taylor\""), 15, "kind = \"\\u001b[2J\\u0007x\"");
  const ProgramResult r = run_biasreg("run '" + dir.write("esc.toml", text) + "' --out out", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown estimator '?[2J?x'"), std::string::npos) << r.err;
  ASSERT_FALSE(r.err.empty());
  for (std::size_t i = 0; i + 1 < r.err.size(); ++i) {
    EXPECT_GE(static_cast<unsigned char>(r.err[i]), 0x20) << "byte " << i;
  }
}

// quick.toml with exact ML at 3000 steps: trials long enough to signal into.
std::string long_config(const TempDir& dir) {
  std::string text = read_file(std::filesystem::path(BIASREG_SOURCE_DIR) / "configs/quick.toml");
  text.replace(text.find("steps = 50"), 10, "steps = 3000");
  text.replace(text.find("kind = \"taylor\""), 15, "kind = \"exact-ml\"");
  return dir.write("long.toml", text);
}

// A run whose first blocks say it would take days stops there with exit 2
// and nothing written, naming --checkpoint and --yes.
TEST(Cli, ARunOfDaysIsStoppedAfterItsFirstBlock) {
  TempDir dir;
  std::string text = read_file(std::filesystem::path(BIASREG_SOURCE_DIR) / "configs/quick.toml");
  text.replace(text.find("steps = 50"), 10, "steps = 300");
  text.replace(text.find("kind = \"taylor\""), 15, "kind = \"exact-ml\"");
  const ProgramResult r = run_biasreg(
      "run '" + dir.write("days.toml", text) + "' --trials 1000000000 --out out", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("field 'run.trials': the run would take about"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--checkpoint FILE"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--yes"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
}

// `biasreg run CONFIG --out out` in `dir`, in the background.
pid_t start_run(const TempDir& dir, const std::string& config) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::chdir(dir.path().c_str()) != 0) ::_exit(126);
    std::freopen("/dev/null", "w", stderr);
    ::execl(BIASREG_EXE, BIASREG_EXE, "run", config.c_str(), "--out", "out", nullptr);
    ::_exit(127);
  }
  return pid;
}

// SIGINT, SIGTERM and SIGHUP stop a long run (exact ML, 3000 steps a trial)
// within a step, exit 128 + the signal, and leave nothing.
TEST(Cli, SignalsStopALongRunPromptly) {
  TempDir dir;
  const std::string config = long_config(dir);
  for (const auto& [signal_number, status] :
       std::vector<std::pair<int, int>>{{SIGINT, 130}, {SIGTERM, 143}, {SIGHUP, 129}}) {
    const pid_t pid = start_run(dir, config);
    ASSERT_GE(pid, 0);
    ::usleep(800000);  // well inside the first trials
    const auto sent = std::chrono::steady_clock::now();
    ::kill(pid, signal_number);
    int raw = 0;
    ::waitpid(pid, &raw, 0);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
    ASSERT_TRUE(WIFEXITED(raw)) << signal_number;
    EXPECT_EQ(WEXITSTATUS(raw), status) << signal_number;
    EXPECT_LT(seconds, 2.0) << signal_number;
    for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
      EXPECT_EQ(entry.path().filename(), "long.toml") << "left behind: " << entry.path();
    }
  }
}

// Two runs to one DIR at once: the second is refused, never interleaved.
TEST(Cli, ASecondRunToTheSameFolderIsRefused) {
  TempDir dir;
  const std::string config = long_config(dir);
  const pid_t pid = start_run(dir, config);
  ASSERT_GE(pid, 0);
  ::usleep(500000);
  const ProgramResult second = run_biasreg("run '" + config + "' --out out --trials 1", dir);
  ::kill(pid, SIGINT);
  int raw = 0;
  ::waitpid(pid, &raw, 0);
  EXPECT_EQ(second.status, 2) << second.err;
  EXPECT_NE(second.err.find("another biasreg run is writing"), std::string::npos) << second.err;
}

// --out in folders that do not exist yet: they are made, and the lock beside
// DIR is removed at the end.
TEST(Cli, MissingParentFoldersOfOutAreMade) {
  TempDir dir;
  const ProgramResult made = run_biasreg(
      "run '" + std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml' --trials 2 --out new/a/out",
      dir);
  EXPECT_EQ(made.status, 0) << made.err;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "new/a/out/summary.json"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "new/a/.out.lock"));
}

TEST(Cli, EstimateReadsAHeaderWithAByteOrderMark) {
  TempDir dir;
  const std::string path = dir.write("bom.csv", "\xEF\xBB\xBF" + read_file(kData));
  const ProgramResult r = run_biasreg("estimate --input '" + path + "'", dir);
  EXPECT_EQ(r.status, 0) << r.err;
}

TEST(Cli, EstimateBoundsAStreamAndRefusesAFolder) {
  TempDir dir;
  ProgramResult r = run_biasreg("estimate --input /dev/zero", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("a line longer than 1 MiB"), std::string::npos) << r.err;
  r = run_biasreg("estimate --input '" + dir.path().string() + "'", dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("is it a folder"), std::string::npos) << r.err;
}

TEST(Cli, UnknownSubcommandExitsTwo) {
  TempDir dir;
  EXPECT_EQ(run_biasreg("frobnicate", dir).status, 2);
}

// A TOML syntax error names the file, the line and the key being parsed, on
// one line, whichever form the config has and whatever bytes the text holds.
struct BadToml {
  const char* name;
  const char* command;  // "run" or "estimate"
  std::string text;
  std::string expect;  // text the one error line must contain
};
void PrintTo(const BadToml& c, std::ostream* os) { *os << c.name; }
class CliBadToml : public ::testing::TestWithParam<BadToml> {};

TEST_P(CliBadToml, NamesFileLineAndFieldOnOneLine) {
  TempDir dir;
  const BadToml& c = GetParam();
  const std::string config = dir.write("bad.toml", c.text);
  const std::string args = std::string(c.command) == "run"
                               ? "run '" + config + "' --out out"
                               : "estimate --config '" + config + "' --input '" + kData + "'";
  const ProgramResult r = run_biasreg(args, dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.back(), '\n') << r.err;
  EXPECT_TRUE(std::none_of(r.err.begin(), r.err.end() - 1, [](char ch) {
    return static_cast<unsigned char>(ch) < 0x20;
  })) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out"));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, CliBadToml,
    ::testing::Values(
        BadToml{"paper_key", "run", "[run]\ntrials = 10\n[gps]\nsigma_m = 1.0.0\n",
                "bad.toml:4: field 'gps.sigma_m': TOML syntax error: "},
        BadToml{"newline_in_message", "run", "[run]\ntrials = tru\n",
                "bad.toml:2: field 'run.trials': TOML syntax error: "},
        BadToml{"nul_in_message", "run", std::string("[run]\nseed = t\0\n", 15),
                "bad.toml:2: field 'run.seed': TOML syntax error: control character 0x00 at "
                "column 9"},
        BadToml{"newline_in_string", "run", "[run]\nseed = \"abc\n\x01\"\n",
                "bad.toml:2: field 'run.seed': TOML syntax error: "},
        // A control character in a table header (toml++'s parser asserts on it;
        // it is refused before the parser sees it).
        BadToml{"control_in_header", "run", "[run]\ntrials = 5\n[[\x01scenario]]\nname = \"a\"\n",
                "bad.toml:3: field 'toml': TOML syntax error: control character 0x01 at column 3"},
        // A non-ASCII character outside strings and comments (toml++'s parser
        // reaches an unreachable branch on U+0418 right after a value; found by
        // the fuzzer), and after a comment and strings that hold some.
        BadToml{"non_ascii_after_value", "run", "[run]\ntrials = 5.\xd0\x98\n",
                "bad.toml:2: field 'run.trials': TOML syntax error: non-ASCII character at "
                "column 12"},
        BadToml{"non_ascii_after_strings", "run",
                "# \xc3\xa9t\xc3\xa9\n[run]\nname = \"\xc3\xa9\\\"\"  # \xc3\xa9\n"
                "other = '''\n\xc3\xa9'''\ntrials = 1\xc2\xa1\n",
                "bad.toml:6: field 'run.trials': TOML syntax error: non-ASCII character at "
                "column 11"},
        BadToml{"table_array", "run",
                "[[scenario]]\nname = \"a\"\n[[scenario]]\nname = \"b\"\nmotion = x\n",
                "bad.toml:5: field 'scenario[1].motion': TOML syntax error"},
        BadToml{"header", "run", "[run]\ntrials = 1\n[radar\nsigma_range_m = 1\n",
                "bad.toml:3: field 'radar': TOML syntax error"},
        BadToml{"no_key", "run", "[run]\ntrials = 1\n+\n",
                "bad.toml:3: field 'toml': TOML syntax error"},
        BadToml{"general_form", "run",
                "[run]\nduration_s = 10.0\n[[radar]]\nname = \"r\"\n[[reference]]\n"
                "name = \"gps\"\nsigma_m = 1e\n",
                "bad.toml:7: field 'reference[0].sigma_m': TOML syntax error"},
        BadToml{"nested_table_array", "run",
                "[[scenario]]\nname = \"a\"\n[[scenario]]\nname = \"b\"\n"
                "[[scenario.target]]\nname = \"t\"\n[[scenario.target]]\nname = 't\n",
                "bad.toml:8: field 'scenario[1].target[1].name': TOML syntax error"},
        BadToml{"sensors_config", "estimate", "[[radar]]\nname = \"r\"\nsite_m = [0.0, 0.0\n",
                "bad.toml:3: field 'radar[0].site_m': TOML syntax error"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// A file that cannot be unlinked while this lives: its folder made read-only
// (enough for a user), or the file made immutable (for root, who ignores
// permissions; needs CAP_LINUX_IMMUTABLE and a file system that has the flag).
// Both are undone through descriptors, wherever the folder has moved since.
class Undeletable {
 public:
  explicit Undeletable(const std::filesystem::path& file) {
    if (::geteuid() != 0) {
      dir_fd_ = ::open(file.parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
      active_ = dir_fd_ >= 0 && ::fchmod(dir_fd_, 0555) == 0;
      return;
    }
    file_fd_ = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    int flags = 0;
    if (file_fd_ >= 0 && ::ioctl(file_fd_, FS_IOC_GETFLAGS, &flags) == 0) {
      flags |= FS_IMMUTABLE_FL;
      active_ = ::ioctl(file_fd_, FS_IOC_SETFLAGS, &flags) == 0;
    }
  }
  ~Undeletable() { release(); }
  Undeletable(const Undeletable&) = delete;
  Undeletable& operator=(const Undeletable&) = delete;
  bool active() const { return active_; }
  void release() {
    if (active_ && dir_fd_ >= 0) ::fchmod(dir_fd_, 0755);
    if (active_ && file_fd_ >= 0) {
      int flags = 0;
      if (::ioctl(file_fd_, FS_IOC_GETFLAGS, &flags) == 0) {
        flags &= ~FS_IMMUTABLE_FL;
        ::ioctl(file_fd_, FS_IOC_SETFLAGS, &flags);
      }
    }
    active_ = false;
    for (int* fd : {&dir_fd_, &file_fd_}) {
      if (*fd >= 0) ::close(*fd);
      *fd = -1;
    }
  }

 private:
  int dir_fd_ = -1, file_fd_ = -1;
  bool active_ = false;
};

// The old DIR, swapped out by the exchange, cannot be removed: the run fails
// with a message naming what is left, and the new results are in place.
TEST(Cli, AFailedRemovalOfTheOldFolderIsReported) {
  TempDir dir;
  const std::string config = std::string(BIASREG_SOURCE_DIR) + "/configs/quick.toml";
  ASSERT_EQ(run_biasreg("run '" + config + "' --out prev --trials 2", dir).status, 0);
  std::filesystem::create_directory(dir.path() / "prev" / "keep");
  dir.write("prev/keep/stuck.txt", "s");
  Undeletable stuck(dir.path() / "prev" / "keep" / "stuck.txt");
  if (!stuck.active()) {
    GTEST_SKIP() << "cannot make a file undeletable here (root without CAP_LINUX_IMMUTABLE, or "
                    "a file system without the immutable flag)";
  }
  const ProgramResult r = run_biasreg("run '" + config + "' --out prev --trials 3", dir);
  stuck.release();
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("the old folder could not be removed: '" + dir.path().string() +
                       "/.prev.partial-"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "prev" / "summary.json"));
  EXPECT_EQ(summary["scenarios"][0]["trials"], 3) << "the new results are in place";
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "prev" / "keep"));
}

}  // namespace
}  // namespace biasreg::test
