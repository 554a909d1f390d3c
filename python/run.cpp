// biasreg.run: the Monte Carlo of a config in memory, with estimators written
// in Python scored on the same trials; Ctrl-C and a user estimator's
// exception stop it.
#include <fmt/format.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>

#include <omp.h>

#include "app/config/toml_reader.hpp"
#include "app/io/csv_lines.hpp"
#include "app/io/file_lock.hpp"
#include "app/io/run_output.hpp"
#include "app/io/staged_directory.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "estimators/estimator_registry.hpp"
#include "python/commands.hpp"
#include "python/support.hpp"

namespace biasreg::python {
namespace {

namespace fs = std::filesystem;

// One run()'s stop flag and first error: its own, so that runs in several
// Python threads, or a run inside a user estimator, never see each other's.
struct RunState {
  std::atomic<int> stop{0};  // 1: Ctrl-C, 2: a user estimator failed
  std::mutex mutex;
  std::exception_ptr first;  // the first exception a user estimator raised
  /// Called with the GIL held from inside a user estimator's catch: keeps
  /// the error and stops the run.
  void keep_failure() {
    {
      const std::lock_guard<std::mutex> lock(mutex);
      if (!first) first = std::current_exception();
    }
    stop.store(2);
  }
};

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

// A user estimator's callable, copied and freed by the runners while the GIL
// is released: both take it.
class Callable {
 public:
  Callable(py::object fn, std::shared_ptr<RunState> run) : fn_(std::move(fn)), run_(std::move(run)) {}
  Callable(const Callable& other) : run_(other.run_) {
    py::gil_scoped_acquire gil;
    fn_ = other.fn_;
  }
  Callable& operator=(const Callable&) = delete;
  ~Callable() {
    try {
      py::gil_scoped_acquire gil;
      fn_ = py::object();
    } catch (...) {  // no thread state to be had: leak the reference rather than race on it
      fn_.release();
    }
  }
  /// With the GIL held.
  const py::object& get() const { return fn_; }
  /// The run it is called in.
  RunState& run() const { return *run_; }

 private:
  py::object fn_;
  std::shared_ptr<RunState> run_;
};

// A Python callable as a paper-model estimator: at step n it gets the first n
// steps as arrays and returns (bias, covariance).
class PythonRecursive final : public est::RecursiveEstimator {
 public:
  PythonRecursive(const Callable& fn, int steps) : fn_(fn) {
    rows_.reserve(static_cast<std::size_t>(steps));
  }
  void reset() override { rows_.clear(); }
  est::BiasEstimate update(const est::Observation& observation) override {
    rows_.push_back(observation);
    py::gil_scoped_acquire gil;
    try {
      return call();
    } catch (...) {  // never out of the trial loop's threads: stop the run, keep the error
      fn_.run().keep_failure();
      est::BiasEstimate failed;
      failed.bias.setConstant(std::numeric_limits<double>::quiet_NaN());
      failed.status = est::Status::singular;
      return failed;
    }
  }

 private:
  est::BiasEstimate call() {
    const auto n = static_cast<py::ssize_t>(rows_.size());
    Array t(n), r(n), b(n), g({n, py::ssize_t{2}});
    for (py::ssize_t k = 0; k < n; ++k) {
      const est::Observation& o = rows_[static_cast<std::size_t>(k)];
      t.mutable_at(k) = o.time_s;
      r.mutable_at(k) = o.range_m;
      b.mutable_at(k) = o.bearing_rad;
      g.mutable_at(k, 0) = o.gps_m.x();
      g.mutable_at(k, 1) = o.gps_m.y();
    }
    const py::tuple answer = py::cast<py::tuple>(fn_.get()(t, r, b, g));
    if (answer.size() != 2) throw py::value_error("a user estimator returns (bias, covariance)");
    const Array bias = column(answer[0], "bias", 2);
    const Array cov = column(answer[1], "covariance", 2, 2);
    est::BiasEstimate e;
    e.bias << bias.at(0), bias.at(1);
    e.covariance << cov.at(0, 0), cov.at(0, 1), cov.at(1, 0), cov.at(1, 1);
    e.status = e.bias.allFinite() ? est::Status::converged : est::Status::singular;
    e.iterations = 1;
    return e;
  }

  Callable fn_;
  std::vector<est::Observation> rows_;
};

std::string shape_text(const py::array& a) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) {
    text += fmt::format("{}{}", d > 0 ? ", " : "", a.shape(d));
  }
  return text + (a.ndim() == 1 ? ",)" : ")");
}

// A Python callable as a general-model estimator (DESIGN 8): at each
// evaluation it gets the reports stamped up to then, as simulate() gives
// them, and returns (biases, covariance) in the order of parameter_names().
class PythonRunner final : public est::RegistrationRunner {
 public:
  PythonRunner(const Callable& fn, std::string name, const model::RegistrationSetup& setup)
      : fn_(fn), name_(std::move(name)), biases_(model::ParameterLayout(setup).bias_count()) {
    py::gil_scoped_acquire gil;
    columns_ = std::make_unique<ReportColumns>(setup);
    estimate_.x.resize(biases_);
    estimate_.bias_covariance.resize(biases_, biases_);
  }
  PythonRunner(const PythonRunner&) = delete;
  PythonRunner& operator=(const PythonRunner&) = delete;
  ~PythonRunner() override {
    try {
      py::gil_scoped_acquire gil;
      columns_.reset();
    } catch (...) {  // as in ~Callable
      static_cast<void>(columns_.release());
    }
  }
  void reset() override {}
  const est::RegistrationEstimate& update(std::span<const model::Report> reports) override {
    py::gil_scoped_acquire gil;
    try {
      call(reports);
    } catch (...) {  // as in PythonRecursive
      fn_.run().keep_failure();
      estimate_.x.setConstant(std::numeric_limits<double>::quiet_NaN());
      estimate_.summary.status = est::Status::singular;
    }
    return estimate_;
  }

 private:
  void call(std::span<const model::Report> reports) {
    const py::object answer = fn_.get()((*columns_)(reports));
    if (!py::isinstance<py::tuple>(answer) || py::len(answer) != 2) {
      throw py::value_error(fmt::format("estimator '{}': returns (biases, covariance), found {}",
                                        name_, py::cast<std::string>(py::repr(answer))));
    }
    const auto x = py::cast<Array>(answer.attr("__getitem__")(0));
    const auto cov = py::cast<Array>(answer.attr("__getitem__")(1));
    const py::ssize_t p = biases_;
    if (x.ndim() != 1 || x.shape(0) != p) {
      throw py::value_error(
          fmt::format("estimator '{}': biases of shape {}, expected ({},): one per estimated bias",
                      name_, shape_text(x), p));
    }
    if (cov.ndim() != 2 || cov.shape(0) != p || cov.shape(1) != p) {
      throw py::value_error(fmt::format("estimator '{}': covariance of shape {}, expected ({}, {})",
                                        name_, shape_text(cov), p, p));
    }
    for (py::ssize_t i = 0; i < p; ++i) {
      estimate_.x[i] = x.at(i);
      for (py::ssize_t k = 0; k < p; ++k) estimate_.bias_covariance(i, k) = cov.at(i, k);
    }
    estimate_.summary.status =
        estimate_.x.allFinite() ? est::Status::converged : est::Status::singular;
    estimate_.summary.iterations = 1;
  }

  Callable fn_;
  std::string name_;
  Eigen::Index biases_;
  std::unique_ptr<ReportColumns> columns_;  // freed with the GIL held
  est::RegistrationEstimate estimate_;
};

class PythonEstimator final
    : public est::EstimatorForms<est::PaperModelForms, est::GeneralModelForms> {
 public:
  PythonEstimator(py::object fn, std::string name, std::shared_ptr<RunState> run)
      : fn_(std::move(fn), std::move(run)), name_(std::move(name)) {}
  est::BiasEstimate estimate(std::span<const est::Observation> rows,
                             const est::SensorNoise& noise) const override {
    PythonRecursive r(fn_, static_cast<int>(rows.size()));
    est::BiasEstimate e;
    for (const est::Observation& o : rows) e = r.update(o);
    (void)noise;
    return e;
  }
  std::unique_ptr<est::RecursiveEstimator> recursive(const est::SensorNoise&,
                                                     int steps) const override {
    return std::make_unique<PythonRecursive>(fn_, steps);
  }
  est::RegistrationEstimate estimate_general(
      const model::RegistrationSetup& setup,
      std::span<const model::Report> reports) const override {
    PythonRunner r(fn_, name_, setup);
    r.reset();
    return r.update(reports);
  }
  std::unique_ptr<est::RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                                  std::size_t) const override {
    return std::make_unique<PythonRunner>(fn_, name_, setup);
  }

 private:
  Callable fn_;
  std::string name_;
};

std::unique_ptr<est::ConfiguredEstimator> no_configure(est::OptionReader&) { return nullptr; }
const est::EstimatorEntry kPythonEntry{"python", "an estimator written in Python", {},
                                       no_configure, PythonEstimator::kModels};

// The user estimators beside the config's, named apart from them; on the
// paired reports in the paper form.
void add_user_estimators(const py::dict& estimators, app::GeneralConfig& config,
                         const std::shared_ptr<RunState>& run) {
  std::vector<app::GeneralEstimatorSpec>& specs = config.estimators;
  for (const auto& [key, fn] : estimators) {
    if (!PyCallable_Check(fn.ptr())) throw py::type_error("estimators: values must be callables");
    const std::string name = py::str(key);
    if (!app::valid_name(name)) {  // before the run, not when its outputs are written
      throw py::value_error(fmt::format("estimators: '{}': {}", app::CsvLines::printable(name),
                                        app::kNameRule));
    }
    for (const app::GeneralEstimatorSpec& spec : specs) {
      if (spec.name() == name) {
        throw py::value_error(
            fmt::format("estimators: '{}' is already an estimator of the config", name));
      }
    }
    app::GeneralEstimatorSpec spec;
    spec.estimator = {
        name, &kPythonEntry,
        std::make_shared<PythonEstimator>(py::reinterpret_borrow<py::object>(fn), name, run)};
    spec.paired = config.step_moments;
    specs.push_back(std::move(spec));
  }
}

// Runs `monte_carlo(options)` with the GIL released, Ctrl-C caught and the
// stop flag given to the trials; then raises a user estimator's error, with
// its traceback, or KeyboardInterrupt.
template <class Results, class F>
Results run_stoppable(std::optional<int> threads, RunState& run, F&& monte_carlo) {
  app::RunOptions options;
  if (threads && (*threads < 1 || *threads > 1024)) throw py::value_error("threads: 1 to 1024");
  options.threads = threads.value_or(0);
  options.stop = &run.stop;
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

// DESIGN 8.  The base run of the config: a [sweep] runs in the command only.
py::dict run_config(app::GeneralConfig c, const std::string& text, std::optional<long> trials,
                    std::optional<int> threads, std::optional<std::uint64_t> seed, const py::dict& estimators,
                    const std::optional<std::string>& out) {
  if (trials) c.trials = *trials;
  if (seed) c.seed = *seed;
  // Refused as the command refuses them, before any work: what memory cannot
  // hold, and an `out` the command would not replace.
  fs::path target;
  try {
    app::check_memory({c});
    if (out) {
      target = app::checked_out_dir(*out, false);
      if (!c.path.empty()) app::check_outside(target, *out, c.path, "the config");
    }
  } catch (const app::InputError& e) {
    throw py::value_error(e.what());
  }
  const auto run = std::make_shared<RunState>();
  add_user_estimators(estimators, c, run);
  const auto results = run_stoppable<std::vector<app::GeneralScenarioResult>>(
      threads, *run,
      [&](const app::RunOptions& options) { return app::run_general_monte_carlo(c, options); });
  if (out) {  // staged and exchanged in one step, as the command writes DIR
    std::unique_ptr<app::FileLock> lock;  // one writer of DIR at a time, as the command
    try {
      lock = std::make_unique<app::FileLock>(
          target.parent_path() / fmt::format(".{}.lock", target.filename().string()), "out",
          fmt::format("another biasreg run is writing '{}'", target.string()));
    } catch (const app::InputError& e) {
      throw py::value_error(e.what());
    }
    app::StagedDirectory staged(target);
    app::ProvenanceInputs provenance;
    provenance.config_path = c.path;
    provenance.config_text = text;
    provenance.trials = c.trials;
    provenance.seed = c.seed;
    provenance.threads = threads.value_or(omp_get_max_threads());
    if (c.step_moments) {
      app::write_run(staged.path(), c, results, 0.0, provenance);
    } else {
      app::write_general_run(staged.path(), c, results, 0.0, provenance);
    }
    staged.commit();
  }
  return c.step_moments ? paper_results(c, results) : general_results(c, results);
}

}  // namespace

py::dict run(const py::object& config, std::optional<long> trials, std::optional<int> threads,
             std::optional<std::uint64_t> seed, const py::dict& estimators,
             const std::optional<std::string>& out) {
  if (trials && (*trials < 1 || *trials > 1000000000)) throw py::value_error("trials: 1 to 1e9");
  const Document document = config_document(config, "config");
  return run_config(load(document), config_text(document), trials, threads, seed, estimators,
                    out);
}

}  // namespace biasreg::python
