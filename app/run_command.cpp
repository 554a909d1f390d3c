#include "app/run_command.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "app/general_config.hpp"
#include "app/general_monte_carlo.hpp"
#include "app/input_error.hpp"
#include "app/monte_carlo.hpp"
#include "app/run_config.hpp"
#include "app/run_output.hpp"

namespace biasreg::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::atomic<bool> g_interrupted{false};
extern "C" void on_signal(int) { g_interrupted.store(true); }

struct Interrupted {};

void check_out_dir(const std::string& out_dir) {
  if (out_dir.empty()) throw InputError("command line", 0, "--out", "must not be empty");
  if (fs::exists(out_dir) && !fs::is_directory(out_dir)) {
    throw InputError("command line", 0, "--out",
                     fmt::format("'{}' exists and is not a directory", out_dir));
  }
}

// Makes a directory's entries durable; with `whole_file_system`, also every
// file written in it (one syncfs costs one journal commit, where an fsync per
// file costs one each).
void sync_directory(const fs::path& dir, bool whole_file_system = false) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0 || (whole_file_system ? ::syncfs(fd) : ::fsync(fd)) != 0) {
    const int error = errno;
    if (fd >= 0) ::close(fd);
    throw std::runtime_error(
        fmt::format("cannot sync the directory '{}': {}", dir.string(), std::strerror(error)));
  }
  ::close(fd);
}

// A sibling temporary directory, renamed onto DIR only when everything is
// written; removed otherwise (error, exception, interrupt).
class StagedDirectory {
 public:
  explicit StagedDirectory(const fs::path& target) : target_(fs::absolute(target)) {
    if (target_.filename().empty()) target_ = target_.parent_path();  // "out/"
    const std::string name = target_.filename().string();
    staging_ = target_.parent_path() / fmt::format(".{}.partial-{}", name, ::getpid());
    try {
      fs::create_directories(target_.parent_path());
      fs::remove_all(staging_);
      fs::create_directory(staging_);
    } catch (const fs::filesystem_error& e) {
      throw InputError("command line", 0, "--out",
                       fmt::format("cannot create '{}': {}", target.string(), e.code().message()));
    }
  }
  ~StagedDirectory() {
    std::error_code ignored;
    if (!committed_) fs::remove_all(staging_, ignored);
  }
  const fs::path& path() const { return staging_; }
  void commit() {
    std::error_code ignored;
    sync_directory(staging_, true);  // every file and name durable before the rename
    const fs::path old =
        target_.parent_path() / fmt::format(".{}.old-{}", target_.filename().string(), ::getpid());
    const bool replace = fs::exists(target_);
    if (replace) fs::rename(target_, old);
    fs::rename(staging_, target_);
    committed_ = true;
    sync_directory(target_.parent_path());
    if (replace) fs::remove_all(old, ignored);
  }

 private:
  fs::path target_;
  fs::path staging_;
  bool committed_ = false;
};

// "trials done, rate, ETA" on stderr, only on a terminal, after the first
// second, at most four times a second.
class Progress {
 public:
  Progress() : start_(Clock::now()), enabled_(::isatty(STDERR_FILENO) == 1) {}
  void operator()(long done, long total) {
    if (g_interrupted.load()) throw Interrupted{};
    if (!enabled_) return;
    const auto now = Clock::now();
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    if (elapsed < 1.0 || (shown_ && now - last_ < std::chrono::milliseconds(250))) return;
    last_ = now;
    const double rate = static_cast<double>(done) / elapsed;
    const double eta = rate > 0.0 ? static_cast<double>(total - done) / rate : 0.0;
    std::fprintf(stderr, "\rbiasreg: %ld/%ld trials, %.0f trials/s, ETA %.0f s   ", done, total,
                 rate, eta);
    shown_ = true;
  }
  /// Ends the progress line (if one was shown).
  void finish() {
    if (shown_) std::fprintf(stderr, "\n");
    shown_ = false;
  }
  ~Progress() { finish(); }

 private:
  Clock::time_point start_;
  Clock::time_point last_;
  bool enabled_;
  bool shown_ = false;
};

}  // namespace

namespace {

// The general form (DESIGN 8): the same staging, progress and signals.
int run_general(const RunRequest& request) {
  GeneralConfig config = load_general_config(request.config_path);
  if (request.trials) {
    if (*request.trials < 1) throw InputError("command line", 0, "--trials", "must be >= 1");
    config.trials = *request.trials;
  }
  if (request.threads && *request.threads < 1) {
    throw InputError("command line", 0, "--threads", "must be >= 1");
  }
  if (request.seed) config.seed = *request.seed;
  check_out_dir(request.out_dir);
  g_interrupted.store(false);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGXFSZ, SIG_IGN);  // a file-size limit then fails the write (EFBIG), checked
  RunOptions options;
  options.threads = request.threads ? static_cast<int>(*request.threads) : 0;
  try {
    StagedDirectory staged(request.out_dir);
    Progress progress;
    options.on_progress = [&](long done, long total) { progress(done, total); };
    const auto start = Clock::now();
    const auto results = run_general_monte_carlo(config, options);
    write_general_run(staged.path(), config, results,
                      std::chrono::duration<double>(Clock::now() - start).count());
    if (g_interrupted.load()) throw Interrupted{};
    staged.commit();
    progress.finish();
  } catch (const Interrupted&) {
    std::fprintf(stderr, "\nbiasreg: interrupted; nothing was written\n");
    return 130;
  }
  return 0;
}

}  // namespace

int run_monte_carlo_command(const RunRequest& request) {
  if (is_general_form(request.config_path)) return run_general(request);
  RunConfig config = load_config(request.config_path);
  if (request.trials) {
    if (*request.trials < 1) throw InputError("command line", 0, "--trials", "must be >= 1");
    config.trials = *request.trials;
  }
  if (request.threads && *request.threads < 1) {
    throw InputError("command line", 0, "--threads", "must be >= 1");
  }
  if (request.seed) config.seed = *request.seed;
  check_out_dir(request.out_dir);

  g_interrupted.store(false);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGXFSZ, SIG_IGN);  // a file-size limit then fails the write (EFBIG), checked

  RunOptions options;
  options.threads = request.threads ? static_cast<int>(*request.threads) : 0;
  try {
    StagedDirectory staged(request.out_dir);
    Progress progress;
    // One progress line over the base run and every sweep value.
    const long runs = 1 + (config.sweep ? static_cast<long>(config.sweep->values.size()) : 0);
    long runs_done = 0;
    options.on_progress = [&](long done, long total) {
      progress(runs_done * total + done, runs * total);
    };

    const auto start = Clock::now();
    const std::vector<ScenarioResult> results = run_monte_carlo(config, options);
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    write_run(staged.path(), config, results, seconds);

    if (config.sweep) {
      std::vector<SweepPoint> points;
      for (double value : config.sweep->values) {
        ++runs_done;
        RunConfig swept = config;
        apply_parameter(swept, config.sweep->parameter, value);  // validated at load
        const auto sweep_start = Clock::now();
        std::vector<ScenarioResult> r = run_monte_carlo(swept, options);
        points.push_back({value, std::move(r),
                          std::chrono::duration<double>(Clock::now() - sweep_start).count()});
      }
      write_sweep(staged.path(), points);
    }
    if (g_interrupted.load()) throw Interrupted{};
    staged.commit();
    progress.finish();
    if (::isatty(STDERR_FILENO) == 1) {
      const double total = std::chrono::duration<double>(Clock::now() - start).count();
      std::fprintf(stderr,
                   "biasreg: %ld trials x %zu scenarios x %ld run(s) in %.2f s; results in %s\n",
                   config.trials, config.scenarios.size(), runs, total, request.out_dir.c_str());
    }
  } catch (const Interrupted&) {
    std::fprintf(stderr, "\nbiasreg: interrupted; nothing was written\n");
    return 130;
  }
  return 0;
}

}  // namespace biasreg::app
