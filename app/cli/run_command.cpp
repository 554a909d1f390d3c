#include "app/cli/run_command.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string_view>
#include <thread>

#include "app/config/general_config.hpp"
#include "app/io/file_lock.hpp"
#include "app/io/input_error.hpp"
#include "app/io/run_output.hpp"
#include "app/io/staged_directory.hpp"
#include "app/run/blocked_run.hpp"
#include "app/run/checkpoint.hpp"
#include "app/run/cluster.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "sim/vector_math.hpp"

namespace biasreg::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The signal that asked the run to stop (SIGINT, SIGTERM, SIGHUP), 0 if none.
std::atomic<int> g_stop_signal{0};
extern "C" void on_signal(int signal_number) { g_stop_signal.store(signal_number); }

struct Interrupted {};
// The first blocks say the run would take longer than a day (seconds).
struct TooLong {
  double seconds;
};
constexpr double kLongRunSeconds = 86400.0;
// A process other than the first that ends with this status and no message:
// the first process, or its own earlier line, says why.  (A worker that exits
// non-zero at once can make the launcher kill the first before it prints.)
struct EndedQuietly {
  int status;
};

// "trials done, rate, ETA" on stderr, only on a terminal, after the first
// second, at most four times a second.
class Progress {
 public:
  /// `guard_trials` (0: none), the base run's trials: stop (TooLong) when the
  /// blocks merged in the first second after the first one say the base run
  /// alone would take more than a day (a sweep's values are not judged: their
  /// cost per trial may differ from the base run's).
  explicit Progress(long guard_trials)
      : start_(Clock::now()),
        enabled_(::isatty(STDERR_FILENO) == 1),
        guard_long_(guard_trials > 0),
        guard_trials_(guard_trials) {}
  void operator()(long done, long total) {
    if (g_stop_signal.load() != 0) throw Interrupted{};
    const auto now = Clock::now();
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    if (guard_long_) {  // judged once, on the rate of the blocks after the first
      if (first_done_ < 0) {
        first_ = now;
        first_done_ = done;
      } else if (const double dt = std::chrono::duration<double>(now - first_).count();
                 dt >= 1.0 && done > first_done_) {
        guard_long_ = false;
        const double rate = static_cast<double>(done - first_done_) / dt;
        const long left = std::max(0L, std::min(guard_trials_, total) - done);
        const double expected = elapsed + static_cast<double>(left) / rate;
        if (expected > kLongRunSeconds) throw TooLong{expected};
      }
    }
    if (!enabled_) return;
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
  bool guard_long_;
  long guard_trials_;
  Clock::time_point first_;  // the first block's merge, and the trials then
  long first_done_ = -1;
  bool shown_ = false;
};

// The processes of the run: this one alone, or an MPI job's.
struct Processes {
  Cluster* cluster = nullptr;
  int rank = 0;
  bool started = false;  ///< the first block was announced (execute began)
};

int stopped_status() {
  const int signal_number = g_stop_signal.load();
  return 128 + (signal_number != 0 ? signal_number : SIGINT);
}

// What both forms share: the command line checked before any work, DIR locked
// and staged, the signals, the progress line (and the one-day guard on the
// base run's `guarded_trials`) and the commit.  `body` runs the
// Monte Carlo and (on the first process) writes into the staging directory.
// The command line and the environment, checked before any work.
void check_run_request(const RunRequest& request, const Processes& processes) {
  const long max_threads = 4L * std::max(1u, std::thread::hardware_concurrency());
  if (request.threads && (*request.threads < 1 || *request.threads > max_threads)) {
    throw InputError("command line", 0, "--threads",
                     fmt::format("must be between 1 and {} (4 x the cores), found {}", max_threads,
                                 *request.threads));
  }
  if (request.checkpoint && request.checkpoint->empty()) {
    throw InputError("command line", 0, "--checkpoint", "must not be empty");
  }
  // The first process's value is checked; another process's bad one leaves
  // that process on its widest path, which the start of the run then checks
  // against the first's (execute).
  if (const std::string problem = sim::vector_math_env_problem();
      !problem.empty() && processes.rank == 0) {
    throw InputError("environment", 0, "BIASREG_VECTOR_MATH", problem);
  }
}

// The message of a run stopped by a signal (or by another process of the
// job), and its exit status.
int stopped_run(const RunRequest& request) {
  const int signal_number = g_stop_signal.load();
  std::fprintf(stderr, "\nbiasreg: stopped by %s; nothing was written%s\n",
               signal_number == SIGTERM  ? "SIGTERM"
               : signal_number == SIGHUP ? "SIGHUP"
               : signal_number == 0      ? "another process of the job"
                                         : "SIGINT",
               request.checkpoint ? " (the checkpoint keeps the work done)" : "");
  return stopped_status();
}

template <class Body>
int staged_run(const RunRequest& request, Processes& processes, long guarded_trials, Body&& body) {
  check_run_request(request, processes);
  g_stop_signal.store(0);
  for (int signal_number : {SIGINT, SIGTERM, SIGHUP}) std::signal(signal_number, on_signal);
  std::signal(SIGXFSZ, SIG_IGN);  // a file-size limit then fails the write (EFBIG), checked
  RunOptions options;
  options.threads = request.threads ? static_cast<int>(*request.threads) : 0;
  options.stop = &g_stop_signal;
  if (processes.rank != 0) {  // computes its share; the first process writes
    try {
      body(fs::path(), options, nullptr);
      return 0;
    } catch (const Interrupted&) {
      return stopped_status();
    } catch (const EndedQuietly& e) {
      return e.status;
    }
  }
  const fs::path target = checked_out_dir(request.out_dir, request.force);
  // DIR is replaced at the end: the config and the checkpoint must outlive it.
  check_outside(target, request.out_dir, request.config_path, "the config");
  if (request.checkpoint) {
    check_outside(target, request.out_dir, *request.checkpoint, "the checkpoint");
  }
  try {
    StagedDirectory staged(target);  // makes DIR's missing parents (removed on failure)
    // One run at a time per DIR: a lock on .DIR.lock beside it.
    const std::string name = target.filename().string();
    const FileLock lock(target.parent_path() / fmt::format(".{}.lock", name), "--out",
                        fmt::format("another biasreg run is writing '{}'", target.string()));
    remove_leftovers(target.parent_path(), fmt::format(".{}.partial-", name));
    Progress progress(request.yes || request.checkpoint ? 0 : guarded_trials);
    body(staged.path(), options, &progress);
    if (g_stop_signal.load() != 0) throw Interrupted{};
    const bool clean = staged.commit();
    progress.finish();
    return clean ? 0 : 1;
  } catch (const TooLong& e) {
    throw InputError(request.config_path, 0, "run.trials",
                     fmt::format("the run would take about {:.1f} days (from its first blocks): "
                                 "give --checkpoint FILE to run it in parts, or --yes to run it "
                                 "anyway; nothing was written",
                                 e.seconds / 86400.0));
  } catch (const Interrupted&) {
    return stopped_run(request);
  }
}

// The checkpoint of a run (on the first process only), naming what its totals
// depend on.
std::unique_ptr<Checkpoint> make_checkpoint(const RunRequest& request,
                                            const Processes& processes,
                                            const std::string& config_path, long trials,
                                            std::uint64_t seed) {
  if (!request.checkpoint || processes.rank != 0) return nullptr;
  RunIdentity identity;
  identity.config_path = config_path;
  std::ifstream in(config_path, std::ios::binary);
  identity.config_text.assign(std::istreambuf_iterator<char>(in), {});
  identity.trials = trials;
  identity.seed = seed;
  return std::make_unique<Checkpoint>(*request.checkpoint, std::move(identity),
                                      request.checkpoint_interval_s);
}

template <class Run>
std::vector<BlockedRun*> parts_of(const std::vector<std::unique_ptr<Run>>& runs) {
  std::vector<BlockedRun*> parts;
  parts.reserve(runs.size());
  for (const auto& run : runs) parts.push_back(run.get());
  return parts;
}

// What every process of a job must run alike (compared with the first's when
// the run starts): the config's bytes, the trials and seed after the command
// line's, and the build.  Each 64-bit value as two exact 32-bit halves.
std::vector<std::pair<std::string, double>> run_identity(const std::string& config_path,
                                                         long trials, std::uint64_t seed) {
  auto fnv1a = [](std::string_view bytes) {
    std::uint64_t h = 14695981039346656037ull;
    for (const char c : bytes) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
    return h;
  };
  std::ifstream in(config_path, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  const std::uint64_t config = fnv1a(text), build = program_file_hash();
  auto high = [](std::uint64_t v) { return static_cast<double>(v >> 32); };
  auto low = [](std::uint64_t v) { return static_cast<double>(v & 0xffffffffu); };
  return {{"config text", high(config)}, {"config text", low(config)},
          {"trials", static_cast<double>(trials)}, {"seed", high(seed)}, {"seed", low(seed)},
          {"build", high(build)}, {"build", low(build)}};
}

// Runs every block of `runs` over the processes, merged on the first.
// Throws Interrupted when the run stopped.
void execute_all(std::vector<BlockedRun*> runs, Processes& processes, const RunOptions& options,
                 Progress* progress, Checkpoint* checkpoint,
                 std::vector<std::pair<std::string, double>> identity) {
  RunSequence sequence(std::move(runs));
  ExecuteOptions execute_options;
  execute_options.identity = std::move(identity);
  if (progress != nullptr) {
    execute_options.on_progress = [progress](long done, long total) { (*progress)(done, total); };
  }
  execute_options.stop = options.stop;
  execute_options.cluster = processes.cluster;
  execute_options.checkpoint = checkpoint;
  processes.started = true;  // execute announces the start (or its refusal) first of all
  switch (execute(sequence, execute_options)) {
    case Outcome::complete:
      if (g_stop_signal.load() != 0) throw Interrupted{};
      return;
    case Outcome::stopped:
      throw Interrupted{};
    case Outcome::ended_by_first:
      throw EndedQuietly{0};  // the first process says why
    case Outcome::failed:
      throw EndedQuietly{1};  // this process printed its error
  }
}

void check_trials(const RunRequest& request) {
  if (request.trials && (*request.trials < 1 || *request.trials > 1000000000)) {
    throw InputError("command line", 0, "--trials",
                     fmt::format("must be between 1 and 1000000000, found {}", *request.trials));
  }
}

// DESIGN G9: each distinct weak-direction warning of the runs once, on stderr.
void warn_weak_directions(const std::vector<std::unique_ptr<GeneralRun>>& runs) {
  std::vector<std::string> warned;
  for (const auto& run : runs) {
    for (const GeneralScenarioResult& scenario : run->results()) {
      const std::string warning = weak_direction_warning(scenario);
      if (warning.empty() || std::find(warned.begin(), warned.end(), warning) != warned.end()) {
        continue;
      }
      std::fprintf(stderr, "biasreg: %s\n", warning.c_str());
      warned.push_back(warning);
    }
  }
}

// Either form (DESIGN 8; the paper form as its general form, written with the
// paper's step tables): the base run and every sweep value, as one sequence
// of blocks.
int run_config(const RunRequest& request, Processes& processes) {
  GeneralConfig config = load_run_config(request.config_path);
  check_trials(request);
  const bool paper = config.step_moments;
  std::vector<GeneralConfig> all{config};
  all.insert(all.end(), config.sweep_configs.begin(), config.sweep_configs.end());
  for (GeneralConfig& c : all) {
    if (request.trials) c.trials = *request.trials;
    if (request.seed) c.seed = *request.seed;
  }
  check_memory(all);
  // What made the run, the config's bytes read now: an edit during the run is
  // not what ran.
  ProvenanceInputs provenance;
  provenance.config_path = config.path;
  provenance.config_text = config_bytes(config.path);
  provenance.trials = all[0].trials;
  provenance.seed = all[0].seed;
  if (request.trials) provenance.overrides.emplace_back("run.trials", *request.trials);
  if (request.seed) provenance.overrides.emplace_back("run.seed", *request.seed);
  const long base_trials = all[0].trials * static_cast<long>(all[0].scenarios.size());
  return staged_run(request, processes, base_trials, [&](const fs::path& dir, RunOptions& options,
                                            Progress* progress) {
    std::vector<std::unique_ptr<GeneralRun>> runs;
    runs.reserve(all.size());
    for (const GeneralConfig& c : all) {
      runs.push_back(std::make_unique<GeneralRun>(c, options.threads, options.stop));
    }
    if (processes.rank == 0) warn_weak_directions(runs);
    const std::unique_ptr<Checkpoint> checkpoint =
        make_checkpoint(request, processes, config.path, all[0].trials, all[0].seed);
    const auto start = Clock::now();
    execute_all(parts_of(runs), processes, options, progress, checkpoint.get(),
                processes.cluster != nullptr
                    ? run_identity(config.path, all[0].trials, all[0].seed)
                    : std::vector<std::pair<std::string, double>>{});
    if (processes.rank != 0) return;
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    std::vector<SweepPoint> points;
    for (std::size_t v = 0; v < config.sweep_values.size(); ++v) {
      std::vector<GeneralScenarioResult>& r = runs[v + 1]->results();
      double point_seconds = 0.0;
      for (const GeneralScenarioResult& scenario : r) point_seconds += scenario.seconds;
      points.push_back({config.sweep_values[v], std::move(r), point_seconds});
    }
    provenance.threads = runs[0]->threads();
    provenance.processes = processes.cluster != nullptr ? processes.cluster->size() : 1;
    if (paper) {
      write_run(dir, all[0], runs[0]->results(), seconds, provenance);
      if (!points.empty()) write_sweep(dir, points);
    } else {
      write_general_run(dir, all[0], runs[0]->results(), seconds, provenance);
      if (!points.empty()) write_general_sweep(dir, points);
    }
    if (::isatty(STDERR_FILENO) == 1) {
      const double total = std::chrono::duration<double>(Clock::now() - start).count();
      std::fprintf(stderr,
                   "biasreg: %ld trials x %zu scenarios x %zu run(s) in %.2f s; results in %s\n",
                   all[0].trials, config.scenarios.size(), runs.size(), total,
                   request.out_dir.c_str());
    }
  });
}

}  // namespace

int run_monte_carlo_command(const RunRequest& request) {
  const std::unique_ptr<Cluster> cluster = join_cluster();
  Processes processes;
  processes.cluster = cluster.get();
  processes.rank = cluster ? cluster->rank() : 0;
  try {
    return run_config(request, processes);
  } catch (const InputError& e) {
    // Every process reads the same config and command line and fails alike:
    // the first one prints the message and exits 2.  A worker alone with
    // bad input (another file on its node) says so and tells the first,
    // which ends the job with exit 2 (the worker's own status stays 0, so
    // that the launcher does not cut the first one's message short).
    if (processes.rank != 0) {
      if (cluster && !processes.started) refuse_as_worker(*cluster, e.what(), true);
      return 0;
    }
    if (cluster && !processes.started) refuse_start(*cluster);
    throw;
  } catch (const std::exception& e) {
    if (cluster && processes.rank != 0 && !processes.started) {
      refuse_as_worker(*cluster, std::string("error: ") + e.what(), false);
      return 0;
    }
    if (cluster && processes.rank == 0 && !processes.started) refuse_start(*cluster);
    throw;
  } catch (...) {
    if (cluster && processes.rank == 0 && !processes.started) refuse_start(*cluster);
    throw;
  }
}

}  // namespace biasreg::app
