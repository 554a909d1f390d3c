// `import biasreg`: the harness from Python (pybind11).  The same loaders,
// checks and estimators as the command, in memory: arrays go row by row
// through the checks of the command's CSV readers (ObservationRows,
// ReportRows), configs are parsed as documents, results come from the
// structs the command writes from, so bad input raises ValueError with the
// command's message in the terms of the Python arguments (python_message).
// One file per command (python/commands.hpp); this one binds them.  The
// docstrings are python/biasreg.pyi's, made into docstrings.hpp at build
// time (stub_docstrings.py): the documentation renders the stub.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "app/io/provenance.hpp"
#include "estimators/estimator_registry.hpp"
#include "python/commands.hpp"
#include "python/docstrings.hpp"  // generated from biasreg.pyi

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
  m.doc() = docs::kModule;
  m.attr("__version__") = biasreg::app::program_version();
  m.attr("__build__") = biasreg::app::program_build();
  m.def("estimate", &estimate, py::arg("time_s"), py::arg("range_m"), py::arg("bearing_rad"),
        py::arg("gps_xy"), py::arg("estimator") = "wnls", py::arg("sigma_range") = 1.0,
        py::arg("sigma_bearing") = 0.01, py::arg("sigma_gps") = 10.0, docs::kEstimate);
  m.def("estimate_reports", &estimate_reports, py::arg("reports"), py::arg("sensors"),
        py::arg("estimator") = "trajectory-ml", docs::kEstimateReports);
  m.def("simulate", &simulate, py::arg("config"), py::arg("scenario") = 0, py::arg("trial") = 0,
        docs::kSimulate);
  m.def("bound", &bound, py::arg("config"), docs::kBound);
  m.def("run", &run, py::arg("config"), py::arg("trials") = py::none(),
        py::arg("threads") = py::none(), py::arg("seed") = py::none(),
        py::arg("estimators") = py::dict(), py::arg("out") = py::none(),
        py::arg("return_trials") = false, docs::kRun);
  m.def("estimators", &estimators, docs::kEstimators);
}
