// The paper form's step view of a run (DESIGN M1-M4, C1): for one radar at the
// origin with a reference fix at each of its stamps, evaluated at every stamp,
// the systematic error's Monte-Carlo moments beside the model's (M1-M2 at the
// truth) and the conditional ones (M3-M4 at the measurements), and the paper's
// bound C1.  An observer of the one runner: it reads each trial's radar
// reports and estimates nothing.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "app/run/running_stats.hpp"
#include "estimators/error_model.hpp"
#include "estimators/observation.hpp"
#include "model/registration_setup.hpp"
#include "sim/trial_generator.hpp"

namespace biasreg::app {

/// One step of one trial: the systematic error and its conditional model.
struct MomentRecord {
  Eigen::Vector2d error;            ///< p_m - p
  Eigen::Vector2d cond_mean;        ///< M3 at the measurements, the true beta
  Eigen::Vector3d cond_covariance;  ///< M4 as (xx, xy, yy)
};

struct MomentStepStats {
  RunningMoments<2> error;            ///< e = p_m - p over trials
  RunningMoments<2> cond_mean;        ///< M3
  RunningMoments<3> cond_covariance;  ///< M4 (xx, xy, yy)
};

/// A scenario's step view: what is known before any trial, and the moments'
/// statistics per step.
struct StepMoments {
  std::vector<sim::TruthSample> truth;            ///< per step
  std::vector<Eigen::Vector2d> crlb_variance;     ///< C1 per step
  std::vector<Eigen::Vector2d> model_mean;        ///< M1 per step
  std::vector<Eigen::Matrix2d> model_covariance;  ///< M2 per step
  std::vector<MomentStepStats> moments;           ///< M3-M4 and the Monte-Carlo moments
  // The radar's truth as the records need it.
  double range_bias_m = 0.0, sigma_range_m = 0.0;
  Eigen::Vector2d bearing_bias_unit = Eigen::Vector2d::UnitX();
  est::BearingNoiseFactors factors{0.0};

  /// The view of the paper's case `setup` (its first radar, its first
  /// reference's sigma, its first target: the truth) at the evaluation times.
  StepMoments(const model::RegistrationSetup& setup, std::span<const double> times_s);
  StepMoments() = default;

  /// Trial records of step k: `error` etc. from the radar's report (range,
  /// bearing and u(bearing), shared with the estimators) at that step.
  void record(std::size_t k, const est::Observation& report, MomentRecord& out) const;
  /// Folds step k of `count` trials (`records(i)` trial i's record of step k)
  /// into the (empty) statistics of step k, in trial order, in two passes.
  template <class Records>
  void fold(std::size_t k, long count, Records&& records);

  void clear();
  void save(FlatWriter& out) const;
  void load(FlatReader& in);
  /// Adds a block's statistics that come after these.
  void merge(const StepMoments& block);
};

/// C += a a^T on the upper triangle; mirrored() fills the lower once the sum
/// is done (the same bits as the full product, at about half its work).
template <int N>
void add_outer_upper(Eigen::Matrix<double, N, N>& c, const Eigen::Matrix<double, N, 1>& a) {
  for (int j = 0; j < N; ++j) {
    for (int i = 0; i <= j; ++i) c(i, j) += a[i] * a[j];
  }
}
template <int N>
Eigen::Matrix<double, N, N> mirrored(Eigen::Matrix<double, N, N> c) {
  for (int j = 0; j < N; ++j) {
    for (int i = j + 1; i < N; ++i) c(i, j) = c(j, i);
  }
  return c;
}

template <class Records>
void StepMoments::fold(std::size_t k, long count, Records&& records) {
  if (count == 0) return;
  const double n = static_cast<double>(count);
  Eigen::Vector2d error = Eigen::Vector2d::Zero(), cond_mean = Eigen::Vector2d::Zero();
  Eigen::Vector3d cond_covariance = Eigen::Vector3d::Zero();
  for (long i = 0; i < count; ++i) {
    const MomentRecord& m = records(i);
    error += m.error;
    cond_mean += m.cond_mean;
    cond_covariance += m.cond_covariance;
  }
  error /= n;
  cond_mean /= n;
  cond_covariance /= n;
  Eigen::Matrix2d error_c = Eigen::Matrix2d::Zero(), cond_mean_c = Eigen::Matrix2d::Zero();
  Eigen::Matrix3d cond_covariance_c = Eigen::Matrix3d::Zero();
  for (long i = 0; i < count; ++i) {
    const MomentRecord& m = records(i);
    add_outer_upper<2>(error_c, m.error - error);
    add_outer_upper<2>(cond_mean_c, m.cond_mean - cond_mean);
    add_outer_upper<3>(cond_covariance_c, m.cond_covariance - cond_covariance);
  }
  MomentStepStats& ms = moments[k];
  ms.error = RunningMoments<2>::of(count, error, mirrored(error_c));
  ms.cond_mean = RunningMoments<2>::of(count, cond_mean, mirrored(cond_mean_c));
  ms.cond_covariance = RunningMoments<3>::of(count, cond_covariance, mirrored(cond_covariance_c));
}

}  // namespace biasreg::app
