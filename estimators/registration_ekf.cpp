// DESIGN G7.
#include "estimators/registration_ekf.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <optional>

#include "estimators/goodness_of_fit.hpp"
#include "model/radar_model.hpp"

namespace biasreg::est {
namespace {

// The states one radar update touches: a target's p and v, its radar's biases.
constexpr int kMaxSub = 6 + model::kBiasKinds;
// A target's p and v (4 or 6), and a state of the map from two reports.
constexpr int kMaxTargetStates = 6;
using TargetState = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxTargetStates, 1>;
using TargetBlock = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTargetStates,
                                  kMaxTargetStates>;
// The height of a target first seen without one (a PSR's plots), and its sigma.
constexpr double kUnseenHeight = model::kEnRouteHeight_m, kUnseenHeightSigma = 3000.0,
                 kUnseenClimbSigma = 15.0;
using SubMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxSub, kMaxSub>;
using SubVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxSub, 1>;

}  // namespace

RegistrationEkf::RegistrationEkf(const model::RegistrationSetup& setup,
                                 const RegistrationEkfOptions& options)
    : setup_(setup), layout_(setup_), sensors_(setup_), options_(options) {
  const int targets = static_cast<int>(setup_.targets.size());
  axes_ = setup_.world.earth ? 3 : 2;
  target_states_ = 2 * axes_;
  bias_offset_ = target_states_ * targets;
  const int n = bias_offset_ + layout_.bias_count();
  x_.setZero(n);
  P_.setZero(n, n);
  PHt_.setZero(n, 2);
  K_.setZero(n, 2);
  PHt3_.setZero(n, 3);
  K3_.setZero(n, 3);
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
  dropped_ = 0;
  innovations_ = 0;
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

template <int R>
Eigen::Matrix<double, R, R> RegistrationEkf::noise(const model::Report& report) const {
  const model::SensorModel& sensor = sensors_[report.sensor];
  assert(sensor.dimension() == R);
  return Eigen::Matrix<double, R, 1>(sensor.noise().variance()).asDiagonal();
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
    const int o = target_offset(j), a = axes_;
    // x <- F x, P <- F P F' + Q with F = [I dt I; 0 I] on the target's block.
    x_.segment(o, a) += dt * x_.segment(o + a, a);
    P_.middleRows(o, a) += dt * P_.middleRows(o + a, a);
    P_.middleCols(o, a) += dt * P_.middleCols(o + a, a);
    const double dt2 = dt * dt;
    for (int axis = 0; axis < a; ++axis) {
      P_(o + axis, o + axis) += q * dt2 * dt2 / 4.0;
      P_(o + axis, o + a + axis) += q * dt2 * dt / 2.0;
      P_(o + a + axis, o + axis) += q * dt2 * dt / 2.0;
      P_(o + a + axis, o + a + axis) += q * dt2;
    }
  }
}

void RegistrationEkf::add(const model::Report& report) {
  predict_to(report.time_s);
  const std::size_t j = static_cast<std::size_t>(report.target);
  if (stage_[j] == 2) {
    if (sensors_[report.sensor].dimension() == 2) {
      update<2>(report);
    } else {
      update<3>(report);
    }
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
  const bool same = stage_[static_cast<std::size_t>(target)] == 0;  // one report twice
  const int a = axes_, D = target_states_;
  // Inputs: z1, z2 (2 or 3 rows each), then the bias states the reports
  // depend on: two reports' radars' estimated biases at most.
  int bias_states[2 * model::kBiasKinds] = {}, m = 0;
  for (const model::Report* r : {&first, &second}) {
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int i = layout_.sensor_bias_index(r->sensor, static_cast<model::BiasKind>(k));
      if (i >= 0 && std::find(bias_states, bias_states + m, bias_state(i)) == bias_states + m) {
        bias_states[m++] = bias_state(i);
      }
    }
  }
  // A report's place at its measured time: on the earth its height too,
  // when the report gives one.
  bool height_seen = true;
  double unseen = kUnseenHeight;  // the height given a plot without one
  auto place_at = [&](const model::Report& r, const model::Measurement& z, double& time_s,
                      double& tau) {
    const model::SensorModel& sensor = sensors_[r.sensor];
    const model::RadarBiases b = sensor_biases(r.sensor);
    tau = b[static_cast<int>(model::BiasKind::time_bias)];
    time_s = sensor.measured_time(r.time_s, b);
    model::Place place;
    place << sensor.locate(z, b), 0.0;
    if (a == 3) {  // a PSR's plot at the unseen height, so the place is consistent
      const std::optional<double> height = sensor.located_height(z);
      height_seen = height_seen && height.has_value();
      place[2] = height.value_or(unseen);
      if (!height) place.head<2>() = sensor.locate_at_height(z, b, unseen);
    }
    return place;
  };
  model::Measurement z1 = first.value, z2 = second.value;
  const int d1 = static_cast<int>(z1.size()), d2 = static_cast<int>(z2.size());
  auto map = [&](TargetState& out) {
    double t1, tau1, t2, tau2;
    const model::Place g1 = place_at(first, z1, t1, tau1);
    const model::Place g2 = place_at(second, z2, t2, tau2);
    out.setZero(D);
    if (stationary) {
      out.head(a) = g2.head(a);
      return true;
    }
    const double dt = t2 - t1;
    if (!(std::abs(dt) > 1e-6)) return false;
    const model::Place v = (g2 - g1) / dt;
    out.head(a) = (g2 + v * tau2).head(a);
    out.segment(a, a) = v.head(a);
    return true;
  };
  TargetState state;
  if (!map(state)) return;  // no later measured time yet: wait for another report
  // Steps: a thousandth of each input's sigma.
  constexpr int kMaxInputs = 2 * model::kMaxMeasurement;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTargetStates, kMaxInputs> J_z(
      D, d1 + d2);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTargetStates,
                2 * model::kBiasKinds>
      J_b = Eigen::MatrixXd::Zero(D, Eigen::Index{2} * model::kBiasKinds);
  const model::Measurement var1 = sensors_[first.sensor].noise().variance();
  const model::Measurement var2 = sensors_[second.sensor].noise().variance();
  TargetState plus, minus;
  for (int k = 0; k < d1 + d2; ++k) {
    model::Measurement& z = k < d1 ? z1 : z2;
    const int row = k < d1 ? k : k - d1;
    const double step = 1e-3 * std::sqrt(k < d1 ? var1[row] : var2[row]);
    const double saved = z[row];
    z[row] = saved + step;
    map(plus);
    z[row] = saved - step;
    map(minus);
    z[row] = saved;
    J_z.col(k) = (plus - minus) / (2.0 * step);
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
  if (same) J_z.rightCols(d2) += J_z.leftCols(d1);
  // The new block's covariance and its cross-covariance with every state,
  // through the biases: P_tx = J_b P_bx.
  const int o = target_offset(target);
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxInputs, 1> R(d1 + d2);
  R << (same ? model::Measurement(model::Measurement::Zero(d1)) : var1), var2;
  TargetBlock block = J_z * R.asDiagonal() * J_z.transpose();
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < m; ++k) {
      block.noalias() += J_b.col(i) * P_(bias_states[i], bias_states[k]) * J_b.col(k).transpose();
    }
  }
  if (a == 3 && !height_seen) {
    // A height no report gave: its prior through the map (the plot's ground
    // point moves with it), and a climb prior.
    unseen = kUnseenHeight + 1.0;
    map(plus);
    unseen = kUnseenHeight - 1.0;
    map(minus);
    unseen = kUnseenHeight;
    const TargetState column = (plus - minus) / 2.0;
    block.noalias() += (kUnseenHeightSigma * kUnseenHeightSigma) * column * column.transpose();
    if (!stationary) block(5, 5) += kUnseenClimbSigma * kUnseenClimbSigma;
  }
  for (int col = 0; col < P_.cols(); ++col) {
    TargetState cross = TargetState::Zero(D);
    for (int i = 0; i < m; ++i) cross += J_b.col(i) * P_(bias_states[i], col);
    P_.block(o, col, D, 1) = cross;
    P_.block(col, o, 1, D) = cross.transpose();
  }
  P_.block(o, o, D, D) = 0.5 * (block + block.transpose());
  x_.segment(o, D) = state;
  stage_[static_cast<std::size_t>(target)] = 2;
}

template <int R>
void RegistrationEkf::update(const model::Report& report) {
  using Vector = Eigen::Matrix<double, R, 1>;
  using Matrix = Eigen::Matrix<double, R, R>;
  const model::SensorModel& sensor = sensors_[report.sensor];
  const model::DiagonalNoise& noise_model = sensor.noise();
  if (sensor.has_biases()) ++biased_updates_;
  const int o = target_offset(report.target), a = axes_;
  const bool moving =
      setup_.targets[static_cast<std::size_t>(report.target)].kind != model::MotionKind::stationary;
  const model::RadarBiases b = sensor_biases(report.sensor);
  const int tau = static_cast<int>(model::BiasKind::time_bias);
  // The states the report depends on, and d z / d those.
  count_ = 0;
  int bias_kind[model::kBiasKinds], biases = 0;
  for (int k = 0; k < (moving ? 2 * a : a); ++k) index_[count_++] = o + k;
  for (int k = 0; k < model::kBiasKinds; ++k) {
    const int i = layout_.sensor_bias_index(report.sensor, static_cast<model::BiasKind>(k));
    if (i >= 0) {
      bias_kind[biases++] = k;
      index_[count_++] = bias_state(i);
    }
  }
  Eigen::MatrixXd& PHt = R == 2 ? PHt_ : PHt3_;
  Eigen::MatrixXd& K = R == 2 ? K_ : K3_;
  const Matrix noise_covariance = noise<R>(report);
  auto measure = [&](const model::Place& p, const model::Place& v,
                     const model::RadarBiases& biases_now) {
    return Vector(sensor.measure(p - v * biases_now[tau], v, biases_now));
  };
  // The target's place and rate (the plane's height 0).
  model::Place p = model::Place::Zero(), v = model::Place::Zero();
  p.head(a) = x_.segment(o, a);
  v.head(a) = x_.segment(o + a, a);
  Vector innovation;
  Matrix S = noise_covariance;
  // Unscented: sigma points of the sub-state s (alpha 1, beta 2, kappa 0),
  // from the Cholesky factor of its covariance scaled to unit diagonal, so
  // states known to metres and biases known to kilometres factorise together.
  if (options_.unscented) {
    const int m = count_;
    SubVector s(m), scale = SubVector::Ones(m);
    SubMatrix C(m, m);
    bool usable = true;
    for (int i = 0; i < m; ++i) {
      s[i] = x_[index_[i]];
      const double variance = P_(index_[i], index_[i]);
      usable = usable && variance > 0.0 && std::isfinite(variance);
      if (usable) scale[i] = std::sqrt(variance);
    }
    for (int i = 0; i < m && usable; ++i) {
      for (int c = 0; c < m; ++c) C(i, c) = P_(index_[i], index_[c]) / (scale[i] * scale[c]);
    }
    const Eigen::LLT<SubMatrix> llt(C);
    usable = usable && llt.info() == Eigen::Success;
    if (usable) {
      const SubMatrix L = scale.asDiagonal() * SubMatrix(llt.matrixL()) * std::sqrt(m);
      const int motion = moving ? 2 * a : a;
      auto at_point = [&](const SubVector& chi) {
        model::Place pp = model::Place::Zero(), vv = model::Place::Zero();
        pp.head(a) = chi.head(a);
        if (moving) vv.head(a) = chi.segment(a, a);
        model::RadarBiases bb = b;
        for (int i = 0; i < biases; ++i) bb[bias_kind[i]] = chi[motion + i];
        return measure(pp, vv, bb);
      };
      const Vector centre = at_point(s);
      const double w = 1.0 / (2.0 * m);
      Vector z_mean = Vector::Zero();
      Eigen::Matrix<double, R, 2 * kMaxSub + 1> Z;
      Eigen::Matrix<double, kMaxSub, 2 * kMaxSub + 1> D;  // chi - s
      for (int i = 0; i < 2 * m + 1; ++i) {
        SubVector delta = SubVector::Zero(m);
        if (i > 0) delta = (i <= m ? 1.0 : -1.0) * L.col((i - 1) % m);
        const Vector zi = at_point(s + delta);
        for (int r = 0; r < R; ++r) {  // angles about the centre point's
          Z(r, i) = noise_model.wraps(r) ? centre[r] + model::wrap_angle(zi[r] - centre[r]) : zi[r];
        }
        D.col(i).head(m) = delta;
        if (i > 0) z_mean += w * Z.col(i);
      }
      Eigen::Matrix<double, kMaxSub, R> Psz = Eigen::Matrix<double, kMaxSub, R>::Zero();
      for (int i = 0; i < 2 * m + 1; ++i) {
        const double wc = i == 0 ? 2.0 : w;
        const Vector dz = Z.col(i) - z_mean;
        S.noalias() += wc * dz * dz.transpose();
        Psz.topRows(m).noalias() += wc * D.col(i).head(m) * dz.transpose();
      }
      // Cross-covariance of every state with z through the sub-state:
      // P_xz = P_xs Pss^-1 Psz, Pss^-1 = D^-1 C^-1 D^-1.
      const Eigen::Matrix<double, Eigen::Dynamic, R, 0, kMaxSub, R> G =
          scale.cwiseInverse().asDiagonal() *
          llt.solve(SubMatrix(scale.cwiseInverse().asDiagonal() * Psz.topRows(m)));
      PHt.setZero();
      for (int i = 0; i < m; ++i) PHt.noalias() += P_.col(index_[i]) * G.row(i);
      innovation = noise_model.difference(report.value, z_mean);
      correct<R>(innovation, S, PHt, K);
      return;
    }
    S = noise_covariance;  // not factorisable: the extended update below
  }
  model::PositionJacobian J_h_p;
  model::BiasJacobian J_h_b;
  const model::Measurement h = sensor.measure(p - v * b[tau], v, b, &J_h_p, &J_h_b);
  Eigen::Matrix<double, R, kMaxTouched> H = Eigen::Matrix<double, R, kMaxTouched>::Zero();
  H.leftCols(a) = J_h_p.topLeftCorner(R, a);
  int c = a;
  if (moving) {
    H.middleCols(a, a) = -b[tau] * J_h_p.topLeftCorner(R, a);
    c = 2 * a;
  }
  for (int i = 0; i < biases; ++i) H.col(c + i) = J_h_b.col(bias_kind[i]).template head<R>();
  innovation = noise_model.difference(report.value, h);
  PHt.setZero();
  for (int i = 0; i < count_; ++i) PHt.noalias() += P_.col(index_[i]) * H.col(i).transpose();
  for (int i = 0; i < count_; ++i) {
    for (int c2 = 0; c2 < count_; ++c2) {
      S.noalias() += H.col(i) * P_(index_[i], index_[c2]) * H.col(c2).transpose();
    }
  }
  correct<R>(innovation, S, PHt, K);
}

template <int R>
void RegistrationEkf::correct(const Eigen::Matrix<double, R, 1>& innovation,
                              const Eigen::Matrix<double, R, R>& S, Eigen::MatrixXd& PHt,
                              Eigen::MatrixXd& K) {
  const double det = S.determinant();
  if (!(det > 0.0) || !std::isfinite(det)) return;
  const Eigen::Matrix<double, R, R> S_inverse = S.inverse();
  const double d2 = innovation.dot(S_inverse * innovation);
  ++innovations_;
  if (options_.loss.beyond_gate(d2)) {  // DESIGN D6
    ++dropped_;
    return;
  }
  innovation_cost_ += d2;  // DESIGN G8
  innovation_dof_ += R;
  K.noalias() = PHt * S_inverse;
  if (options_.loss.robust()) {
    const double w = options_.loss.weight(d2);
    x_.noalias() += (w * K) * innovation;
    P_.noalias() -= ((2.0 * w - w * w) * K) * PHt.transpose();
  } else {
    x_.noalias() += K * innovation;
    P_.noalias() -= K * PHt.transpose();
  }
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
  result_.summary.dropped = dropped_;
  result_.summary.status = x_.allFinite() && P_.allFinite() && biased_updates_ > 0
                               ? judged(Status::converged, result_.summary.fit)
                               : Status::singular;
  if (result_.summary.status == Status::converged &&
      !RobustLoss::plausible_drops(dropped_, static_cast<std::size_t>(innovations_))) {
    result_.summary.status = Status::poor_fit;
  }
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
  std::vector<model::Report> sorted;
  if (!model::in_stamp_order(reports)) sorted = model::sorted_by_stamp(reports);
  RegistrationEkf filter(setup, options);
  for (const model::Report& r : sorted.empty() ? reports : sorted) filter.add(r);
  return filter.estimate();
}

}  // namespace biasreg::est
