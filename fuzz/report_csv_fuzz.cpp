// libFuzzer target: the general model's recorded reports (`biasreg estimate
// --config S.toml --input`), read against a fixed setup of two radars, one
// reference and three targets (one of each motion), in the plane and on the
// earth (an SSR and a PSR, DESIGN A).  Bad input must end in InputError;
// anything else is a finding.
#include <cstddef>
#include <cstdint>

#include "app/io/input_error.hpp"
#include "app/io/report_csv.hpp"
#include "fuzz/fuzz_input.hpp"

namespace {

biasreg::model::RegistrationSetup make_setup(bool earth) {
  using biasreg::model::MotionKind;
  biasreg::model::RegistrationSetup setup;
  if (earth) setup.world = {true, 45.8, 16.0};
  for (const char* name : {"r1", "r2"}) {
    biasreg::model::RadarSetup radar;
    radar.name = name;
    radar.site = {45.9, 15.96, 1030.0};
    radar.reports_altitude = earth && setup.radars.empty();  // r1 an SSR, r2 a PSR
    setup.radars.push_back(radar);
  }
  biasreg::model::ReferenceSetup gps;
  gps.name = "gps";
  gps.targets = {0, 1, 2};
  setup.references.push_back(gps);
  const std::pair<const char*, MotionKind> targets[] = {{"t1", MotionKind::stationary},
                                                        {"t2", MotionKind::constant_velocity},
                                                        {"t3", MotionKind::constant_turn}};
  for (const auto& [name, kind] : targets) {
    biasreg::model::TargetSetup target;
    target.name = name;
    target.kind = kind;
    setup.targets.push_back(target);
  }
  return setup;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const biasreg::model::RegistrationSetup setups[] = {make_setup(false), make_setup(true)};
  const std::string& path = biasreg::fuzz::write_input(data, size, ".csv");
  for (const biasreg::model::RegistrationSetup& setup : setups) {
    try {
      biasreg::app::read_reports(path, setup);
    } catch (const biasreg::app::InputError&) {
    }
  }
  return 0;
}
