// configs/traffic.toml and configs/network_hour.toml (docs/DESIGN.md T7):
// drawn traffic is the same in every trial and on every thread count, its
// ADS-B aircraft are the ones the named reference reports, every aircraft
// kept is seen, and bad traffic keys are refused with their field.
#include <algorithm>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "app/config/general_config.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

TEST(TrafficConfig, RunIsThreadCountIndependent) {
  TempDir dir;
  expect_thread_count_independent(dir, config_path("traffic.toml"), 2, 2, "network",
                                  {"errors.csv", "nees.csv", "geometry.csv"});
}

TEST(TrafficConfig, TheReferenceReportsTheAircraftWithAdsbAndEveryAircraftIsSeen) {
  const app::GeneralConfig config = app::load_run_config(config_path("traffic.toml"));
  const app::GeneralScenario& scenario = config.scenarios[0];
  const model::RegistrationSetup truth = config.truth(0);
  ASSERT_EQ(truth.references.size(), 1u);
  ASSERT_GT(truth.targets.size(), 20u);
  std::vector<int> equipped;
  for (std::size_t j = 0; j < truth.targets.size(); ++j) {
    EXPECT_EQ(scenario.drawn_by[j], 0);
    EXPECT_TRUE(truth.targets[j].replay != nullptr);
    if (scenario.adsb[j] != 0) equipped.push_back(static_cast<int>(j));
  }
  EXPECT_EQ(truth.references[0].targets, equipped);
  EXPECT_GT(equipped.size(), 0u);
  EXPECT_LT(equipped.size(), truth.targets.size());
  std::set<int> seen;
  for (const model::Report& r : sim::schedule_stamps(truth, config.duration_s)) {
    seen.insert(r.target);
    const model::TargetSetup& t = truth.targets[static_cast<std::size_t>(r.target)];
    EXPECT_GE(r.time_s, t.start_s);
    EXPECT_LE(r.time_s, t.end_s);
  }
  EXPECT_EQ(seen.size(), truth.targets.size());
}

// The hour of the network: its size as the config says, in one trial.
TEST(TrafficConfig, TheNetworkHourHasItsTraffic) {
  const app::GeneralConfig config = app::load_run_config(config_path("network_hour.toml"));
  const model::RegistrationSetup truth = config.truth(0);
  EXPECT_EQ(truth.radars.size(), 10u);
  // About 300 aircraft an hour crossing in about 45 minutes, each seen.
  EXPECT_GT(truth.targets.size(), 400u);
  EXPECT_LT(truth.targets.size(), 800u);
  const double equipped = static_cast<double>(truth.references[0].targets.size());
  const double n = static_cast<double>(truth.targets.size());
  EXPECT_NEAR(equipped / n, 0.6, 4.0 * std::sqrt(0.24 / n));
}

struct BadTraffic {
  const char* name;
  std::string from, to;  // substitution in configs/traffic.toml
  std::string expect;
};
void PrintTo(const BadTraffic& c, std::ostream* os) { *os << c.name; }
class TrafficBadConfig : public ::testing::TestWithParam<BadTraffic> {};

TEST_P(TrafficBadConfig, ExitsTwoBeforeAnyTrial) {
  const BadTraffic c = GetParam();
  TempDir dir;
  std::string text = read_file(config_path("traffic.toml"));
  const auto at = text.find(c.from);
  ASSERT_NE(at, std::string::npos) << c.from;
  text.replace(at, c.from.size(), c.to);
  expect_refused_before_any_trial(dir, text, c.expect);
}

INSTANTIATE_TEST_SUITE_P(
    Cases, TrafficBadConfig,
    ::testing::Values(
        BadTraffic{"unknown_reference", "adsb_reference = \"adsb\"", "adsb_reference = \"mlat\"",
                   "field 'scenario[0].traffic[0].adsb_reference': no [[reference]] is named "
                   "'mlat'"},
        BadTraffic{"adsb_without_reference", "adsb_reference = \"adsb\"", "",
                   "field 'scenario[0].traffic[0].adsb_reference': missing"},
        BadTraffic{"no_region", "region_size_km = [400.0, 400.0]", "",
                   "field 'scenario[0].traffic[0].region_size_km': missing"},
        BadTraffic{"tiny_region", "region_size_km = [400.0, 400.0]",
                   "region_size_km = [0.1, 400.0]",
                   "field 'scenario[0].traffic[0].region_size_km': each side"},
        BadTraffic{"five_legs", "max_legs = 3", "max_legs = 5",
                   "field 'scenario[0].traffic[0].max_legs'"},
        BadTraffic{"altitudes_reversed", "altitude_ft = [10000.0, 39000.0]",
                   "altitude_ft = [39000.0, 10000.0]",
                   "field 'scenario[0].traffic[0].altitude_ft'"},
        BadTraffic{"no_flight_level", "altitude_ft = [10000.0, 39000.0]",
                   "altitude_ft = [10500.0, 10900.0]",
                   "field 'scenario[0].traffic[0].altitude_ft': holds no flight level"},
        BadTraffic{"region_far_away", "region_size_km = [400.0, 400.0]",
                   "region_size_km = [400.0, 400.0]\nregion_centre_deg = [-45.5, -164.0]",
                   "field 'scenario[0].traffic[0].region_centre_deg': the region must lie"},
        BadTraffic{"too_much_traffic", "aircraft_per_hour = 60.0", "aircraft_per_hour = 99000.0",
                   "draws more than 100 000 aircraft"},
        BadTraffic{"no_rate", "aircraft_per_hour = 60.0", "",
                   "field 'scenario[0].traffic[0].aircraft_per_hour': missing"},
        BadTraffic{"negative_rate", "aircraft_per_hour = 60.0", "aircraft_per_hour = -1.0",
                   "field 'scenario[0].traffic[0].aircraft_per_hour'"},
        BadTraffic{"unknown_key", "max_legs = 3", "max_leg = 3",
                   "field 'scenario[0].traffic[0].max_leg': unknown key"}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

}  // namespace
}  // namespace biasreg::test
