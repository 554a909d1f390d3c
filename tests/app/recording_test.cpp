// DESIGN D5: an ASTERIX recording's plots and fixes as the general model's
// reports: paired by address, mapped by SAC/SIC, times of day taken on
// across midnight, each fix's sigma from its NACp, everything dropped
// counted.
#include "app/io/recording.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "app/app_test_helpers.hpp"
#include "app/io/input_error.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

// An SSR (SAC/SIC 1/2) and ADS-B (1/9) on the earth, two targets by address.
model::RegistrationSetup setup() {
  model::RegistrationSetup s;
  s.world = {true, 45.8, 16.0};
  model::RadarSetup radar;
  radar.name = "ssr";
  radar.site = {45.9, 15.96, 1030.0};
  radar.reports_altitude = true;
  radar.source = {1, 2};
  s.radars.push_back(radar);
  model::ReferenceSetup adsb{"adsb", 1.0, 0.0, 15.0, {}};
  adsb.source = {1, 9};
  s.references.push_back(adsb);
  s.targets.push_back({"a", model::MotionKind::constant_velocity, {}, 0x4CA2F1});
  s.targets.push_back({"b", model::MotionKind::constant_velocity, {}, 0x3C0001});
  return s;
}

asterix::TargetReport plot(double time_of_day, std::uint32_t address) {
  asterix::TargetReport r;
  r.category = 48;
  r.sac = 1;
  r.sic = 2;
  r.time_of_day_s = time_of_day;
  r.aircraft_address = address;
  r.range_nm = 40.0;
  r.azimuth_deg = 90.0;
  r.flight_level = 350.0;
  return r;
}

asterix::TargetReport fix(double time_of_day, std::uint32_t address, std::optional<int> nacp) {
  asterix::TargetReport r;
  r.category = 21;
  r.sac = 1;
  r.sic = 9;
  r.time_of_day_s = time_of_day;
  r.aircraft_address = address;
  r.lat_deg = 45.8;
  r.lon_deg = 16.0;
  r.geometric_height_ft = 35000.0;
  r.nacp = nacp;
  return r;
}

std::string write_recording(test::TempDir& dir, const std::vector<asterix::TargetReport>& reports) {
  asterix::BlockWriter writer;
  for (const asterix::TargetReport& r : reports) writer.add(r);
  const std::vector<std::uint8_t> bytes = writer.finish();
  return dir.write("recording.ast", std::string(bytes.begin(), bytes.end()));
}

// A recording from 23:59:59 to 00:00:02: stamps from the first report on,
// one midnight; slant range in NM, azimuth in degrees and flight level to
// SI; the fix on the centre's plane at its geometric height.
TEST(Recording, TimesGoOnAcrossMidnight) {
  test::TempDir dir;
  const std::string path =
      write_recording(dir, {plot(86399.0, 0x4CA2F1), fix(86399.5, 0x4CA2F1, 9),
                            plot(1.0, 0x3C0001), fix(2.0, 0x3C0001, 9)});
  model::RegistrationSetup s = setup();
  Association a;
  RecordingCounts counts;
  const std::vector<model::Report> reports = read_recording_reports(path, "sensors.toml", s, a, counts);
  ASSERT_EQ(reports.size(), 4u);
  EXPECT_EQ(a.midnights, 1);
  EXPECT_EQ(a.time_origin_s, 86399.0);
  EXPECT_EQ(reports[0].time_s, 0.0);
  EXPECT_EQ(reports[1].time_s, 0.5);
  EXPECT_EQ(reports[2].time_s, 2.0);
  EXPECT_EQ(reports[3].time_s, 3.0);
  EXPECT_EQ(reports[0].target, 0);
  EXPECT_EQ(reports[2].target, 1);
  ASSERT_EQ(reports[0].value.size(), 3);
  EXPECT_NEAR(reports[0].value[0], 40.0 * 1852.0, 1852.0 / 512.0);
  EXPECT_NEAR(reports[0].value[1], std::numbers::pi / 2.0, 1e-4);
  EXPECT_NEAR(reports[0].value[2], 35000.0 * 0.3048, 0.25 * 30.48);
  ASSERT_EQ(reports[1].value.size(), 3);
  EXPECT_NEAR(reports[1].value[0], 0.0, 0.01);  // the centre
  EXPECT_NEAR(reports[1].value[2], 35000.0 * 0.3048, 3.125 * 0.3048);
}

// Fixes of NACp 9 and 7 become references of their own with the sigma of
// their bound (30 m and 185.2 m over 2.448); a fix without a NACp keeps the
// reference's sigma_m, one of NACp 0 is dropped; unknown SAC/SIC, an address
// no target has and a plot without an address are dropped and counted.
TEST(Recording, FixesTakeTheirNacpsSigmaAndTheRestIsCounted) {
  test::TempDir dir;
  asterix::TargetReport psr = plot(3.0, 0);
  psr.aircraft_address.reset();
  asterix::TargetReport stranger = plot(4.0, 0x4CA2F1);
  stranger.sic = 77;
  const std::string path = write_recording(
      dir, {fix(1.0, 0x4CA2F1, 9), fix(2.0, 0x3C0001, 7), fix(2.5, 0x3C0001, std::nullopt),
            fix(2.7, 0x3C0001, 0), psr, stranger, plot(5.0, 0x123456), plot(6.0, 0x4CA2F1)});
  model::RegistrationSetup s = setup();
  Association a;
  RecordingCounts counts;
  const std::vector<model::Report> reports = read_recording_reports(path, "sensors.toml", s, a, counts);
  ASSERT_EQ(reports.size(), 4u);
  ASSERT_EQ(s.references.size(), 3u);
  EXPECT_EQ(s.references[1].name, "adsb/nacp9");
  EXPECT_DOUBLE_EQ(s.references[1].sigma_m, 30.0 / 2.448);
  EXPECT_EQ(s.references[2].name, "adsb/nacp7");
  EXPECT_DOUBLE_EQ(s.references[2].sigma_m, 185.2 / 2.448);
  EXPECT_EQ(reports[0].sensor, s.reference_sensor(1));
  EXPECT_EQ(reports[1].sensor, s.reference_sensor(2));
  EXPECT_EQ(reports[2].sensor, s.reference_sensor(0));
  EXPECT_EQ(reports[3].sensor, s.radar_sensor(0));
  EXPECT_EQ(a.plots, 4);
  EXPECT_EQ(a.fixes, 4);
  EXPECT_EQ(a.used_plots, 1);
  EXPECT_EQ(a.used_fixes, 3);
  EXPECT_EQ(a.without_sigma, 1);
  EXPECT_EQ(a.without_address, 1);
  EXPECT_EQ(a.unknown_source, 1);
  EXPECT_EQ(a.unknown_address, 1);
}

// A sensor or target the recording cannot name is refused before reading.
TEST(Recording, EverySensorAndTargetNeedsItsIdentity) {
  test::TempDir dir;
  const std::string path = write_recording(dir, {plot(1.0, 0x4CA2F1)});
  Association a;
  RecordingCounts counts;
  model::RegistrationSetup s = setup();
  s.radars[0].source = {};
  try {
    read_recording_reports(path, "sensors.toml", s, a, counts);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "sensors.toml");
    EXPECT_EQ(e.field(), "radar[0].sac_sic");
  }
  s = setup();
  s.targets[1].address = -1;
  try {
    read_recording_reports(path, "sensors.toml", s, a, counts);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "target[1].address");
  }
}

// A radar whose biases are sought but whose SAC/SIC no plot has is refused,
// naming the sensors file's field and the SAC/SICs the recording holds.
TEST(Recording, ARadarWithoutPlotsIsRefusedSayingWhatThereWas) {
  test::TempDir dir;
  asterix::TargetReport other = plot(1.0, 0x4CA2F1);
  other.sic = 3;
  const std::string path = write_recording(dir, {other, fix(1.5, 0x4CA2F1, 9)});
  model::RegistrationSetup s = setup();
  Association a;
  RecordingCounts counts;
  try {
    read_recording_reports(path, "sensors.toml", s, a, counts);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "sensors.toml");
    EXPECT_EQ(e.field(), "radar[0].sac_sic");
    EXPECT_NE(e.message().find("the plots' SAC/SICs: 1/3"), std::string::npos) << e.message();
  }
}

}  // namespace
}  // namespace biasreg::app
