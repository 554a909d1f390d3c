// DESIGN G3.
#include "estimators/trajectory_ml.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <string>
#include <limits>
#include <optional>
#include <vector>

#include "estimators/goodness_of_fit.hpp"
#include "model/radar_model.hpp"

namespace biasreg::est {
namespace {

// Up to 32 values, on the stack.
class Chunks {
 public:
  void push_back(double v) { values_[size_++] = v; }
  double back() const { return values_[size_ - 1]; }
  bool empty() const { return size_ == 0; }
  std::size_t size() const { return size_; }
  double operator[](std::size_t i) const { return values_[i]; }
  const double* begin() const { return values_.data(); }
  const double* end() const { return values_.data() + size_; }

 private:
  std::array<double, 32> values_{};
  std::size_t size_ = 0;
};

// Least-squares line p(t) = a + b t through the points; b = 0 for one point.
void fit_line(std::span<const double> t, std::span<const Eigen::Vector2d> p, Eigen::Vector2d& a,
              Eigen::Vector2d& b) {
  const double n = static_cast<double>(t.size());
  double t_mean = 0.0;
  Eigen::Vector2d p_mean = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < t.size(); ++k) {
    t_mean += t[k] / n;
    p_mean += p[k] / n;
  }
  double stt = 0.0;
  Eigen::Vector2d stp = Eigen::Vector2d::Zero();
  for (std::size_t k = 0; k < t.size(); ++k) {
    stt += (t[k] - t_mean) * (t[k] - t_mean);
    stp += (t[k] - t_mean) * (p[k] - p_mean);
  }
  b = stt > 0.0 ? Eigen::Vector2d(stp / stt) : Eigen::Vector2d::Zero();
  a = p_mean - b * t_mean;
}

}  // namespace

model::MotionParameters fit_motion(model::MotionKind kind, std::span<const double> times_s,
                                   std::span<const Eigen::Vector2d> positions_m) {
  model::MotionParameters theta = model::MotionParameters::Zero();
  if (times_s.empty()) return theta;
  Eigen::Vector2d a, b;
  fit_line(times_s, positions_m, a, b);
  switch (kind) {
    case model::MotionKind::stationary: {
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (const Eigen::Vector2d& p : positions_m)
        mean += p / static_cast<double>(positions_m.size());
      theta.head<2>() = mean;
      break;
    }
    case model::MotionKind::constant_velocity:
      theta.head<4>() << a, b;
      break;
    case model::MotionKind::constant_turn: {
      // Headings of straight-line fits to consecutive chunks of the track,
      // unwrapped chunk to chunk, then a line through heading against time:
      // its slope is the turn rate.  Chunks of a few points each keep every
      // chunk's turn well below pi, so a target may loop any number of times.
      double speed = b.norm(), heading = std::atan2(b.y(), b.x()), turn_rate = 0.0;
      const std::size_t n = times_s.size();
      const std::size_t chunks = std::min<std::size_t>(32, n / 3);
      if (chunks >= 2) {
        Chunks t_mid, h_mid, speeds;
        for (std::size_t c = 0; c < chunks; ++c) {
          const std::size_t first = c * n / chunks, last = (c + 1) * n / chunks;
          Eigen::Vector2d ac, bc;
          fit_line(times_s.subspan(first, last - first), positions_m.subspan(first, last - first),
                   ac, bc);
          if (bc.norm() == 0.0) continue;
          double h = std::atan2(bc.y(), bc.x());
          if (!h_mid.empty()) h = h_mid.back() + model::wrap_angle(h - h_mid.back());
          t_mid.push_back(0.5 * (times_s[first] + times_s[last - 1]));
          h_mid.push_back(h);
          speeds.push_back(bc.norm());
        }
        if (t_mid.size() >= 2) {
          double tm = 0.0, hm = 0.0;
          for (std::size_t c = 0; c < t_mid.size(); ++c) {
            tm += t_mid[c] / static_cast<double>(t_mid.size());
            hm += h_mid[c] / static_cast<double>(t_mid.size());
          }
          double stt = 0.0, sth = 0.0;
          for (std::size_t c = 0; c < t_mid.size(); ++c) {
            stt += (t_mid[c] - tm) * (t_mid[c] - tm);
            sth += (t_mid[c] - tm) * (h_mid[c] - hm);
          }
          if (stt > 0.0) turn_rate = sth / stt;
          heading = hm - turn_rate * tm;
          // A line through an arc of angle a has about the chord's speed,
          // v sin(a/2) / (a/2).
          double mean_speed = 0.0;
          for (double v : speeds) mean_speed += v / static_cast<double>(speeds.size());
          const double half_arc =
              0.5 * turn_rate * (times_s.back() - times_s.front()) / static_cast<double>(chunks);
          speed = mean_speed * (half_arc != 0.0 ? half_arc / std::sin(half_arc) : 1.0);
        }
      }
      theta.head<5>() << 0.0, 0.0, speed, heading, turn_rate;
      // Given the rest, the best start position is the mean offset.
      Eigen::Vector2d offset = Eigen::Vector2d::Zero();
      for (std::size_t k = 0; k < times_s.size(); ++k) {
        offset += (positions_m[k] - model::motion_position(kind, theta, times_s[k])) /
                  static_cast<double>(times_s.size());
      }
      theta.head<2>() = offset;
      break;
    }
  }
  return theta;
}

namespace {

// On the earth (DESIGN A2): a target's height at t = 0 and climb (or its
// height alone) by a least-squares line through the heights its reports
// give (fixes first, else the SSR altitudes).
template <class Segment>
void fit_height(const RegistrationProblem& problem, std::span<const std::size_t> of_target,
                double level_m, Segment vertical, StartScratch& scratch) {
  std::vector<double>& t = scratch.height_times;
  std::vector<double>& h = scratch.heights;
  t.clear();
  h.clear();
  for (const bool fixes : {true, false}) {
    for (const std::size_t k : of_target) {
      const model::Report& r = problem.reports()[k];
      const model::SensorModel& sensor = problem.sensors()[r.sensor];
      if (sensor.has_biases() == fixes) continue;
      if (const std::optional<double> height = sensor.located_height(r.value)) {
        t.push_back(r.time_s);
        h.push_back(*height);
      }
    }
    if (!t.empty()) break;
  }
  vertical.setZero();
  if (t.empty()) {
    // No height of its own (a PSR's plots alone): level with the rest of the
    // traffic (level_m), or at an en-route height.  A start level with the
    // radar (0) is a saddle: the slant range does not change with the height there.
    vertical[0] = level_m;
    return;
  }
  double tm = 0.0, hm = 0.0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    tm += t[k] / static_cast<double>(t.size());
    hm += h[k] / static_cast<double>(t.size());
  }
  double stt = 0.0, sth = 0.0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    stt += (t[k] - tm) * (t[k] - tm);
    sth += (t[k] - tm) * (h[k] - hm);
  }
  const double climb = vertical.size() > 1 && stt > 0.0 ? sth / stt : 0.0;
  vertical[0] = hm - climb * tm;
  if (vertical.size() > 1) vertical[1] = climb;
}

}  // namespace

namespace {

// DESIGN D6: with a robust loss the start must not be pulled by the outliers
// either: a clutter plot 100 km off moves a least-squares line through 150
// plots by most of a kilometre, and the solve from there can settle with a
// target's true plots beyond the gate.  A point is clutter to the start when
// the median of its distances to its four neighbours in time exceeds 10
// times the median of that over the track (a track's points lie a scan's
// travel apart; clutter lies tens of kilometres off them), which needs no
// model of the motion, so it also holds on a turn the line cannot follow.
model::MotionParameters trimmed_fit(model::MotionKind kind, std::vector<double>& times,
                                    std::vector<Eigen::Vector2d>& points, StartScratch& scratch) {
  const std::size_t n = points.size();
  if (n < 5) return fit_motion(kind, times, points);
  std::vector<double>& spread = scratch.distances;
  spread.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    std::array<double, 4> d{};
    std::size_t count = 0;
    for (std::size_t i = k >= 2 ? k - 2 : 0; i <= std::min(n - 1, k + 2) && count < d.size(); ++i) {
      if (i != k) d[count++] = (points[i] - points[k]).norm();
    }
    for (std::size_t a = 1; a < count; ++a) {  // insertion sort of at most four
      for (std::size_t b = a; b > 0 && d[b] < d[b - 1]; --b) std::swap(d[b], d[b - 1]);
    }
    spread[k] = count % 2 == 1 ? d[count / 2] : 0.5 * (d[count / 2 - 1] + d[count / 2]);
  }
  scratch.sorted.assign(spread.begin(), spread.end());
  const auto middle = scratch.sorted.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(scratch.sorted.begin(), middle, scratch.sorted.end());
  const double bound = 10.0 * *middle;
  std::size_t kept = 0;
  for (std::size_t k = 0; k < n; ++k) kept += spread[k] <= bound ? 1 : 0;
  if (kept >= 3 && kept < n) {  // (fewer than three: every point, as without a loss)
    kept = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (!(spread[k] <= bound)) continue;
      times[kept] = times[k];
      points[kept++] = points[k];
    }
    times.resize(kept);
    points.resize(kept);
  }
  return fit_motion(kind, times, points);
}

}  // namespace

void fit_targets(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch) {
  const model::RegistrationSetup& setup = problem.setup();
  const model::ParameterLayout& layout = problem.layout();
  std::vector<double>& times = scratch.times;
  std::vector<Eigen::Vector2d>& points = scratch.points;
  // Each target's reports, found in one pass (a long recording in segments
  // has thousands of targets), and the traffic's mean height.
  const std::span<const model::Report> reports = problem.reports();
  std::vector<std::size_t>& first = scratch.first;
  std::vector<std::size_t>& by_target = scratch.by_target;
  first.assign(setup.targets.size() + 1, 0);
  double sum = 0.0;
  long count = 0;
  for (const model::Report& r : reports) {
    ++first[static_cast<std::size_t>(r.target) + 1];
    if (const auto height = problem.sensors()[r.sensor].located_height(r.value)) {
      sum += *height;
      ++count;
    }
  }
  const double level = count > 0 ? sum / static_cast<double>(count) : model::kEnRouteHeight_m;
  for (std::size_t j = 0; j < setup.targets.size(); ++j) first[j + 1] += first[j];
  by_target.resize(reports.size());
  std::vector<std::size_t>& next = scratch.next;
  next.assign(first.begin(), first.end() - 1);
  for (std::size_t k = 0; k < reports.size(); ++k) {
    by_target[next[static_cast<std::size_t>(reports[k].target)]++] = k;
  }
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    times.clear();
    points.clear();
    const std::span<const std::size_t> of_target(by_target.data() + first[j],
                                                  first[j + 1] - first[j]);
    for (const std::size_t k : of_target) {
      const model::Report& r = reports[k];
      const model::SensorModel& sensor = problem.sensors()[r.sensor];
      if (!sensor.has_biases()) {
        times.push_back(r.time_s);
        points.push_back(sensor.locate(r.value, model::RadarBiases::Zero()));
      }
    }
    // Fixes at fewer distinct stamps than the motion needs (1 stationary, 2
    // constant velocity, 3 constant turn) do not determine it: the radar plots.
    std::size_t distinct = 0;
    for (std::size_t k = 0; k < times.size(); ++k) {
      distinct += (k == 0 || times[k] != times[k - 1]) ? 1 : 0;
    }
    const std::size_t needed = setup.targets[j].kind == model::MotionKind::stationary      ? 1
                               : setup.targets[j].kind == model::MotionKind::constant_turn ? 3
                                                                                           : 2;
    if (distinct < needed) {
      times.clear();
      points.clear();
    }
    if (times.empty()) {  // no reference: the radar plots, de-biased as far as known
      for (const std::size_t k : of_target) {
        const model::Report& r = reports[k];
        const model::SensorModel& sensor = problem.sensors()[r.sensor];
        if (!sensor.has_biases()) continue;
        const model::RadarBiases b = layout.sensor_biases(r.sensor, x);
        times.push_back(sensor.measured_time(r.time_s, b));
        points.push_back(sensor.locate(r.value, b));
      }
    }
    const int plane = model::parameter_count(setup.targets[j].kind);
    const int m = layout.target_size(static_cast<int>(j));
    const int offset = layout.target_offset(static_cast<int>(j));
    x.segment(offset, plane) =
        problem.loss().robust()
            ? trimmed_fit(setup.targets[j].kind, times, points, scratch).head(plane)
            : fit_motion(setup.targets[j].kind, times, points).head(plane);
    if (m > plane) {
      fit_height(problem, of_target, level, x.segment(offset + plane, m - plane), scratch);
    }
  }
}

namespace {

// The track's position at t by linear interpolation between the points that
// bracket it; false outside the track or across a gap of more than a minute.
bool interpolate(std::span<const TrackPoint> track, double t, Eigen::Vector2d& p) {
  if (track.empty() || t < track.front().time_s || t > track.back().time_s) return false;
  const auto after =
      std::upper_bound(track.begin(), track.end(), t,
                       [](double time, const TrackPoint& q) { return time < q.time_s; });
  if (after == track.end()) {
    p = track.back().position_m;
    return true;
  }
  const TrackPoint& b = *after;
  const TrackPoint& a = *(after - 1);
  const double gap = b.time_s - a.time_s;
  if (!(gap <= 60.0)) return false;
  const double f = gap > 0.0 ? (t - a.time_s) / gap : 0.0;
  p = a.position_m + f * (b.position_m - a.position_m);
  return true;
}

// A report converted to a position with the biases b, at its measured time.
TrackPoint located(const model::SensorModel& sensor, const model::Report& r,
                   const model::RadarBiases& b) {
  return {sensor.measured_time(r.time_s, b), sensor.locate(r.value, b)};
}

// The angle of the rotation about the origin that best maps the q_k onto the
// p_k in least squares (2-D Procrustes): atan2(sum q x p, sum q . p).
struct RotationSums {
  double cross = 0.0, dot = 0.0;
  long count = 0;
  void add(const Eigen::Vector2d& q, const Eigen::Vector2d& p) {
    cross += q.x() * p.y() - q.y() * p.x();
    dot += q.dot(p);
    ++count;
  }
  double angle() const { return std::atan2(cross, dot); }
};

}  // namespace

// DESIGN G8's start: each radar's bearing bias from a closed-form alignment
// of its plots (converted with the biases known so far) to the reference's
// fixes of the same targets, a rotation about its site; a radar that no
// reference meets is aligned to the first radar's picture by a 2-D rigid fit
// (rotation psi and translation T, Procrustes).  For a picture P_k = s_k +
// R(e_k)(p - s_k) left rotated by e_k about its site, the fit of radar i onto
// radar d gives psi = e_d - e_i and R(e_d)(s_i - s_d) = T - s_d + R(psi) s_i:
// the translation tells the first radar's own rotation e_d, weighted over the
// radars by the baseline's square.  Range, gain and time biases are left to
// the full solve.
void align_bearings(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch) {
  const model::RegistrationSetup& setup = problem.setup();
  const model::ParameterLayout& layout = problem.layout();
  const std::size_t radars = setup.radars.size(), targets = setup.targets.size();
  std::vector<std::vector<TrackPoint>>& fixes = scratch.fixes;
  std::vector<std::vector<TrackPoint>>& plot_tracks = scratch.plots;  // radar-major
  fixes.resize(targets);
  plot_tracks.resize(radars * targets);
  for (auto& track : fixes) track.clear();
  for (auto& track : plot_tracks) track.clear();
  auto plots = [&](std::size_t i, std::size_t j) -> std::vector<TrackPoint>& {
    return plot_tracks[i * targets + j];
  };
  // The fixes first; then the plots of the targets they track (a plot of
  // another target is located only if a rigid fit below needs it: the
  // conversion is most of the start's time on the earth).
  for (const model::Report& r : problem.reports()) {
    const model::SensorModel& sensor = problem.sensors()[r.sensor];
    if (!sensor.has_biases()) {
      fixes[static_cast<std::size_t>(r.target)].push_back(
          located(sensor, r, layout.sensor_biases(r.sensor, x)));
    }
  }
  // Radar plots of the targets for which `wanted` holds.
  const auto locate_plots = [&](auto wanted) {
    for (const model::Report& r : problem.reports()) {
      const std::size_t j = static_cast<std::size_t>(r.target);
      const model::SensorModel& sensor = problem.sensors()[r.sensor];
      if (!sensor.has_biases()) continue;
      const std::size_t i = static_cast<std::size_t>(setup.radar_of(r.sensor));
      if (wanted(i, j)) plots(i, j).push_back(located(sensor, r, layout.sensor_biases(r.sensor, x)));
    }
  };
  // One radar's plots of one target are in stamp order, so in measured-time
  // order too (one time bias); fixes in stamp order.  Reports given otherwise
  // are sorted here (std::sort: a stable sort would allocate).
  auto by_time = [](const TrackPoint& a, const TrackPoint& b) { return a.time_s < b.time_s; };
  const auto sort_tracks = [&](std::vector<std::vector<TrackPoint>>& tracks) {
    for (auto& track : tracks) {
      if (!std::is_sorted(track.begin(), track.end(), by_time)) {
        std::sort(track.begin(), track.end(), by_time);
      }
    }
  };
  locate_plots([&](std::size_t, std::size_t j) { return !fixes[j].empty(); });
  sort_tracks(plot_tracks);
  sort_tracks(fixes);
  std::vector<double>& rotation = scratch.rotation;  // e_i, left in radar i's picture
  std::vector<double>& psi = scratch.psi;
  rotation.assign(radars, 0.0);
  psi.assign(radars, 0.0);
  std::vector<char>& aligned = scratch.aligned;
  std::vector<char>& fitted = scratch.fitted;
  aligned.assign(radars, 0);
  fitted.assign(radars, 0);
  for (std::size_t i = 0; i < radars; ++i) {
    RotationSums sums;
    const Eigen::Vector2d& site = setup.radars[i].site_m;
    for (std::size_t j = 0; j < targets; ++j) {
      for (const TrackPoint& q : plots(i, j)) {
        Eigen::Vector2d p;
        if (interpolate(fixes[j], q.time_s, p)) sums.add(q.position_m - site, p - site);
      }
    }
    if (sums.count >= 2) {
      rotation[i] = -sums.angle();
      aligned[i] = 1;
    }
  }
  // Radars no reference meets: a rigid fit onto the first radar's picture,
  // over all their plots.
  const std::size_t d = 0;
  bool rigid = false;
  for (std::size_t i = 0; i < radars; ++i) rigid = rigid || (!aligned[i] && i != d);
  if (rigid) {
    locate_plots([&](std::size_t i, std::size_t j) {
      return fixes[j].empty() && (i == d || !aligned[i]);
    });
    sort_tracks(plot_tracks);
  }
  double sin_sum = 0.0, cos_sum = 0.0;
  for (std::size_t i = 0; i < radars; ++i) {
    if (aligned[i] || i == d) continue;
    auto& pairs = scratch.pairs;  // (P_i, P_d)
    pairs.clear();
    for (std::size_t j = 0; j < targets; ++j) {
      for (const TrackPoint& q : plots(i, j)) {
        Eigen::Vector2d p;
        if (interpolate(plots(d, j), q.time_s, p)) pairs.emplace_back(q.position_m, p);
      }
    }
    if (pairs.size() < 3) continue;
    Eigen::Vector2d q_mean = Eigen::Vector2d::Zero(), p_mean = Eigen::Vector2d::Zero();
    for (const auto& [q, p] : pairs) {
      q_mean += q / static_cast<double>(pairs.size());
      p_mean += p / static_cast<double>(pairs.size());
    }
    RotationSums sums;
    for (const auto& [q, p] : pairs) sums.add(q - q_mean, p - p_mean);
    psi[i] = sums.angle();
    fitted[i] = 1;
    const double c = std::cos(psi[i]), sn = std::sin(psi[i]);
    auto rotate = [&](const Eigen::Vector2d& v) {
      return Eigen::Vector2d(c * v.x() - sn * v.y(), sn * v.x() + c * v.y());
    };
    const Eigen::Vector2d T = p_mean - rotate(q_mean);
    const Eigen::Vector2d& s_i = setup.radars[i].site_m;
    const Eigen::Vector2d& s_d = setup.radars[d].site_m;
    const Eigen::Vector2d baseline = s_i - s_d, w = T - s_d + rotate(s_i);
    const double weight = baseline.squaredNorm();
    if (weight > 0.0) {
      const double e_d =
          model::wrap_angle(std::atan2(w.y(), w.x()) - std::atan2(baseline.y(), baseline.x()));
      sin_sum += weight * std::sin(e_d);
      cos_sum += weight * std::cos(e_d);
    }
  }
  const int d_bearing = layout.bias_index(static_cast<int>(d), model::BiasKind::bearing_bias);
  if (!aligned[d]) {
    rotation[d] =
        d_bearing >= 0 && (sin_sum != 0.0 || cos_sum != 0.0) ? std::atan2(sin_sum, cos_sum) : 0.0;
  }
  for (std::size_t i = 0; i < radars; ++i) {
    if (fitted[i]) rotation[i] = rotation[d] - psi[i];
  }
  for (std::size_t i = 0; i < radars; ++i) {
    const int at = layout.bias_index(static_cast<int>(i), model::BiasKind::bearing_bias);
    // A counter-clockwise turn of the picture is a clockwise azimuth's -.
    const double sense = problem.sensors()[setup.radar_sensor(static_cast<int>(i))].angle_sense();
    if (at >= 0) x[at] = model::wrap_angle(x[at] + sense * rotation[i]);
  }
}

bool rotation_unseen(const RegistrationProblem& problem, const StartScratch& scratch) {
  const model::ParameterLayout& layout = problem.layout();
  for (std::size_t i = 0; i < scratch.aligned.size(); ++i) {
    const int at = layout.bias_index(static_cast<int>(i), model::BiasKind::bearing_bias);
    if (at >= 0 && scratch.aligned[i] == 0) return true;
  }
  return false;
}

void initial_guess(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch) {
  x.setZero(problem.layout().size());   // estimated biases start at 0 ...
  align_bearings(problem, x, scratch);  // ... but the bearings, aligned
  fit_targets(problem, x, scratch);
}

Eigen::VectorXd initial_guess(const RegistrationProblem& problem) {
  Eigen::VectorXd x;
  StartScratch scratch;
  initial_guess(problem, x, scratch);
  return x;
}

TrajectoryMlSolver::TrajectoryMlSolver(const model::RegistrationSetup& setup,
                                       const TrajectoryMlOptions& options)
    : setup_(setup), options_(options), problem_(setup_, {}) {
  problem_.set_loss(options.loss);
  const int n = problem_.layout().size();
  delta_.setZero(n);
  trial_.setZero(n);
  result_.x.setZero(n);
}

double TrajectoryMlSolver::linearize(const Eigen::VectorXd& x) {
  if (have_trial_ && trial_x_ == x) {  // the accepted trial point: its equations are built
    std::swap(system_, trial_system_);
    have_trial_ = false;
    return system_.cost;
  }
  problem_.linearize(x, system_);
  return system_.cost;
}

bool TrajectoryMlSolver::step(double damping, Eigen::VectorXd& delta) {
  return solve_arrowhead(system_, problem_.layout(), damping, delta, nullptr, work_);
}

double TrajectoryMlSolver::trial_cost(const Eigen::VectorXd& x) {
  // Gauss-Newton accepts most trial points, and the next iteration is
  // linearised there: its normal equations are built now, with the cost.
  problem_.linearize(x, trial_system_);
  trial_x_ = x;
  have_trial_ = true;
  return trial_system_.cost;
}

void TrajectoryMlSolver::solve_from_x() {
  problem_.set_reports(problem_.reports());  // nothing dropped
  have_trial_ = false;  // (and below, whenever the loss or the reports kept change)
  const RobustLoss& loss = options_.loss;
  // DESIGN D6: the cauchy loss, not convex, starts from the huber fit of the
  // same scale, so that a start pulled by the outliers does not lock inliers
  // out; then the reports beyond the gate of this first fit are dropped and
  // the fit is made again from it without them.
  if (loss.kind == LossKind::cauchy) {
    RobustLoss huber = loss;
    huber.kind = LossKind::huber;
    problem_.set_loss(huber);
    have_trial_ = false;
  }
  result_.summary = solve_least_squares(*this, result_.x, delta_, trial_, options_.solver);
  auto solve_again = [&] {
    const LeastSquaresSummary first = result_.summary;
    result_.summary = solve_least_squares(*this, result_.x, delta_, trial_, options_.solver);
    result_.summary.initial_cost = first.initial_cost;
    result_.summary.iterations += first.iterations;
    result_.summary.dropped = first.dropped;
  };
  if (loss.kind == LossKind::cauchy) {
    problem_.set_loss(loss);
    have_trial_ = false;
    if (result_.summary.status != Status::singular) solve_again();
  }
  if (loss.gated() && result_.summary.status != Status::singular) {
    result_.summary.dropped = problem_.gate(result_.x);
    have_trial_ = false;
    if (result_.summary.dropped > 0) solve_again();
  }
  if (result_.summary.status != Status::singular) {
    linearize(result_.x);  // the information at the solution
    if (!solve_arrowhead(system_, problem_.layout(), 0.0, delta_, &result_.bias_covariance,
                         work_)) {
      result_.summary.status = Status::singular;
    }
  }
  // DESIGN G8: every residual of every report kept, less every unknown they
  // determine (a target without reports has none); the cost their squares
  // (DESIGN D6: not the robust loss's).
  const double dof = problem_.kept_rows() - static_cast<double>(problem_.seen_unknowns() -
                                                                 work_.rank_deficiency);
  const bool squared = !loss.robust() && result_.summary.dropped == 0;
  result_.summary.fit = fit_test(
      squared ? result_.summary.final_cost : problem_.squared_cost(result_.x), dof);
  result_.summary.status = judged(result_.summary.status, result_.summary.fit);
  if (!RobustLoss::plausible_drops(result_.summary.dropped, problem_.reports().size()) &&
      result_.summary.status == Status::converged) {
    result_.summary.status = Status::poor_fit;
  }
}

const RegistrationEstimate& TrajectoryMlSolver::solve(std::span<const model::Report> reports,
                                                      const Eigen::VectorXd* start, bool restart) {
  problem_.set_reports(reports);
  // The attempts, until one passes G8: the given start, the aligned start,
  // then the aligned start turned by each of kTurns (every estimated bearing
  // bias at once: the common rotation is what the alignment cannot see
  // without a reference, so they are tried only when some estimated bearing
  // bias was aligned without one), keeping the lowest cost.
  bool have_best = false;
  int attempts = start != nullptr && !restart ? 1 : 2 + static_cast<int>(kTurns.size());
  for (int a = start ? 0 : 1; a < attempts; ++a) {
    if (a == 0) {
      result_.x = *start;
    } else {
      result_.x.setZero(problem_.layout().size());
      align_bearings(problem_, result_.x, scratch_);
      if (a >= 2) turn_bearings(result_.x, kTurns[static_cast<std::size_t>(a - 2)]);
      fit_targets(problem_, result_.x, scratch_);
    }
    solve_from_x();
    ++result_.summary.attempts;
    if (a == 1 && !rotation_unseen(problem_, scratch_)) attempts = 2;  // no turn to try
    if (result_.summary.status == Status::converged) {
      if (have_best) result_.summary.attempts += best_.summary.attempts;
      have_best = false;
      break;
    }
    const bool better = !have_best || (result_.summary.status != Status::singular &&
                                       (best_.summary.status == Status::singular ||
                                        result_.summary.final_cost < best_.summary.final_cost));
    if (better) {
      const int tried = have_best ? best_.summary.attempts : 0;
      best_ = result_;
      best_.summary.attempts += tried;
    } else {
      best_.summary.attempts += result_.summary.attempts;
    }
    have_best = true;
    // A start that cannot be solved, or a fit that fails for want of a
    // model (the same cost from a different basin), gains nothing from more turns.
    if (a >= 1 && result_.summary.status == Status::singular) break;
  }
  if (have_best) result_ = best_;
  // Report bearing biases wrapped, as everywhere.
  const model::ParameterLayout& layout = problem_.layout();
  for (int i = 0; i < layout.bias_count(); ++i) {
    if (layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias) {
      result_.x[i] = model::wrap_angle(result_.x[i]);
    }
  }
  return result_;
}

void TrajectoryMlSolver::turn_bearings(Eigen::VectorXd& x, double angle) const {
  const model::ParameterLayout& layout = problem_.layout();
  for (int i = 0; i < layout.bias_count(); ++i) {
    if (layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias) {
      x[i] = model::wrap_angle(x[i] + angle);
    }
  }
}

namespace {

// T5: the segments with their windows [start_s, start_s + length_s).
struct Windows {
  model::Segmentation cut;
  std::vector<double> start_s, length_s;
};

// A segment's own test is looser than G8's (a false alarm of 1 %, not
// 1e-4): a turn spread over a few segments raises each one's cost by less
// than G8's margin, yet their sum fails the whole fit.  A segment cut
// without need costs its unknowns' share of information, no more.
inline constexpr double kSegmentFalseAlarm = 0.01;

// Each segment's squared whitened residuals at x and its rows (with a gate,
// the reports beyond it at x left out).
struct SegmentFit {
  std::vector<double> cost, rows;
};
SegmentFit segment_fit(const RegistrationProblem& problem, const Eigen::VectorXd& x) {
  const std::size_t segments = problem.setup().targets.size();
  SegmentFit fit{std::vector<double>(segments, 0.0), std::vector<double>(segments, 0.0)};
  for (const model::Report& r : problem.reports()) {
    const double s = problem.residual(r, x).squaredNorm();
    if (problem.loss().beyond_gate(s)) continue;
    const auto j = static_cast<std::size_t>(r.target);
    fit.cost[j] += s;
    fit.rows[j] += problem.sensors()[r.sensor].dimension();
  }
  return fit;
}

// The test at kSegmentFalseAlarm, its thresholds by whole degrees of freedom
// computed on first use; false with nothing to test.
class SegmentTest {
 public:
  bool fails(double cost, double dof) {
    if (!(dof >= 1.0)) return false;
    const auto whole = static_cast<std::size_t>(dof);
    if (whole >= threshold_.size()) threshold_.resize(whole + 1, 0.0);
    if (threshold_[whole] == 0.0) threshold_[whole] = chi2_upper_quantile(dof, kSegmentFalseAlarm);
    return cost > threshold_[whole];
  }

 private:
  std::vector<double> threshold_;
};

// The segments to cut: those whose own fit fails the test (their cost
// against their rows less their unknowns); when none does, every segment of
// a track whose segments together fail it (a bend spread thinner than one
// segment's test sees).  Only segments of at least 2 min_s.
std::vector<char> misfit_segments(const RegistrationProblem& problem, const Eigen::VectorXd& x,
                                  const std::vector<int>& target_of,
                                  const std::vector<double>& length_s, double min_s) {
  const std::size_t segments = problem.setup().targets.size();
  const SegmentFit fit = segment_fit(problem, x);
  SegmentTest test;
  std::vector<char> misfit(segments, 0);
  bool any = false;
  for (std::size_t j = 0; j < segments; ++j) {
    const double dof = fit.rows[j] - problem.layout().target_size(static_cast<int>(j));
    misfit[j] = 0.5 * length_s[j] >= min_s && test.fails(fit.cost[j], dof) ? 1 : 0;
    any = any || misfit[j] != 0;
  }
  if (any) return misfit;
  std::size_t tracks = 0;
  for (const int t : target_of) tracks = std::max(tracks, static_cast<std::size_t>(t) + 1);
  std::vector<double> cost(tracks, 0.0), dof(tracks, 0.0);
  for (std::size_t j = 0; j < segments; ++j) {
    const auto t = static_cast<std::size_t>(target_of[j]);
    cost[t] += fit.cost[j];
    dof[t] += fit.rows[j] - problem.layout().target_size(static_cast<int>(j));
  }
  std::vector<char> failed(tracks, 0);
  for (std::size_t t = 0; t < tracks; ++t) failed[t] = test.fails(cost[t], dof[t]) ? 1 : 0;
  for (std::size_t j = 0; j < segments; ++j) {
    misfit[j] = 0.5 * length_s[j] >= min_s && failed[static_cast<std::size_t>(target_of[j])] != 0;
  }
  return misfit;
}

// Whether the finer fit's drop in cost is more than its added unknowns
// explain: (dJ / dp) / (J / dof) above F_{dp, dof}^-1(0.99).  An understated
// noise fails G8 in every segment; cutting them all lowers the cost by
// about what the new unknowns absorb, and is refused.
bool cut_explains(const LeastSquaresSummary& coarse, int coarse_unknowns,
                  const LeastSquaresSummary& fine, int fine_unknowns) {
  const double added = fine_unknowns - coarse_unknowns;
  const double dof = fine.fit.degrees_of_freedom;
  if (!(added >= 1.0) || !(dof >= 1.0) || !(fine.fit.cost > 0.0)) return true;
  const double f = ((coarse.fit.cost - fine.fit.cost) / added) / (fine.fit.cost / dof);
  return f > f_upper_quantile(added, dof, kSegmentFalseAlarm);
}

// Each segment marked cut at the middle of its window (first narrowed to
// the half that holds all its reports, while one does), the halves segments
// of their own ("name.0", "name.1"), the others whole; a window narrowed
// below 2 min_s is not cut.  parent[k] is new segment k's segment before.
Windows halved(const Windows& w, std::vector<char> cut, double min_s, std::vector<int>& parent) {
  const model::Segmentation& from = w.cut;
  const std::size_t segments = from.setup.targets.size();
  std::vector<double> first(segments, std::numeric_limits<double>::infinity());
  std::vector<double> last(segments, -std::numeric_limits<double>::infinity());
  for (const model::Report& r : from.reports) {
    const auto j = static_cast<std::size_t>(r.target);
    first[j] = std::min(first[j], r.time_s);
    last[j] = std::max(last[j], r.time_s);
  }
  std::vector<double> start = w.start_s, length = w.length_s;
  for (std::size_t j = 0; j < segments; ++j) {
    while (cut[j] != 0 && 0.5 * length[j] >= min_s) {
      const double middle = start[j] + 0.5 * length[j];
      if (first[j] < middle && last[j] >= middle) break;  // reports on both sides
      if (first[j] >= middle) start[j] = middle;
      length[j] *= 0.5;
    }
    if (0.5 * length[j] < min_s) cut[j] = 0;
  }
  auto side = [&](const model::Report& r) {
    const auto j = static_cast<std::size_t>(r.target);
    return r.time_s < start[j] + 0.5 * length[j] ? 0 : 1;
  };
  Windows out;
  out.cut.setup = from.setup;
  out.cut.setup.targets.clear();
  parent.clear();
  std::vector<std::array<int, 2>> index(segments, {-1, -1});
  for (std::size_t j = 0; j < segments; ++j) {
    for (int h = 0; h < (cut[j] != 0 ? 2 : 1); ++h) {
      index[j][static_cast<std::size_t>(h)] = static_cast<int>(out.cut.setup.targets.size());
      model::TargetSetup t = from.setup.targets[j];
      if (cut[j] != 0) t.name += h == 0 ? ".0" : ".1";
      out.cut.setup.targets.push_back(std::move(t));
      out.cut.target_of.push_back(from.target_of[j]);
      const double part = cut[j] != 0 ? 0.5 * length[j] : length[j];
      out.start_s.push_back(start[j] + (h == 1 ? part : 0.0));
      out.length_s.push_back(part);
      parent.push_back(static_cast<int>(j));
    }
  }
  for (model::ReferenceSetup& reference : out.cut.setup.references) {
    std::vector<int> targets;
    for (const int j : reference.targets) {
      for (const int k : index[static_cast<std::size_t>(j)]) {
        if (k >= 0) targets.push_back(k);
      }
    }
    reference.targets = std::move(targets);
  }
  out.cut.reports = from.reports;
  for (model::Report& r : out.cut.reports) {
    const auto& of = index[static_cast<std::size_t>(r.target)];
    r.target = of[1] >= 0 && side(r) == 1 ? of[1] : of[0];
  }
  return out;
}

// The finer problem's start: the biases as found; a halved segment's
// motion fitted with them, the others' as found.
Eigen::VectorXd finer_start(const RegistrationProblem& coarse, const Eigen::VectorXd& solution,
                            const RegistrationProblem& fine, const std::vector<int>& parent,
                            StartScratch& scratch) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(fine.layout().size());
  const int nb = fine.layout().bias_count();
  x.head(nb) = solution.head(nb);
  fit_targets(fine, x, scratch);
  std::vector<int> children(coarse.setup().targets.size(), 0);
  for (const int j : parent) ++children[static_cast<std::size_t>(j)];
  for (std::size_t k = 0; k < parent.size(); ++k) {
    const int j = parent[k];
    if (children[static_cast<std::size_t>(j)] != 1) continue;
    const int m = fine.layout().target_size(static_cast<int>(k));
    x.segment(fine.layout().target_offset(static_cast<int>(k)), m) =
        solution.segment(coarse.layout().target_offset(j), m);
  }
  return x;
}

}  // namespace

RegistrationEstimate estimate_trajectory_ml(const model::RegistrationSetup& setup,
                                            std::span<const model::Report> reports,
                                            const TrajectoryMlOptions& options,
                                            const Eigen::VectorXd* start) {
  if (options.segment_s <= 0.0) {
    TrajectoryMlSolver solver(setup, options);
    return solver.solve(reports, start);
  }
  // T5: the segments' problem; its biases are the answer.
  TrajectoryMlOptions whole = options;
  whole.segment_s = 0.0;
  Windows w{model::segmented(setup, reports, options.segment_s), {}, {}};
  w.start_s.resize(w.cut.setup.targets.size());
  w.length_s.assign(w.cut.setup.targets.size(), options.segment_s);
  for (const model::Report& r : w.cut.reports) {  // every segment has a report
    w.start_s[static_cast<std::size_t>(r.target)] =
        std::floor(r.time_s / options.segment_s) * options.segment_s;
  }
  RegistrationEstimate r = estimate_trajectory_ml(w.cut.setup, w.cut.reports, whole);
  const int nb = model::ParameterLayout(setup).bias_count();
  // While the fit fails, its misfit segments are halved down to
  // min_segment_s and the finer problem solved from this one's solution.
  std::vector<int> parent;
  StartScratch scratch;
  while (options.min_segment_s > 0.0 && r.summary.status == Status::poor_fit) {
    RegistrationProblem coarse(w.cut.setup, w.cut.reports);
    coarse.set_loss(options.loss);
    const std::vector<char> misfit =
        misfit_segments(coarse, r.x, w.cut.target_of, w.length_s, options.min_segment_s);
    if (std::find(misfit.begin(), misfit.end(), 1) == misfit.end()) break;
    Windows finer = halved(w, misfit, options.min_segment_s, parent);
    if (finer.cut.setup.targets.size() == w.cut.setup.targets.size()) break;  // nothing cut
    RegistrationProblem fine(finer.cut.setup, finer.cut.reports);
    fine.set_loss(options.loss);
    const Eigen::VectorXd x = finer_start(coarse, r.x, fine, parent, scratch);
    TrajectoryMlSolver solver(finer.cut.setup, whole);
    RegistrationEstimate next = solver.solve(finer.cut.reports, &x, false);
    // The coarser fit stands when the finer one did not end in a fit, or
    // when its cost fell by no more than its added unknowns explain.
    const bool fitted = next.summary.status == Status::converged ||
                        next.summary.status == Status::poor_fit;
    const bool kept = fitted && (next.summary.status == Status::converged ||
                                 cut_explains(r.summary, coarse.seen_unknowns(), next.summary,
                                              fine.seen_unknowns()));
    if (!kept) {
      r.summary.iterations += next.summary.iterations;
      r.summary.attempts += next.summary.attempts;
      break;
    }
    next.summary.initial_cost = r.summary.initial_cost;
    next.summary.iterations += r.summary.iterations;
    next.summary.attempts += r.summary.attempts;
    r = std::move(next);
    w = std::move(finer);
  }
  r.segments = static_cast<int>(w.cut.setup.targets.size());
  if (r.x.size() >= nb) r.x = r.x.head(nb).eval();
  return r;
}

// ------------------------------------------------------------ registry entry

namespace {

constexpr OptionHelp kTrajectoryMlOwnOptions[] = {
    {"solver", "gauss-newton", "or levenberg-marquardt"},
    {"max_iterations", "200", "normal-equation evaluations per solve"},
    {"step_tolerance", "1e-10", "|delta_i| <= tol max(1, |x_i|)"},
    {"segment_s", "0", "each track in segments of at most this many seconds, each its own "
                       "motion (0: one motion a track)"},
    {"min_segment_s", "5", "while the fit fails, a segment whose own fit fails is cut in halves "
                           "down to this many seconds (0: never)"},
};
constexpr auto kTrajectoryMlOptions = with_loss_options(kTrajectoryMlOwnOptions);

// Each evaluation starts from the previous one's estimate when that one
// converged; after the first trial nothing is allocated.
class TrajectoryMlRunner final : public RegistrationRunner {
 public:
  TrajectoryMlRunner(const model::RegistrationSetup& setup, const TrajectoryMlOptions& options)
      : solver_(setup, options) {}
  void reset() override { have_start_ = false; }
  const RegistrationEstimate& update(std::span<const model::Report> reports) override {
    const RegistrationEstimate& result = solver_.solve(reports, have_start_ ? &start_ : nullptr);
    // DESIGN G8: only a fit that passes its test starts the next evaluation.
    if (result.summary.status == Status::converged && result.x.allFinite()) {
      start_ = result.x;
      have_start_ = true;
    }
    return result;
  }

 private:
  TrajectoryMlSolver solver_;
  Eigen::VectorXd start_;
  bool have_start_ = false;
};

// T5: each evaluation's segments are its own problem, solved from its start
// (its segments differ from the last evaluation's).
class SegmentedRunner final : public RegistrationRunner {
 public:
  SegmentedRunner(const model::RegistrationSetup& setup, const TrajectoryMlOptions& options)
      : setup_(setup), options_(options) {}
  void reset() override {}
  const RegistrationEstimate& update(std::span<const model::Report> reports) override {
    result_ = estimate_trajectory_ml(setup_, reports, options_);
    return result_;
  }

 private:
  model::RegistrationSetup setup_;
  TrajectoryMlOptions options_;
  RegistrationEstimate result_;
};

class ConfiguredTrajectoryMl final : public EstimatorForms<GeneralModelForms> {
 public:
  explicit ConfiguredTrajectoryMl(const TrajectoryMlOptions& options) : options_(options) {}
  RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                        std::span<const model::Report> reports) const override {
    return estimate_trajectory_ml(setup, reports, options_);
  }
  std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                             std::size_t) const override {
    if (options_.segment_s > 0.0) return std::make_unique<SegmentedRunner>(setup, options_);
    return std::make_unique<TrajectoryMlRunner>(setup, options_);
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    auto settings = options_.loss.settings();
    settings.insert(settings.begin(), {"solver", std::string(to_string(options_.solver.kind))});
    if (options_.segment_s > 0.0) {
      char text[32];
      const auto end = std::to_chars(text, text + sizeof text, options_.segment_s).ptr;
      settings.emplace_back("segment_s", std::string(text, end));
      const auto least = std::to_chars(text, text + sizeof text, options_.min_segment_s).ptr;
      settings.emplace_back("min_segment_s", std::string(text, least));
    }
    return settings;
  }

 private:
  TrajectoryMlOptions options_;
};

std::unique_ptr<ConfiguredEstimator> configure_trajectory_ml(OptionReader& reader) {
  TrajectoryMlOptions o;
  o.solver = read_solver_options(reader, o.solver, false);
  o.loss = read_loss_options(reader);
  o.segment_s = reader.non_negative("segment_s", 0.0);
  if (o.segment_s > 0.0 && !(o.segment_s >= 1.0 && o.segment_s <= 1e7)) {
    reader.fail("segment_s", "must be 0 (one motion a track) or in [1, 1e7] s");
  }
  o.min_segment_s = reader.non_negative("min_segment_s", o.min_segment_s);
  if (o.min_segment_s > 0.0 && !(o.min_segment_s >= 1.0 && o.min_segment_s <= 1e7)) {
    reader.fail("min_segment_s", "must be 0 (never cut) or in [1, 1e7] s");
  }
  return std::make_unique<ConfiguredTrajectoryMl>(o);
}

}  // namespace

const EstimatorEntry kTrajectoryMlEstimator{
    "trajectory-ml",
    "trajectory maximum likelihood over every bias and target motion, targets eliminated by "
    "Schur complement (DESIGN G3)",
    kTrajectoryMlOptions, configure_trajectory_ml, ConfiguredTrajectoryMl::kModels};
BIASREG_REGISTER_ESTIMATOR(kTrajectoryMlEstimator, 60);

}  // namespace biasreg::est
