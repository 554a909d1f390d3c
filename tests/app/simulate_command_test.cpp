// `biasreg simulate` through the real program: the trial `run` draws, as the
// recorded data `estimate --config` reads.
#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "app/config/general_config.hpp"
#include "app/io/input_error.hpp"
#include "app/io/report_csv.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"
#include "textbook_earth.hpp"

namespace biasreg::test {
namespace {

// The reports read back are the world's draws for that trial, bit for bit,
// and truth.csv is each target where it was when measured.
TEST(Simulate, WritesTheTrialRunDraws) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("simulate '" + config_path("atc.toml") + "' --trial 5 --out sim", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const app::GeneralConfig config = app::load_run_config(config_path("atc.toml"));
  const model::RegistrationSetup truth = config.truth(0);
  const std::vector<model::Report> schedule = sim::report_schedule(truth, config.duration_s);
  std::vector<model::Report> drawn(schedule.size());
  sim::generate_reports(truth, schedule, config.seed, 0, 5, drawn);
  const std::vector<model::Report> read =
      app::read_reports((dir.path() / "sim" / "reports.csv").string(), truth);
  ASSERT_EQ(read.size(), drawn.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].time_s, drawn[i].time_s);
    EXPECT_EQ(read[i].sensor, drawn[i].sensor);
    EXPECT_EQ(read[i].target, drawn[i].target);
    EXPECT_EQ(read[i].value, drawn[i].value) << i;
  }
  std::istringstream lines(read_file(dir.path() / "sim" / "truth.csv"));
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "time_s,sensor,target,x_m,y_m");
  for (const model::Report& report : drawn) {
    ASSERT_TRUE(std::getline(lines, line));
    const int radar = truth.radar_of(report.sensor);
    const double tau = radar >= 0 ? truth.radars[static_cast<std::size_t>(radar)].biases[3] : 0.0;
    const model::TargetSetup& target = truth.targets[static_cast<std::size_t>(report.target)];
    const Eigen::Vector2d p = model::motion_position(target.kind, target.theta, report.time_s - tau);
    EXPECT_EQ(line, fmt::format("{},{},{},{},{}", report.time_s, truth.sensor_name(report.sensor),
                                target.name, p.x(), p.y()));
  }
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "sim" / "summary.json"));
  EXPECT_EQ(summary["trial"], 5);
  EXPECT_EQ(summary["scenario"], "atc");
  EXPECT_EQ(summary["reports"], drawn.size());
}

// The Python module's report arrays take read_reports' checks without a
// file: the same reports from the same rows, and its refusals named by the
// source and line given.
TEST(ReportRows, RowsFromMemoryAreTheFilesReports) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("simulate '" + config_path("atc.toml") + "' --trial 5 --out sim", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const model::RegistrationSetup truth = app::load_run_config(config_path("atc.toml")).truth(0);
  const std::vector<model::Report> read =
      app::read_reports((dir.path() / "sim" / "reports.csv").string(), truth);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto row_of = [&](const model::Report& report) {
    app::ReportRow row;
    row.time_s = report.time_s;
    row.sensor = truth.sensor_name(report.sensor);
    row.target = truth.targets[static_cast<std::size_t>(report.target)].name;
    row.values.fill(nan);
    const std::size_t first = truth.radar_of(report.sensor) >= 0 ? 0 : 2;
    row.values[first] = report.value[0];
    row.values[first + 1] = report.value[1];
    return row;
  };
  app::ReportRows rows("arrays", truth);
  for (std::size_t k = 0; k < read.size(); ++k) rows.add(static_cast<long>(k) + 2, row_of(read[k]));
  const std::vector<model::Report> from_memory = std::move(rows).finish(2);
  ASSERT_EQ(from_memory.size(), read.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(from_memory[i].time_s, read[i].time_s);
    EXPECT_EQ(from_memory[i].value, read[i].value) << i;
  }
  std::size_t radar_row = 0;
  while (truth.radar_of(read[radar_row].sensor) < 0) ++radar_row;
  auto refused = [&](app::ReportRow row, const char* field) {
    app::ReportRows bad("arrays", truth);
    try {
      bad.add(7, row);
      ADD_FAILURE() << "no error for " << field;
    } catch (const app::InputError& e) {
      EXPECT_EQ(e.file(), "arrays");
      EXPECT_EQ(e.line(), 7);
      EXPECT_EQ(e.field(), field) << e.what();
    }
  };
  app::ReportRow unknown = row_of(read[radar_row]);
  unknown.sensor = "nobody";
  refused(unknown, "sensor");
  app::ReportRow with_xy = row_of(read[radar_row]);
  with_xy.values[2] = 1.0;
  refused(with_xy, "x_m");
  app::ReportRow without_bearing = row_of(read[radar_row]);
  without_bearing.values[1] = nan;
  refused(without_bearing, "bearing_rad");
}

// simulate, then estimate --config on what it wrote: every bias within 4 of
// its sigmas of the truth (8 biases: a false alarm about 5e-4 per run), and
// the sensors file tells no estimated bias's value.
TEST(Simulate, EstimateOnItsOutputsFindsTheBiases) {
  TempDir dir;
  for (const char* file : {"atc.toml", "quick.toml", "croatia.toml"}) {
    const ProgramResult r =
        run_biasreg(fmt::format("simulate '{}' --trial 2 --out sim --force", config_path(file)), dir);
    ASSERT_EQ(r.status, 0) << r.err;
    const std::string sensors = read_file(dir.path() / "sim" / "sensors.toml");
    EXPECT_EQ(sensors.find("range_bias_m"), std::string::npos) << sensors;
    EXPECT_EQ(sensors.find("bearing_bias_rad"), std::string::npos) << sensors;
    EXPECT_EQ(sensors.find("azimuth_bias_deg"), std::string::npos) << sensors;
    const ProgramResult e = run_biasreg(
        "estimate --config sim/sensors.toml --input sim/reports.csv", dir);
    ASSERT_EQ(e.status, 0) << e.err;
    const auto doc = nlohmann::json::parse(e.out);
    const app::GeneralConfig config = app::load_run_config(config_path(file));
    const model::RegistrationSetup truth = config.truth(0);
    ASSERT_FALSE(doc["parameters"].empty());
    for (const auto& p : doc["parameters"]) {
      double true_value = std::nan("");
      for (const model::RadarSetup& radar : truth.radars) {
        if (radar.name != p["radar"]) continue;
        model::BiasKind kind;
        ASSERT_TRUE(
            model::parse_bias_kind(p["parameter"].get<std::string>(), kind, truth.world.earth));
        true_value = radar.biases[static_cast<int>(kind)];
      }
      EXPECT_LT(std::abs(p["estimate"].get<double>() - true_value), 4.0 * p["sigma"].get<double>())
          << file << " " << p["radar"] << " " << p["parameter"];
    }
  }
}

// DESIGN A3, A4 on the earth, the noise at the least sigma: every slant
// range within 1e-3 m, azimuth within 1e-7 deg and altitude within 1e-3 m
// of the textbook geometry (ECEF and ENU by their formulas, in the test) of
// the truth.csv position with the radar's biases; every fix at its truth.
TEST(Simulate, EarthReportsAreTheTextbookGeometry) {
  TempDir dir;
  // Every sigma line of the config set to 1e-9, its comment kept.
  std::istringstream original(read_file(config_path("croatia.toml")));
  std::string quiet, line;
  while (std::getline(original, line)) {
    const std::size_t equals = line.find(" = ");
    if (line.rfind("sigma_", 0) == 0 && equals != std::string::npos) {
      const std::size_t comment = line.find('#');
      line = line.substr(0, equals) + " = 1e-9" +
             (comment == std::string::npos ? "" : "  " + line.substr(comment));
    }
    quiet += line + "\n";
  }
  ASSERT_NE(quiet.find("sigma_altitude_m = 1e-9"), std::string::npos);
  const std::string path = dir.write("quiet.toml", quiet);
  const ProgramResult r = run_biasreg("simulate '" + path + "' --out sim", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const model::RegistrationSetup truth = app::load_run_config(path).truth(0);
  std::istringstream reports(read_file(dir.path() / "sim" / "reports.csv"));
  std::istringstream positions(read_file(dir.path() / "sim" / "truth.csv"));
  std::string report, position;
  std::getline(reports, report);
  std::getline(positions, position);
  EXPECT_EQ(report, app::kEarthReportHeader);
  EXPECT_EQ(position, "time_s,sensor,target,lat_deg,lon_deg,height_m");
  long radar_rows = 0, fix_rows = 0;
  while (std::getline(reports, report)) {
    ASSERT_TRUE(std::getline(positions, position));
    const std::vector<std::string> z = fields_of(report), p = fields_of(position);
    ASSERT_EQ(z.size(), 9u) << report;
    ASSERT_EQ(p.size(), 6u) << position;
    const double lat = std::stod(p[3]), lon = std::stod(p[4]), height = std::stod(p[5]);
    const auto radar = std::find_if(truth.radars.begin(), truth.radars.end(),
                                    [&](const model::RadarSetup& s) { return s.name == z[1]; });
    if (radar == truth.radars.end()) {  // a fix: the truth itself
      EXPECT_NEAR(std::stod(z[6]), lat, 1e-10) << report;
      EXPECT_NEAR(std::stod(z[7]), lon, 1e-10) << report;
      EXPECT_NEAR(std::stod(z[8]), height, 1e-3) << report;
      ++fix_rows;
      continue;
    }
    const model::Geodetic& s = radar->site;
    const Eigen::Vector3d q =
        textbook_enu_axes(s.lat_deg, s.lon_deg).transpose() *
        (textbook_ecef(lat, lon, height) - textbook_ecef(s.lat_deg, s.lon_deg, s.height_m));
    const model::RadarBiases& b = radar->biases;
    const double range = (1.0 + b[2]) * q.norm() + b[0];
    double azimuth = std::atan2(q.x(), q.y()) / kDegree + b[1] / kDegree;
    azimuth = std::fmod(azimuth + 720.0, 360.0);
    EXPECT_NEAR(std::stod(z[3]), range, 1e-3) << report;
    EXPECT_NEAR(std::stod(z[4]), azimuth, 1e-7) << report;
    EXPECT_NEAR(std::stod(z[5]), height, 1e-3) << report;
    ++radar_rows;
  }
  EXPECT_GT(radar_rows, 2000);
  EXPECT_GT(fix_rows, 1000);
}

// Bad input: one message, exit 2, nothing written.
TEST(Simulate, BadInputWritesNothing) {
  TempDir dir;
  // A trial whose draws recorded data may not hold (ranges of a 100 km sigma
  // below zero), which `estimate` would refuse: refused here.
  std::string wide = read_file(config_path("atc.toml"));
  wide.replace(wide.find("sigma_range_m = 25.0"), 20, "sigma_range_m = 1e5");
  const ProgramResult w =
      run_biasreg("simulate '" + dir.write("wide.toml", wide) + "' --out sim", dir);
  EXPECT_EQ(w.status, 2);
  EXPECT_NE(w.err.find("which recorded data may not hold"), std::string::npos) << w.err;
  EXPECT_NE(w.err.find("field 'radar[0].sigma_range_m'"), std::string::npos) << w.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "sim"));
  for (const auto& [args, says] :
       {std::pair{std::string("--scenario nowhere"), std::string("field '--scenario': unknown "
                                                                 "scenario 'nowhere'")},
        std::pair{std::string("--trial -1"), std::string("field '--trial': must be >= 0")},
        std::pair{std::string("--trial x"), std::string("field '--trial': expected a whole")}}) {
    const ProgramResult r = run_biasreg(
        fmt::format("simulate '{}' {} --out sim", config_path("atc.toml"), args), dir);
    EXPECT_EQ(r.status, 2) << args;
    EXPECT_NE(r.err.find(says), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "sim")) << args;
  }
  const ProgramResult bad = run_biasreg("simulate nowhere.toml --out sim", dir);
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("nowhere.toml: cannot open the file"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "sim"));
}

}  // namespace
}  // namespace biasreg::test
