// `import biasreg`: the harness from Python (pybind11).  The same loaders,
// checks and estimators as the command, in memory: arrays go row by row
// through the checks of the command's CSV readers (ObservationRows,
// ReportRows), configs are parsed as documents, results come from the
// structs the command writes from, so bad input raises ValueError with the
// command's message (arrays named `arrays`, line N being row N - 1; a config
// given as text or a dict named `config` or `sensors`).  One file per
// command (python/commands.hpp); this one binds them.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "estimators/estimator_registry.hpp"
#include "python/commands.hpp"

namespace biasreg::python {

py::dict estimators() {
  py::dict out;
  for (const est::EstimatorEntry* e : est::estimator_registry()) {
    py::dict options;
    for (const est::OptionHelp& o : e->options) {
      options[py::str(std::string(o.key))] =
          py::make_tuple(std::string(o.default_value), std::string(o.meaning));
    }
    out[py::str(std::string(e->name))] =
        py::dict(py::arg("summary") = std::string(e->summary),
                 py::arg("models") = std::string(e->models_text()), py::arg("options") = options);
  }
  return out;
}

}  // namespace biasreg::python

using namespace biasreg::python;

PYBIND11_MODULE(biasreg, m) {
  m.doc() =
      "biasreg: radar bias estimation (range and bearing offsets, the general registration "
      "model), its Monte Carlo and its bounds.  The same estimators, checks and messages as "
      "the `biasreg` command; bad input raises ValueError with the command's message.  "
      "simulate, bound and run take a config of either form (the paper's one radar, or the "
      "general form's [[radar]], [[reference]] and run.duration_s) and answer in its terms.";
  m.def("estimate", &estimate, py::arg("time_s"), py::arg("range_m"), py::arg("bearing_rad"),
        py::arg("gps_xy"), py::arg("estimator") = "wnls", py::arg("sigma_range") = 1.0,
        py::arg("sigma_bearing") = 0.01, py::arg("sigma_gps") = 10.0,
        "Biases of the paper model from N steps: time_s, range_m, bearing_rad (length N) and\n"
        "gps_xy (N x 2).  `estimator` is any paper-model estimator of `estimators()`, with its\n"
        "options as keywords (e.g. solver='levenberg-marquardt').  Returns the dict of\n"
        "`biasreg estimate`'s JSON: range_bias_m, bearing_bias_rad, covariance, converged,\n"
        "status, iterations, final_cost, steps.");
  m.def("estimate_reports", &estimate_reports, py::arg("reports"), py::arg("sensors"),
        py::arg("estimator") = "trajectory-ml",
        "Biases of the general model from recorded reports: `reports` is a dict of arrays\n"
        "time_s, sensor and target (names), range_m and bearing_rad (radar rows; NaN elsewhere),\n"
        "x_m and y_m (reference rows); on the earth range_m, azimuth_deg and altitude_m (radar\n"
        "rows), lat_deg, lon_deg and height_m (fixes).  `sensors` is SENSORS.toml as a path,\n"
        "TOML text or a dict.\n"
        "Returns the dict of `biasreg estimate --config`'s JSON.");
  m.def("simulate", &simulate, py::arg("config"), py::arg("scenario") = 0, py::arg("trial") = 0,
        "One trial of a config (path, TOML text or dict), exactly the one `run` draws.\n"
        "Paper form: {'time_s', 'range_m', 'bearing_rad', 'gps_xy', 'truth_xy'} (N, N, N,\n"
        "N x 2, N x 2).\n"
        "General form: the N reports in stamp order as the columns of the report CSV,\n"
        "'time_s', 'sensor', 'target' (names), 'range_m', 'bearing_rad' (radar rows, NaN\n"
        "elsewhere), 'x_m', 'y_m' (reference rows), with 'sensor_kind' ('radar' or\n"
        "'reference'), 'sensor_index' (into the radars, then the references) and\n"
        "'target_index'; the truth: 'truth_xy' (N x 2, the\n"
        "report's target at its stamp), 'parameters' [(radar, bias)] and 'bias' (P, their\n"
        "true values); 'evaluation_time_s' and 'evaluation_reports' (E: how many reports an\n"
        "estimator gets at each evaluation).  The report columns suit estimate_reports.");
  m.def("bound", &bound, py::arg("config"),
        "The bounds of a config per scenario.\n"
        "Paper form, per step: 'crlb_sqrt' (C1) and 'g4_sqrt' (G4, the motion model known),\n"
        "each N x 2 (range m, bearing rad).\n"
        "General form, per evaluation time 'time_s' (E): 'g4_sqrt' (E x P, G4 per estimated\n"
        "bias in the order of 'parameters' [(radar, bias)]; inf while not yet determined).");
  m.def("run", &run, py::arg("config"), py::arg("trials") = py::none(),
        py::arg("threads") = py::none(), py::arg("seed") = py::none(),
        py::arg("estimators") = py::dict(), py::arg("out") = py::none(),
        "The Monte Carlo of a config (path, TOML text or dict), the base run without a\n"
        "[sweep].  `estimators` adds estimators written in Python, {'name': fn}, scored on\n"
        "the same trials as the config's:\n"
        "Paper form: fn(time_s, range_m, bearing_rad, gps_xy) called with the first n steps\n"
        "at each step n, returning (bias, covariance) (2, 2 x 2).\n"
        "General form: fn(reports) called at each evaluation time with the reports stamped\n"
        "up to it (a dict of arrays, the report columns of simulate), returning (biases,\n"
        "covariance) (P, P x P) in the order of bound()'s 'parameters'.\n"
        "Returns a dict shaped like summary.json with arrays added to each estimator: paper\n"
        "form 'rmse' (N x 2) and 'nees' (N) per step; general form 'rmse' (E x P) and 'nees'\n"
        "(E, NaN where no trial had a usable covariance) per evaluation, at the scenario's\n"
        "'time_s' (E), taken from the results in memory.  `out` also writes the output folder\n"
        "as `biasreg run --out` does (nothing is written without it).  Releases the GIL;\n"
        "Ctrl-C stops\n"
        "it with KeyboardInterrupt; a user estimator's exception stops it and is raised.");
  m.def("estimators", &estimators,
        "Every registered estimator: its summary, models and options (default, meaning).");
}
