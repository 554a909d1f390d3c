// The general registration world (DESIGN G1, G2): every radar reports every
// target it sees (docs/DESIGN.md T1-T2) at each of its scans, every
// reference reports its targets at its own rate, all stamped within
// [0, duration] and within each target's lifetime (T4).  One trial's reports draw from the
// trial's own counter-based stream (DESIGN 5), each report taking its
// dimension of the stream's normals in schedule order, so they depend neither
// on threads nor on the schedule of the work.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "model/registration_setup.hpp"

namespace biasreg::sim {

/// The reports of a setup over [0, duration], noise-free (the truth), in stamp
/// order (radars before references, then by sensor and target, at equal
/// stamps): every plot a radar could detect (T1, T2) and every fix, of the
/// targets that exist at their stamps (T4).
/// With `coverage` false, every radar reports every existing target at each
/// scan (for checks of the truth beyond what the radars see).
std::vector<model::Report> report_schedule(const model::RegistrationSetup& truth,
                                           double duration_s, bool coverage = true);
/// The same stamps, sensors and targets without the measurements (each
/// report's value empty): what is scheduled, for checks that need no value.
std::vector<model::Report> schedule_stamps(const model::RegistrationSetup& truth,
                                           double duration_s, bool coverage = true);
/// By target: whether the schedule (with coverage) holds any report of it,
/// as report_schedule would say, without making the schedule: each target's
/// stamps are walked only until its first report.
std::vector<char> reported_targets(const model::RegistrationSetup& truth, double duration_s);

/// Fills `out` (same size as `schedule`) with one trial's noisy reports:
/// each sensor's noise model perturbs its reports.  Does not allocate.
void generate_reports(const model::Sensors& sensors, std::span<const model::Report> schedule,
                      std::uint64_t seed, std::uint64_t scenario_index,
                      std::uint64_t trial_index, std::span<model::Report> out);
/// The same for the sensors of `truth` (builds them: allocates), with
/// `truth`'s outliers injected (inject_outliers); every plot kept.
void generate_reports(const model::RegistrationSetup& truth,
                      std::span<const model::Report> schedule, std::uint64_t seed,
                      std::uint64_t scenario_index, std::uint64_t trial_index,
                      std::span<model::Report> out);
/// One trial's reports as its sensors give them: generate_reports, then
/// without the plots its radars miss (drop_missed_plots, T3).
std::vector<model::Report> trial_reports(const model::RegistrationSetup& truth,
                                         std::span<const model::Report> schedule,
                                         std::uint64_t seed, std::uint64_t scenario_index,
                                         std::uint64_t trial_index);

/// What a trial's outliers (DESIGN D6) are drawn from: each sensor's
/// outlier fraction and, for a radar, its farthest report in the schedule.
struct OutlierPlan {
  std::vector<double> fraction;     ///< by sensor
  std::vector<double> max_range_m;  ///< by sensor (radars; 0 for references)
  int targets = 0;
  bool any() const;
};
OutlierPlan outlier_plan(const model::RegistrationSetup& truth,
                         std::span<const model::Report> schedule);

/// Replaces a trial's reports by outliers, each report k of a sensor with
/// fraction f with probability f, from its own block k of the trial's outlier
/// stream: a radar's plot by one at a uniform range in (0, its farthest
/// report] and a uniform azimuth (its other rows kept); a reference's fix by
/// the same fix given another target, uniform among the others.  Nothing
/// changes when the plan has no outliers.  Does not allocate.
void inject_outliers(const OutlierPlan& plan, const model::Sensors& sensors,
                     std::uint64_t seed, std::uint64_t scenario_index, std::uint64_t trial_index,
                     std::span<model::Report> reports);

}  // namespace biasreg::sim
