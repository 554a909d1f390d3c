// A paper-model estimator that writes `estimate` but, unless
// BIASREG_WRITE_RECURSIVE is defined, forgets `recursive`: making it must not
// compile (tests/CMakeLists.txt, Registry.ForgottenFormIsACompileError).
#include <memory>

#include "estimators/estimator_registry.hpp"

namespace biasreg::est {

class HalfWritten final : public EstimatorForms<PaperModelForms> {
 public:
  BiasEstimate estimate(std::span<const Observation>, const SensorNoise&) const override {
    return {};
  }
#ifdef BIASREG_WRITE_RECURSIVE
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise&, int) const override {
    return nullptr;
  }
#endif
};

std::unique_ptr<ConfiguredEstimator> configure_half_written(OptionReader&) {
  return std::make_unique<HalfWritten>();
}

static_assert(HalfWritten::kModels == kPaperModel);

}  // namespace biasreg::est
