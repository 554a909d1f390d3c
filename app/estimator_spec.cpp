#include "app/estimator_spec.hpp"

#include "estimators/enum_names.hpp"
#include "estimators/polar_wls.hpp"
#include "estimators/taylor_ls.hpp"

namespace biasreg::app {

namespace {

constexpr std::array<est::Named<EstimatorKind>, 5> kEstimators{{
    {"wnls", EstimatorKind::wnls},
    {"taylor", EstimatorKind::taylor},
    {"polar-wls", EstimatorKind::polar_wls},
    {"exact-ml", EstimatorKind::exact_ml},
    {"ekf", EstimatorKind::ekf},
}};

}  // namespace

bool parse_estimator_kind(std::string_view name, EstimatorKind& kind) {
  return est::parse_named(kEstimators, name, kind);
}

std::string_view to_string(EstimatorKind kind) { return est::name_of(kEstimators, kind); }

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
