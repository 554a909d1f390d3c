// `biasreg simulate CONFIG --out DIR [--scenario NAME] [--trial N]`: exactly
// the trial `run` draws (DESIGN 5: the same schedule and stream), written as
// recorded data:
//   DIR/reports.csv   the format `estimate --config` reads (report_csv.hpp);
//   DIR/truth.csv     per report its stamp and the true position at the
//                     instant it measured (the stamp minus the sensor's time
//                     bias): time_s,sensor,target,x_m,y_m;
//   DIR/sensors.toml  the sensors file for `estimate --config`: what the
//                     estimators are told, without the estimated biases'
//                     true values;
//   DIR/summary.json  what was simulated (config, seed, scenario, trial).
// With --format asterix (wgs84) DIR/recording.ast replaces reports.csv: the
// same reports as ASTERIX data blocks (asterix.hpp's BlockWriter), each
// sensor at its sac_sic (by default SAC 0 and the next free SIC) and each
// SSR plot and fix at its target's address (by default one derived from
// its name), every fix's NACp the reference's sigma_m rounded up to a NACp
// bound; sensors.toml then lists the sac_sic and addresses.
// DIR is replaced atomically, as `run` replaces its --out.
#pragma once

#include <optional>
#include <string>

namespace biasreg::app {

struct SimulateRequest {
  std::string config_path;
  std::string out_dir;
  std::optional<std::string> scenario;  ///< by name; the first when not given
  long long trial = 0;                  ///< >= 0
  bool force = false;                   ///< replace a folder that is not a biasreg output
  /// "csv" (reports.csv) or "asterix" (DIR/recording.ast: CAT048 plots and
  /// CAT021 fixes, DESIGN D; wgs84 only).
  std::string format = "csv";
};

/// Returns the exit status (0; 1 when a write failed, the old DIR left as it
/// was).  Throws InputError for a bad config or option before anything is
/// written.
int run_simulate_command(const SimulateRequest& request);

}  // namespace biasreg::app
