// The proposed weighted nonlinear least squares (paper eq. 27-28).
// DESIGN E1-E5 and the conversion and weight variants of DESIGN 3.
//
// Every conversion variant has a residual of one shape,
//   eps_k(beta) = c_k + kappa (r_m,k - dr) u(th_m,k - dth),
// with a data-only offset c_k and a constant kappa:
//   conditional (E1): c_k = (1 - lambda^2) p_m,k - p_g,k, kappa = lambda
//   classical:        c_k = -p_g,k,                        kappa = 1
//   unbiased:         c_k = -p_g,k,                        kappa = 1 / lambda
//   posterior (E5):   c_k = -p_g,k,                        kappa = lambda
// With `measured` weights W_k does not depend on beta, so J_n(beta) (E3) is a
// polynomial in (dr, cos dth, sin dth) whose coefficients are 14 running sums of
// data-only terms (WnlsSums): the recursive estimator then costs O(1) per step
// and per iteration, whatever n is.  `corrected` weights (E4) depend on beta and
// are O(n) per iteration.
//
// The mirror (DESIGN E3): (2 r_m - dr, dth + pi) gives the same residual as
// (dr, dth) wherever r_m is constant, and is a local minimum of J otherwise.  A
// solution is physical when every r_m - dr > 0.  Every solve here, batch and
// recursive, that ends at a non-physical point is restarted once from the point
// reflected through the mean measured range, (2 mean(r_m) - dr, dth + pi), which
// lies in the physical basin (exactly so for a stationary target); a solution
// that stays non-physical is reported with Status::non_physical, never as
// converged.  Cost alone cannot choose between the two minima: on a stationary
// target the mirror's is lower about half the time.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "estimators/bias_solver.hpp"
#include "estimators/error_model.hpp"
#include "estimators/estimator_registry.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"

namespace biasreg::est {

enum class Conversion { conditional, classical, unbiased, posterior };
enum class Weighting { measured, corrected };
bool parse_conversion(std::string_view name, Conversion& conversion);
bool parse_weighting(std::string_view name, Weighting& weighting);
std::string_view to_string(Conversion conversion);
/// Every conversion's name, joined by `separator`.
std::string conversion_names(std::string_view separator = ", ");
std::string_view to_string(Weighting weighting);

struct WnlsOptions {
  SolverOptions solver{SolverKind::gauss_newton, /*max_iterations=*/500};
  Conversion conversion = Conversion::conditional;
  Weighting weights = Weighting::measured;
  Bias initial = Bias::Zero();  ///< beta_hat_0
  /// Batch only: also solve from the closed-form polar WLS estimate (P1) unless
  /// the first solve already ended next to it, and keep the physical (every
  /// r_m - dr > 0), then the lower-cost, optimum.  The recursive estimator
  /// warm-starts instead (DESIGN 3) and relies on the mirror restart alone.
  bool polar_restart = true;
  /// Restart a non-physical solution from its reflection (see the file comment).
  /// Off only to show the trap in tests.
  bool mirror_restart = true;
};

/// The data-only terms of one step's residual.
struct WnlsRow {
  Eigen::Vector2d offset;  ///< c_k
  double range_m;          ///< r_m,k
  double bearing_rad;      ///< th_m,k
  Eigen::Vector2d u;       ///< u(th_m,k)
  Eigen::Vector2d u_perp;  ///< u'(th_m,k)
  Eigen::Matrix2d weight;  ///< W_k
};

/// The conversion and weighting constants shared by all rows.
class WnlsModel {
 public:
  WnlsModel(const SensorNoise& noise, Conversion conversion, Weighting weighting);
  /// The row of one observation, its weight the `measured` one (E2) or, for
  /// `corrected`, E4 at beta.
  WnlsRow make_row(const Observation& observation, const Bias& beta) const;
  /// E4: W_k = (Q_k(beta) + s_g^2 I)^-1.
  Eigen::Matrix2d corrected_weight(const WnlsRow& row, const Bias& beta) const;
  double kappa() const { return kappa_; }
  Weighting weighting() const { return weighting_; }

 private:
  SensorNoise noise_;
  BearingNoiseFactors factors_;
  Conversion conversion_;
  Weighting weighting_;
  double kappa_;
};

/// E1: eps_k(beta).
Eigen::Vector2d wnls_residual(const WnlsRow& row, double kappa, const Bias& beta);
/// d eps / d beta (columns: dr, dth), DESIGN E1-E3 "Jacobian".
Eigen::Matrix2d wnls_jacobian(const WnlsRow& row, double kappa, const Bias& beta);

/// J_n(beta) over stored rows: O(n) per evaluation.  Iteratively reweighted
/// when the model's weighting is `corrected`.
class WnlsBatchProblem {
 public:
  static constexpr bool kReweighted = true;  // (a no-op relinearize for measured weights)
  WnlsBatchProblem(const WnlsModel& model, std::span<WnlsRow> rows) : model_(model), rows_(rows) {}
  void relinearize(const Bias& beta);
  NormalEquations normal(const Bias& beta) const;
  double cost(const Bias& beta) const;

 private:
  const WnlsModel& model_;
  std::span<WnlsRow> rows_;
};

/// J_n(beta) for beta-independent weights from 14 running sums: O(1).
class WnlsSums {
 public:
  static constexpr bool kReweighted = false;
  explicit WnlsSums(double kappa) : kappa_(kappa) {}
  void clear();
  void add(const WnlsRow& row);
  void relinearize(const Bias&) {}
  [[gnu::always_inline]] NormalEquations normal(const Bias& beta) const;
  double cost(const Bias& beta) const;

 private:
  struct Shifted;  // the sums weighted by (r_m - dr)^m instead of r_m^m
  [[gnu::always_inline]] Shifted shifted(const Bias& beta) const;
  /// (cos dth, sin dth); see trig() in wnls.cpp.
  [[gnu::always_inline]] Eigen::Vector2d trig(double dth) const;

  double kappa_;
  double offset_offset_ = 0.0;             // sum c^T W c
  double offset_u_[2] = {0.0, 0.0};        // sum r^j c^T W u,  j = 0, 1
  double offset_perp_[2] = {0.0, 0.0};     // sum r^j c^T W u'
  double u_u_[3] = {0.0, 0.0, 0.0};        // sum r^j u^T W u,  j = 0, 1, 2
  double u_perp_[3] = {0.0, 0.0, 0.0};     // sum r^j u^T W u'
  double perp_perp_[3] = {0.0, 0.0, 0.0};  // sum r^j u'^T W u'
  // The last angle whose cosine and sine were taken, and how many short
  // rotations away from an exact std::cos/std::sin it is.
  mutable double trig_angle_ = 0.0;
  mutable double trig_cos_ = 1.0;
  mutable double trig_sin_ = 0.0;
  mutable int trig_chain_ = 0;
};

/// (cos, sin)(a + d) from c = cos a and s = sin a, for |d| <= 1e-3: the
/// series of cos d and sin d to d^6 and d^7 are exact in double precision
/// there (the next terms, d^8/8! and d^9/9!, are below 1e-24).  In Estrin's
/// form, (1 - d^2/2) + d^4 (1/24 - d^2/720) and the like: the solve waits on
/// these, and two short chains end sooner than one long one.
[[gnu::always_inline]] inline void rotate_by_small_angle(double d, double c, double s,
                                                         double& cos_out, double& sin_out) {
  const double d2 = d * d;
  const double d4 = d2 * d2;
  const double cd = (1.0 - 0.5 * d2) + d4 * (1.0 / 24.0 - (1.0 / 720.0) * d2);
  const double sd = d * ((1.0 - (1.0 / 6.0) * d2) + d4 * (1.0 / 120.0 - (1.0 / 5040.0) * d2));
  cos_out = c * cd - s * sd;
  sin_out = s * cd + c * sd;
}

// The running sums' normal equations, inline: they are the inner loop of the
// recursive solve at every step of every trial.

inline Eigen::Vector2d WnlsSums::trig(double dth) const {
  // Solvers evaluate J at angles that differ by tiny steps (and warm starts
  // repeat the last angle), so cos/sin are usually one short rotation away
  // from the last ones: rotate by d = dth - last (rotate_by_small_angle).  An
  // exact evaluation every 16 rotations bounds the accumulated rounding to
  // ~16 ulp.
  // The cache is kept as scalars, read and written whole: a vector store
  // followed by a scalar one and a vector load would stall store forwarding.
  const double d = dth - trig_angle_;
  if (d == 0.0) return {trig_cos_, trig_sin_};
  if (std::abs(d) <= 1e-3 && trig_chain_ < 16) {
    rotate_by_small_angle(d, trig_cos_, trig_sin_, trig_cos_, trig_sin_);
    ++trig_chain_;
  } else {
    trig_cos_ = std::cos(dth);
    trig_sin_ = std::sin(dth);
    trig_chain_ = 0;
  }
  trig_angle_ = dth;
  return {trig_cos_, trig_sin_};
}

struct WnlsSums::Shifted {
  // sum (r - dr)^m X for m = 0, 1 (offset terms) and m = 0, 1, 2 (the others).
  double offset_u[2], offset_perp[2], u_u[3], u_perp[3], perp_perp[3];
};

inline WnlsSums::Shifted WnlsSums::shifted(const Bias& beta) const {
  const double dr = beta[0];
  auto shift2 = [dr](const double(&s)[2], double(&out)[2]) {
    out[0] = s[0];
    out[1] = s[1] - dr * s[0];
  };
  auto shift3 = [dr](const double(&s)[3], double(&out)[3]) {
    out[0] = s[0];
    out[1] = s[1] - dr * s[0];
    out[2] = s[2] - 2.0 * dr * s[1] + dr * dr * s[0];
  };
  Shifted s;
  shift2(offset_u_, s.offset_u);
  shift2(offset_perp_, s.offset_perp);
  shift3(u_u_, s.u_u);
  shift3(u_perp_, s.u_perp);
  shift3(perp_perp_, s.perp_perp);
  return s;
}

inline NormalEquations WnlsSums::normal(const Bias& beta) const {
  const Shifted s = shifted(beta);
  const Eigen::Vector2d cs = trig(beta[1]);
  const double C = cs.x();
  const double S = cs.y();
  const double k = kappa_;
  // Sums of (r - dr)^m times c^T W v, c^T W w, v^T W v, v^T W w, w^T W w with
  // v = C u - S u', w = -(C u' + S u)  (see rotate()).
  auto cWv = [&](int m) { return C * s.offset_u[m] - S * s.offset_perp[m]; };
  auto cWw = [&](int m) { return -(C * s.offset_perp[m] + S * s.offset_u[m]); };
  auto vWv = [&](int m) {
    return C * C * s.u_u[m] - 2.0 * C * S * s.u_perp[m] + S * S * s.perp_perp[m];
  };
  auto vWw = [&](int m) {
    return -((C * C - S * S) * s.u_perp[m] + C * S * (s.u_u[m] - s.perp_perp[m]));
  };
  auto wWw = [&](int m) {
    return C * C * s.perp_perp[m] + 2.0 * C * S * s.u_perp[m] + S * S * s.u_u[m];
  };
  NormalEquations ne;
  ne.cost = offset_offset_ + 2.0 * k * cWv(1) + k * k * vWv(2);  // DESIGN E3
  ne.gradient << -k * cWv(0) - k * k * vWv(1), k * cWw(1) + k * k * vWw(2);
  const double h_rb = -k * k * vWw(1);
  ne.hessian << k * k * vWv(0), h_rb, h_rb, k * k * wWw(2);
  const double magnitude = std::abs(offset_offset_) +
                           2.0 * k * (std::abs(s.offset_u[1]) + std::abs(s.offset_perp[1])) +
                           k * k * (s.u_u[2] + 2.0 * std::abs(s.u_perp[2]) + s.perp_perp[2]);
  ne.cost_noise = 8.0 * std::numeric_limits<double>::epsilon() * magnitude;
  return ne;
}

/// Batch WNLS over all observations (fully converged), the lower-cost optimum
/// of the starts `initial` and, with `polar_restart`, P1.
BiasEstimate estimate_wnls(std::span<const Observation> observations, const SensorNoise& noise,
                           const WnlsOptions& options);

/// Recursive WNLS: O(1) per step for `measured` weights, O(n) for `corrected`.
class RecursiveWnls final : public RecursiveEstimator {
 public:
  RecursiveWnls(const SensorNoise& noise, const WnlsOptions& options, int capacity);
  void reset() override;
  BiasEstimate update(const Observation& observation) override;
  /// With `measured` weights and another RecursiveWnls, the two solves interleaved.
  void update_two(RecursiveEstimator& other, const Observation& mine, const Observation& theirs,
                  BiasEstimate& out_mine, BiasEstimate& out_theirs) override;

 private:
  // A step's observation taken in; returns the mean measured range.
  double begin_step(const Observation& observation);
  // The estimate finished (wrapped, G8) and kept as the next start unless a poor fit.
  void end_step(BiasEstimate& result);
  WnlsOptions options_;
  WnlsModel model_;
  WnlsSums sums_;
  std::vector<WnlsRow> rows_;  // corrected weights only
  Bias previous_;
  double min_range_m_;        // min r_m over the steps so far
  double range_sum_m_ = 0.0;  // sum r_m
  int steps_ = 0;
};

/// The registry entry `wnls` (estimator_registry.hpp).
extern const EstimatorEntry kWnlsEstimator;

}  // namespace biasreg::est
