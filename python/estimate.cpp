// biasreg.estimate and biasreg.estimate_reports: the command's estimate on
// arrays, checked in memory row by row as its CSV readers check their rows.
#include <fmt/format.h>

#include <memory>
#include <optional>

#include "app/cli/estimate_command.hpp"
#include "app/config/toml_reader.hpp"
#include "app/io/observation_csv.hpp"
#include "app/io/report_csv.hpp"
#include "python/commands.hpp"
#include "python/support.hpp"

namespace biasreg::python {
namespace {

// The paper form's arrays as the rows of the command's observations CSV,
// checked as its reader checks them (row k is line k + 2).
std::vector<est::Observation> observation_rows(const py::object& time_s, const py::object& range_m,
                                               const py::object& bearing_rad,
                                               const py::object& gps_xy) {
  const Array t = as_array(time_s, "estimate(): argument 'time_s'");
  if (t.ndim() != 1) {
    throw py::value_error(fmt::format(
        "estimate(): argument 'time_s' must be one-dimensional, found {} dimension(s)", t.ndim()));
  }
  const py::ssize_t n = t.shape(0);
  const Array r = column(range_m, "estimate(): argument 'range_m'", n);
  const Array b = column(bearing_rad, "estimate(): argument 'bearing_rad'", n);
  const Array g = column(gps_xy, "estimate(): argument 'gps_xy'", n, 2);
  app::ObservationRows rows("arrays");
  for (py::ssize_t k = 0; k < n; ++k) {
    rows.add(k + 2, {t.at(k), r.at(k), b.at(k), g.at(k, 0), g.at(k, 1)});
  }
  return std::move(rows).finish(n + 1);
}

}  // namespace

py::object estimate(const py::object& time_s, const py::object& range_m,
                    const py::object& bearing_rad, const py::object& gps_xy,
                    const std::string& estimator, double sigma_range, double sigma_bearing,
                    double sigma_gps, const py::kwargs& options) {
  app::EstimateRequest request;
  request.input_path = "arrays";
  request.noise = {sigma_range, sigma_bearing, sigma_gps};
  for (double s : {sigma_range, sigma_bearing, sigma_gps}) {
    if (!(s >= app::kMinSigma && s <= 1e6)) {
      throw py::value_error(
          fmt::format("estimate(): arguments 'sigma_*' must be from 1e-9 to 1e6, found {}", s));
    }
  }
  return json(checked("estimate", [&] {
    request.estimator = app::make_estimator(estimator, estimator, option_text(options));
    if (!request.estimator.entry->solves_paper_model()) {
      throw app::InputError("command line", 0, "--estimator",
                            fmt::format("'{}' solves the {} only: use estimate_reports", estimator,
                                        request.estimator.entry->models_text()));
    }
    return app::estimate_document(request,
                                  observation_rows(time_s, range_m, bearing_rad, gps_xy));
  }));
}

py::object estimate_reports(const py::dict& reports, const py::object& sensors,
                            const std::string& estimator, const py::kwargs& options) {
  const Array t = py::cast<Array>(reports["time_s"]);
  if (t.ndim() != 1) throw py::value_error("reports['time_s']: expected a one-dimensional array");
  const py::ssize_t n = t.shape(0);
  const py::list sensor = as_list(reports["sensor"]), target = as_list(reports["target"]);
  if (static_cast<py::ssize_t>(sensor.size()) != n || static_cast<py::ssize_t>(target.size()) != n) {
    throw py::value_error("reports: 'sensor' and 'target' must have one name per report");
  }
  // The value columns of the report CSV (report_csv.hpp), the earth's when
  // the reports have them, else the plane's; a column left out is empty.
  const bool earth = reports.contains("azimuth_deg") || reports.contains("lat_deg");
  const std::vector<const char*> keys =
      earth ? std::vector<const char*>{"range_m", "azimuth_deg", "altitude_m", "lat_deg",
                                       "lon_deg", "height_m"}
            : std::vector<const char*>{"range_m", "bearing_rad", "x_m", "y_m"};
  std::vector<std::optional<Array>> values;
  values.reserve(keys.size());
  for (const char* key : keys) {
    values.push_back(reports.contains(key)
                         ? std::optional(column(reports[key],
                                                fmt::format("estimate_reports(): reports['{}']", key), n))
                         : std::nullopt);
  }
  std::vector<std::string> sensor_names, target_names;
  for (py::ssize_t k = 0; k < n; ++k) {
    sensor_names.push_back(py::str(sensor[static_cast<std::size_t>(k)]));
    target_names.push_back(py::str(target[static_cast<std::size_t>(k)]));
  }
  app::GeneralEstimateRequest request;
  request.input_path = "arrays";
  // Row k as line k + 2 of the report CSV, NaN (or inf) an empty value.
  request.reports = [&](const model::RegistrationSetup& setup) {
    if (earth != setup.world.earth) {  // as the CSV reader's header check
      throw app::InputError(
          "arrays", 1, "header",
          fmt::format("expected the columns of '{}'{}, found the {}'s",
                      setup.world.earth ? app::kEarthReportHeader : app::kReportHeader,
                      setup.world.earth ? " (the sensors are in wgs84)" : "",
                      earth ? "earth" : "plane"));
    }
    app::ReportRows rows("arrays", setup);
    app::ReportRow row;
    for (py::ssize_t k = 0; k < n; ++k) {
      row.time_s = t.at(k);
      row.sensor = sensor_names[static_cast<std::size_t>(k)];
      row.target = target_names[static_cast<std::size_t>(k)];
      row.values.fill(std::numeric_limits<double>::quiet_NaN());
      for (std::size_t c = 0; c < keys.size(); ++c) {
        if (values[c] && std::isfinite(values[c]->at(k))) row.values[c] = values[c]->at(k);
      }
      rows.add(k + 2, row);
    }
    return std::move(rows).finish(n + 1);
  };
  Document document = config_document(sensors, "sensors");
  request.config_path = document.source;
  request.sensors = std::make_shared<const toml::table>(std::move(document.root));
  return json(checked("estimate_reports", [&] {
    request.estimator = app::make_estimator(estimator, estimator, option_text(options));
    return app::general_estimate_document(request);
  }));
}

}  // namespace biasreg::python
