// A toy estimator added the way CONTRIBUTING's recipe says, for
// Registry.AddingAnEstimatorIsOneFilePairAndOneTest: the plain mean of the
// range and bearing differences to the GPS fix.
#pragma once

#include "estimators/estimator_registry.hpp"

namespace biasreg::est {

/// The registry entry `toy-mean`.
extern const EstimatorEntry kToyMeanEstimator;

}  // namespace biasreg::est
