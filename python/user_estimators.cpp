#include "python/user_estimators.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <array>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "app/config/toml_reader.hpp"
#include "app/io/csv_lines.hpp"
#include "estimators/estimator_registry.hpp"
#include "python/support.hpp"

namespace biasreg::python {
namespace {

// How a user estimator is called, found once from the object before the run.
enum class Form {
  data,              // fn(data): the paper form's four arrays, or the general form's reports
  data_and_sensors,  // fn(data..., sensors): one positional parameter more
  stateful,          // reset(sensors), update(new data), estimate()
};

bool stateful_object(const py::handle& fn) {
  for (const char* method : {"reset", "update", "estimate"}) {
    if (!py::hasattr(fn, method) || !PyCallable_Check(fn.attr(method).ptr())) return false;
  }
  return true;
}

// By Python's inspect: a function with more positional parameters without a
// default than the data take, or one named `sensors`, is given the sensors
// (no signature to be had: the data only).
Form form_of(const py::handle& fn, int data_parameters) {
  if (stateful_object(fn)) return Form::stateful;
  const py::module_ inspect = py::module_::import("inspect");
  py::object signature;
  try {
    signature = inspect.attr("signature")(fn);
  } catch (const py::error_already_set&) {  // a builtin without a signature
    return Form::data;
  }
  const py::object parameter = inspect.attr("Parameter");
  int required = 0;
  bool named = false;
  for (const py::handle& p : signature.attr("parameters").attr("values")()) {
    const py::object kind = p.attr("kind");
    if (!kind.equal(parameter.attr("POSITIONAL_ONLY")) &&
        !kind.equal(parameter.attr("POSITIONAL_OR_KEYWORD"))) {
      continue;
    }
    named = named || py::str(p.attr("name")).equal(py::str("sensors"));
    if (p.attr("default").is(parameter.attr("empty"))) ++required;
  }
  return required > data_parameters || named ? Form::data_and_sensors : Form::data;
}

// A user estimator's object, copied and freed by the runners while the GIL
// is released: both take it.
class Callable {
 public:
  Callable(py::object fn, Form form, std::shared_ptr<RunState> run)
      : fn_(std::move(fn)), form_(form), run_(std::move(run)) {}
  Callable(const Callable& other) : form_(other.form_), run_(other.run_) {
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
  Form form() const { return form_; }
  /// The run it is called in.
  RunState& run() const { return *run_; }
  /// With the GIL held: the object a runner's trials use, a class's new
  /// instance, or an instance itself (a deep copy of it for each runner when
  /// the run has several threads).
  py::object instance() const {
    if (py::isinstance<py::type>(fn_)) return fn_();
    if (run_->threads > 1) return py::module_::import("copy").attr("deepcopy")(fn_);
    return fn_;
  }

 private:
  py::object fn_;
  Form form_;
  std::shared_ptr<RunState> run_;
};

std::string shape_text(const py::array& a) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) {
    text += fmt::format("{}{}", d > 0 ? ", " : "", a.shape(d));
  }
  return text + (a.ndim() == 1 ? ",)" : ")");
}

// (x, covariance) as a user estimator returns them, checked: x of shape (p,),
// covariance (p, p).
std::pair<Array, Array> answer_of(const py::object& answer, const std::string& name,
                                  py::ssize_t p) {
  if (!py::isinstance<py::tuple>(answer) || py::len(answer) != 2) {
    throw py::value_error(fmt::format("estimator '{}': returns (biases, covariance), found {}",
                                      name, py::cast<std::string>(py::repr(answer))));
  }
  auto x = py::cast<Array>(answer.attr("__getitem__")(0));
  auto cov = py::cast<Array>(answer.attr("__getitem__")(1));
  if (x.ndim() != 1 || x.shape(0) != p) {
    throw py::value_error(
        fmt::format("estimator '{}': biases of shape {}, expected ({},): one per estimated bias",
                    name, shape_text(x), p));
  }
  if (cov.ndim() != 2 || cov.shape(0) != p || cov.shape(1) != p) {
    throw py::value_error(fmt::format("estimator '{}': covariance of shape {}, expected ({}, {})",
                                      name, shape_text(cov), p, p));
  }
  return {x, cov};
}

// The paper form's steps as arrays: time_s, range_m, bearing_rad (n) and gps_xy (n x 2).
py::dict paper_columns(std::span<const est::Observation> rows) {
  const auto n = static_cast<py::ssize_t>(rows.size());
  Array t(n), r(n), b(n), g({n, py::ssize_t{2}});
  for (py::ssize_t k = 0; k < n; ++k) {
    const est::Observation& o = rows[static_cast<std::size_t>(k)];
    t.mutable_at(k) = o.time_s;
    r.mutable_at(k) = o.range_m;
    b.mutable_at(k) = o.bearing_rad;
    g.mutable_at(k, 0) = o.gps_m.x();
    g.mutable_at(k, 1) = o.gps_m.y();
  }
  py::dict out;
  out["time_s"] = t;
  out["range_m"] = r;
  out["bearing_rad"] = b;
  out["gps_xy"] = g;
  return out;
}

// The paper form's sensors: its one radar at the origin (the steps are
// relative to its site) and the GPS.
py::dict paper_sensors(const est::SensorNoise& noise) {
  py::dict radar, gps, out;
  radar["name"] = "radar";
  const std::array<double, 2> origin{};
  radar["site_m"] = Array(2, origin.data());
  radar["sigma_range_m"] = noise.sigma_range_m;
  radar["sigma_bearing_rad"] = noise.sigma_bearing_rad;
  radar["estimated"] = py::make_tuple("range_bias", "bearing_bias");
  radar["known_biases"] = py::dict();
  gps["name"] = "gps";
  gps["sigma_m"] = noise.sigma_gps_m;
  out["radars"] = py::make_tuple(radar);
  out["references"] = py::make_tuple(gps);
  out["parameters"] = py::make_tuple(py::make_tuple("radar", "range_bias"),
                                     py::make_tuple("radar", "bearing_bias"));
  out["earth"] = false;
  return out;
}

// A runner's Python objects (the sensors, a stateful estimator's instance,
// the report columns), freed with the GIL held.
struct PythonState {
  py::dict sensors;
  py::object instance;
  std::unique_ptr<ReportColumns> columns;
};
void free_with_gil(std::unique_ptr<PythonState>& state) {
  try {
    py::gil_scoped_acquire gil;
    state.reset();
  } catch (...) {  // as in ~Callable
    static_cast<void>(state.release());
  }
}

// A new trial for a stateful estimator: reset(sensors); its failure stops the run.
void reset_stateful(const Callable& fn, PythonState* state) {
  if (fn.form() != Form::stateful) return;
  py::gil_scoped_acquire gil;
  try {
    state->instance.attr("reset")(state->sensors);
  } catch (...) {
    fn.run().keep_failure();
  }
}

// A Python estimator of the paper model: at step n it gets the first n steps
// (or, stateful, the new one) and returns (bias, covariance).
class PythonRecursive final : public est::RecursiveEstimator {
 public:
  PythonRecursive(const Callable& fn, std::string name, const est::SensorNoise& noise, int steps)
      : fn_(fn), name_(std::move(name)) {
    rows_.reserve(static_cast<std::size_t>(steps));
    py::gil_scoped_acquire gil;
    state_ = std::make_unique<PythonState>();
    try {  // made in the trial threads: an error stops the run, as in update
      state_->sensors = paper_sensors(noise);
      if (fn_.form() == Form::stateful) state_->instance = fn_.instance();
    } catch (...) {
      fn_.run().keep_failure();
    }
  }
  PythonRecursive(const PythonRecursive&) = delete;
  PythonRecursive& operator=(const PythonRecursive&) = delete;
  ~PythonRecursive() override { free_with_gil(state_); }
  void reset() override {
    rows_.clear();
    reset_stateful(fn_, state_.get());
  }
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
    py::object answer;
    if (fn_.form() == Form::stateful) {
      state_->instance.attr("update")(paper_columns(std::span(rows_).last(1)));
      answer = state_->instance.attr("estimate")();
    } else {
      const py::dict c = paper_columns(rows_);
      answer =
          fn_.form() == Form::data_and_sensors
              ? fn_.get()(c["time_s"], c["range_m"], c["bearing_rad"], c["gps_xy"], state_->sensors)
              : fn_.get()(c["time_s"], c["range_m"], c["bearing_rad"], c["gps_xy"]);
    }
    const auto [bias, cov] = answer_of(answer, name_, 2);
    est::BiasEstimate e;
    e.bias << bias.at(0), bias.at(1);
    e.covariance << cov.at(0, 0), cov.at(0, 1), cov.at(1, 0), cov.at(1, 1);
    e.status = e.bias.allFinite() ? est::Status::converged : est::Status::singular;
    e.iterations = 1;
    return e;
  }

  Callable fn_;
  std::string name_;
  std::vector<est::Observation> rows_;
  std::unique_ptr<PythonState> state_;
};

// A Python estimator of the general model (DESIGN 8): at each evaluation it
// gets the reports stamped up to then (or, stateful, those since the last
// evaluation), as simulate() gives them, and returns (biases, covariance) in
// the order of parameter_names().
class PythonRunner final : public est::RegistrationRunner {
 public:
  PythonRunner(const Callable& fn, std::string name, const model::RegistrationSetup& setup)
      : fn_(fn), name_(std::move(name)), biases_(model::ParameterLayout(setup).bias_count()) {
    py::gil_scoped_acquire gil;
    state_ = std::make_unique<PythonState>();
    try {  // as in PythonRecursive
      state_->columns = std::make_unique<ReportColumns>(setup);
      state_->sensors = sensors_dict(setup);
      if (fn_.form() == Form::stateful) state_->instance = fn_.instance();
    } catch (...) {
      fn_.run().keep_failure();
    }
    estimate_.x.resize(biases_);
    estimate_.bias_covariance.resize(biases_, biases_);
  }
  PythonRunner(const PythonRunner&) = delete;
  PythonRunner& operator=(const PythonRunner&) = delete;
  ~PythonRunner() override { free_with_gil(state_); }
  void reset() override {
    seen_ = 0;
    reset_stateful(fn_, state_.get());
  }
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
    if (!state_->columns) throw std::runtime_error("the estimator was not made");  // kept before
    const ReportColumns& columns = *state_->columns;
    py::object answer;
    if (fn_.form() == Form::stateful) {  // each report once: those since the last evaluation
      state_->instance.attr("update")(columns(reports.subspan(std::min(seen_, reports.size()))));
      seen_ = reports.size();
      answer = state_->instance.attr("estimate")();
    } else if (fn_.form() == Form::data_and_sensors) {
      answer = fn_.get()(columns(reports), state_->sensors);
    } else {
      answer = fn_.get()(columns(reports));
    }
    const auto [x, cov] = answer_of(answer, name_, biases_);
    for (py::ssize_t i = 0; i < biases_; ++i) {
      estimate_.x[i] = x.at(i);
      for (py::ssize_t k = 0; k < biases_; ++k) estimate_.bias_covariance(i, k) = cov.at(i, k);
    }
    estimate_.summary.status =
        estimate_.x.allFinite() ? est::Status::converged : est::Status::singular;
    estimate_.summary.iterations = 1;
  }

  Callable fn_;
  std::string name_;
  Eigen::Index biases_;
  std::size_t seen_ = 0;  // reports given to a stateful estimator this trial
  std::unique_ptr<PythonState> state_;
  est::RegistrationEstimate estimate_;
};

class PythonEstimator final
    : public est::EstimatorForms<est::PaperModelForms, est::GeneralModelForms> {
 public:
  PythonEstimator(const Callable& fn, std::string name) : fn_(fn), name_(std::move(name)) {}
  est::BiasEstimate estimate(std::span<const est::Observation> rows,
                             const est::SensorNoise& noise) const override {
    PythonRecursive r(fn_, name_, noise, static_cast<int>(rows.size()));
    r.reset();
    est::BiasEstimate e;
    for (const est::Observation& o : rows) e = r.update(o);
    return e;
  }
  std::unique_ptr<est::RecursiveEstimator> recursive(const est::SensorNoise& noise,
                                                     int steps) const override {
    return std::make_unique<PythonRecursive>(fn_, name_, noise, steps);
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
const est::EstimatorEntry kPythonEntry{
    "python", "an estimator written in Python", {}, no_configure, PythonEstimator::kModels};

}  // namespace

void add_user_estimators(const py::dict& estimators, app::GeneralConfig& config,
                         const std::shared_ptr<RunState>& run) {
  std::vector<app::GeneralEstimatorSpec>& specs = config.estimators;
  for (const auto& [key, fn] : estimators) {
    const std::string name = py::str(key);
    // One of the stateful form's methods names that form: the others must be there too.
    if (!stateful_object(fn)) {
      std::vector<std::string> has, lacks;
      for (const char* method : {"reset", "update", "estimate"}) {
        const bool there = py::hasattr(fn, method) && PyCallable_Check(fn.attr(method).ptr());
        (there ? has : lacks).emplace_back(method);
      }
      if (!has.empty()) {
        throw py::type_error(fmt::format(
            "run(): argument 'estimators': '{}' has {}() but not {}(): a stateful estimator "
            "needs reset(sensors), update(reports) and estimate()",
            app::CsvLines::printable(name), fmt::join(has, "(), "), fmt::join(lacks, "(), ")));
      }
    }
    if (!stateful_object(fn) && !PyCallable_Check(fn.ptr())) {
      throw py::type_error(
          fmt::format("run(): argument 'estimators': '{}' is neither a function nor an object with "
                      "reset(sensors), update(reports) and estimate()",
                      app::CsvLines::printable(name)));
    }
    if (!app::valid_name(name)) {  // before the run, not when its outputs are written
      throw py::value_error(
          fmt::format("estimators: '{}': {}", app::CsvLines::printable(name), app::kNameRule));
    }
    for (const app::GeneralEstimatorSpec& spec : specs) {
      if (spec.name() == name) {
        throw py::value_error(
            fmt::format("estimators: '{}' is already an estimator of the config", name));
      }
    }
    const Form form = form_of(fn, config.step_moments ? 4 : 1);
    app::GeneralEstimatorSpec spec;
    spec.estimator = {name, &kPythonEntry,
                      std::make_shared<PythonEstimator>(
                          Callable(py::reinterpret_borrow<py::object>(fn), form, run), name)};
    spec.paired = config.step_moments;
    specs.push_back(std::move(spec));
  }
}

}  // namespace biasreg::python
