// DESIGN G6.
#include "estimators/polar_regression.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "estimators/goodness_of_fit.hpp"
#include "model/angles.hpp"

namespace biasreg::est {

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
      used_(setup_.radars.size()) {
  for (const model::ReferenceSetup& reference : setup_.references) {
    for (int j : reference.targets) referenced_[static_cast<std::size_t>(j)] = true;
  }
  for (auto& f : fixes_) f.reserve(reports);
  for (Pending& p : pending_) p.reports.reserve(reports);
  result_.x.setZero(layout_.bias_count());
  result_.bias_covariance.setZero(layout_.bias_count(), layout_.bias_count());
  reset();
}

void PolarRegression::reset() {
  for (auto& f : fixes_) f.clear();
  for (Pending& p : pending_) {
    p.reports.clear();
    p.next = p.left = 0;
  }
  for (std::size_t i = 0; i < normal_.size(); ++i) {
    normal_[i].setZero();
    rhs_[i].setZero();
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
  // Weighted line p(s) = a + b (s - s_mean), evaluated at t.
  double w_sum = 0.0, s_mean = 0.0;
  Eigen::Vector2d p_mean = Eigen::Vector2d::Zero();
  for (std::size_t k = lo; k <= hi; ++k) {
    w_sum += fixes[k].weight;
    s_mean += fixes[k].weight * fixes[k].time_s;
    p_mean += fixes[k].weight * fixes[k].position_m;
  }
  s_mean /= w_sum;
  p_mean /= w_sum;
  double stt = 0.0;
  Eigen::Vector2d stp = Eigen::Vector2d::Zero();
  for (std::size_t k = lo; k <= hi; ++k) {
    const double ds = fixes[k].time_s - s_mean;
    stt += fixes[k].weight * ds * ds;
    stp += fixes[k].weight * ds * (fixes[k].position_m - p_mean);
  }
  // A stationary target's track is a constant: no velocity to fit.
  const bool stationary =
      setup_.targets[static_cast<std::size_t>(report.target)].kind == model::MotionKind::stationary;
  const Eigen::Vector2d v_g = stationary ? Eigen::Vector2d::Zero() : Eigen::Vector2d(stp / stt);
  const Eigen::Vector2d p_g = p_mean + v_g * (t - s_mean);
  const double variance =
      1.0 / w_sum + (stationary ? 0.0 : (t - s_mean) * (t - s_mean) / stt);  // per axis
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
  const double w_range = 1.0 / (r.sigma_range_m * r.sigma_range_m + variance);
  const double w_bearing =
      1.0 / (r.sigma_bearing_rad * r.sigma_bearing_rad + variance / (r_g * r_g));
  const std::size_t i = static_cast<std::size_t>(radar);
  normal_[i].noalias() += w_range * a_range * a_range.transpose();
  normal_[i].noalias() += w_bearing * a_bearing * a_bearing.transpose();
  rhs_[i] += w_range * y_range * a_range + w_bearing * y_bearing * a_bearing;
  yy_[i] += w_range * y_range * y_range + w_bearing * y_bearing * y_bearing;
  ++used_[i];
}

const RegistrationEstimate& PolarRegression::estimate() {
  result_.summary = {};
  result_.summary.iterations = 1;
  result_.summary.status = Status::converged;
  result_.x.setZero();
  result_.bias_covariance.setZero();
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
    for (int a = 0; a < m; ++a) {
      result_.x[index[a]] = kind[a] == static_cast<int>(model::BiasKind::bearing_bias)
                                ? model::wrap_angle(beta[a])
                                : beta[a];
      for (int c = 0; c < m; ++c) result_.bias_covariance(index[a], index[c]) = covariance(a, c);
    }
    cost += yy_[radar];  // y'Wy - b' N^-1 b
    for (int a = 0; a < m; ++a) cost -= b[a] * beta[a];
    dof += 2.0 * used_[radar] - m;  // two rows a report
  }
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
