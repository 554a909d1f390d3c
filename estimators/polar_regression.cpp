// DESIGN G6.
#include "estimators/polar_regression.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "estimators/goodness_of_fit.hpp"
#include "model/angles.hpp"

namespace biasreg::est {

namespace {

// A linearised row's neglected time-bias term may reach this fraction of its
// sigma for |tau| up to the bound; beyond, the row takes the exact model.
constexpr double kLinearTolerance = 0.1;
// A row whose target can come nearer the site than this many sigmas of its
// local track is not used.
constexpr double kNearestInSigmas = 10.0;
// Gauss-Newton over the exact rows: steps, and the last step's size in sigmas.
constexpr int kMaxIterations = 20;
constexpr double kStepTolerance = 1e-9;
// Streamed: a target's fixes and a radar's reports are looked over for those
// out of reach once their count has doubled, and at least this many (a
// bookkeeping period, no part of the math: any value gives the same bits).
constexpr std::size_t kLookEvery = 64;
// Streamed (DESIGN G6, "every minute of stamps"): every target without a fix
// for this long (s of stamps) is swept (its fixes and reports out of reach
// let go, its room given back) this often.
constexpr double kQuietS = 60.0;
// DESIGN G6's longest wait: a report whose window is completed (by a fix
// later than t + T/2) only this long after its end is not used: a reference gap that long leaves no local
// track through it (and a report does not wait for ever).
constexpr double kLongestWaitS = 60.0;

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

PolarRegression::PolarRegression(const model::RegistrationSetup& setup, std::size_t reports,
                                 const PolarRegressionOptions& options)
    : setup_(setup),
      options_(options),
      layout_(setup_),
      fixes_(setup_.targets.size()),
      referenced_(setup_.targets.size(), false),
      pending_(setup_.radars.size() * setup_.targets.size()),
      normal_(setup_.radars.size()),
      rhs_(setup_.radars.size()),
      yy_(setup_.radars.size()),
      used_(setup_.radars.size()),
      rows_(setup_.radars.size()),
      radar_noise_(setup_.radars.size()),
      blocks_(setup_.radars.size()),
      exact_(setup_.radars.size()),
      solved_(setup_.radars.size()),
      solution_biases_(setup_.radars.size()) {
  for (const model::ReferenceSetup& reference : setup_.references) {
    for (int j : reference.targets) referenced_[static_cast<std::size_t>(j)] = true;
  }
  if (setup_.world.earth) {
    dim_ = 3;
    earth_.emplace(setup_.world.frame());
    sites_.reserve(setup_.radars.size());
    for (const model::RadarSetup& radar : setup_.radars) sites_.emplace_back(radar.site);
  }
  streamed_ = !options_.loss.robust();
  for (const model::RadarSetup& radar : setup_.radars) {
    widest_half_s_ = std::max(widest_half_s_, 0.5 * radar.scan_period_s);
  }
  bias_count_ = layout_.bias_count();
  share_stride_ = 3 * static_cast<std::size_t>(dim_ * bias_count_);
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
  xc_.setZero(n, dim_);
  xd_.setZero(n, dim_);
  yc_.setZero(n, dim_);
  yd_.setZero(n, dim_);
  fix_share_.setZero(n, dim_);
  x_up_.setZero(n);
  y_up_.setZero(n);
  inverse_normal_.setZero(n, n);
  middle_.setZero(n, n);
  work_.setZero(n, n);
  tau_.setZero(n);
  if (options_.loss.robust()) records_.reserve(reports);
  result_.x.setZero(layout_.bias_count());
  result_.bias_covariance.setZero(layout_.bias_count(), layout_.bias_count());
  reset();
}

void PolarRegression::reset() {
  records_.clear();
  for (TargetFixes& f : fixes_) f.clear(share_stride_);
  last_time_s_ = -std::numeric_limits<double>::infinity();
  next_sweep_s_ = -std::numeric_limits<double>::infinity();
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
    exact_[i].clear();
    yy_[i] = 0.0;
    used_[i] = rows_[i] = 0;
  }
}

void PolarRegression::add(const model::Report& report) {
  if (report.time_s < last_time_s_) {
    throw std::invalid_argument("PolarRegression::add: a report stamped before the last one");
  }
  last_time_s_ = report.time_s;
  if (streamed_ && report.time_s >= next_sweep_s_) sweep(report.time_s);
  const std::size_t j = static_cast<std::size_t>(report.target);
  if (!referenced_[j]) return;
  // The regression is of the plane's radars on its references (DESIGN G6):
  // it reads the sensor's place in the setup, not a model.
  const int radar = setup_.radar_of(report.sensor);
  if (radar >= 0) {
    pending_[static_cast<std::size_t>(radar) * setup_.targets.size() + j].reports.push_back(report);
    drain(radar, report.target);
    return;
  }
  const model::ReferenceSetup& reference =
      setup_.references[static_cast<std::size_t>(setup_.reference_of(report.sensor))];
  const double sigma = reference.sigma_m;
  Fix fix{report.time_s, Eigen::Vector3d::Zero(), 1.0 / (sigma * sigma)};
  if (earth_) {  // (x, y, h) on the centre's plane, taken to ECEF with its vertical
    Eigen::Matrix3d J_p_xyh;
    fix.position_m = earth_->ecef_at(report.value.head<2>(), report.value[2], &J_p_xyh);
    fix.up = J_p_xyh.col(2);
    fix.vertical_excess = reference.sigma_height_m * reference.sigma_height_m - sigma * sigma;
  } else {
    fix.position_m.head<2>() = report.value.head<2>();
  }
  fixes_[j].push(fix);
  for (int i = 0; i < static_cast<int>(setup_.radars.size()); ++i) drain(i, report.target);
  if (streamed_) let_go(j, report.time_s);
}

// Streamed (header): every report still to come of target j is stamped at
// or after t_min, the earliest of now and the reports waiting for their
// windows; its track starts at the earlier of the last fix at or before its
// stamp and the first within T/2 before it, or one fix before that (a
// parabola's third fix), so the fixes before that are out of reach.
void PolarRegression::let_go(std::size_t target, double now_s, bool always) {
  TargetFixes& fixes = fixes_[target];
  if (!always && fixes.held() < fixes.next_look) return;
  double t_min = now_s;
  for (std::size_t i = 0; i < setup_.radars.size(); ++i) {
    const Pending& p = pending_[i * setup_.targets.size() + target];
    if (p.next < p.reports.size()) t_min = std::min(t_min, p.reports[p.next].time_s);
  }
  const std::size_t last = fixes.last_at_or_before(t_min);
  if (last != fixes.end()) {
    const std::size_t reach = std::min(last, fixes.first_at_or_after(t_min - widest_half_s_));
    if (reach > fixes.base() + 1) fixes.let_go(reach - 1);
  }
  fixes.next_look = std::max(kLookEvery, 2 * fixes.held());
}

std::size_t PolarRegression::held_fixes() const {
  std::size_t held = 0;
  for (const TargetFixes& fixes : fixes_) held += fixes.held();
  return held;
}

std::size_t PolarRegression::held_reports() const {
  std::size_t held = 0;
  for (const Pending& p : pending_) held += p.reports.size();
  return held;
}

void PolarRegression::sweep(double now_s) {
  next_sweep_s_ = now_s + kQuietS;
  for (std::size_t j = 0; j < fixes_.size(); ++j) {
    TargetFixes& fixes = fixes_[j];
    // Gone quiet after its fixes (an aircraft gone): its room given back.
    const bool quiet = !fixes.empty() && fixes.back().time_s < now_s - kQuietS;
    // The waiting reports drain would never use (a fix to come is stamped
    // now or later): before a first fix, or past the longest wait.
    for (std::size_t i = 0; i < setup_.radars.size(); ++i) {
      Pending& p = pending_[i * setup_.targets.size() + j];
      const double half = 0.5 * setup_.radars[i].scan_period_s;
      while (p.next < p.reports.size() &&
             (fixes.empty() ? p.reports[p.next].time_s < now_s
                            : now_s - (p.reports[p.next].time_s + half) > kLongestWaitS)) {
        ++p.next;
      }
      compact(p, quiet);
    }
    if (quiet) {
      let_go(j, now_s, true);
      fixes.release();
    }
  }
}

// The used reports let go; with `release`, the room given back too.
void PolarRegression::compact(Pending& pending, bool release) {
  pending.reports.erase(pending.reports.begin(),
                        pending.reports.begin() + static_cast<std::ptrdiff_t>(pending.next));
  pending.next = 0;
  if (release && pending.reports.capacity() > 2 * pending.reports.size()) {
    pending.reports.shrink_to_fit();
  }
}

void PolarRegression::TargetFixes::release() {
  if (fixes_.capacity() > 2 * fixes_.size()) {
    fixes_.shrink_to_fit();
    shares_.shrink_to_fit();
  }
  next_look = kLookEvery;
}

std::size_t PolarRegression::TargetFixes::bytes() const {
  return fixes_.capacity() * sizeof(Fix) + shares_.capacity() * sizeof(double) +
         kept_.capacity() * sizeof(Kept) + kept_shares_.capacity() * sizeof(double);
}

std::size_t PolarRegression::buffer_bytes() const {
  std::size_t bytes = 0;
  for (const TargetFixes& fixes : fixes_) bytes += fixes.bytes();
  for (const Pending& p : pending_) bytes += p.reports.capacity() * sizeof(model::Report);
  return bytes;
}

void PolarRegression::TargetFixes::clear(std::size_t stride) {
  fixes_.clear();
  shares_.clear();
  kept_.clear();
  kept_shares_.clear();
  base_ = 0;
  stride_ = stride;
  next_look = kLookEvery;
}

void PolarRegression::TargetFixes::push(const Fix& fix) {
  if (base_ == 0 && fixes_.empty()) first_time_s_ = fix.time_s;
  fixes_.push_back(fix);
  shares_.resize(shares_.size() + stride_, 0.0);
}

void PolarRegression::TargetFixes::zero_shares() {
  std::fill(shares_.begin(), shares_.end(), 0.0);
  std::fill(kept_shares_.begin(), kept_shares_.end(), 0.0);
}

void PolarRegression::TargetFixes::let_go(std::size_t cut) {
  const std::size_t n = cut - base_;
  for (std::size_t k = 0; k < n; ++k) {
    if (!fixes_[k].kept) continue;
    const auto share = shares_.begin() + static_cast<std::ptrdiff_t>(k * stride_);
    kept_.push_back({base_ + k, fixes_[k]});
    kept_shares_.insert(kept_shares_.end(), share, share + static_cast<std::ptrdiff_t>(stride_));
  }
  fixes_.erase(fixes_.begin(), fixes_.begin() + static_cast<std::ptrdiff_t>(n));
  shares_.erase(shares_.begin(), shares_.begin() + static_cast<std::ptrdiff_t>(n * stride_));
  base_ = cut;
}

std::size_t PolarRegression::TargetFixes::kept_at(std::size_t f) const {
  const auto at = std::lower_bound(kept_.begin(), kept_.end(), f,
                                   [](const Kept& k, std::size_t i) { return k.index < i; });
  if (at == kept_.end() || at->index != f) {
    throw std::logic_error("PolarRegression: a fix let go is used");
  }
  return static_cast<std::size_t>(at - kept_.begin());
}

std::size_t PolarRegression::TargetFixes::first_at_or_after(double t) const {
  const auto at = std::partition_point(fixes_.begin(), fixes_.end(),
                                       [t](const Fix& f) { return f.time_s < t; });
  return base_ + static_cast<std::size_t>(at - fixes_.begin());
}

std::size_t PolarRegression::TargetFixes::last_at_or_before(double t) const {
  const auto after = std::partition_point(fixes_.begin(), fixes_.end(),
                                          [t](const Fix& f) { return f.time_s <= t; });
  if (after == fixes_.begin()) return end();
  return base_ + static_cast<std::size_t>(after - fixes_.begin()) - 1;
}

// Uses the radar's reports of the target whose window is complete, in stamp order.
void PolarRegression::drain(int radar, int target) {
  Pending& p = pending_[static_cast<std::size_t>(radar) * setup_.targets.size() +
                        static_cast<std::size_t>(target)];
  const TargetFixes& fixes = fixes_[static_cast<std::size_t>(target)];
  const double half = 0.5 * setup_.radars[static_cast<std::size_t>(radar)].scan_period_s;
  while (p.next < p.reports.size()) {
    const model::Report& r = p.reports[p.next];
    if (fixes.empty() || !(fixes.back().time_s > r.time_s + half)) break;  // window open
    // No fix before it: never; the window completed too late: never.
    if (fixes.first_time_s() <= r.time_s &&
        !(fixes.back().time_s - (r.time_s + half) > kLongestWaitS)) {
      use(radar, r, p);
    }
    ++p.next;
  }
  if (p.next >= kLookEvery && 2 * p.next >= p.reports.size()) compact(p, false);
}

// The weighted least-squares polynomial p(s) = sum_n b_n (s - t)^n of
// `degree` through fixes lo..hi: its value and slope at t are p_g = sum_f
// c_f p_f and v_g = sum_f d_f p_f, with (c_f, d_f) = w_f (rows 0, 1 of
// P^-1) phi(t_f - t), P = sum_f w_f phi phi', phi(s) = (1, s, s^2).
PolarRegression::LocalTrack PolarRegression::fit_track(const TargetFixes& fixes, std::size_t lo,
                                                       std::size_t hi, double t, int degree) {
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
    const double c = track.position_coefficient(fixes[k]);
    track.position_m += c * fixes[k].position_m;
    track.velocity_mps += track.velocity_coefficient(fixes[k]) * fixes[k].position_m;
    if (fixes[k].vertical_excess != 0.0) {
      track.vertical.noalias() +=
          (c * c * fixes[k].vertical_excess) * fixes[k].up * fixes[k].up.transpose();
    }
  }
  track.variance = inverse(0, 0);
  return track;
}

void PolarRegression::use(int radar, const model::Report& report, Pending& pending) {
  const TargetFixes& fixes = fixes_[static_cast<std::size_t>(report.target)];
  const model::RadarSetup& r = setup_.radars[static_cast<std::size_t>(radar)];
  const double t = report.time_s, half = 0.5 * r.scan_period_s;
  // i0: the last fix at or before t; the fit spans [t - T/2, t + T/2] and at
  // least i0 and i0 + 1 (which exists: a fix later than t + T/2 does).  The
  // fixes let go are out of its reach (let_go).
  pending.left = std::max(pending.left, fixes.base());
  while (pending.left + 1 < fixes.end() && fixes[pending.left + 1].time_s <= t) ++pending.left;
  const std::size_t i0 = pending.left;
  std::size_t lo = i0, hi = i0 + 1;
  while (lo > fixes.base() && fixes[lo - 1].time_s >= t - half) --lo;
  while (hi + 1 < fixes.end() && fixes[hi + 1].time_s <= t + half) ++hi;
  // A stationary target's track is a constant, a straight one's a line, a
  // turning one's a parabola (the line's error there, a/2 times the window's
  // spread of times squared, is a bias shared by all its stamps).
  const int degree = track_degree(setup_.targets[static_cast<std::size_t>(report.target)].kind);
  if (static_cast<int>(hi - lo) < degree) {
    if (lo > fixes.base()) --lo;
    if (static_cast<int>(hi - lo) < degree && hi + 1 < fixes.end()) ++hi;
    if (static_cast<int>(hi - lo) < degree) return;  // the start of the reference track
  }
  const LocalTrack track = fit_track(fixes, lo, hi, t, degree);
  if (earth_) {
    use_earth(radar, report, track);
  } else {
    use_plane(radar, report, track);
  }
}

// The largest |tau| a linearised row must hold for (header): the option for
// a radar that estimates its time bias, the known one's size otherwise.
double PolarRegression::time_bias_bound(const model::RadarSetup& radar) const {
  return radar.estimated[static_cast<std::size_t>(model::BiasKind::time_bias)]
             ? options_.time_bias_bound_s
             : std::abs(radar.biases[static_cast<int>(model::BiasKind::time_bias)]);
}

void PolarRegression::use_plane(int radar, const model::Report& report, const LocalTrack& track) {
  const model::RadarSetup& r = setup_.radars[static_cast<std::size_t>(radar)];
  const Eigen::Vector2d p_g = track.position_m.head<2>();
  const Eigen::Vector2d v_g = track.velocity_mps.head<2>();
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
  // Near the site (header): the time-bias term's neglected part, 1/2 tau^2
  // times the second derivative of the range (at most |v_g|^2 / r) or of the
  // bearing (|v_g|^2 / r^2) over |tau| <= the bound, must be small against
  // the row's sigma; otherwise the row takes the exact model, and a row whose
  // target may come within a few sigmas of its track from the site none.
  const double tau_bound = time_bias_bound(r);
  const double speed = v_g.norm(), nearest = r_g - speed * tau_bound;
  if (nearest < kNearestInSigmas * std::sqrt(track.variance)) return;
  const double range_error = 0.5 * tau_bound * tau_bound * speed * speed / nearest;
  if (range_error * range_error * w_range > kLinearTolerance * kLinearTolerance ||
      (range_error / nearest) * (range_error / nearest) * w_bearing >
          kLinearTolerance * kLinearTolerance) {
    if (blocks_[i].count == 0) return;
    ExactRow row{report.target, track, report.value.head<2>(), 0.0, 0.0, 0.0};
    TargetFixes& fixes = fixes_[static_cast<std::size_t>(report.target)];
    for (std::size_t f = track.lo; f <= track.hi; ++f) {
      fixes.keep(f);  // its shares are used at every estimate
      const double sigma2 = 1.0 / fixes[f].weight;
      const double c = track.position_coefficient(fixes[f]);
      const double d = track.velocity_coefficient(fixes[f]);
      row.cc += sigma2 * c * c;
      row.cd += sigma2 * c * d;
      row.dd += sigma2 * d * d;
    }
    exact_[i].push_back(row);
    ++used_[i];
    rows_[i] += 2;
    return;
  }
  const Row rows[] = {{a_range, y_range, w_range, s2_range},
                      {a_bearing, y_bearing, w_bearing, s2_bearing}};
  // The fixes' errors through the line: a fix's error n_f moves this
  // report's rows by -(c_f - tau d_f) s' n_f, s = u (range), u_perp / r_g
  // (bearing).
  RowShares z(4, 2);
  z.noalias() = (w_range * a_range) * u.transpose();
  z.noalias() += (w_bearing * a_bearing / r_g) * u_perp.transpose();
  take(radar, report.target, track, rows, z);
}

void PolarRegression::take(int radar, int target, const LocalTrack& track, const Row* rows,
                           const RowShares& z) {
  if (!options_.loss.robust()) {
    accumulate(static_cast<std::size_t>(radar), rows, 2);
    share(radar, target, track, z);
    return;
  }
  records_.push_back({radar, target, track, {{rows[0], rows[1]}}, z});
}

// DESIGN A5: the rows on the earth.  p_g and v_g are ECEF; the slant range
// and azimuth come from the exact geometry at p_g, their rates and the
// gradients s from its Jacobian.  A row's weight takes the track's
// covariance along its gradient.  Near a site (the azimuth's second
// derivative over the horizontal distance) the report is not used: the
// plane's exact rows are not carried to the earth.  An SSR's altitude is not
// used either: its row h_m - h_g = -hdot_g tau would take the climb rate
// from the local fit of the fixes' heights, whose error (sigma_height
// sqrt(2) / the fixes' spacing, 10-40 m/s) exceeds the climb itself, and
// such an error in the variable pulls the time bias toward zero (the mean
// NEES of the two SSRs' eight biases was 9.2 for 8 with sigma_height 60 m).
void PolarRegression::use_earth(int radar, const model::Report& report, const LocalTrack& track) {
  const std::size_t i = static_cast<std::size_t>(radar);
  const model::RadarSetup& r = setup_.radars[i];
  const model::SiteFrame& site = sites_[i];
  const Eigen::Vector3d& p_g = track.position_m;
  const Eigen::Vector3d& v_g = track.velocity_mps;
  Eigen::Matrix<double, 2, 3> J_za_p;
  const Eigen::Vector2d za = site.slant_azimuth(p_g, &J_za_p);
  const double horizontal = site.enu_of(p_g).head<2>().norm();
  const auto track_variance = [&](const Eigen::Vector3d& s) {
    return track.variance * s.squaredNorm() + s.dot(track.vertical * s);
  };
  const Eigen::Vector3d s[2] = {J_za_p.row(0).transpose(), J_za_p.row(1).transpose()};
  const double s2_range = r.sigma_range_m * r.sigma_range_m;
  const double s2_azimuth = r.sigma_bearing_rad * r.sigma_bearing_rad;
  Row rows[2] = {{{1.0, 0.0, za[0], -s[0].dot(v_g)}, report.value[0] - za[0],
                  1.0 / (s2_range + track_variance(s[0])), s2_range},
                 {{0.0, 1.0, 0.0, -s[1].dot(v_g)}, model::wrap_angle(report.value[1] - za[1]),
                  1.0 / (s2_azimuth + track_variance(s[1])), s2_azimuth}};
  // Near the site, as in the plane: the neglected 1/2 tau^2 times the second
  // derivative of the slant range (at most |v_g|^2 / r) or of the azimuth
  // (|v_g|^2 / rho^2, rho the horizontal distance) over |tau| <= the bound.
  const double tau_bound = time_bias_bound(r);
  const double speed = v_g.norm(), nearest = horizontal - speed * tau_bound;
  if (nearest < kNearestInSigmas * std::sqrt(track.variance)) return;
  const double second = 0.5 * tau_bound * tau_bound * speed * speed;
  const double range_error = second / (za[0] - speed * tau_bound);
  const double azimuth_error = second / (nearest * nearest);
  if (range_error * range_error * rows[0].w > kLinearTolerance * kLinearTolerance ||
      azimuth_error * azimuth_error * rows[1].w > kLinearTolerance * kLinearTolerance) {
    return;
  }
  for (int k = 0; k < model::kBiasKinds; ++k) {  // known biases to the left
    if (!r.estimated[static_cast<std::size_t>(k)]) {
      for (Row& row : rows) {
        row.y -= row.a[k] * r.biases[k];
        row.a[k] = 0.0;
      }
    }
  }
  RowShares z(4, 3);
  z.noalias() = (rows[0].w * rows[0].a) * s[0].transpose();
  z.noalias() += (rows[1].w * rows[1].a) * s[1].transpose();
  take(radar, report.target, track, rows, z);
}

// A report's linearised rows into its radar's normal equations and, for the
// sandwich, the radar's own noise sum w^2 s^2 a a'.
void PolarRegression::accumulate(std::size_t radar, const Row* rows, int count) {
  Eigen::Vector4d rhs = (rows[0].w * rows[0].y) * rows[0].a;
  double yy = rows[0].w * rows[0].y * rows[0].y;
  normal_[radar].noalias() += rows[0].w * rows[0].a * rows[0].a.transpose();
  for (int k = 1; k < count; ++k) {
    normal_[radar].noalias() += rows[k].w * rows[k].a * rows[k].a.transpose();
    rhs += (rows[k].w * rows[k].y) * rows[k].a;
    yy += rows[k].w * rows[k].y * rows[k].y;
  }
  rhs_[radar] += rhs;
  yy_[radar] += yy;
  ++used_[radar];
  rows_[radar] += count;
  for (int k = 0; k < count; ++k) {
    radar_noise_[radar].noalias() +=
        (rows[k].w * rows[k].w * rows[k].s2) * rows[k].a * rows[k].a.transpose();
  }
}

// Adds one report's shares z (over the four biases) c_f z and d_f z to X_f and
// Y_f of each fix of its line, and their products to S_XX, S_XY, S_YY (DESIGN
// G6, header): with x = c_f z, y = d_f z, X_f, Y_f before the report and
// Sigma_f the fix's covariance, S_AB += A_f Sigma_f b' + a Sigma_f B_f' +
// a Sigma_f b' summed over the fixes.  Sigma_f = s_f^2 I in the plane; on the
// earth its vertical excess adds e_f (A_f up_f) up_f' terms (Fix).
void PolarRegression::share(int radar, int target, const LocalTrack& track,
                            const RowShares& z_kinds) {
  const RadarBlock& block = blocks_[static_cast<std::size_t>(radar)];
  if (block.count == 0) return;
  const Eigen::Index o = block.offset, m = block.count;
  RowShares z = RowShares::Zero(4, dim_);
  for (int a = 0; a < block.count; ++a) z.row(a) = z_kinds.row(block.kind[a]);
  const auto zb = z.topRows(m);
  TargetFixes& fixes = fixes_[static_cast<std::size_t>(target)];
  xc_.setZero();
  xd_.setZero();
  yc_.setZero();
  yd_.setZero();
  double cc = 0.0, cd = 0.0, dd = 0.0;
  Eigen::Matrix3d vertical_cc = Eigen::Matrix3d::Zero(), vertical_cd = vertical_cc,
                  vertical_dd = vertical_cc;
  bool vertical = false;
  for (std::size_t f = track.lo; f <= track.hi; ++f) {
    const Fix& fix = fixes[f];
    const double sigma2 = 1.0 / fix.weight;
    const double c = track.position_coefficient(fix);
    const double d = track.velocity_coefficient(fix);
    double* const share = fixes.share(f);
    ShareMap x(share, bias_count_, dim_);
    ShareMap y(share + dim_ * bias_count_, bias_count_, dim_);
    xc_ += (sigma2 * c) * x;
    xd_ += (sigma2 * d) * x;
    yc_ += (sigma2 * c) * y;
    yd_ += (sigma2 * d) * y;
    cc += sigma2 * c * c;
    cd += sigma2 * c * d;
    dd += sigma2 * d * d;
    if (fix.vertical_excess != 0.0) {
      vertical = true;
      const double e = fix.vertical_excess;
      x_up_.noalias() = x * fix.up;
      y_up_.noalias() = y * fix.up;
      xc_.noalias() += (e * c) * x_up_ * fix.up.transpose();
      xd_.noalias() += (e * d) * x_up_ * fix.up.transpose();
      yc_.noalias() += (e * c) * y_up_ * fix.up.transpose();
      yd_.noalias() += (e * d) * y_up_ * fix.up.transpose();
      const Eigen::Matrix3d up_up = fix.up * fix.up.transpose();
      vertical_cc += (e * c * c) * up_up;
      vertical_cd += (e * c * d) * up_up;
      vertical_dd += (e * d * d) * up_up;
    }
    x.middleRows(o, m) += c * zb;
    y.middleRows(o, m) += d * zb;
  }
  const auto add = [&](Eigen::MatrixXd& s, const Share& left, const Share& right, double scale,
                       const Eigen::Matrix3d& excess) {
    s.middleCols(o, m) += left.lazyProduct(zb.transpose());
    s.middleRows(o, m) += zb.lazyProduct(right.transpose());
    s.block(o, o, m, m) += (scale * zb).lazyProduct(zb.transpose());
    if (vertical) s.block(o, o, m, m) += zb * excess * zb.transpose();
  };
  add(share_xx_, xc_, xc_, cc, vertical_cc);
  add(share_xy_, xd_, yc_, cd, vertical_cd);
  add(share_yy_, yd_, yd_, dd, vertical_dd);
}

// The exact model of a row kept near a site at the radar's biases b:
// q = p_g - v_g tau - site, h = ((1 + g) |q| + dr, atan2(q) + dth), its
// Jacobians, and its weights with the track's variance at t - tau.
PolarRegression::ExactRowAt PolarRegression::evaluate(const ExactRow& row,
                                                      const model::RadarSetup& radar,
                                                      const model::RadarBiases& b) {
  const double dr = b[0], dth = b[1], g = b[2], tau = b[3];
  const Eigen::Vector2d v_g = row.track.velocity_mps.head<2>();
  const Eigen::Vector2d q = row.track.position_m.head<2>() - v_g * tau - radar.site_m;
  const double range = q.norm();
  const Eigen::Vector2d u = q / range, u_perp(-u.y(), u.x());
  ExactRowAt at;
  at.tau = tau;
  at.residual = {row.measured[0] - ((1.0 + g) * range + dr),
                 model::wrap_angle(row.measured[1] - std::atan2(q.y(), q.x()) - dth)};
  at.J_range = {1.0, 0.0, range, -(1.0 + g) * u.dot(v_g)};
  at.J_bearing = {0.0, 1.0, 0.0, -u_perp.dot(v_g) / range};
  at.s_range = (1.0 + g) * u;
  at.s_bearing = u_perp / range;
  const double variance = row.cc - 2.0 * tau * row.cd + tau * tau * row.dd;
  at.w_range = 1.0 / (radar.sigma_range_m * radar.sigma_range_m + (1.0 + g) * (1.0 + g) * variance);
  at.w_bearing =
      1.0 / (radar.sigma_bearing_rad * radar.sigma_bearing_rad + variance / (range * range));
  return at;
}

// The radar's four biases: the known ones from the setup, the estimated ones
// from beta (in the block's order).
model::RadarBiases PolarRegression::biases_at(int radar, const Eigen::Vector4d& beta) const {
  const RadarBlock& block = blocks_[static_cast<std::size_t>(radar)];
  model::RadarBiases b = setup_.radars[static_cast<std::size_t>(radar)].biases;
  for (int a = 0; a < block.count; ++a) b[block.kind[a]] = beta[a];
  return b;
}

// H^-1 over the first m biases, H scaled to unit diagonal first (metres,
// radians and gains differ by 10^7); false when H is singular.
bool PolarRegression::invert(const Eigen::Matrix4d& H, int m, Eigen::Matrix4d& inverse) {
  Eigen::Vector4d scale = Eigen::Vector4d::Ones();
  for (int a = 0; a < m; ++a) {
    if (!(H(a, a) > 0.0)) return false;
    scale[a] = 1.0 / std::sqrt(H(a, a));
  }
  const Eigen::Matrix4d unit = scale.asDiagonal() * H * scale.asDiagonal();
  Eigen::Matrix4d block = Eigen::Matrix4d::Identity();
  block.topLeftCorner(m, m) = unit.topLeftCorner(m, m);
  const Eigen::LDLT<Eigen::Matrix4d> ldlt(block);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12)) return false;
  inverse = scale.asDiagonal() * ldlt.solve(Eigen::Matrix4d::Identity()) * scale.asDiagonal();
  return true;
}

// Radar i's estimated biases: the closed form over its linearised rows, then,
// if it keeps exact rows, Gauss-Newton over the linearised rows' quadratic and
// the exact rows from there (weights re-evaluated at each step).
PolarRegression::RadarSolution PolarRegression::solve(int radar) const {
  const std::size_t i = static_cast<std::size_t>(radar);
  const RadarBlock& block = blocks_[i];
  const model::RadarSetup& r = setup_.radars[i];
  const int m = block.count;
  Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
  Eigen::Vector4d b = Eigen::Vector4d::Zero();
  for (int a = 0; a < m; ++a) {
    b[a] = rhs_[i][block.kind[a]];
    for (int c = 0; c < m; ++c) N(a, c) = normal_[i](block.kind[a], block.kind[c]);
  }
  RadarSolution s;
  s.information = N;
  const bool enough = used_[i] * 2 >= m;
  Eigen::Matrix4d inverse;
  const bool linear = enough && invert(N, m, inverse);
  if (linear) s.beta = inverse * b;
  if (exact_[i].empty()) {
    if (!linear) return s;
    s.informed = s.converged = true;
    s.covariance = inverse;
    s.biases = biases_at(radar, s.beta);
    s.cost = yy_[i] - b.dot(s.beta);  // y'Wy - b' N^-1 b
    return s;
  }
  bool small = false;
  while (true) {
    s.biases = biases_at(radar, s.beta);
    Eigen::Matrix4d H = N;
    Eigen::Vector4d gradient = b - N * s.beta;
    s.cost = yy_[i] - 2.0 * b.dot(s.beta) + s.beta.dot(N * s.beta);
    for (const ExactRow& row : exact_[i]) {
      if (row.dropped) continue;
      ExactRowAt at = evaluate(row, r, s.biases);
      at.w_range *= row.weight;
      at.w_bearing *= row.weight;
      Eigen::Vector4d J_range = Eigen::Vector4d::Zero(), J_bearing = Eigen::Vector4d::Zero();
      for (int a = 0; a < m; ++a) {
        J_range[a] = at.J_range[block.kind[a]];
        J_bearing[a] = at.J_bearing[block.kind[a]];
      }
      H.noalias() += at.w_range * J_range * J_range.transpose();
      H.noalias() += at.w_bearing * J_bearing * J_bearing.transpose();
      gradient += at.w_range * at.residual[0] * J_range + at.w_bearing * at.residual[1] * J_bearing;
      s.cost += at.w_range * at.residual[0] * at.residual[0] +
                at.w_bearing * at.residual[1] * at.residual[1];
    }
    s.information = H;
    if (!enough || !invert(H, m, inverse)) return s;
    if (small || s.iterations == kMaxIterations) break;
    const Eigen::Vector4d delta = inverse * gradient;
    s.beta += delta;
    ++s.iterations;
    small = true;
    for (int a = 0; a < m; ++a) {
      small = small && std::abs(delta[a]) <= kStepTolerance * std::sqrt(inverse(a, a));
    }
  }
  s.informed = true;
  s.converged = small;
  s.covariance = inverse;
  return s;
}

// The exact rows' terms of M at the solution: their radar noise, and their
// shares of each fix's G_f, added to the linear rows' (X_f - T Y_f) fix by fix.
void PolarRegression::add_exact_rows_to_middle() {
  for (std::size_t i = 0; i < exact_.size(); ++i) {
    if (!solved_[i]) continue;
    const RadarBlock& block = blocks_[i];
    const Eigen::Index o = block.offset, m = block.count;
    for (const ExactRow& row : exact_[i]) {
      if (row.dropped) continue;
      ExactRowAt at = evaluate(row, setup_.radars[i], solution_biases_[i]);
      at.w_range *= row.weight;
      at.w_bearing *= row.weight;
      Eigen::Vector4d J_range = Eigen::Vector4d::Zero(), J_bearing = Eigen::Vector4d::Zero();
      for (int a = 0; a < block.count; ++a) {
        J_range[a] = at.J_range[block.kind[a]];
        J_bearing[a] = at.J_bearing[block.kind[a]];
      }
      const double s2_range = setup_.radars[i].sigma_range_m * setup_.radars[i].sigma_range_m;
      const double s2_bearing =
          setup_.radars[i].sigma_bearing_rad * setup_.radars[i].sigma_bearing_rad;
      middle_.block(o, o, m, m) +=
          ((at.w_range * at.w_range * s2_range) * J_range * J_range.transpose() +
           (at.w_bearing * at.w_bearing * s2_bearing) * J_bearing * J_bearing.transpose())
              .topLeftCorner(m, m);
      Eigen::Matrix<double, 4, 2> z;
      z.noalias() = (at.w_range * J_range) * at.s_range.transpose();
      z.noalias() += (at.w_bearing * J_bearing) * at.s_bearing.transpose();
      TargetFixes& fixes = fixes_[static_cast<std::size_t>(row.target)];
      for (std::size_t f = row.track.lo; f <= row.track.hi; ++f) {
        const double coefficient = row.track.position_coefficient(fixes[f]) -
                                   at.tau * row.track.velocity_coefficient(fixes[f]);
        ShareMap near(fixes.share(f) + 2 * dim_ * bias_count_, bias_count_, dim_);
        near.middleRows(o, m) += coefficient * z.topRows(m);
      }
    }
  }
  // Each fix once: its near share is cleared once added.
  for (std::size_t i = 0; i < exact_.size(); ++i) {
    if (!solved_[i]) continue;
    for (const ExactRow& row : exact_[i]) {
      if (row.dropped) continue;
      TargetFixes& fixes = fixes_[static_cast<std::size_t>(row.target)];
      for (std::size_t f = row.track.lo; f <= row.track.hi; ++f) {
        double* share = fixes.share(f);
        ShareMap near(share + 2 * dim_ * bias_count_, bias_count_, dim_);
        if (near.isZero(0.0)) continue;
        const ShareMap x(share, bias_count_, dim_), y(share + dim_ * bias_count_, bias_count_, dim_);
        // (G + N)(G + N)' - G G' = (G + N/2) N' + N (G + N/2)', G = X_f - T Y_f.
        fix_share_ = x - tau_.asDiagonal() * y + 0.5 * near;
        const double sigma2 = 1.0 / fixes[f].weight;
        middle_ += sigma2 * fix_share_.lazyProduct(near.transpose());
        middle_ += sigma2 * near.lazyProduct(fix_share_.transpose());
        near.setZero();
      }
    }
  }
}

void PolarRegression::rebuild(bool with_shares) {
  for (std::size_t i = 0; i < normal_.size(); ++i) {
    normal_[i].setZero();
    rhs_[i].setZero();
    radar_noise_[i].setZero();
    yy_[i] = 0.0;
    used_[i] = rows_[i] = 0;
    for (const ExactRow& row : exact_[i]) {
      if (row.dropped) continue;
      ++used_[i];
      rows_[i] += 2;
    }
  }
  if (with_shares) {
    share_xx_.setZero();
    share_xy_.setZero();
    share_yy_.setZero();
    for (TargetFixes& fixes : fixes_) fixes.zero_shares();
  }
  for (const Record& record : records_) {
    if (record.dropped) continue;
    std::array<Row, 2> rows = record.rows;
    rows[0].w *= record.weight;
    rows[1].w *= record.weight;
    accumulate(static_cast<std::size_t>(record.radar), rows.data(), 2);
    if (with_shares) share(record.radar, record.target, record.track, record.weight * record.z);
  }
}

double PolarRegression::squared_norm(const Record& record) const {
  const model::RadarBiases& b = solution_biases_[static_cast<std::size_t>(record.radar)];
  const double range = record.rows[0].y - record.rows[0].a.dot(b);
  const double bearing = model::wrap_angle(record.rows[1].y - record.rows[1].a.dot(b));
  return record.rows[0].w * range * range + record.rows[1].w * bearing * bearing;
}

double PolarRegression::squared_norm(const ExactRow& row, int radar) const {
  const std::size_t i = static_cast<std::size_t>(radar);
  const ExactRowAt at = evaluate(row, setup_.radars[i], solution_biases_[i]);
  return at.w_range * at.residual[0] * at.residual[0] +
         at.w_bearing * at.residual[1] * at.residual[1];
}

void PolarRegression::reweight(const RobustLoss& loss) {
  constexpr int kMaxReweights = 100;
  for (int pass = 0; pass < kMaxReweights; ++pass) {
    rebuild(false);
    for (std::size_t i = 0; i < setup_.radars.size(); ++i) {
      solution_biases_[i] = setup_.radars[i].biases;
      if (blocks_[i].count == 0) continue;
      const RadarSolution solution = solve(static_cast<int>(i));
      if (solution.informed) solution_biases_[i] = solution.biases;
    }
    double change = 0.0;
    auto update = [&](double& weight, double s) {
      const double w = loss.weight(s);
      change = std::max(change, std::abs(w - weight));
      weight = w;
    };
    for (Record& record : records_) {
      if (!record.dropped) update(record.weight, squared_norm(record));
    }
    for (std::size_t i = 0; i < exact_.size(); ++i) {
      for (ExactRow& row : exact_[i]) {
        if (!row.dropped) update(row.weight, squared_norm(row, static_cast<int>(i)));
      }
    }
    if (change <= 1e-9) break;
  }
}

// DESIGN D6 for the closed form: the rows reweighted by the loss (the cauchy
// loss from the huber fit of its scale), the reports beyond the gate of that
// fit dropped, and reweighted again; the sums then hold the final weights
// and the fixes' shares scaled by them.
int PolarRegression::robust_pass() {
  const RobustLoss& loss = options_.loss;
  for (Record& record : records_) {
    record.weight = 1.0;
    record.dropped = false;
  }
  for (auto& rows : exact_) {
    for (ExactRow& row : rows) {
      row.weight = 1.0;
      row.dropped = false;
    }
  }
  RobustLoss huber = loss;
  huber.kind = LossKind::huber;
  reweight(huber);
  if (loss.kind != LossKind::huber) reweight(loss);
  int dropped = 0;
  if (loss.gated()) {
    for (Record& record : records_) {
      record.dropped = loss.beyond_gate(squared_norm(record));
      dropped += record.dropped ? 1 : 0;
    }
    for (std::size_t i = 0; i < exact_.size(); ++i) {
      for (ExactRow& row : exact_[i]) {
        row.dropped = loss.beyond_gate(squared_norm(row, static_cast<int>(i)));
        dropped += row.dropped ? 1 : 0;
      }
    }
    if (dropped > 0) reweight(loss);
  }
  rebuild(true);
  return dropped;
}

const RegistrationEstimate& PolarRegression::estimate() {
  const bool robust = options_.loss.robust();
  const int dropped = robust ? robust_pass() : 0;
  result_.summary = {};
  result_.summary.iterations = 1;
  result_.summary.status = Status::converged;
  result_.summary.dropped = dropped;
  result_.x.setZero();
  result_.bias_covariance.setZero();
  result_.bias_information.setZero(bias_count_, bias_count_);
  inverse_normal_.setZero();
  middle_.setZero();
  tau_.setZero();
  double cost = 0.0, dof = 0.0;
  for (std::size_t radar = 0; radar < setup_.radars.size(); ++radar) {
    const RadarBlock& block = blocks_[radar];
    solved_[radar] = false;
    if (block.count == 0) continue;
    const RadarSolution solution = solve(static_cast<int>(radar));
    result_.bias_information.block(block.offset, block.offset, block.count, block.count) =
        solution.information.topLeftCorner(block.count, block.count);
    if (!solution.informed) {
      result_.summary.status = Status::singular;
      continue;
    }
    if (!solution.converged) result_.summary.status = Status::max_iterations;
    result_.summary.iterations = std::max(result_.summary.iterations, solution.iterations);
    solved_[radar] = true;
    solution_biases_[radar] = solution.biases;
    const double tau = solution.biases[static_cast<int>(model::BiasKind::time_bias)];
    for (int a = 0; a < block.count; ++a) {
      const Eigen::Index at = block.offset + a;
      result_.x[at] = block.kind[a] == static_cast<int>(model::BiasKind::bearing_bias)
                          ? model::wrap_angle(solution.beta[a])
                          : solution.beta[a];
      tau_[at] = tau;
      for (int c = 0; c < block.count; ++c) {
        inverse_normal_(at, block.offset + c) = solution.covariance(a, c);
        middle_(at, block.offset + c) = radar_noise_[radar](block.kind[a], block.kind[c]);
      }
    }
    cost += solution.cost;
    dof += static_cast<double>(rows_[radar] - block.count);
  }
  // The sandwich H^-1 M H^-1 (header), M = radar noise + S_XX - T S_XY' - S_XY T + T S_YY T
  // + the exact rows' terms.
  for (Eigen::Index a = 0; a < bias_count_; ++a) {
    for (Eigen::Index c = 0; c < bias_count_; ++c) {
      middle_(a, c) += share_xx_(a, c) - tau_[a] * share_xy_(c, a) - share_xy_(a, c) * tau_[c] +
                       tau_[a] * share_yy_(a, c) * tau_[c];
    }
  }
  add_exact_rows_to_middle();
  work_.noalias() = middle_ * inverse_normal_;
  result_.bias_covariance.noalias() = inverse_normal_ * work_;
  result_.summary.final_cost = result_.summary.initial_cost = cost;
  if (robust) {  // DESIGN D6: G8 on the squares of the rows kept, not their weighted sum,
    // over the radars solved, as the degrees of freedom are (a radar whose
    // biases are all known has rows but nothing solved)
    cost = 0.0;
    std::size_t reports = 0;
    for (const Record& record : records_) {
      if (!solved_[static_cast<std::size_t>(record.radar)]) continue;
      ++reports;
      if (!record.dropped) cost += squared_norm(record);
    }
    for (std::size_t i = 0; i < exact_.size(); ++i) {
      if (!solved_[i]) continue;
      reports += exact_[i].size();
      for (const ExactRow& row : exact_[i]) {
        if (!row.dropped) cost += squared_norm(row, static_cast<int>(i));
      }
    }
    if (result_.summary.status == Status::converged &&
        !RobustLoss::plausible_drops(dropped, reports)) {
      result_.summary.status = Status::poor_fit;
    }
  }
  result_.summary.fit = fit_test(cost, dof);  // DESIGN G8
  result_.summary.status = judged(result_.summary.status, result_.summary.fit);
  return result_;
}

// ------------------------------------------------------------ registry entry

namespace {

class PolarRegressionRunner final : public RegistrationRunner {
 public:
  PolarRegressionRunner(const model::RegistrationSetup& setup, std::size_t reports,
                        const PolarRegressionOptions& options)
      : estimator_(setup, reports, options) {}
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

class PolarRegressionStream final : public ReportStream {
 public:
  PolarRegressionStream(const model::RegistrationSetup& setup,
                        const PolarRegressionOptions& options)
      : estimator_(setup, 0, options) {}
  void add(const model::Report& report) override { estimator_.add(report); }
  const RegistrationEstimate& estimate() override { return estimator_.estimate(); }

 private:
  PolarRegression estimator_;
};

class ConfiguredPolarRegression final : public EstimatorForms<GeneralModelForms> {
 public:
  explicit ConfiguredPolarRegression(const PolarRegressionOptions& options) : options_(options) {}
  RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                        std::span<const model::Report> reports) const override {
    // Recorded reports come in any order: the estimator takes them by stamp.
    std::vector<model::Report> sorted;
    if (!model::in_stamp_order(reports)) sorted = model::sorted_by_stamp(reports);
    PolarRegression estimator(setup, reports.size(), options_);
    for (const model::Report& r : sorted.empty() ? reports : sorted) estimator.add(r);
    return estimator.estimate();
  }
  std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                             std::size_t reports) const override {
    return std::make_unique<PolarRegressionRunner>(setup, reports, options_);
  }
  std::unique_ptr<ReportStream> stream(const model::RegistrationSetup& setup) const override {
    return std::make_unique<PolarRegressionStream>(setup, options_);
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    return options_.loss.settings();
  }

 private:
  PolarRegressionOptions options_;
};

constexpr OptionHelp kPolarRegressionOwnOptions[] = {
    {"time_bias_bound_s", "1",
     "largest |time bias| (s) the first-order rows must hold for; rows near a site where they "
     "would not take the exact model"},
};
constexpr auto kPolarRegressionOptions = with_loss_options(kPolarRegressionOwnOptions);

std::unique_ptr<ConfiguredEstimator> configure_polar_regression(OptionReader& reader) {
  PolarRegressionOptions options;
  options.time_bias_bound_s = reader.non_negative("time_bias_bound_s", options.time_bias_bound_s);
  options.loss = read_loss_options(reader);
  return std::make_unique<ConfiguredPolarRegression>(options);
}

}  // namespace

const EstimatorEntry kPolarRegressionEstimator{
    "polar-regression",
    "each radar's biases regressed on a locally fitted reference track, closed form away from "
    "the sites (DESIGN G6)",
    kPolarRegressionOptions,
    configure_polar_regression,
    ConfiguredPolarRegression::kModels,
    polar_regression_unsupported};
BIASREG_REGISTER_ESTIMATOR(kPolarRegressionEstimator, 70);

}  // namespace biasreg::est
