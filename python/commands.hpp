// The module's functions, one file each (python/estimate.cpp, simulate.cpp,
// run.cpp); python/module.cpp binds them with their docstrings.
#pragma once

#include <pybind11/pybind11.h>

#include <optional>
#include <string>

namespace biasreg::python {

namespace py = pybind11;

py::object estimate(const py::object& time_s, const py::object& range_m,
                    const py::object& bearing_rad, const py::object& gps_xy,
                    const std::string& estimator, double sigma_range, double sigma_bearing,
                    double sigma_gps, const py::kwargs& options);
py::object estimate_reports(const py::dict& reports, const py::object& sensors,
                            const std::string& estimator, const py::kwargs& options);
py::dict simulate(const py::object& config, const py::object& scenario, long trial);
py::dict bound(const py::object& config);
py::dict run(const py::object& config, std::optional<long> trials, std::optional<int> threads,
             std::optional<std::uint64_t> seed, const py::dict& estimators,
             const std::optional<std::string>& out, bool return_trials);
py::dict estimators();

}  // namespace biasreg::python
