// Estimators written in Python for biasreg.run: a function of the reports
// (and, taking one more parameter, of the sensors), or a stateful object
// with reset(sensors), update(new reports) and estimate(), run as the
// config's estimators are on the same trials.
#pragma once

#include <pybind11/pybind11.h>

#include <atomic>
#include <exception>
#include <memory>
#include <mutex>

#include "app/config/general_config.hpp"

namespace biasreg::python {

namespace py = pybind11;

// One run()'s stop flag and first error: its own, so that runs in several
// Python threads, or a run inside a user estimator, never see each other's.
struct RunState {
  std::atomic<int> stop{0};  // 1: Ctrl-C, 2: a user estimator failed
  int threads = 1;           // the run's; a stateful instance is copied for each past one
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

/// The user estimators {'name': fn or object} beside the config's, named
/// apart from them; on the paired reports in the paper form.  With the GIL.
void add_user_estimators(const py::dict& estimators, app::GeneralConfig& config,
                         const std::shared_ptr<RunState>& run);

}  // namespace biasreg::python
