// Target motion as a parameter vector: position, velocity and the Jacobian of
// the position with respect to the parameters at any time.  DESIGN S1, G1-G3
// ("motion parameters at t = 0"):
//   stationary         theta = (x, y)
//   constant-velocity  theta = (x0, y0, vx, vy)
//   constant-turn      theta = (x0, y0, speed, heading0, turn rate)
// The simulator, trajectory ML and the bound all evaluate targets here.
//
// Constant turn in chord form: with half = w t / 2,
//   p(t) = p0 + v t S(half) u(h0 + half),   S(x) = sin(x) / x,
// which is S1 rewritten so that w -> 0 is continuous with straight-line motion
// and a tiny turn rate loses nothing to cancellation.
#pragma once

#include <Eigen/Core>
#include <array>
#include <span>
#include <string_view>

namespace biasreg::model {

enum class MotionKind { stationary, constant_velocity, constant_turn };

/// Parses "stationary", "constant-velocity", "constant-turn"; false if unknown.
bool parse_motion_kind(std::string_view name, MotionKind& kind);
std::string_view to_string(MotionKind kind);

/// S1's parameters of a horizontal track: at most 5 (constant turn).
inline constexpr int kMaxPlaneParameters = 5;
/// A target's parameters: its horizontal track's, then on the earth its
/// height and climb (DESIGN A2): at most 7.
inline constexpr int kMaxMotionParameters = kMaxPlaneParameters + 2;
using MotionParameters = Eigen::Matrix<double, kMaxMotionParameters, 1>;  ///< first n used

/// Number of parameters of a motion kind (2, 4, 5).
int parameter_count(MotionKind kind);
/// Their names, e.g. "x_m", "heading_rad".
std::span<const std::string_view> parameter_names(MotionKind kind);
/// On the earth (DESIGN A2) the parameters after the track's: a stationary
/// target's height (1), a moving one's height at t = 0 and climb (2).
int vertical_parameter_count(MotionKind kind);
/// Their names: "height_m", then "climb_mps".
std::span<const std::string_view> vertical_parameter_names(MotionKind kind);
/// The height given a target no report gives one (a PSR's plots alone):
/// en-route traffic's, a start for the solves, not a measurement (DESIGN A5,
/// docs/DESIGN.md 9 "Starts" and "The EKF").
inline constexpr double kEnRouteHeight_m = 9000.0;

struct MotionState {
  Eigen::Vector2d position_m;
  Eigen::Vector2d velocity_mps;
  /// d position / d theta; columns past parameter_count(kind) are zero.
  Eigen::Matrix<double, 2, kMaxPlaneParameters> J_p_theta;
};

/// Position, velocity and (when `with_jacobian`) d p / d theta at time t.
MotionState evaluate_motion(MotionKind kind, const MotionParameters& theta, double time_s,
                            bool with_jacobian = true);

/// Position alone (the simulator's truth).
Eigen::Vector2d motion_position(MotionKind kind, const MotionParameters& theta, double time_s);

}  // namespace biasreg::model
