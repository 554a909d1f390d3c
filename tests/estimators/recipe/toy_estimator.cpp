// The toy estimator: mean range and bearing differences to the GPS fix.
#include "estimators/toy_estimator.hpp"

#include <cmath>

namespace biasreg::est {
namespace {

class ToyMean final : public RecursiveEstimator {
 public:
  void reset() override { n_ = 0, range_ = bearing_ = 0.0; }
  BiasEstimate update(const Observation& o) override {
    ++n_;
    range_ += o.range_m - o.gps_m.norm();
    bearing_ += wrap_angle(o.bearing_rad - std::atan2(o.gps_m.y(), o.gps_m.x()));
    BiasEstimate e;
    e.bias << range_ / n_, bearing_ / n_;
    e.covariance.setIdentity();
    e.status = Status::converged;
    return e;
  }

 private:
  int n_ = 0;
  double range_ = 0.0, bearing_ = 0.0;
};

class ConfiguredToyMean final : public EstimatorForms<PaperModelForms> {
 public:
  BiasEstimate estimate(std::span<const Observation> observations,
                        const SensorNoise&) const override {
    ToyMean toy;
    BiasEstimate e;
    for (const Observation& o : observations) e = toy.update(o);
    return e;
  }
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise&, int) const override {
    return std::make_unique<ToyMean>();
  }
};

std::unique_ptr<ConfiguredEstimator> configure_toy_mean(OptionReader&) {
  return std::make_unique<ConfiguredToyMean>();
}

}  // namespace

const EstimatorEntry kToyMeanEstimator{"toy-mean", "the mean differences to the GPS fix", {},
                                       configure_toy_mean, ConfiguredToyMean::kModels};
BIASREG_REGISTER_ESTIMATOR(kToyMeanEstimator, 95);

}  // namespace biasreg::est
