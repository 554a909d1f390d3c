// biasreg.run: the Monte Carlo of a config in memory, with estimators written
// in Python scored on the same trials; Ctrl-C and a user estimator's
// exception stop it.
#include <fmt/format.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>

#include <omp.h>

#include "app/io/file_lock.hpp"
#include "app/io/run_output.hpp"
#include "app/io/staged_directory.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "estimators/estimator_registry.hpp"
#include "python/commands.hpp"
#include "python/support.hpp"
#include "python/user_estimators.hpp"

namespace biasreg::python {
namespace {

namespace fs = std::filesystem;

// The runs under way, for Ctrl-C to stop them all: slots a signal handler
// may read (lock-free atomics), taken and given back by ActiveRun.
constexpr std::size_t kRunSlots = 64;
std::array<std::atomic<RunState*>, kRunSlots> g_active_runs{};
// Runs in Python's main thread, and the handler the first run replaced.
std::atomic<int> g_main_thread_runs{0};
std::atomic<void (*)(int)> g_previous_handler{SIG_DFL};
extern "C" void on_interrupt(int signal_number) {
  for (std::atomic<RunState*>& slot : g_active_runs) {
    if (RunState* run = slot.load()) run->stop.store(1);
  }
  // With no run in the main thread, Ctrl-C is also the main thread's, as
  // Python would have it (KeyboardInterrupt there): its handler is called too.
  void (*previous)(int) = g_previous_handler.load();
  if (g_main_thread_runs.load() == 0 && previous != SIG_DFL && previous != SIG_IGN &&
      previous != SIG_ERR) {
    previous(signal_number);
  }
}

bool in_main_thread() {
  const py::module_ threading = py::module_::import("threading");
  return threading.attr("current_thread")().is(threading.attr("main_thread")());
}

// A run registered for Ctrl-C; the first installs the handler, the last puts
// the one before it back (whatever order overlapping runs end in).  Made
// with the GIL held.
class ActiveRun {
 public:
  explicit ActiveRun(RunState* run) : run_(run), main_thread_(in_main_thread()) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (slot_ = 0; slot_ < kRunSlots; ++slot_) {
      RunState* empty = nullptr;
      if (g_active_runs[slot_].compare_exchange_strong(empty, run)) break;
    }
    if (slot_ == kRunSlots) throw std::runtime_error("more than 64 runs at once");
    if (main_thread_) g_main_thread_runs.fetch_add(1);
    if (users_++ == 0) g_previous_handler.store(std::signal(SIGINT, on_interrupt));
  }
  ~ActiveRun() {
    const std::lock_guard<std::mutex> lock(mutex_);
    g_active_runs[slot_].store(nullptr);
    if (main_thread_) g_main_thread_runs.fetch_sub(1);
    if (--users_ == 0) std::signal(SIGINT, g_previous_handler.load());
  }
  ActiveRun(const ActiveRun&) = delete;
  ActiveRun& operator=(const ActiveRun&) = delete;

 private:
  RunState* run_;
  bool main_thread_;
  std::size_t slot_ = 0;
  static inline std::mutex mutex_;
  static inline int users_ = 0;
};

// Runs `monte_carlo(options)` with the GIL released, Ctrl-C caught and the
// stop flag given to the trials; then raises a user estimator's error, with
// its traceback, or KeyboardInterrupt.
template <class Results, class F>
Results run_stoppable(RunState& run, app::TrialObserver* observer, F&& monte_carlo) {
  app::RunOptions options;
  options.threads = run.threads;
  options.stop = &run.stop;
  options.observer = observer;
  struct Stopped {};
  options.on_progress = [&run](long, long) {  // between blocks: end the run, not just the trials
    if (run.stop.load() != 0) throw Stopped{};
  };
  Results results;
  std::exception_ptr failure;
  {
    const ActiveRun active(&run);
    py::gil_scoped_release released;
    try {
      results = monte_carlo(options);
    } catch (const Stopped&) {  // run.stop says why
    } catch (...) {
      failure = std::current_exception();
    }
  }
  if (run.first) failure = run.first;
  if (failure) std::rethrow_exception(failure);
  if (run.stop.load() != 0) {  // Ctrl-C (a failure was raised above)
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  return results;
}

constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

// summary.json's document with, per estimator, the RMSE per step (N x 2) and
// the NEES per step (N; NaN where no trial had a usable covariance): the
// numbers of rmse.csv and nees.csv, taken from the results themselves.
py::dict paper_results(const app::GeneralConfig& config,
                       const std::vector<app::GeneralScenarioResult>& results) {
  py::dict summary = py::cast<py::dict>(json(app::run_summary(config, results, 0.0).dump()));
  const py::list scenarios = as_list(summary["scenarios"]);
  for (std::size_t i = 0; i < results.size(); ++i) {
    py::dict estimators = py::reinterpret_borrow<py::dict>(scenarios[i])["estimators"];
    for (const app::GeneralEstimatorResult& e : results[i].estimators) {
      const auto steps = static_cast<py::ssize_t>(e.evaluations.size());
      Array rmse({steps, py::ssize_t{2}}), nees(steps);
      auto r = rmse.mutable_unchecked<2>();
      auto n = nees.mutable_unchecked<1>();
      for (py::ssize_t k = 0; k < steps; ++k) {
        const app::PaperStep st = app::paper_step(e.evaluations[static_cast<std::size_t>(k)]);
        r(k, 0) = st.rmse[0];
        r(k, 1) = st.rmse[1];
        n(k) = st.nees;  // NaN: none
      }
      py::dict d = estimators[py::str(e.name)];
      d["rmse"] = rmse;
      d["nees"] = nees;
    }
  }
  return summary;
}

// The general summary.json with, per scenario, the evaluation times and, per
// estimator, errors.csv's rmse (E x P; NaN before the data tell a bias) and
// nees.csv's nees (E; NaN where no trial had a usable covariance).
py::dict general_results(const app::GeneralConfig& config,
                         const std::vector<app::GeneralScenarioResult>& results) {
  py::dict summary =
      py::cast<py::dict>(json(app::general_run_summary(config, results, 0.0).dump()));
  const py::list scenarios = as_list(summary["scenarios"]);
  for (std::size_t s = 0; s < results.size(); ++s) {
    const app::GeneralScenarioResult& result = results[s];
    py::dict scenario = py::reinterpret_borrow<py::dict>(scenarios[s]);
    const auto evaluations = static_cast<py::ssize_t>(result.times_s.size());
    scenario["time_s"] = Array(evaluations, result.times_s.data());
    py::dict estimators = scenario["estimators"];
    for (const app::GeneralEstimatorResult& e : result.estimators) {
      const auto biases = static_cast<py::ssize_t>(e.evaluations.front().error.size());
      Array rmse({evaluations, biases}), nees(evaluations);
      auto r = rmse.mutable_unchecked<2>();
      auto n = nees.mutable_unchecked<1>();
      for (py::ssize_t k = 0; k < evaluations; ++k) {
        const app::GeneralEvaluationStats& st = e.evaluations[static_cast<std::size_t>(k)];
        for (py::ssize_t b = 0; b < biases; ++b) {
          const bool valued =
              std::isfinite(std::sqrt(result.bound_variance[static_cast<std::size_t>(k)][b]));
          r(k, b) = valued ? std::sqrt(st.error[static_cast<std::size_t>(b)].mean_square()[0])
                           : kNone;
        }
        n(k) = st.nees.count() > 0 ? st.nees.mean()[0] : kNone;
      }
      py::dict d = estimators[py::str(e.name)];
      d["rmse"] = rmse;
      d["nees"] = nees;
    }
  }
  return summary;
}

// Every trial's estimates, kept by trial index as the threads make them
// (each point written once, by one thread): the same arrays for any thread
// count.  Per scenario and estimator: the estimates (T x E x P), the NEES and
// status codes (T x E) and the covariance of the last evaluation (T x P x P).
class TrialStore final : public app::TrialObserver {
 public:
  explicit TrialStore(const app::GeneralConfig& c)
      : trials_(static_cast<std::size_t>(c.trials)),
        evaluations_(static_cast<std::size_t>(c.evaluations())),
        estimators_(c.estimators.size()) {
    for (std::size_t s = 0; s < c.scenarios.size(); ++s) {
      const auto p = static_cast<std::size_t>(model::ParameterLayout(c.truth(s)).bias_count());
      for (std::size_t e = 0; e < estimators_; ++e) {
        Kept k;
        k.biases = p;
        k.estimate.assign(trials_ * evaluations_ * p, kNone);
        k.covariance.assign(trials_ * p * p, kNone);
        k.nees.assign(trials_ * evaluations_, kNone);
        k.status.assign(trials_ * evaluations_, 0);
        kept_.push_back(std::move(k));
      }
    }
  }
  /// A status name in NumPy's fixed-width text: 14 characters ("max_iterations") of 4 bytes.
  static constexpr double kStatusBytes = 56.0;
  /// Bytes the arrays of `c` take, for refusing what memory cannot hold.
  static double bytes(const app::GeneralConfig& c) {
    double total = 0.0;
    for (std::size_t s = 0; s < c.scenarios.size(); ++s) {
      const double p = model::ParameterLayout(c.truth(s)).bias_count();
      total += static_cast<double>(c.estimators.size()) * static_cast<double>(c.trials) *
               (static_cast<double>(c.evaluations()) * (8.0 * p + 8.0 + 1.0 + kStatusBytes) +
                8.0 * p * p);
    }
    return total;
  }
  void estimated(const app::TrialPoint& at, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Eigen::Ref<const Eigen::MatrixXd>& covariance, est::Status status,
                 double nees) override {
    Kept& k = kept_[at.scenario * estimators_ + static_cast<std::size_t>(at.estimator)];
    const std::size_t p = k.biases, trial = static_cast<std::size_t>(at.trial);
    const std::size_t point = trial * evaluations_ + static_cast<std::size_t>(at.evaluation);
    for (std::size_t i = 0; i < p && i < static_cast<std::size_t>(x.size()); ++i) {
      k.estimate[point * p + i] = x[static_cast<Eigen::Index>(i)];
    }
    k.nees[point] = nees;
    k.status[point] = static_cast<std::uint8_t>(status);
    const bool shaped = static_cast<std::size_t>(covariance.rows()) == p &&
                        static_cast<std::size_t>(covariance.cols()) == p;
    if (static_cast<std::size_t>(at.evaluation) + 1 == evaluations_ && shaped) {
      for (std::size_t i = 0; i < p; ++i) {
        for (std::size_t j = 0; j < p; ++j) {
          k.covariance[(trial * p + i) * p + j] =
              covariance(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
        }
      }
    }
  }
  /// Scenario s's estimator e as arrays: 'estimate' (T, E, P), 'covariance'
  /// (T, P, P), 'nees' (T, E), 'status' (T, E) and 'final_status' (T,).
  py::dict arrays(std::size_t s, std::size_t e) const {
    const Kept& k = kept_[s * estimators_ + e];
    const auto t = static_cast<py::ssize_t>(trials_), n = static_cast<py::ssize_t>(evaluations_),
               p = static_cast<py::ssize_t>(k.biases);
    // The names by indexing a table of them with the codes: no Python object per cell.
    py::list table;
    for (int code = 0; code <= static_cast<int>(est::Status::weak_geometry); ++code) {
      table.append(std::string(est::to_string(static_cast<est::Status>(code))));
    }
    const py::array_t<std::uint8_t> codes({t, n}, k.status.data());
    const py::object status = py::module_::import("numpy").attr("array")(table)[codes];
    py::dict d;
    d["estimate"] = Array({t, n, p}, k.estimate.data());
    d["covariance"] = Array({t, p, p}, k.covariance.data());
    d["nees"] = Array({t, n}, k.nees.data());
    d["status"] = status;
    d["final_status"] = status.attr("take")(-1, py::arg("axis") = 1);
    return d;
  }

 private:
  struct Kept {
    std::size_t biases = 0;
    std::vector<double> estimate, covariance, nees;
    std::vector<std::uint8_t> status;
  };
  std::size_t trials_, evaluations_, estimators_;
  std::vector<Kept> kept_;
};

// The output folder, staged and exchanged in one step as the command writes DIR.
void write_out(const fs::path& target, const app::GeneralConfig& c,
               const std::vector<app::GeneralScenarioResult>& results,
               const app::ProvenanceInputs& provenance) {
  std::unique_ptr<app::FileLock> lock;  // one writer of DIR at a time, as the command
  try {
    lock = std::make_unique<app::FileLock>(
        target.parent_path() / fmt::format(".{}.lock", target.filename().string()), "out",
        fmt::format("another biasreg run is writing '{}'", target.string()));
  } catch (const app::InputError& e) {
    throw py::value_error(python_message(e, "run"));
  }
  app::StagedDirectory staged(target);
  if (c.step_moments) {
    app::write_run(staged.path(), c, results, 0.0, provenance);
  } else {
    app::write_general_run(staged.path(), c, results, 0.0, provenance);
  }
  staged.commit();
}

// What run() was asked besides the config.
struct RunRequest {
  std::optional<int> threads;
  const py::dict& estimators;
  std::optional<std::string> out;
  bool return_trials = false;
  app::ProvenanceInputs provenance;  ///< the config's path, text and overrides
};

// Refused as the command refuses them, before any work: what memory cannot
// hold, and an `out` the command would not replace.  The out folder's path.
fs::path check_run(const app::GeneralConfig& c, const RunRequest& request) {
  fs::path target;
  try {
    app::check_memory({c});
    if (request.out) {
      target = app::checked_out_dir(*request.out, false);
      if (!c.path.empty()) app::check_outside(target, *request.out, c.path, "the config");
    }
  } catch (const app::InputError& e) {
    throw py::value_error(python_message(e, "run"));
  }
  const double memory =
      static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGESIZE));
  if (request.return_trials && memory > 0.0 && TrialStore::bytes(c) > 0.5 * memory) {
    throw py::value_error(fmt::format(
        "run(): argument 'return_trials': the trials' arrays need about {:.1f} GB, more than "
        "half of this machine's {:.1f} GB: fewer trials or a longer report period",
        TrialStore::bytes(c) / 1e9, memory / 1e9));
  }
  return target;
}

// DESIGN 8.  The base run of the config: a [sweep] runs in the command only.
py::dict run_config(app::GeneralConfig c, const RunRequest& request) {
  const auto run = std::make_shared<RunState>();
  add_user_estimators(request.estimators, c, run);
  // Python estimators hold the GIL while they run: more threads only wait for it.
  run.get()->threads = request.threads.value_or(request.estimators.empty() ? 0 : 1);
  const fs::path target = check_run(c, request);
  std::unique_ptr<TrialStore> store;
  if (request.return_trials) store = std::make_unique<TrialStore>(c);
  const auto results = run_stoppable<std::vector<app::GeneralScenarioResult>>(
      *run, store.get(),
      [&](const app::RunOptions& options) { return app::run_general_monte_carlo(c, options); });
  app::ProvenanceInputs provenance = request.provenance;
  provenance.config_path = c.path;
  provenance.trials = c.trials;
  provenance.seed = c.seed;
  provenance.threads = run->threads > 0 ? run->threads : omp_get_max_threads();
  if (request.out) write_out(target, c, results, provenance);
  py::dict summary = c.step_moments ? paper_results(c, results) : general_results(c, results);
  summary["provenance"] = json(app::provenance_json(provenance).dump());
  if (store) {
    const py::list scenarios = as_list(summary["scenarios"]);
    for (std::size_t s = 0; s < results.size(); ++s) {
      py::dict estimators = py::reinterpret_borrow<py::dict>(scenarios[s])["estimators"];
      for (std::size_t e = 0; e < results[s].estimators.size(); ++e) {
        py::dict d = estimators[py::str(results[s].estimators[e].name)];
        d["trials"] = store->arrays(s, e);
      }
    }
  }
  return summary;
}

}  // namespace

py::dict run(const py::object& config, std::optional<long> trials, std::optional<int> threads,
             std::optional<std::uint64_t> seed, const py::dict& estimators,
             const std::optional<std::string>& out, bool return_trials) {
  if (trials && (*trials < 1 || *trials > 1000000000)) {
    throw py::value_error(
        fmt::format("run(): argument 'trials' must be 1 to 1e9, found {}", *trials));
  }
  if (threads && (*threads < 1 || *threads > 1024)) {
    throw py::value_error(
        fmt::format("run(): argument 'threads' must be 1 to 1024, found {}", *threads));
  }
  const Document document = config_document(config, "config");
  app::GeneralConfig c = load(document);
  if (trials) c.trials = *trials;
  if (seed) c.seed = *seed;
  app::ProvenanceInputs provenance;
  provenance.config_text = config_text(document);
  if (trials) provenance.overrides.emplace_back("run.trials", *trials);
  if (seed) provenance.overrides.emplace_back("run.seed", *seed);
  return run_config(std::move(c), {threads, estimators, out, return_trials, provenance});
}

}  // namespace biasreg::python
