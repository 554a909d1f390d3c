// The recursive use of an estimator (DESIGN 3, "Recursive use"): at step n the
// estimate uses steps 1..n, warm-started from the estimate of step n - 1.
#pragma once

#include "estimators/observation.hpp"

namespace biasreg::est {

class RecursiveEstimator {
 public:
  virtual ~RecursiveEstimator() = default;
  /// Forgets all steps: the next update() is step 1 of a new trial.
  virtual void reset() = 0;
  /// Adds step n and returns the estimate from steps 1..n.  Does not allocate
  /// once the estimator has seen as many steps as it was constructed for.
  virtual BiasEstimate update(const Observation& observation) = 0;
  /// update(mine) of this estimator and update(theirs) of `other` (one of the
  /// same kind and options, on another trial), each giving the same result
  /// to the bit; an estimator whose steps are a short chain of dependent
  /// arithmetic may interleave the two.
  virtual void update_two(RecursiveEstimator& other, const Observation& mine,
                          const Observation& theirs, BiasEstimate& out_mine,
                          BiasEstimate& out_theirs) {
    out_mine = update(mine);
    out_theirs = other.update(theirs);
  }
};

}  // namespace biasreg::est
