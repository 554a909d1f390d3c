// DESIGN S1 and the motion parameters of DESIGN 8.
#include "model/motion_model.hpp"

#include <cmath>

namespace biasreg::model {
namespace {

constexpr std::array<std::string_view, 2> kStationaryNames{"x_m", "y_m"};
constexpr std::array<std::string_view, 4> kVelocityNames{"x_m", "y_m", "vx_mps", "vy_mps"};
constexpr std::array<std::string_view, 5> kTurnNames{"x_m", "y_m", "speed_mps", "heading_rad",
                                                     "turn_rate_radps"};
constexpr std::array<std::string_view, 2> kVerticalNames{"height_m", "climb_mps"};

Eigen::Vector2d unit(double a) { return {std::cos(a), std::sin(a)}; }
Eigen::Vector2d unit_normal(double a) { return {-std::sin(a), std::cos(a)}; }

// S(x) = sin(x)/x and S'(x) = (x cos x - sin x) / x^2, by series where the
// closed forms cancel (|x| < 1e-3: the next terms are below 1e-19).
double sinc(double x) {
  if (std::abs(x) < 1e-3) {
    const double x2 = x * x;
    return 1.0 - x2 / 6.0 * (1.0 - x2 / 20.0);
  }
  return std::sin(x) / x;
}
double sinc_derivative(double x) {
  if (std::abs(x) < 1e-3) {
    const double x2 = x * x;
    return -x / 3.0 * (1.0 - x2 / 10.0);
  }
  return (x * std::cos(x) - std::sin(x)) / (x * x);
}

}  // namespace

bool parse_motion_kind(std::string_view name, MotionKind& kind) {
  if (name == "stationary") {
    kind = MotionKind::stationary;
  } else if (name == "constant-velocity") {
    kind = MotionKind::constant_velocity;
  } else if (name == "constant-turn") {
    kind = MotionKind::constant_turn;
  } else {
    return false;
  }
  return true;
}

std::string_view to_string(MotionKind kind) {
  switch (kind) {
    case MotionKind::stationary:
      return "stationary";
    case MotionKind::constant_velocity:
      return "constant-velocity";
    case MotionKind::constant_turn:
      return "constant-turn";
  }
  return "unknown";
}

int parameter_count(MotionKind kind) { return static_cast<int>(parameter_names(kind).size()); }

std::span<const std::string_view> parameter_names(MotionKind kind) {
  switch (kind) {
    case MotionKind::stationary:
      return kStationaryNames;
    case MotionKind::constant_velocity:
      return kVelocityNames;
    case MotionKind::constant_turn:
      return kTurnNames;
  }
  return {};
}

int vertical_parameter_count(MotionKind kind) {
  return kind == MotionKind::stationary ? 1 : 2;
}

std::span<const std::string_view> vertical_parameter_names(MotionKind kind) {
  return std::span<const std::string_view>(kVerticalNames)
      .first(static_cast<std::size_t>(vertical_parameter_count(kind)));
}

Eigen::Vector2d motion_position(MotionKind kind, const MotionParameters& theta, double time_s) {
  Eigen::Vector2d p0(theta[0], theta[1]);
  switch (kind) {
    case MotionKind::stationary:
      return p0;
    case MotionKind::constant_velocity:
      return p0 + Eigen::Vector2d(theta[2], theta[3]) * time_s;
    case MotionKind::constant_turn: {
      const double speed = theta[2], h0 = theta[3], w = theta[4];
      // DESIGN S1: w = 0 is CV (and below 1e-300 rad/s, 2 v / w would overflow).
      if (std::abs(w) < 1e-300) return p0 + speed * time_s * unit(h0);
      // DESIGN S1 with sin a - sin b = 2 cos((a+b)/2) sin((a-b)/2): the chord.
      const double half_turn = 0.5 * w * time_s;
      const double chord = 2.0 * speed / w * std::sin(half_turn);
      return p0 + chord * unit(h0 + half_turn);
    }
  }
  return p0;
}

MotionState evaluate_motion(MotionKind kind, const MotionParameters& theta, double time_s,
                            bool with_jacobian) {
  MotionState s;
  s.position_m = motion_position(kind, theta, time_s);
  s.J_p_theta.setZero();
  if (with_jacobian) s.J_p_theta.leftCols<2>().setIdentity();
  switch (kind) {
    case MotionKind::stationary:
      s.velocity_mps.setZero();
      break;
    case MotionKind::constant_velocity:
      s.velocity_mps = Eigen::Vector2d(theta[2], theta[3]);
      if (with_jacobian) s.J_p_theta.middleCols<2>(2) = time_s * Eigen::Matrix2d::Identity();
      break;
    case MotionKind::constant_turn: {
      const double speed = theta[2], h0 = theta[3], w = theta[4];
      s.velocity_mps = speed * unit(h0 + w * time_s);
      if (with_jacobian) {
        const double half_turn = 0.5 * w * time_s;
        const Eigen::Vector2d along = unit(h0 + half_turn), across = unit_normal(h0 + half_turn);
        const double chord_per_speed = time_s * sinc(half_turn);  // |p - p0| / v
        s.J_p_theta.col(2) = chord_per_speed * along;
        s.J_p_theta.col(3) = speed * chord_per_speed * across;
        // d/dw of v t S(half) u(h0 + half), d half / d w = t / 2.
        s.J_p_theta.col(4) = speed * time_s * 0.5 * time_s *
                             (sinc_derivative(half_turn) * along + sinc(half_turn) * across);
      }
      break;
    }
  }
  return s;
}

}  // namespace biasreg::model
