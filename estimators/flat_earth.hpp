// DESIGN A6: what the flat earth costs.  A naive tool takes a radar's slant
// range as ground range and the centre's plane as the earth: its radars at
// their sites' plane points, its bearings the azimuths turned to the plane's
// convention (pi/2 - azimuth, counter-clockwise from east), its fixes their
// plane points without height, its SSR altitudes dropped.  Any general
// estimator can run on that view of earth data (`earth = "flat"` in a
// config's [[estimator]]); its biases come back in the earth's terms (the
// azimuth bias is minus the bearing bias), so their errors against the
// earth's truth are what the flat earth leaves.
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

/// The plane setup a naive tool would make of an earth setup: the same
/// radars, references, targets (their track's parameters alone) and the
/// same estimated biases; known bearing biases are minus the azimuth's.
model::RegistrationSetup flat_earth_setup(const model::RegistrationSetup& earth);

/// An earth report as that tool reads it (`sensor` is the earth setup's).
model::Report flat_earth_report(const model::RegistrationSetup& earth, const model::Report& report);

/// A flat estimate in the earth's terms: the biases alone (the targets'
/// parameters are the plane's, not the earth's), bearing biases negated
/// with their covariance rows and columns.
RegistrationEstimate from_flat_earth(const model::RegistrationSetup& earth,
                                     const RegistrationEstimate& flat);

/// `inner`'s general forms run on the flat view of earth setups and reports.
std::shared_ptr<const ConfiguredEstimator> on_flat_earth(
    std::shared_ptr<const ConfiguredEstimator> inner);

}  // namespace biasreg::est
