// DESIGN G6.
#include "estimators/polar_regression.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "estimators/goodness_of_fit.hpp"
#include "model/angles.hpp"

namespace biasreg::est {

namespace {

int track_degree(model::MotionKind kind) {
  switch (kind) {
    case model::MotionKind::stationary:
      return 0;
    case model::MotionKind::constant_velocity:
      return 1;
    case model::MotionKind::constant_turn:
      return 2;
  }
  return 1;
}

}  // namespace

std::string polar_regression_unsupported(const model::RegistrationSetup& setup) {
  bool any_reference = false;
  for (const model::ReferenceSetup& reference : setup.references) {
    any_reference = any_reference || !reference.targets.empty();
  }
  if (any_reference || setup.targets.empty()) return {};
  for (const model::RadarSetup& radar : setup.radars) {
    for (bool estimated : radar.estimated) {
      if (estimated) {
        return "radar '" + radar.name +
               "' sees no target that a reference reports (polar-regression fits the "
               "radar's reports against a reference track)";
      }
    }
  }
  return {};
}

PolarRegression::PolarRegression(const model::RegistrationSetup& setup, std::size_t reports)
    : setup_(setup),
      layout_(setup_),
      fixes_(setup_.targets.size()),
      referenced_(setup_.targets.size(), false),
      pending_(setup_.radars.size() * setup_.targets.size()),
      normal_(setup_.radars.size()),
      rhs_(setup_.radars.size()),
      yy_(setup_.radars.size()),
      used_(setup_.radars.size()),
      radar_noise_(setup_.radars.size()),
      blocks_(setup_.radars.size()),
      shares_(setup_.targets.size()) {
  for (const model::ReferenceSetup& reference : setup_.references) {
    for (int j : reference.targets) referenced_[static_cast<std::size_t>(j)] = true;
  }
  for (auto& f : fixes_) f.reserve(reports);
  bias_count_ = layout_.bias_count();
  share_stride_ = 4 * static_cast<std::size_t>(bias_count_);
  for (std::size_t i = 0; i < blocks_.size(); ++i) {
    RadarBlock& block = blocks_[i];
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int at = layout_.bias_index(static_cast<int>(i), static_cast<model::BiasKind>(k));
      if (at < 0) continue;
      if (block.count == 0) block.offset = at;
      block.kind[block.count++] = k;
    }
  }
  const Eigen::Index n = bias_count_;
  share_xx_.setZero(n, n);
  share_xy_.setZero(n, n);
  share_yy_.setZero(n, n);
  xc_.setZero(n, 2);
  xd_.setZero(n, 2);
  yc_.setZero(n, 2);
  yd_.setZero(n, 2);
  inverse_normal_.setZero(n, n);
  middle_.setZero(n, n);
  work_.setZero(n, n);
  tau_.setZero(n);
  for (Pending& p : pending_) p.reports.reserve(reports);
  result_.x.setZero(layout_.bias_count());
  result_.bias_covariance.setZero(layout_.bias_count(), layout_.bias_count());
  reset();
}

void PolarRegression::reset() {
  for (auto& f : fixes_) f.clear();
  for (auto& s : shares_) s.clear();
  share_xx_.setZero();
  share_xy_.setZero();
  share_yy_.setZero();
  for (Pending& p : pending_) {
    p.reports.clear();
    p.next = p.left = 0;
  }
  for (std::size_t i = 0; i < normal_.size(); ++i) {
    normal_[i].setZero();
    rhs_[i].setZero();
    radar_noise_[i].setZero();
    yy_[i] = 0.0;
    used_[i] = 0;
  }
}

void PolarRegression::add(const model::Report& report) {
  const std::size_t j = static_cast<std::size_t>(report.target);
  if (!referenced_[j]) return;
  if (report.from_radar) {
    pending_[static_cast<std::size_t>(report.sensor) * setup_.targets.size() + j].reports.push_back(
        report);
    drain(report.sensor, report.target);
    return;
  }
  const double sigma = setup_.references[static_cast<std::size_t>(report.sensor)].sigma_m;
  fixes_[j].push_back({report.time_s, report.value, 1.0 / (sigma * sigma)});
  shares_[j].resize(shares_[j].size() + share_stride_, 0.0);
  for (int i = 0; i < static_cast<int>(setup_.radars.size()); ++i) drain(i, report.target);
}

// Uses the radar's reports of the target whose window is complete, in stamp order.
void PolarRegression::drain(int radar, int target) {
  Pending& p = pending_[static_cast<std::size_t>(radar) * setup_.targets.size() +
                        static_cast<std::size_t>(target)];
  const std::vector<Fix>& fixes = fixes_[static_cast<std::size_t>(target)];
  const double half = 0.5 * setup_.radars[static_cast<std::size_t>(radar)].scan_period_s;
  while (p.next < p.reports.size()) {
    const model::Report& r = p.reports[p.next];
    if (fixes.empty() || !(fixes.back().time_s > r.time_s + half)) return;  // window open
    if (fixes.front().time_s <= r.time_s) use(radar, r, p);  // else: no fix before it, never
    ++p.next;
  }
}

// The weighted least-squares polynomial p(s) = sum_n b_n (s - t)^n of
// `degree` through fixes lo..hi: its value and slope at t are p_g = sum_f
// c_f p_f and v_g = sum_f d_f p_f, with (c_f, d_f) = w_f (rows 0, 1 of
// P^-1) phi(t_f - t), P = sum_f w_f phi phi', phi(s) = (1, s, s^2).
PolarRegression::LocalTrack PolarRegression::fit_track(const std::vector<Fix>& fixes,
                                                       std::size_t lo, std::size_t hi, double t,
                                                       int degree) {
  LocalTrack track;
  track.lo = lo;
  track.hi = hi;
  track.time_s = t;
  const int n = degree + 1;
  Eigen::Matrix3d design = Eigen::Matrix3d::Zero();
  for (std::size_t k = lo; k <= hi; ++k) {
    const Eigen::Vector3d phi = LocalTrack::powers(fixes[k].time_s - t);
    design.noalias() += fixes[k].weight * phi * phi.transpose();
  }
  // Fixed-size inverses (the normal matrix of up to three coefficients).
  Eigen::Matrix3d inverse = Eigen::Matrix3d::Zero();
  if (n == 1) inverse(0, 0) = 1.0 / design(0, 0);
  if (n == 2) inverse.topLeftCorner<2, 2>() = design.topLeftCorner<2, 2>().inverse();
  if (n == 3) inverse = design.inverse();
  track.to_track = inverse.topRows<2>();
  track.position_m.setZero();
  track.velocity_mps.setZero();
  for (std::size_t k = lo; k <= hi; ++k) {
    track.position_m += track.position_coefficient(fixes[k]) * fixes[k].position_m;
    track.velocity_mps += track.velocity_coefficient(fixes[k]) * fixes[k].position_m;
  }
  track.variance = inverse(0, 0);
  return track;
}

void PolarRegression::use(int radar, const model::Report& report, Pending& pending) {
  const std::vector<Fix>& fixes = fixes_[static_cast<std::size_t>(report.target)];
  const model::RadarSetup& r = setup_.radars[static_cast<std::size_t>(radar)];
  const double t = report.time_s, half = 0.5 * r.scan_period_s;
  // i0: the last fix at or before t; the fit spans [t - T/2, t + T/2] and at
  // least i0 and i0 + 1 (which exists: a fix later than t + T/2 does).
  while (pending.left + 1 < fixes.size() && fixes[pending.left + 1].time_s <= t) ++pending.left;
  const std::size_t i0 = pending.left;
  std::size_t lo = i0, hi = i0 + 1;
  while (lo > 0 && fixes[lo - 1].time_s >= t - half) --lo;
  while (hi + 1 < fixes.size() && fixes[hi + 1].time_s <= t + half) ++hi;
  // A stationary target's track is a constant, a straight one's a line, a
  // turning one's a parabola (the line's error there, a/2 times the window's
  // spread of times squared, is a bias shared by all its stamps).
  const int degree = track_degree(setup_.targets[static_cast<std::size_t>(report.target)].kind);
  if (static_cast<int>(hi - lo) < degree) {
    if (lo > 0) --lo;
    if (static_cast<int>(hi - lo) < degree && hi + 1 < fixes.size()) ++hi;
    if (static_cast<int>(hi - lo) < degree) return;  // the start of the reference track
  }
  const LocalTrack track = fit_track(fixes, lo, hi, t, degree);
  const Eigen::Vector2d& p_g = track.position_m;
  const Eigen::Vector2d& v_g = track.velocity_mps;
  // The reference in the radar's polar frame.
  const Eigen::Vector2d q = p_g - r.site_m;
  const double r_g = q.norm(), th_g = std::atan2(q.y(), q.x());
  const Eigen::Vector2d u = q / r_g, u_perp(-u.y(), u.x());
  const double rdot = u.dot(v_g), thdot = u_perp.dot(v_g) / r_g;
  // Rows of the linearised model over (dr, dth, g, tau); known biases to the left.
  Eigen::Vector4d a_range(1.0, 0.0, r_g, -rdot), a_bearing(0.0, 1.0, 0.0, -thdot);
  double y_range = report.value[0] - r_g;
  double y_bearing = model::wrap_angle(report.value[1] - th_g);
  for (int k = 0; k < model::kBiasKinds; ++k) {
    if (r.estimated[static_cast<std::size_t>(k)]) continue;
    y_range -= a_range[k] * r.biases[k];
    y_bearing -= a_bearing[k] * r.biases[k];
    a_range[k] = a_bearing[k] = 0.0;
  }
  const double s2_range = r.sigma_range_m * r.sigma_range_m;
  const double s2_bearing = r.sigma_bearing_rad * r.sigma_bearing_rad;
  const double w_range = 1.0 / (s2_range + track.variance);
  const double w_bearing = 1.0 / (s2_bearing + track.variance / (r_g * r_g));
  const std::size_t i = static_cast<std::size_t>(radar);
  normal_[i].noalias() += w_range * a_range * a_range.transpose();
  normal_[i].noalias() += w_bearing * a_bearing * a_bearing.transpose();
  rhs_[i] += w_range * y_range * a_range + w_bearing * y_bearing * a_bearing;
  yy_[i] += w_range * y_range * y_range + w_bearing * y_bearing * y_bearing;
  ++used_[i];
  // The radar's own noise, and the fixes' through the line: a fix's error n_f
  // moves this report's rows by -(c_f - tau d_f) s' n_f, s = u (range),
  // u_perp / r_g (bearing).
  radar_noise_[i].noalias() += (w_range * w_range * s2_range) * a_range * a_range.transpose();
  radar_noise_[i].noalias() +=
      (w_bearing * w_bearing * s2_bearing) * a_bearing * a_bearing.transpose();
  Eigen::Matrix<double, 4, 2> z;
  z.noalias() = (w_range * a_range) * u.transpose();
  z.noalias() += (w_bearing * a_bearing / r_g) * u_perp.transpose();
  share(radar, report.target, track, z);
}

// Adds one report's shares z (over the four biases) c_f z and d_f z to X_f and
// Y_f of each fix of its line, and their products to S_XX, S_XY, S_YY (DESIGN
// G6, header): with x = c_f z, y = d_f z and X_f, Y_f before the report,
// S_AB += A_f b' + a B_f' + a b' summed over the fixes.
void PolarRegression::share(int radar, int target, const LocalTrack& track,
                            const Eigen::Matrix<double, 4, 2>& z_kinds) {
  const RadarBlock& block = blocks_[static_cast<std::size_t>(radar)];
  if (block.count == 0) return;
  const Eigen::Index o = block.offset, m = block.count;
  Eigen::Matrix<double, 4, 2> z = Eigen::Matrix<double, 4, 2>::Zero();
  for (int a = 0; a < block.count; ++a) z.row(a) = z_kinds.row(block.kind[a]);
  const auto zb = z.topRows(m);
  const std::vector<Fix>& fixes = fixes_[static_cast<std::size_t>(target)];
  std::vector<double>& shares = shares_[static_cast<std::size_t>(target)];
  xc_.setZero();
  xd_.setZero();
  yc_.setZero();
  yd_.setZero();
  double cc = 0.0, cd = 0.0, dd = 0.0;
  for (std::size_t f = track.lo; f <= track.hi; ++f) {
    const double sigma2 = 1.0 / fixes[f].weight;
    const double c = track.position_coefficient(fixes[f]);
    const double d = track.velocity_coefficient(fixes[f]);
    ShareMap x(shares.data() + f * share_stride_, bias_count_, 2);
    ShareMap y(shares.data() + f * share_stride_ + 2 * bias_count_, bias_count_, 2);
    xc_ += (sigma2 * c) * x;
    xd_ += (sigma2 * d) * x;
    yc_ += (sigma2 * c) * y;
    yd_ += (sigma2 * d) * y;
    cc += sigma2 * c * c;
    cd += sigma2 * c * d;
    dd += sigma2 * d * d;
    x.middleRows(o, m) += c * zb;
    y.middleRows(o, m) += d * zb;
  }
  const auto add = [&](Eigen::MatrixXd& s, const Eigen::MatrixXd& left,
                       const Eigen::MatrixXd& right, double scale) {
    s.middleCols(o, m) += left.lazyProduct(zb.transpose());
    s.middleRows(o, m) += zb.lazyProduct(right.transpose());
    s.block(o, o, m, m) += (scale * zb).lazyProduct(zb.transpose());
  };
  add(share_xx_, xc_, xc_, cc);
  add(share_xy_, xd_, yc_, cd);
  add(share_yy_, yd_, yd_, dd);
}

const RegistrationEstimate& PolarRegression::estimate() {
  result_.summary = {};
  result_.summary.iterations = 1;
  result_.summary.status = Status::converged;
  result_.x.setZero();
  result_.bias_covariance.setZero();
  inverse_normal_.setZero();
  middle_.setZero();
  double cost = 0.0, dof = 0.0;
  for (std::size_t radar = 0; radar < setup_.radars.size(); ++radar) {
    int index[model::kBiasKinds], kind[model::kBiasKinds], m = 0;
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int at = layout_.bias_index(static_cast<int>(radar), static_cast<model::BiasKind>(k));
      if (at >= 0) {
        index[m] = at;
        kind[m++] = k;
      }
    }
    if (m == 0) continue;
    Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
    Eigen::Vector4d b = Eigen::Vector4d::Zero();
    for (int a = 0; a < m; ++a) {
      b[a] = rhs_[radar][kind[a]];
      for (int c = 0; c < m; ++c) N(a, c) = normal_[radar](kind[a], kind[c]);
    }
    // The estimated block, scaled to unit diagonal (metres, radians and gains
    // differ by 10^7), then factorised.
    Eigen::Vector4d scale = Eigen::Vector4d::Ones();
    bool informed = used_[radar] * 2 >= m;
    for (int a = 0; a < m; ++a) {
      informed = informed && N(a, a) > 0.0;
      scale[a] = N(a, a) > 0.0 ? 1.0 / std::sqrt(N(a, a)) : 0.0;
    }
    const Eigen::Matrix4d unit = scale.asDiagonal() * N * scale.asDiagonal();
    Eigen::Matrix4d block = Eigen::Matrix4d::Identity();
    block.topLeftCorner(m, m) = unit.topLeftCorner(m, m);
    const Eigen::LDLT<Eigen::Matrix4d> ldlt(block);
    if (!informed || ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12)) {
      result_.summary.status = Status::singular;
      continue;
    }
    const Eigen::Matrix4d covariance =
        scale.asDiagonal() * ldlt.solve(Eigen::Matrix4d::Identity()) * scale.asDiagonal();
    const Eigen::Vector4d beta = covariance * b;
    double tau = setup_.radars[radar].biases[static_cast<int>(model::BiasKind::time_bias)];
    for (int a = 0; a < m; ++a) {
      if (kind[a] == static_cast<int>(model::BiasKind::time_bias)) tau = beta[a];
    }
    for (int a = 0; a < m; ++a) {
      result_.x[index[a]] = kind[a] == static_cast<int>(model::BiasKind::bearing_bias)
                                ? model::wrap_angle(beta[a])
                                : beta[a];
      tau_[index[a]] = tau;
      for (int c = 0; c < m; ++c) {
        inverse_normal_(index[a], index[c]) = covariance(a, c);
        middle_(index[a], index[c]) = radar_noise_[radar](kind[a], kind[c]);
      }
    }
    cost += yy_[radar];  // y'Wy - b' N^-1 b
    for (int a = 0; a < m; ++a) cost -= b[a] * beta[a];
    dof += 2.0 * used_[radar] - m;  // two rows a report
  }
  // The sandwich H^-1 M H^-1 (header), M = radar noise + S_XX - T S_XY' - S_XY T + T S_YY T.
  for (Eigen::Index a = 0; a < bias_count_; ++a) {
    for (Eigen::Index c = 0; c < bias_count_; ++c) {
      middle_(a, c) += share_xx_(a, c) - tau_[a] * share_xy_(c, a) - share_xy_(a, c) * tau_[c] +
                       tau_[a] * share_yy_(a, c) * tau_[c];
    }
  }
  work_.noalias() = middle_ * inverse_normal_;
  result_.bias_covariance.noalias() = inverse_normal_ * work_;
  result_.summary.final_cost = result_.summary.initial_cost = cost;
  result_.summary.fit = fit_test(cost, dof);  // DESIGN G8
  result_.summary.status = judged(result_.summary.status, result_.summary.fit);
  return result_;
}

// ------------------------------------------------------------ registry entry

namespace {

class PolarRegressionRunner final : public RegistrationRunner {
 public:
  PolarRegressionRunner(const model::RegistrationSetup& setup, std::size_t reports)
      : estimator_(setup, reports) {}
  void reset() override {
    estimator_.reset();
    consumed_ = 0;
  }
  const RegistrationEstimate& update(std::span<const model::Report> reports) override {
    for (; consumed_ < reports.size(); ++consumed_) estimator_.add(reports[consumed_]);
    return estimator_.estimate();
  }

 private:
  PolarRegression estimator_;
  std::size_t consumed_ = 0;
};

class ConfiguredPolarRegression final : public ConfiguredEstimator {
 public:
  RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                        std::span<const model::Report> reports) const override {
    // Recorded reports come in any order: the estimator takes them by stamp.
    const std::vector<model::Report> sorted = model::sorted_by_stamp(reports);
    PolarRegression estimator(setup, sorted.size());
    for (const model::Report& r : sorted) estimator.add(r);
    return estimator.estimate();
  }
  std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                             std::size_t reports) const override {
    return std::make_unique<PolarRegressionRunner>(setup, reports);
  }
};

std::unique_ptr<ConfiguredEstimator> configure_polar_regression(OptionReader&) {
  return std::make_unique<ConfiguredPolarRegression>();
}

}  // namespace

const EstimatorEntry kPolarRegressionEstimator{
    "polar-regression",
    "each radar's biases regressed on a locally fitted reference track, closed form (DESIGN G6)",
    {},
    configure_polar_regression,
    kGeneralModel,
    polar_regression_unsupported};
BIASREG_REGISTER_ESTIMATOR(kPolarRegressionEstimator, 70);

}  // namespace biasreg::est
