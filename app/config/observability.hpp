// DESIGN G5 for a config: the first unobservable direction of a setup named
// by the bias it is about, in words a user can act on.
#pragma once

#include <span>
#include <string>

#include <vector>

#include "estimators/registration_bound.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::app {

/// The G5 test of one setup over the given reports: empty when observable,
/// else "radar 'r1': parameter 'time_bias' is not observable: ..." and, in
/// `radar`, the radar it names.
std::string observability_problem(const model::RegistrationSetup& setup,
                                  std::span<const model::Report> reports, int& radar);
/// The same from the setup's directions below G5's threshold (those of
/// est::unobservable_directions with its default).
std::string observability_problem(const model::RegistrationSetup& setup,
                                  const std::vector<est::UnobservableDirection>& directions,
                                  int& radar);

}  // namespace biasreg::app
