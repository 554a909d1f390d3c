// Robust losses and the residual gate of the general estimators.  DESIGN D6.
//
// A report's whitened residual r (its sensor's rows, whitened as in G3) has
// the squared norm s = |r|^2.  The squared loss adds s to the cost; a robust
// loss adds rho(s), as Ceres's losses do for a residual block, with c the
// scale `loss_scale` in sigmas:
//   huber:   rho(s) = s                 for s <= c^2,  2 c sqrt(s) - c^2 beyond;
//   cauchy:  rho(s) = c^2 log(1 + s / c^2).
// A least-squares estimator minimises sum rho(s) by Gauss-Newton on the
// reweighted problem: each report's rows weighted by w = rho'(s) at the point
// of linearisation (iteratively reweighted least squares); a closed-form or
// recursive one uses the same weight on each report.  So an outlier's pull is
// bounded (huber) or vanishes (cauchy) instead of growing with its distance.
//
// The gate: after a first fit with the loss, a report whose |r| exceeds
// `gate_sigma` is dropped and counted, and the fit is made again without it.
// Its goodness of fit (DESIGN G8) is then the sum of s over the reports kept,
// whose degrees of freedom are their rows less the unknowns: a fit whose
// kept residuals are Gaussian passes it as a least-squares fit does.  With a
// robust loss the gate is on by default (kDefaultGateSigma); the squared loss
// has none (its first fit is not robust), so that the default fit is the
// least-squares one, bit for bit.  A fit that drops more than
// kMaxDroppedFraction of its reports is `poor_fit`: what the gate removed is
// then a model the data do not follow, not a few outliers.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "estimators/estimator_registry.hpp"

namespace biasreg::est {

enum class LossKind { squared, huber, cauchy };
bool parse_loss_kind(std::string_view name, LossKind& kind);
std::string_view to_string(LossKind kind);

inline constexpr double kDefaultLossScale = 3.0;  ///< sigmas
inline constexpr double kDefaultGateSigma = 5.0;  ///< sigmas, with a robust loss
inline constexpr double kMaxDroppedFraction = 0.2;

struct RobustLoss {
  LossKind kind = LossKind::squared;
  double scale = kDefaultLossScale;  ///< c, in sigmas
  double gate_sigma = 0.0;           ///< 0: no gate

  bool robust() const { return kind != LossKind::squared; }
  bool gated() const { return gate_sigma > 0.0; }
  /// rho(s) of a squared whitened norm s.
  double rho(double s) const;
  /// rho'(s), the report's weight (1 for the squared loss and within c).
  double weight(double s) const;
  /// True when a report of squared norm s lies beyond the gate.
  bool beyond_gate(double s) const { return gated() && !(s <= gate_sigma * gate_sigma); }
  /// DESIGN G8 with the gate: false when more than kMaxDroppedFraction of
  /// `reports` were dropped.
  static bool plausible_drops(int dropped, std::size_t reports) {
    return !(static_cast<double>(dropped) > kMaxDroppedFraction * static_cast<double>(reports));
  }
  /// ("loss", "huber"), ("loss_scale", "3"), ("gate_sigma", "5") for a
  /// result's settings; nothing for the default squared loss without a gate.
  std::vector<std::pair<std::string, std::string>> settings() const;
};

/// `loss`, `loss_scale` and `gate_sigma` from an estimator's options.
RobustLoss read_loss_options(OptionReader& reader);

/// Their help lines.
inline constexpr std::array<OptionHelp, 3> kLossOptionHelp{{
    {"loss", "squared", "or huber, cauchy: a report's loss (DESIGN D6)"},
    {"loss_scale", "3", "the robust loss's scale c, in sigmas of a report's whitened residual",
     "loss=huber"},
    {"gate_sigma", "5",
     "with a robust loss: after a first fit, drop and count reports beyond it (0: no gate)",
     "loss=huber"},
}};

/// An estimator's own option lines followed by the loss's.
template <std::size_t N>
constexpr std::array<OptionHelp, N + kLossOptionHelp.size()> with_loss_options(
    const OptionHelp (&own)[N]) {
  std::array<OptionHelp, N + kLossOptionHelp.size()> all{};
  for (std::size_t i = 0; i < N; ++i) all[i] = own[i];
  for (std::size_t i = 0; i < kLossOptionHelp.size(); ++i) all[N + i] = kLossOptionHelp[i];
  return all;
}

}  // namespace biasreg::est
