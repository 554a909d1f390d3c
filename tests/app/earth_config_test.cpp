// Bad earth configs and recordings (DESIGN A): one message naming file, line
// and field, exit 2, nothing written; the model's limits checked before any
// trial, as `simulate` would find them after.
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "app/config/general_config.hpp"
#include "app/run/residual_monitor.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

struct BadEarth {
  const char* name;
  std::string from, to;  // substitution in configs/croatia.toml
  std::string expect;
  std::string from2 = {}, to2 = {};  // a second one, when given
};
void PrintTo(const BadEarth& c, std::ostream* os) { *os << c.name; }
class EarthBadConfig : public ::testing::TestWithParam<BadEarth> {};

TEST_P(EarthBadConfig, ExitsTwoBeforeAnyTrial) {
  const BadEarth c = GetParam();
  TempDir dir;
  std::string text = read_file(config_path("croatia.toml"));
  const auto at = text.find(c.from);
  ASSERT_NE(at, std::string::npos) << c.from;
  text.replace(at, c.from.size(), c.to);
  if (!c.from2.empty()) {
    const auto second = text.find(c.from2);
    ASSERT_NE(second, std::string::npos) << c.from2;
    text.replace(second, c.from2.size(), c.to2);
  }
  expect_refused_before_any_trial(dir, text, c.expect);
}

INSTANTIATE_TEST_SUITE_P(
    Cases, EarthBadConfig,
    ::testing::Values(
        // Beyond the centre's plane's reach (it would wrap round the earth).
        BadEarth{"track_too_far", "position_m = [90000.0, -60000.0]",
                 "position_m = [1e15, -60000.0]", "from the centre on the centre's plane"},
        // A climb that takes the target under the ground by the end.
        BadEarth{"climbs_underground", "climb_mps = -7.0", "climb_mps = -50.0",
                 "field 'scenario[0].target[3].climb_mps'"},
        // Every measured slant range negative.
        BadEarth{"negative_ranges", "range_bias_m = 60.0", "range_bias_m = -1e6",
                 "field 'radar[0].range_bias_m'"},
        // An early time bias: the radar measures the target before t = 0,
        // below the ground.
        BadEarth{"measured_underground", "time_bias_s = -0.3", "time_bias_s = 2000.0",
                 "field 'scenario[0].target[0].climb_mps'"},
        // An earth key in a plane config.
        BadEarth{"earth_key_in_plane", "frame = \"wgs84\"", "frame = \"plane\"",
                 "field 'world.centre_deg'"},
        // DESIGN D: a SAC beyond a byte, one the reference shares with a
        // radar, an address that is not six hex digits.
        BadEarth{"sac_out_of_range", "height_m = 1030.0", "height_m = 1030.0\nsac_sic = [256, 1]",
                 "field 'radar[0].sac_sic'"},
        BadEarth{"sac_sic_twice", "name = \"adsb\"", "name = \"adsb\"\nsac_sic = [0, 1]",
                 "field 'reference[0].sac_sic'", "height_m = 1030.0",
                 "height_m = 1030.0\nsac_sic = [0, 1]"},
        BadEarth{"address_not_hex", "name = \"ctn123\"", "name = \"ctn123\"\naddress = \"4CA2G1\"",
                 "field 'scenario[0].target[0].address'"},
        // DESIGN D6: a fraction beyond one half, a gate without a robust
        // loss, an unknown loss, a loss scale below its range.
        BadEarth{"min_elevation_too_low", "height_m = 1030.0",
                 "height_m = 1030.0\nmin_elevation_deg = -20.0",
                 "field 'radar[0].min_elevation_deg'"},
        BadEarth{"outlier_fraction_too_large", "height_m = 1030.0",
                 "height_m = 1030.0\noutlier_fraction = 0.6", "field 'radar[0].outlier_fraction'"},
        BadEarth{"outlier_fraction_negative", "name = \"adsb\"",
                 "name = \"adsb\"\noutlier_fraction = -0.1", "field 'reference[0].outlier_fraction'"},
        BadEarth{"gate_without_robust_loss", "kind = \"trajectory-ml\"",
                 "kind = \"trajectory-ml\"\ngate_sigma = 4.0", "field 'estimator[0].gate_sigma'"},
        BadEarth{"unknown_loss", "kind = \"trajectory-ml\"", "kind = \"trajectory-ml\"\nloss = \"l1\"",
                 "unknown value 'l1' (expected squared, huber, cauchy)"},
        BadEarth{"loss_scale_too_small", "kind = \"trajectory-ml\"",
                 "kind = \"trajectory-ml\"\nloss = \"huber\"\nloss_scale = 0.01",
                 "field 'estimator[0].loss_scale'"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// A recording with one row twice: refused (it would count twice and shrink
// every sigma), naming both lines.
TEST(EarthRecording, ARepeatedRowIsRefused) {
  TempDir dir;
  const ProgramResult s =
      run_biasreg("simulate '" + config_path("croatia.toml") + "' --out sim", dir);
  ASSERT_EQ(s.status, 0) << s.err;
  std::string csv = read_file(dir.path() / "sim" / "reports.csv");
  const std::size_t second = csv.find('\n') + 1;
  const std::string row = csv.substr(second, csv.find('\n', second) + 1 - second);
  csv += row;
  const std::string path = dir.write("twice.csv", csv);
  const ProgramResult r = run_biasreg(
      "estimate --config sim/sensors.toml --input '" + path + "'", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_TRUE(r.out.empty());
  EXPECT_NE(r.err.find("field 'time_s': a second report of"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(the first is on line 2)"), std::string::npos) << r.err;
}

// `estimate --residuals` (DESIGN D6): the table of every radar's cells, the
// same for a recording read twice; refused without --config, with a sector
// that does not divide the turn, or onto a directory, before any work.
TEST(EarthRecording, ResidualsAfterTheRegistration) {
  TempDir dir;
  ASSERT_EQ(run_biasreg("simulate '" + config_path("croatia.toml") + "' --out sim", dir).status, 0);
  const std::string args = "estimate --config sim/sensors.toml --input sim/reports.csv";
  const ProgramResult r = run_biasreg(args + " --residuals res.csv --sector-deg 45", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string csv = read_file(dir.path() / "res.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), app::kResidualHeader);
  for (const char* radar : {"\nsljeme,", "\nucka,", "\npsunj,"}) {
    EXPECT_NE(csv.find(radar), std::string::npos) << radar;
  }
  EXPECT_NE(csv.find(",45,90,"), std::string::npos) << "45-degree sectors";
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "res.csv.partial"));
  ASSERT_EQ(run_biasreg(args + " --residuals again.csv --sector-deg 45", dir).status, 0);
  EXPECT_EQ(read_file(dir.path() / "again.csv"), csv);
  std::filesystem::create_directory(dir.path() / "folder");
  for (const std::string& bad :
       {std::string("estimate --input sim/reports.csv --residuals x.csv"),
        args + " --residuals x.csv --sector-deg 7", args + " --residuals folder",
        args + " --sector-deg 45", args + " --residuals sim/reports.csv",
        args + " --residuals no_such_folder/x.csv"}) {
    const ProgramResult b = run_biasreg(bad, dir);
    EXPECT_EQ(b.status, 2) << bad << ": " << b.err;
    EXPECT_TRUE(b.out.empty()) << bad;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "x.csv")) << bad;
  }
}

// The true value of an estimate's parameter (its "radar" and "parameter").
double true_bias(const model::RegistrationSetup& truth, const nlohmann::json& p) {
  const auto radar = std::find_if(truth.radars.begin(), truth.radars.end(),
                                  [&](const model::RadarSetup& s) { return s.name == p["radar"]; });
  EXPECT_NE(radar, truth.radars.end()) << p["radar"];
  if (radar == truth.radars.end()) return std::nan("");
  for (int kind = 0; kind < model::kBiasKinds; ++kind) {
    if (truth.bias_name(static_cast<model::BiasKind>(kind)) == p["parameter"].get<std::string>()) {
      return radar->biases[kind];
    }
  }
  ADD_FAILURE() << "no parameter " << p["parameter"];
  return std::nan("");
}

// DESIGN D6 from a cold start: configs/outliers.toml (croatia with 2 % clutter
// on each radar, three aircraft without ADS-B, one of them turning a full
// circle).  Trials 3, 4 and 7 once ended singular: the start's track of an
// aircraft without ADS-B, fitted through the clutter, led the first fit
// to a minimum with that aircraft's true plots beyond the gate.  Each is
// converged with loss = huber, drops about the clutter (2 % of ~2700 plots,
// so within 25-90) and puts every bias within 5 claimed sigmas of the truth.
TEST(EarthRecording, HuberSurvivesClutterFromAColdStart) {
  TempDir dir;
  const std::string config = config_path("outliers.toml");
  const model::RegistrationSetup truth = app::load_run_config(config).truth(0);
  for (const char* trial : {"3", "4", "7"}) {
    const std::string out = std::string("sim") + trial;
    ASSERT_EQ(run_biasreg("simulate '" + config + "' --out " + out + " --trial " + trial, dir).status, 0);
    const ProgramResult r = run_biasreg("estimate --config " + out + "/sensors.toml --input " + out +
                                            "/reports.csv --loss huber",
                                        dir);
    ASSERT_EQ(r.status, 0) << r.err;
    const auto doc = nlohmann::json::parse(r.out);
    EXPECT_EQ(doc["status"], "converged") << trial;
    EXPECT_GE(doc["dropped_residuals"].get<int>(), 25) << trial;
    EXPECT_LE(doc["dropped_residuals"].get<int>(), 90) << trial;
    for (const auto& p : doc["parameters"]) {
      EXPECT_LT(std::abs(p["estimate"].get<double>() - true_bias(truth, p)), 5.0 * p["sigma"].get<double>())
          << trial << " " << p["radar"] << " " << p["parameter"];
    }
  }
}

// `estimate --earth flat` (DESIGN A6) on a croatia trial: the flat view's
// range biases are hundreds of metres off where the earth's model's are not;
// on plane sensors, or without --config, it is refused.
TEST(EarthRecording, EstimateOnTheFlatEarthIsFarOff) {
  TempDir dir;
  ASSERT_EQ(run_biasreg("simulate '" + config_path("croatia.toml") + "' --out sim", dir).status, 0);
  const std::string args = "estimate --config sim/sensors.toml --input sim/reports.csv";
  const ProgramResult model = run_biasreg(args, dir);
  const ProgramResult flat = run_biasreg(args + " --earth flat", dir);
  ASSERT_EQ(model.status, 0) << model.err;
  ASSERT_EQ(flat.status, 0) << flat.err;
  const auto m = nlohmann::json::parse(model.out), f = nlohmann::json::parse(flat.out);
  ASSERT_EQ(m["parameters"][0]["parameter"], "range_bias");
  ASSERT_EQ(f["parameters"][0]["parameter"], "range_bias");
  const double truth = 60.0;  // sljeme's, in configs/croatia.toml
  EXPECT_LT(std::abs(m["parameters"][0]["estimate"].get<double>() - truth),
            4.0 * m["parameters"][0]["sigma"].get<double>());
  EXPECT_GT(std::abs(f["parameters"][0]["estimate"].get<double>() - truth), 100.0);
  EXPECT_EQ(f["earth"], "flat");
  // The fitted targets keep their height and climb (DESIGN A2).
  ASSERT_FALSE(m["targets"].empty());
  EXPECT_NEAR(m["targets"][0]["height_m"].get<double>(), 7000.0, 100.0);  // ctn123
  EXPECT_NEAR(m["targets"][0]["climb_mps"].get<double>(), 8.0, 1.0);
  ASSERT_EQ(run_biasreg("simulate '" + config_path("atc.toml") + "' --out plane", dir).status, 0);
  const ProgramResult plane = run_biasreg(
      "estimate --config plane/sensors.toml --input plane/reports.csv --earth flat", dir);
  EXPECT_EQ(plane.status, 2);
  EXPECT_NE(plane.err.find("field '--earth'"), std::string::npos) << plane.err;
}

// DESIGN A5 on recorded data: `simulate` then `estimate --config` on a
// croatia trial with each general estimator gives every bias within 4 of its
// claimed sigmas of the truth (the config's, read here); and the same from
// the trial as an ASTERIX recording (DESIGN D: `simulate --format asterix`,
// the plots and fixes quantised, associated by address, the fixes' sigma
// from their NACp), every plot and fix associated.
TEST(EarthRecording, EveryGeneralEstimatorFindsTheBiases) {
  TempDir dir;
  const std::string config = config_path("croatia.toml");
  ASSERT_EQ(run_biasreg("simulate '" + config + "' --out sim", dir).status, 0);
  ASSERT_EQ(run_biasreg("simulate '" + config + "' --out ast --format asterix", dir).status, 0);
  const model::RegistrationSetup truth = app::load_run_config(config).truth(0);
  const std::pair<const char*, const char*> inputs[] = {
      {"sim/sensors.toml", "sim/reports.csv"}, {"ast/sensors.toml", "ast/recording.ast"}};
  for (const auto& [sensors, input] : inputs) {
  for (const char* estimator : {"trajectory-ml", "polar-regression", "ekf"}) {
    const ProgramResult r = run_biasreg(std::string("estimate --config ") + sensors + " --input " +
                                            input + " --estimator " + estimator,
                                        dir);
    ASSERT_EQ(r.status, 0) << estimator << ": " << r.err;
    const auto document = nlohmann::json::parse(r.out);
    EXPECT_EQ(document["status"], "converged") << estimator << " " << input;
    if (std::string(input).ends_with(".ast")) {
      EXPECT_EQ(document["recording"]["used_plots"], document["recording"]["plots"]);
      EXPECT_EQ(document["recording"]["used_fixes"], document["recording"]["fixes"]);
      EXPECT_EQ(document["reports"], 4329);
    }
    const auto parameters = document["parameters"];
    ASSERT_EQ(parameters.size(), 12u) << estimator;
    for (const auto& p : parameters) {
      EXPECT_LT(std::abs(p["estimate"].get<double>() - true_bias(truth, p)),
                4.0 * p["sigma"].get<double>())
          << estimator << " " << input << " " << p["radar"] << " " << p["parameter"];
    }
  }
  }
}

// A trial whose drawn altitudes leave what recorded data may hold (a target
// 10 m under the limit, a sigma of 100 m): simulate refuses it at the sigma.
TEST(EarthRecording, SimulateRefusesAltitudesARecordingCannotHold) {
  TempDir dir;
  std::string text = read_file(config_path("croatia.toml"));
  text.replace(text.find("height_m = 11280.0"), 18, "height_m = 99990.0");
  for (auto at = text.find("sigma_altitude_m = 8.0"); at != std::string::npos;
       at = text.find("sigma_altitude_m = 8.0")) {
    text.replace(at, 22, "sigma_altitude_m = 1.0");  // the others' draws stay inside
  }
  text.replace(text.find("sigma_altitude_m = 1.0"), 22, "sigma_altitude_m = 100.0");
  text.replace(text.find("sigma_height_m = 10.0"), 21, "sigma_height_m = 1.0");
  const std::string path = dir.write("high.toml", text);
  const ProgramResult r = run_biasreg("simulate '" + path + "' --out sim", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("(in [-2000, 1e5] m)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("field 'radar[0].sigma_altitude_m'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "sim"));
}

// Earth keys without [world] say what they need.
TEST(EarthRecording, EarthKeysNeedTheWorld) {
  TempDir dir;
  const std::string path = dir.write(
      "sensors.toml",
      "[[radar]]\nname = \"r\"\nkind = \"ssr\"\nsite_deg = [45.0, 16.0]\nsigma_range_m = 30.0\n"
      "sigma_azimuth_deg = 0.05\nsigma_altitude_m = 8.0\n[[target]]\nname = \"a\"\n"
      "motion = \"stationary\"\n");
  const std::string csv = dir.write("r.csv", "time_s,sensor,target,range_m,bearing_rad,x_m,y_m\n");
  const ProgramResult r = run_biasreg("estimate --config '" + path + "' --input '" + csv + "'", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("needs [world] frame = \"wgs84\""), std::string::npos) << r.err;
}

}  // namespace
}  // namespace biasreg::test
