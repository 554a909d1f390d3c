// A recorded flight path as a target's truth (docs/DESIGN.md T6): a natural
// cubic spline of its ECEF position in time through the recorded fixes, so
// position and velocity are smooth (the velocity continuous, the
// acceleration continuous and piecewise linear) and the path passes through
// every fix.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "model/earth.hpp"

namespace biasreg::model {

class ReplayTrack {
 public:
  struct Fix {
    double time_s;  ///< run time (the trace's time less its offset)
    Geodetic point;
  };
  /// Throws std::invalid_argument for fewer than two fixes or times that do
  /// not increase.
  explicit ReplayTrack(const std::vector<Fix>& fixes);
  double start_s() const { return t_.front(); }
  double end_s() const { return t_.back(); }
  std::size_t fixes() const { return t_.size(); }
  /// ECEF position and velocity at run time t in [start_s, end_s] (clamped
  /// to it outside).
  void state(double time_s, Eigen::Vector3d& position_m, Eigen::Vector3d& velocity_mps) const;

 private:
  std::vector<double> t_;
  std::vector<Eigen::Vector3d> p_, second_;  ///< positions, second derivatives at the fixes
  double index_rate_ = 0.0;  ///< fixes per second on average
};

}  // namespace biasreg::model
