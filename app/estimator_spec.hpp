// A named estimator with its variant options, as a config or the command line
// gives it, and the one place that turns it into a batch or recursive solve.
// DESIGN 3, 6.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "estimators/ekf.hpp"
#include "estimators/exact_ml.hpp"
#include "estimators/recursive_estimator.hpp"
#include "estimators/wnls.hpp"

namespace biasreg::app {

enum class EstimatorKind { wnls, taylor, polar_wls, exact_ml, ekf };
bool parse_estimator_kind(std::string_view name, EstimatorKind& kind);
std::string_view to_string(EstimatorKind kind);
inline constexpr const char* kEstimatorKinds = "wnls, taylor, polar-wls, exact-ml, ekf";

struct EstimatorSpec {
  std::string name = "wnls";
  EstimatorKind kind = EstimatorKind::wnls;
  est::WnlsOptions wnls;         ///< kind wnls
  est::ExactMlOptions exact_ml;  ///< kind exact-ml
  est::EkfOptions ekf;           ///< kind ekf
};

/// All rows at once (`biasreg estimate`).
est::BiasEstimate estimate_batch(const EstimatorSpec& spec,
                                 std::span<const est::Observation> observations,
                                 const est::SensorNoise& noise);

/// Steps 1..n, warm-started (the Monte-Carlo runner); sized for `steps`.
std::unique_ptr<est::RecursiveEstimator> make_recursive(const EstimatorSpec& spec,
                                                        const est::SensorNoise& noise, int steps);

}  // namespace biasreg::app
