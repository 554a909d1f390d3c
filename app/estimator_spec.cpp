#include "app/estimator_spec.hpp"

#include "estimators/polar_wls.hpp"
#include "estimators/taylor_ls.hpp"

namespace biasreg::app {

bool parse_estimator_kind(std::string_view name, EstimatorKind& kind) {
  if (name == "wnls")
    kind = EstimatorKind::wnls;
  else if (name == "taylor")
    kind = EstimatorKind::taylor;
  else if (name == "polar-wls")
    kind = EstimatorKind::polar_wls;
  else if (name == "exact-ml")
    kind = EstimatorKind::exact_ml;
  else if (name == "ekf")
    kind = EstimatorKind::ekf;
  else
    return false;
  return true;
}

std::string_view to_string(EstimatorKind kind) {
  switch (kind) {
    case EstimatorKind::wnls:
      return "wnls";
    case EstimatorKind::taylor:
      return "taylor";
    case EstimatorKind::polar_wls:
      return "polar-wls";
    case EstimatorKind::exact_ml:
      return "exact-ml";
    case EstimatorKind::ekf:
      return "ekf";
  }
  return "unknown";
}

est::BiasEstimate estimate_batch(const EstimatorSpec& spec,
                                 std::span<const est::Observation> observations,
                                 const est::SensorNoise& noise) {
  switch (spec.kind) {
    case EstimatorKind::wnls:
      return est::estimate_wnls(observations, noise, spec.wnls);
    case EstimatorKind::taylor:
      return est::estimate_taylor(observations, noise);
    case EstimatorKind::polar_wls:
      return est::estimate_polar_wls(observations, noise);
    case EstimatorKind::exact_ml:
      return est::estimate_exact_ml(observations, noise, spec.exact_ml);
    case EstimatorKind::ekf:
      return est::estimate_ekf(observations, noise, spec.ekf);
  }
  return {};
}

std::unique_ptr<est::RecursiveEstimator> make_recursive(const EstimatorSpec& spec,
                                                        const est::SensorNoise& noise, int steps) {
  switch (spec.kind) {
    case EstimatorKind::wnls:
      return std::make_unique<est::RecursiveWnls>(noise, spec.wnls, steps);
    case EstimatorKind::taylor:
      return std::make_unique<est::RecursiveTaylor>(noise);
    case EstimatorKind::polar_wls:
      return std::make_unique<est::RecursivePolarWls>(noise);
    case EstimatorKind::exact_ml:
      return std::make_unique<est::RecursiveExactMl>(noise, spec.exact_ml, steps);
    case EstimatorKind::ekf:
      return std::make_unique<est::RecursiveEkf>(noise, spec.ekf);
  }
  return nullptr;
}

}  // namespace biasreg::app
