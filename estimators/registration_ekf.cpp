// DESIGN G7.
#include "estimators/registration_ekf.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "estimators/goodness_of_fit.hpp"
#include "model/radar_model.hpp"

namespace biasreg::est {
namespace {

// The states one radar update touches: a target's p and v, its radar's biases.
constexpr int kMaxSub = 4 + model::kBiasKinds;
using SubMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxSub, kMaxSub>;
using SubVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxSub, 1>;

}  // namespace

RegistrationEkf::RegistrationEkf(const model::RegistrationSetup& setup,
                                 const RegistrationEkfOptions& options)
    : setup_(setup), layout_(setup_), sensors_(setup_), options_(options) {
  const int targets = static_cast<int>(setup_.targets.size());
  bias_offset_ = 4 * targets;
  const int n = bias_offset_ + layout_.bias_count();
  x_.setZero(n);
  P_.setZero(n, n);
  PHt_.setZero(n, 2);
  K_.setZero(n, 2);
  stage_.assign(static_cast<std::size_t>(targets), 0);
  referenced_.assign(static_cast<std::size_t>(targets), false);
  for (const model::ReferenceSetup& reference : setup_.references) {
    for (int j : reference.targets) referenced_[static_cast<std::size_t>(j)] = true;
  }
  first_.resize(static_cast<std::size_t>(targets));
  result_.x.setZero(layout_.bias_count());
  result_.bias_covariance.setZero(layout_.bias_count(), layout_.bias_count());
  reset();
}

void RegistrationEkf::reset() {
  x_.setZero();
  P_.setZero();
  for (int i = 0; i < layout_.bias_count(); ++i) {
    const double s =
        options_
            .prior_bias_sigma[static_cast<int>(layout_.biases()[static_cast<std::size_t>(i)].kind)];
    P_(bias_state(i), bias_state(i)) = s * s;
  }
  std::fill(stage_.begin(), stage_.end(), 0);
  started_ = false;
  biased_updates_ = 0;
  innovation_cost_ = 0.0;
  innovation_dof_ = 0.0;
  time_s_ = 0.0;
}

model::RadarBiases RegistrationEkf::sensor_biases(int sensor) const {
  const int radar = setup_.radar_of(sensor);
  if (radar < 0) return model::RadarBiases::Zero();
  model::RadarBiases b = setup_.radars[static_cast<std::size_t>(radar)].biases;
  for (int k = 0; k < model::kBiasKinds; ++k) {
    const int i = layout_.bias_index(radar, static_cast<model::BiasKind>(k));
    if (i >= 0) b[k] = x_[bias_state(i)];
  }
  return b;
}

Eigen::Matrix2d RegistrationEkf::noise(const model::Report& report) const {
  const model::SensorModel& sensor = sensors_[report.sensor];
  assert(sensor.dimension() == 2);  // the filter's updates are 2-row
  return Eigen::Vector2d(sensor.noise().variance()).asDiagonal();
}

void RegistrationEkf::predict_to(double time_s) {
  if (!started_) {
    time_s_ = time_s;
    started_ = true;
    return;
  }
  const double dt = time_s - time_s_;
  if (!(dt > 0.0)) return;
  time_s_ = time_s;
  const double q = options_.accel_sigma_mps2 * options_.accel_sigma_mps2;
  for (int j = 0; j < static_cast<int>(stage_.size()); ++j) {
    if (stage_[static_cast<std::size_t>(j)] != 2 ||
        setup_.targets[static_cast<std::size_t>(j)].kind == model::MotionKind::stationary) {
      continue;
    }
    const int o = target_offset(j);
    // x <- F x, P <- F P F' + Q with F = [I dt I; 0 I] on the target's block.
    x_.segment<2>(o) += dt * x_.segment<2>(o + 2);
    P_.middleRows<2>(o) += dt * P_.middleRows<2>(o + 2);
    P_.middleCols<2>(o) += dt * P_.middleCols<2>(o + 2);
    const double dt2 = dt * dt;
    for (int axis = 0; axis < 2; ++axis) {
      P_(o + axis, o + axis) += q * dt2 * dt2 / 4.0;
      P_(o + axis, o + 2 + axis) += q * dt2 * dt / 2.0;
      P_(o + 2 + axis, o + axis) += q * dt2 * dt / 2.0;
      P_(o + 2 + axis, o + 2 + axis) += q * dt2;
    }
  }
}

void RegistrationEkf::add(const model::Report& report) {
  predict_to(report.time_s);
  const std::size_t j = static_cast<std::size_t>(report.target);
  if (stage_[j] == 2) {
    update(report);
    return;
  }
  // A target a reference reports enters from the reference's fixes (linear);
  // its biased reports before that are not used.
  if (sensors_[report.sensor].has_biases() && referenced_[j]) return;
  const bool stationary = setup_.targets[j].kind == model::MotionKind::stationary;
  if (stage_[j] == 0 && !stationary) {
    first_[j] = report;
    stage_[j] = 1;
    return;
  }
  // The second point from the same sensor, so that its biases mostly cancel
  // in the velocity.
  if (stage_[j] == 1 && first_[j].sensor != report.sensor) return;
  initialize(report.target, stage_[j] == 1 ? first_[j] : report, report);
}

// The map from two reports (or one, for a stationary target) and the biases
// to the target's (p, v) at the second report's stamp; its Jacobians by
// central differences.
void RegistrationEkf::initialize(int target, const model::Report& first,
                                 const model::Report& second) {
  const bool stationary =
      setup_.targets[static_cast<std::size_t>(target)].kind == model::MotionKind::stationary;
  // Inputs: z1 (2), z2 (2), then the bias states the reports depend on.
  // Two reports' radars' estimated biases at most.
  int bias_states[2 * model::kBiasKinds] = {}, m = 0;
  for (const model::Report* r : {&first, &second}) {
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int i = layout_.sensor_bias_index(r->sensor, static_cast<model::BiasKind>(k));
      if (i >= 0 && std::find(bias_states, bias_states + m, bias_state(i)) == bias_states + m) {
        bias_states[m++] = bias_state(i);
      }
    }
  }
  auto position_at = [&](const model::Report& r, const model::Measurement& z, double& time_s,
                         double& tau) {
    const model::SensorModel& sensor = sensors_[r.sensor];
    const model::RadarBiases b = sensor_biases(r.sensor);
    tau = b[static_cast<int>(model::BiasKind::time_bias)];
    time_s = sensor.measured_time(r.time_s, b);
    return sensor.locate(z, b);
  };
  model::Measurement z1 = first.value, z2 = second.value;
  auto map = [&](Eigen::Vector4d& out) {
    double t1, tau1, t2, tau2;
    const Eigen::Vector2d g1 = position_at(first, z1, t1, tau1);
    const Eigen::Vector2d g2 = position_at(second, z2, t2, tau2);
    if (stationary) {
      out << g2, 0.0, 0.0;
      return true;
    }
    const double dt = t2 - t1;
    if (!(std::abs(dt) > 1e-6)) return false;
    const Eigen::Vector2d v = (g2 - g1) / dt;
    out << g2 + v * tau2, v;
    return true;
  };
  Eigen::Vector4d state;
  if (!map(state)) return;  // no later measured time yet: wait for another report
  // Steps: a thousandth of each input's sigma.
  Eigen::Matrix4d J_z = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 2 * model::kBiasKinds> J_b =
      Eigen::Matrix<double, 4, 2 * model::kBiasKinds>::Zero();
  const Eigen::Matrix2d R1 = noise(first), R2 = noise(second);
  const Eigen::Vector4d z_step(1e-3 * std::sqrt(R1(0, 0)), 1e-3 * std::sqrt(R1(1, 1)),
                               1e-3 * std::sqrt(R2(0, 0)), 1e-3 * std::sqrt(R2(1, 1)));
  Eigen::Vector4d plus, minus;
  for (int k = 0; k < 4; ++k) {
    model::Measurement& z = k < 2 ? z1 : z2;
    const double saved = z[k % 2];
    z[k % 2] = saved + z_step[k];
    map(plus);
    z[k % 2] = saved - z_step[k];
    map(minus);
    z[k % 2] = saved;
    J_z.col(k) = (plus - minus) / (2.0 * z_step[k]);
  }
  for (int c = 0; c < m; ++c) {
    const int s = bias_states[c];
    const double saved = x_[s], step = 1e-3 * std::sqrt(P_(s, s)) + 1e-12;
    x_[s] = saved + step;
    map(plus);
    x_[s] = saved - step;
    map(minus);
    x_[s] = saved;
    J_b.col(c) = (plus - minus) / (2.0 * step);
  }
  if (stage_[static_cast<std::size_t>(target)] == 0) J_z.rightCols<2>() += J_z.leftCols<2>();
  // The new block's covariance and its cross-covariance with every state,
  // through the biases: P_tx = J_b P_bx.
  const int o = target_offset(target);
  Eigen::Matrix4d R = Eigen::Matrix4d::Zero();
  R.topLeftCorner<2, 2>() =
      stage_[static_cast<std::size_t>(target)] == 0 ? Eigen::Matrix2d::Zero() : R1;
  R.bottomRightCorner<2, 2>() = R2;
  Eigen::Matrix4d block = J_z * R * J_z.transpose();
  for (int a = 0; a < m; ++a) {
    for (int b = 0; b < m; ++b) {
      block.noalias() += J_b.col(a) * P_(bias_states[a], bias_states[b]) * J_b.col(b).transpose();
    }
  }
  for (int col = 0; col < P_.cols(); ++col) {
    Eigen::Vector4d cross = Eigen::Vector4d::Zero();
    for (int a = 0; a < m; ++a) cross += J_b.col(a) * P_(bias_states[a], col);
    P_.block<4, 1>(o, col) = cross;
    P_.block<1, 4>(col, o) = cross.transpose();
  }
  P_.block<4, 4>(o, o) = 0.5 * (block + block.transpose());
  x_.segment<4>(o) = state;
  stage_[static_cast<std::size_t>(target)] = 2;
}

void RegistrationEkf::update(const model::Report& report) {
  const model::SensorModel& sensor = sensors_[report.sensor];
  const model::DiagonalNoise& noise_model = sensor.noise();
  if (sensor.has_biases()) ++biased_updates_;
  const int o = target_offset(report.target);
  const bool moving =
      setup_.targets[static_cast<std::size_t>(report.target)].kind != model::MotionKind::stationary;
  const model::RadarBiases b = sensor_biases(report.sensor);
  const int tau = static_cast<int>(model::BiasKind::time_bias);
  // The states the report depends on, and d z / d those.
  count_ = 0;
  int bias_kind[model::kBiasKinds], biases = 0;
  for (int k = 0; k < (moving ? 4 : 2); ++k) index_[count_++] = o + k;
  for (int k = 0; k < model::kBiasKinds; ++k) {
    const int i = layout_.sensor_bias_index(report.sensor, static_cast<model::BiasKind>(k));
    if (i >= 0) {
      bias_kind[biases++] = k;
      index_[count_++] = bias_state(i);
    }
  }
  const Eigen::Matrix2d R = noise(report);
  auto measure = [&](const Eigen::Vector2d& p, const Eigen::Vector2d& v,
                     const model::RadarBiases& biases_now) {
    return Eigen::Vector2d(sensor.measure(p - v * biases_now[tau], v, biases_now));
  };
  Eigen::Vector2d innovation;
  Eigen::Matrix2d S = R;
  // Unscented: sigma points of the sub-state s (alpha 1, beta 2, kappa 0),
  // from the Cholesky factor of its covariance scaled to unit diagonal, so
  // states known to metres and biases known to kilometres factorise together.
  if (options_.unscented) {
    const int m = count_;
    SubVector s(m), scale = SubVector::Ones(m);
    SubMatrix C(m, m);
    bool usable = true;
    for (int a = 0; a < m; ++a) {
      s[a] = x_[index_[a]];
      const double variance = P_(index_[a], index_[a]);
      usable = usable && variance > 0.0 && std::isfinite(variance);
      if (usable) scale[a] = std::sqrt(variance);
    }
    for (int a = 0; a < m && usable; ++a) {
      for (int c = 0; c < m; ++c) C(a, c) = P_(index_[a], index_[c]) / (scale[a] * scale[c]);
    }
    const Eigen::LLT<SubMatrix> llt(C);
    usable = usable && llt.info() == Eigen::Success;
    if (usable) {
      const SubMatrix L = scale.asDiagonal() * SubMatrix(llt.matrixL()) * std::sqrt(m);
      auto at_point = [&](const SubVector& chi) {
        Eigen::Vector2d p = chi.head<2>(), v = Eigen::Vector2d::Zero();
        if (moving) v = chi.segment<2>(2);
        model::RadarBiases bb = b;
        for (int a = 0; a < biases; ++a) bb[bias_kind[a]] = chi[(moving ? 4 : 2) + a];
        return measure(p, v, bb);
      };
      const Eigen::Vector2d centre = at_point(s);
      const double w = 1.0 / (2.0 * m);
      Eigen::Vector2d z_mean = Eigen::Vector2d::Zero();
      Eigen::Matrix<double, 2, 2 * kMaxSub + 1> Z;
      Eigen::Matrix<double, kMaxSub, 2 * kMaxSub + 1> D;  // chi - s
      for (int i = 0; i < 2 * m + 1; ++i) {
        SubVector delta = SubVector::Zero(m);
        if (i > 0) delta = (i <= m ? 1.0 : -1.0) * L.col((i - 1) % m);
        const Eigen::Vector2d zi = at_point(s + delta);
        for (int r = 0; r < 2; ++r) {  // angles about the centre point's
          Z(r, i) = noise_model.wraps(r) ? centre[r] + model::wrap_angle(zi[r] - centre[r]) : zi[r];
        }
        D.col(i).head(m) = delta;
        if (i > 0) z_mean += w * Z.col(i);
      }
      Eigen::Matrix<double, kMaxSub, 2> Psz = Eigen::Matrix<double, kMaxSub, 2>::Zero();
      for (int i = 0; i < 2 * m + 1; ++i) {
        const double wc = i == 0 ? 2.0 : w;
        const Eigen::Vector2d dz = Z.col(i) - z_mean;
        S.noalias() += wc * dz * dz.transpose();
        Psz.topRows(m).noalias() += wc * D.col(i).head(m) * dz.transpose();
      }
      // Cross-covariance of every state with z through the sub-state:
      // P_xz = P_xs Pss^-1 Psz, Pss^-1 = D^-1 C^-1 D^-1.
      const SubMatrix G = scale.cwiseInverse().asDiagonal() *
                          llt.solve(SubMatrix(scale.cwiseInverse().asDiagonal() * Psz.topRows(m)));
      PHt_.setZero();
      for (int a = 0; a < m; ++a) PHt_.noalias() += P_.col(index_[a]) * G.row(a);
      innovation = noise_model.difference(report.value, z_mean);
      correct(innovation, S);
      return;
    }
    S = R;  // not factorisable: the extended update below
  }
  const Eigen::Vector2d p = x_.segment<2>(o), v = x_.segment<2>(o + 2);
  model::PositionJacobian J_h_p;
  model::BiasJacobian J_h_b;
  const model::Measurement h = sensor.measure(p - v * b[tau], v, b, &J_h_p, &J_h_b);
  H_.setZero();
  H_.leftCols<2>() = J_h_p.topRows<2>();
  int c = 2;
  if (moving) {
    H_.block<2, 2>(0, 2) = -b[tau] * J_h_p.topRows<2>();
    c = 4;
  }
  for (int a = 0; a < biases; ++a) H_.col(c + a) = J_h_b.col(bias_kind[a]).head<2>();
  innovation = noise_model.difference(report.value, h);
  PHt_.setZero();
  for (int a = 0; a < count_; ++a) PHt_.noalias() += P_.col(index_[a]) * H_.col(a).transpose();
  for (int a = 0; a < count_; ++a) {
    for (int c2 = 0; c2 < count_; ++c2) {
      S.noalias() += H_.col(a) * P_(index_[a], index_[c2]) * H_.col(c2).transpose();
    }
  }
  correct(innovation, S);
}

void RegistrationEkf::correct(const Eigen::Vector2d& innovation, const Eigen::Matrix2d& S) {
  const double det = S.determinant();
  if (!(det > 0.0) || !std::isfinite(det)) return;
  const Eigen::Matrix2d S_inverse = S.inverse();
  innovation_cost_ += innovation.dot(S_inverse * innovation);  // DESIGN G8
  innovation_dof_ += 2.0;
  K_.noalias() = PHt_ * S_inverse;
  x_.noalias() += K_ * innovation;
  P_.noalias() -= K_ * PHt_.transpose();
  // Keep P symmetric against rounding (P -= K S K' is symmetric in exact arithmetic).
  for (Eigen::Index c = 0; c < P_.cols(); ++c) {
    for (Eigen::Index r = c + 1; r < P_.rows(); ++r) {
      const double mean = 0.5 * (P_(r, c) + P_(c, r));
      P_(r, c) = P_(c, r) = mean;
    }
  }
}

const RegistrationEstimate& RegistrationEkf::estimate() {
  const int nb = layout_.bias_count();
  for (int i = 0; i < nb; ++i) {
    const bool bearing =
        layout_.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias;
    result_.x[i] = bearing ? model::wrap_angle(x_[bias_state(i)]) : x_[bias_state(i)];
  }
  result_.bias_covariance = P_.bottomRightCorner(nb, nb);
  result_.summary.iterations = 1;
  // A filter minimises no cost: its cost is the sum of its normalised
  // innovations squared, tested against their dimensions (DESIGN G8).
  result_.summary.final_cost = result_.summary.initial_cost = innovation_cost_;
  result_.summary.fit = fit_test(innovation_cost_, innovation_dof_);
  // No radar report used yet: the biases are still the prior.
  result_.summary.status = x_.allFinite() && P_.allFinite() && biased_updates_ > 0
                               ? judged(Status::converged, result_.summary.fit)
                               : Status::singular;
  return result_;
}

namespace {

class RegistrationEkfRunner final : public RegistrationRunner {
 public:
  RegistrationEkfRunner(const model::RegistrationSetup& setup,
                        const RegistrationEkfOptions& options)
      : filter_(setup, options) {}
  void reset() override {
    filter_.reset();
    consumed_ = 0;
  }
  const RegistrationEstimate& update(std::span<const model::Report> reports) override {
    for (; consumed_ < reports.size(); ++consumed_) filter_.add(reports[consumed_]);
    return filter_.estimate();
  }

 private:
  RegistrationEkf filter_;
  std::size_t consumed_ = 0;
};

}  // namespace

std::unique_ptr<RegistrationRunner> make_registration_ekf_runner(
    const model::RegistrationSetup& setup, const RegistrationEkfOptions& options) {
  return std::make_unique<RegistrationEkfRunner>(setup, options);
}

RegistrationEstimate estimate_registration_ekf(const model::RegistrationSetup& setup,
                                               std::span<const model::Report> reports,
                                               const RegistrationEkfOptions& options) {
  // Recorded reports come in any order: the filter takes them by stamp.
  const std::vector<model::Report> sorted = model::sorted_by_stamp(reports);
  RegistrationEkf filter(setup, options);
  for (const model::Report& r : sorted) filter.add(r);
  return filter.estimate();
}

}  // namespace biasreg::est
