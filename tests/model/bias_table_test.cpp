// The bias table (model/radar_model.hpp): every kind once, and everything
// sized by a bias count follows it.  The tests iterate the table, so a new
// row is exercised by each of them.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <string>

#include "app/app_test_helpers.hpp"
#include "app/config/general_config.hpp"
#include "estimators/registration_ekf.hpp"
#include "model/radar_model.hpp"
#include "model/registration_setup.hpp"
#include "registration_test_helpers.hpp"
#include "sim/registration_world.hpp"
#include "test_helpers.hpp"

namespace biasreg::model {
namespace {

TEST(BiasTable, EveryKindOnceWithItsOwnNameAndKey) {
  std::set<std::string_view> names, keys;
  for (std::size_t k = 0; k < kBiasTable.size(); ++k) {
    const BiasKindInfo& info = kBiasTable[k];
    EXPECT_EQ(static_cast<std::size_t>(info.kind), k);
    EXPECT_TRUE(names.insert(info.name).second) << info.name;
    EXPECT_TRUE(keys.insert(info.config_key).second) << info.config_key;
    EXPECT_GT(info.prior_sigma, 0.0) << info.name;
    BiasKind parsed;
    ASSERT_TRUE(parse_bias_kind(info.name, parsed)) << info.name;
    EXPECT_EQ(parsed, info.kind);
    EXPECT_EQ(kBiasNames[k], info.name);
    EXPECT_NE(bias_names_text().find(info.name), std::string::npos);
  }
  EXPECT_TRUE(bias_info(BiasKind::bearing_bias).wraps);
  EXPECT_FALSE(bias_info(BiasKind::range_bias).wraps);
}

// Known biases come from the setup, estimated ones from x, for every kind
// either way: no kind reads another's slot (a layout whose "known" marker
// covered fewer kinds than the table would read x[0] for the rest).
TEST(BiasTable, LayoutReadsEveryKindFromItsOwnPlace) {
  for (std::size_t estimated = 0; estimated < kBiasKinds; ++estimated) {
    RegistrationSetup setup = test::atc_setup();
    for (RadarSetup& radar : setup.radars) {
      radar.estimated.fill(false);
      radar.estimated[estimated] = true;
      for (int k = 0; k < kBiasKinds; ++k) radar.biases[k] = 10.0 + k;
    }
    const ParameterLayout layout(setup);
    ASSERT_EQ(layout.bias_count(), 2);
    Eigen::VectorXd x = Eigen::VectorXd::Constant(layout.size(), -7.0);
    x[0] = 1e9;
    x[1] = 2e9;
    for (int radar = 0; radar < 2; ++radar) {
      const RadarBiases b = layout.radar_biases(radar, x);
      for (int k = 0; k < kBiasKinds; ++k) {
        const double expect =
            static_cast<std::size_t>(k) == estimated ? (radar == 0 ? 1e9 : 2e9) : 10.0 + k;
        EXPECT_EQ(b[k], expect) << "estimated " << kBiasNames[estimated] << ", kind "
                                << kBiasNames[static_cast<std::size_t>(k)];
        EXPECT_EQ(layout.bias_index(radar, static_cast<BiasKind>(k)),
                  static_cast<std::size_t>(k) == estimated ? radar : -1);
      }
    }
  }
}

// The general config reads every kind's value by the table's key.
TEST(BiasTable, ConfigReadsEveryKindsKey) {
  test::TempDir dir;
  std::string radar =
      "[[radar]]\nname = \"r\"\nsite_m = [0.0, 0.0]\nscan_period_s = 4.0\n"
      "sigma_range_m = 20.0\nsigma_bearing_rad = 0.001\n";
  for (const BiasKindInfo& info : kBiasTable) {
    radar += std::string(info.config_key) + " = " +
             std::to_string(0.001 * (1.0 + static_cast<double>(info.kind))) + "\n";
  }
  const std::string text = "[run]\ntrials = 2\nduration_s = 40.0\nreport_period_s = 40.0\n" +
                           radar +
                           "[[reference]]\nname = \"gps\"\nperiod_s = 1.0\nsigma_m = 10.0\n"
                           "[[scenario]]\nname = \"s\"\n[[scenario.target]]\nname = \"t\"\n"
                           "motion = \"constant-velocity\"\nposition_m = [10000.0, 5000.0]\n"
                           "velocity_mps = [100.0, 50.0]\n[[estimator]]\nname = \"ml\"\n"
                           "kind = \"trajectory-ml\"\n";
  const app::GeneralConfig config = app::load_run_config(dir.write("all.toml", text));
  for (const BiasKindInfo& info : kBiasTable) {
    EXPECT_DOUBLE_EQ(config.radars[0].biases[static_cast<int>(info.kind)],
                     0.001 * (1.0 + static_cast<double>(info.kind)))
        << info.config_key;
  }
}

// The filter's state and its per-update work are sized by the table: every
// kind of both radars estimated, a whole trial runs (the sanitizer build
// would catch an overflow) and ends finite.
TEST(BiasTable, FilterHoldsEveryKindOfEveryRadar) {
  const RegistrationSetup truth = test::atc_setup();  // all four kinds on both radars
  for (const RadarSetup& radar : truth.radars) {
    for (bool e : radar.estimated) ASSERT_TRUE(e);
  }
  const auto schedule = sim::report_schedule(truth, 120.0);
  std::vector<Report> reports(schedule.size());
  sim::generate_reports(truth, schedule, 3, 0, 0, reports);
  for (bool unscented : {false, true}) {
    est::RegistrationEkfOptions options;
    options.unscented = unscented;
    const est::RegistrationEstimate r =
        est::estimate_registration_ekf(known_to_estimators(truth), reports, options);
    EXPECT_EQ(r.x.size(), 2 * kBiasKinds);
    EXPECT_TRUE(r.x.allFinite() && r.bias_covariance.allFinite());
  }
  EXPECT_EQ(est::RegistrationEkfOptions{}.prior_bias_sigma[1],
            bias_info(BiasKind::bearing_bias).prior_sigma);
}

}  // namespace
}  // namespace biasreg::model
