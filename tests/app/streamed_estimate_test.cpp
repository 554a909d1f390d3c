// `biasreg estimate` with an estimator that streams (polar-regression,
// GeneralModelForms::stream): a report table already in stamp order is read
// twice (once for what the setup takes from it, once into the estimator) and
// never held, so the command's memory is flat in the recording's length; a
// table in another order, the residuals and Python's arrays are held and
// sorted, with the same answer to the bit.  G5 and G9 are asked of the
// estimator's own information.
#include <fmt/format.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/app_test_helpers.hpp"
#include "app/io/report_csv.hpp"
#include "estimators/registration_bound.hpp"
#include "model/registration_setup.hpp"
#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

// Two radars and ADS-B on `aircraft` aircraft circling 20 km turns (so
// that a time bias is seen) 50-130 km north, away from the sites (where
// polar regression would keep exact rows), for `duration_s`: one trial's
// reports, in stamp order.
struct Circling {
  model::RegistrationSetup truth = atc_setup();
  std::vector<model::Report> rows;
  Circling(int aircraft, double duration_s) {
    truth.targets.clear();
    truth.references[0].targets.clear();
    for (int j = 0; j < aircraft; ++j) {
      const double x = -30000.0 + 8000.0 * j, y = 90000.0 + 3000.0 * j;
      truth.targets.push_back({fmt::format("c{}", j), model::MotionKind::constant_turn,
                               motion({x, y, 200.0, 0.7 * j, j % 2 == 0 ? 0.01 : -0.01})});
      truth.references[0].targets.push_back(j);
    }
    const auto schedule = sim::report_schedule(truth, duration_s);
    rows.resize(schedule.size());
    sim::generate_reports(truth, schedule, 11, 0, 0, rows);
    rows = model::sorted_by_stamp(std::move(rows));
  }
};

// SENSORS.toml of a setup: every bias estimated, the scan periods left out
// (the command takes them from the reports).
std::string sensors_toml(const model::RegistrationSetup& truth) {
  std::string toml;
  for (const model::RadarSetup& radar : truth.radars) {
    toml += fmt::format(
        "[[radar]]\nname = \"{}\"\nsite_m = [{}, {}]\nsigma_range_m = {}\nsigma_bearing_rad = {}\n"
        "estimate = [\"range_bias\", \"bearing_bias\", \"range_gain\", \"time_bias\"]\n\n",
        radar.name, radar.site_m.x(), radar.site_m.y(), radar.sigma_range_m,
        radar.sigma_bearing_rad);
  }
  toml += fmt::format("[[reference]]\nname = \"adsb\"\nsigma_m = {}\n\n",
                      truth.references[0].sigma_m);
  for (const model::TargetSetup& target : truth.targets) {
    toml += fmt::format("[[target]]\nname = \"{}\"\nmotion = \"{}\"\n\n", target.name,
                        model::to_string(target.kind));
  }
  return toml;
}

// The rows as REPORTS.csv, first to last or last to first.
std::string reports_csv(const model::RegistrationSetup& truth,
                        const std::vector<model::Report>& rows, bool reversed = false) {
  std::string csv = "time_s,sensor,target,range_m,bearing_rad,x_m,y_m\n";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const model::Report& r = rows[reversed ? rows.size() - 1 - k : k];
    const std::string sensor = truth.sensor_name(r.sensor);
    const std::string& target = truth.targets[static_cast<std::size_t>(r.target)].name;
    csv += truth.radar_of(r.sensor) >= 0
               ? fmt::format("{},{},{},{},{},,\n", r.time_s, sensor, target, r.value[0],
                             r.value[1])
               : fmt::format("{},{},{},,,{},{}\n", r.time_s, sensor, target, r.value[0],
                             r.value[1]);
  }
  return csv;
}

struct Measured {
  int status;
  long peak_kb;  ///< the process's peak resident memory
};

// Runs `biasreg ARGS` as a child of its own and measures its peak memory.
Measured run_measured(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  std::string exe = BIASREG_EXE;
  argv.push_back(exe.data());
  std::vector<std::string> copies = args;
  for (std::string& a : copies) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execv(exe.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  rusage usage{};
  ::wait4(pid, &status, 0, &usage);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, usage.ru_maxrss};
}

// The document without its provenance (which names the input file).
nlohmann::json answer(const std::string& out) {
  nlohmann::json doc = nlohmann::json::parse(out);
  doc.erase("provenance");
  return doc;
}

// The streamed reading, the held one of the same rows reversed, the stream
// fed from held reports (with --residuals) and from a pipe: one document,
// to the bit; every bias within 4 of its sigmas of the truth.
TEST(StreamedEstimate, AnswersAsTheHeldReadingToTheBit) {
  TempDir dir;
  const Circling c(6, 1200.0);
  const std::string sensors = dir.write("sensors.toml", sensors_toml(c.truth));
  const std::string ordered = dir.write("ordered.csv", reports_csv(c.truth, c.rows));
  const std::string reversed = dir.write("reversed.csv", reports_csv(c.truth, c.rows, true));
  const std::string command =
      "estimate --estimator polar-regression --config '" + sensors + "' --input ";
  const ProgramResult streamed = run_biasreg(command + "'" + ordered + "'", dir);
  ASSERT_EQ(streamed.status, 0) << streamed.err;
  const ProgramResult held = run_biasreg(command + "'" + reversed + "'", dir);
  ASSERT_EQ(held.status, 0) << held.err;
  const ProgramResult with_residuals =
      run_biasreg(command + "'" + ordered + "' --residuals res.csv", dir);
  ASSERT_EQ(with_residuals.status, 0) << with_residuals.err;
  // A pipe cannot be read twice: held, the same answer.
  const std::string piped = "cat '" + ordered + "' | '" + std::string(BIASREG_EXE) + "' " +
                            command + "/dev/stdin > '" + (dir.path() / "piped.json").string() +
                            "'";
  ASSERT_EQ(std::system(piped.c_str()), 0);
  EXPECT_EQ(answer(streamed.out), answer(held.out));
  EXPECT_EQ(answer(streamed.out), answer(with_residuals.out));
  EXPECT_EQ(answer(streamed.out), answer(read_file(dir.path() / "piped.json")));
  const nlohmann::json doc = answer(streamed.out);
  EXPECT_EQ(doc["status"], "converged");
  EXPECT_EQ(doc["reports"].get<std::size_t>(), c.rows.size());
  EXPECT_TRUE(doc["weak_directions"].empty());
  const Eigen::VectorXd truth = model::ParameterLayout(c.truth).pack(c.truth);
  ASSERT_EQ(doc["parameters"].size(), 8u);
  for (std::size_t i = 0; i < 8; ++i) {
    const auto& p = doc["parameters"][i];
    EXPECT_LT(std::abs(p["estimate"].get<double>() - truth[static_cast<Eigen::Index>(i)]),
              4.0 * p["sigma"].get<double>())
        << p["radar"] << " " << p["parameter"];
  }
}

// The bad rows of a table in stamp order are refused as those of any other:
// exit 2, the file, line and field, nothing on standard output.
TEST(StreamedEstimate, BadRowsOfAnOrderedTableAreRefused) {
  TempDir dir;
  const Circling c(2, 120.0);
  const std::string sensors = dir.write("sensors.toml", sensors_toml(c.truth));
  const std::string good = reports_csv(c.truth, c.rows);
  const struct {
    std::string row, expect;
    std::size_t line;  // of the row refused, after the good ones
  } cases[] = {
      {"500,west,c0,30000,0.5,,", "", 1},  // (the control: a good row)
      {"500,north,c0,30000,0.5,,", "field 'sensor': unknown sensor 'north'", 1},
      {"500,west,c0,far,0.5,,", "field 'range_m': not a number: 'far'", 1},
      {"500,adsb,c0,,,10,-2e7", "field 'y_m': beyond", 1},
      {"500,west,c0,30000,0.5,,\n500,west,c0,30001,0.5,,",
       "field 'time_s': a second report of 'west' on 'c0'", 2},
  };
  // The refused row's line: the header, the good rows, then the appended ones.
  for (const auto& bad : cases) {
    const std::string csv = dir.write("bad.csv", good + bad.row + "\n");
    const ProgramResult r = run_biasreg(
        "estimate --estimator polar-regression --config '" + sensors + "' --input '" + csv + "'",
        dir);
    if (bad.expect.empty()) {
      EXPECT_EQ(r.status, 0) << r.err;
      continue;
    }
    EXPECT_EQ(r.status, 2) << bad.row << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << bad.row;
    const std::string line = fmt::format("bad.csv:{}: ", c.rows.size() + 1 + bad.line);
    EXPECT_NE(r.err.find(line + bad.expect), std::string::npos) << r.err;
  }
  // A header and no rows.
  const std::string empty = dir.write("empty.csv", good.substr(0, good.find('\n') + 1));
  const ProgramResult none = run_biasreg(
      "estimate --estimator polar-regression --config '" + sensors + "' --input '" + empty + "'",
      dir);
  EXPECT_EQ(none.status, 2) << none.err;
  EXPECT_NE(none.err.find("empty.csv:1: no data rows after the header"), std::string::npos)
      << none.err;
  // A target listed without any report, in an ordered table.
  const std::string more =
      dir.write("more.toml", sensors_toml(c.truth) +
                                 "[[target]]\nname = \"silent\"\nmotion = \"constant-velocity\"\n");
  const std::string csv = dir.write("good.csv", good);
  const ProgramResult r = run_biasreg(
      "estimate --estimator polar-regression --config '" + more + "' --input '" + csv + "'", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("field 'target': target 'silent' has no report"), std::string::npos)
      << r.err;
}

// DESIGN G5 of the estimator's own information.  West estimates its range,
// bearing and time biases; the reference tracks two aircraft that stand
// still, and a third flies, seen by west and by east (whose biases are
// known) but by no reference.  G3 sees west's time bias through the flying
// one; polar regression, whose rows are the referenced aircraft's, cannot:
// refused, read streamed or held, naming it.  With the reference on the
// flying one too it is estimated.
TEST(StreamedEstimate, G5AsksTheEstimatorsOwnInformation) {
  TempDir dir;
  model::RegistrationSetup truth = atc_setup();
  truth.radars[0].biases << 40.0, 0.004, 0.0, 0.8;
  truth.radars[0].estimated = {true, true, false, true};
  truth.radars[1].biases.setZero();
  truth.radars[1].estimated = {false, false, false, false};
  truth.targets = {
      {"s0", model::MotionKind::stationary, motion({10000.0, 60000.0})},
      {"s1", model::MotionKind::stationary, motion({-25000.0, 45000.0})},
      {"m", model::MotionKind::constant_turn, motion({0.0, 70000.0, 200.0, 0.3, 0.01})}};
  truth.references[0].targets = {0, 1};
  const model::RegistrationSetup known = model::known_to_estimators(truth);
  ASSERT_TRUE(est::unobservable_directions(known, sim::report_schedule(known, 300.0)).empty())
      << "G3 sees every bias";
  auto rows_of = [&](const model::RegistrationSetup& setup) {
    const auto schedule = sim::report_schedule(setup, 300.0);
    std::vector<model::Report> rows(schedule.size());
    sim::generate_reports(setup, schedule, 5, 0, 0, rows);
    return model::sorted_by_stamp(std::move(rows));
  };
  const std::string toml =
      "[[radar]]\nname = \"west\"\nsite_m = [-20000, 0]\nsigma_range_m = 20\n"
      "sigma_bearing_rad = 0.001\nestimate = [\"range_bias\", \"bearing_bias\", "
      "\"time_bias\"]\n\n"
      "[[radar]]\nname = \"east\"\nsite_m = [20000, -3000]\nsigma_range_m = 20\n"
      "sigma_bearing_rad = 0.001\nestimate = []\n\n"
      "[[reference]]\nname = \"adsb\"\nsigma_m = 12.0\n\n"
      "[[target]]\nname = \"s0\"\nmotion = \"stationary\"\n\n"
      "[[target]]\nname = \"s1\"\nmotion = \"stationary\"\n\n"
      "[[target]]\nname = \"m\"\nmotion = \"constant-turn\"\n";
  const std::string sensors = dir.write("sensors.toml", toml);
  const std::vector<model::Report> rows = rows_of(truth);
  for (const bool reversed : {false, true}) {
    const std::string csv = dir.write("r.csv", reports_csv(truth, rows, reversed));
    const ProgramResult r = run_biasreg(
        "estimate --estimator polar-regression --config '" + sensors + "' --input '" + csv + "'",
        dir);
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_TRUE(r.out.empty());
    EXPECT_NE(r.err.find("sensors.toml:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("radar 'west': parameter 'time_bias' is not observable"),
              std::string::npos)
        << r.err;
  }
  model::RegistrationSetup referenced = truth;
  referenced.references[0].targets = {0, 1, 2};
  const std::string csv = dir.write("r.csv", reports_csv(referenced, rows_of(referenced)));
  const ProgramResult r = run_biasreg(
      "estimate --estimator polar-regression --config '" + sensors + "' --input '" + csv + "'",
      dir);
  EXPECT_EQ(r.status, 0) << r.err;
}

// What a setup takes from its reports: a radar's scan period left out is the
// median of its intervals between reports of one target (a missed scan
// gives one twice as long; equal stamps give none), 1 s without any, and
// one given stays; a reference reports the targets it has reports of, in
// the order first reported.
TEST(SetupFromReports, TakesTheMedianIntervalAndTheReferencesTargets) {
  model::RegistrationSetup setup = atc_setup();
  setup.radars[0].scan_period_s = 0.0;  // west: from its reports
  setup.radars[1].scan_period_s = 5.0;  // east: given
  model::RadarSetup third = setup.radars[0];
  third.name = "third";
  setup.radars.push_back(third);  // seen once per target: no interval
  setup.references[0].targets.clear();
  auto report = [&](double t, int sensor, int target) {
    model::Report r;
    r.time_s = t;
    r.sensor = sensor;
    r.target = target;
    return r;
  };
  const int west = setup.radar_sensor(0), east = setup.radar_sensor(1);
  const int third_radar = setup.radar_sensor(2), adsb = setup.reference_sensor(0);
  // west: a1 at 0, 4, 8.5, 16.5 (intervals 4, 4.5, 8), a2 at 1, 4.5, 4.5
  // (3.5, then none): ascending 3.5, 4, 4.5, 8, the median (rank 2 of 4) 4.5.
  std::vector<model::Report> reports = {
      report(0.0, west, 0),  report(0.5, adsb, 1),  report(1.0, west, 1),
      report(1.0, east, 0),  report(2.0, third_radar, 0), report(2.5, adsb, 0),
      report(4.0, west, 0),  report(4.5, west, 1),  report(4.5, west, 1),
      report(8.5, west, 0),  report(9.0, east, 0),  report(16.5, west, 0)};
  reports = model::sorted_by_stamp(std::move(reports));
  app::SetupFromReports from(setup);
  for (const model::Report& r : reports) from.add(r);
  from.apply(setup);
  EXPECT_EQ(setup.radars[0].scan_period_s, 4.5);
  EXPECT_EQ(setup.radars[1].scan_period_s, 5.0);
  EXPECT_EQ(setup.radars[2].scan_period_s, 1.0);
  EXPECT_EQ(setup.references[0].targets, (std::vector<int>{1, 0}));
}

// The command's peak memory on 8 hours of a table in stamp order is that of
// 1 hour: holding the 7 hours between would take at least their reports
// (sizeof(model::Report) each), and the test allows a quarter of that.  The
// tables are written by a child of their own, so that this process stays
// small (a child's peak counts the memory it was forked with).
TEST(StreamedEstimate, MemoryIsFlatInTheRecordingsLength) {
  TempDir dir;
  long rows[2] = {0, 0};
  long peak[2] = {0, 0};
  const double hours[2] = {1.0, 8.0};
  for (int k = 0; k < 2; ++k) {
    const std::string sensors = (dir.path() / "sensors.toml").string();
    const std::string csv = (dir.path() / "reports.csv").string();
    const pid_t writer = ::fork();
    if (writer == 0) {
      const Circling c(8, 3600.0 * hours[k]);
      dir.write("sensors.toml", sensors_toml(c.truth));
      dir.write("reports.csv", reports_csv(c.truth, c.rows));
      ::_exit(0);
    }
    int status = 0;
    ::waitpid(writer, &status, 0);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    std::ifstream in(csv);
    for (std::string line; std::getline(in, line);) ++rows[k];
    --rows[k];  // the header
    const Measured m = run_measured(
        {"estimate", "--estimator", "polar-regression", "--config", sensors, "--input", csv});
    ASSERT_EQ(m.status, 0);
    peak[k] = m.peak_kb;
  }
  const double held_kb =
      static_cast<double>(rows[1] - rows[0]) * sizeof(model::Report) / 1024.0;
  ASSERT_GT(held_kb, 10000.0);  // the table is long enough to tell
  EXPECT_LT(static_cast<double>(peak[1] - peak[0]), 0.25 * held_kb)
      << peak[0] << " kB for " << rows[0] << " reports, " << peak[1] << " kB for " << rows[1];
}

}  // namespace
}  // namespace biasreg::test
