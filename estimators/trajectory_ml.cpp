// DESIGN G3.
#include "estimators/trajectory_ml.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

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
      theta << a, b, 0.0;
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
      theta << 0.0, 0.0, speed, heading, turn_rate;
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

void initial_guess(const RegistrationProblem& problem, Eigen::VectorXd& x, StartScratch& scratch) {
  const model::RegistrationSetup& setup = problem.setup();
  const model::ParameterLayout& layout = problem.layout();
  x.setZero(layout.size());  // estimated biases start at 0
  std::vector<double>& times = scratch.times;
  std::vector<Eigen::Vector2d>& points = scratch.points;
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    times.clear();
    points.clear();
    for (const model::Report& r : problem.reports()) {
      if (r.target == static_cast<int>(j) && !r.from_radar) {
        times.push_back(r.time_s);
        points.push_back(r.value);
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
      for (const model::Report& r : problem.reports()) {
        if (r.target != static_cast<int>(j) || !r.from_radar) continue;
        const model::RadarSetup& radar = setup.radars[static_cast<std::size_t>(r.sensor)];
        const model::RadarBiases b = layout.radar_biases(r.sensor, x);
        const double range = (r.value[0] - b[0]) / (1.0 + b[2]);
        const double bearing = r.value[1] - b[1];
        times.push_back(r.time_s - b[3]);
        points.push_back(radar.site_m +
                         range * Eigen::Vector2d(std::cos(bearing), std::sin(bearing)));
      }
    }
    const int m = layout.target_size(static_cast<int>(j));
    x.segment(layout.target_offset(static_cast<int>(j)), m) =
        fit_motion(setup.targets[j].kind, times, points).head(m);
  }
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
  const int n = problem_.layout().size();
  delta_.setZero(n);
  trial_.setZero(n);
  result_.x.setZero(n);
}

double TrajectoryMlSolver::linearize(const Eigen::VectorXd& x) {
  problem_.linearize(x, system_);
  return system_.cost;
}

bool TrajectoryMlSolver::step(double damping, Eigen::VectorXd& delta) {
  return solve_arrowhead(system_, problem_.layout(), damping, delta, nullptr, work_);
}

double TrajectoryMlSolver::trial_cost(const Eigen::VectorXd& x) const { return problem_.cost(x); }

const RegistrationEstimate& TrajectoryMlSolver::solve(std::span<const model::Report> reports,
                                                      const Eigen::VectorXd* start) {
  problem_.set_reports(reports);
  if (start) {
    result_.x = *start;
  } else {
    initial_guess(problem_, result_.x, scratch_);
  }
  result_.summary = solve_least_squares(*this, result_.x, delta_, trial_, options_.solver);
  if (result_.summary.status != Status::singular) {
    linearize(result_.x);  // the information at the solution
    if (!solve_arrowhead(system_, problem_.layout(), 0.0, delta_, &result_.bias_covariance,
                         work_)) {
      result_.summary.status = Status::singular;
    }
  }
  // Report bearing biases wrapped, as everywhere.
  const model::ParameterLayout& layout = problem_.layout();
  for (int i = 0; i < layout.bias_count(); ++i) {
    if (layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias) {
      result_.x[i] = model::wrap_angle(result_.x[i]);
    }
  }
  return result_;
}

RegistrationEstimate estimate_trajectory_ml(const model::RegistrationSetup& setup,
                                            std::span<const model::Report> reports,
                                            const TrajectoryMlOptions& options,
                                            const Eigen::VectorXd* start) {
  TrajectoryMlSolver solver(setup, options);
  return solver.solve(reports, start);
}

// ------------------------------------------------------------ registry entry

namespace {

constexpr OptionHelp kTrajectoryMlOptions[] = {
    {"solver", "gauss-newton", "or levenberg-marquardt"},
    {"max_iterations", "200", "normal-equation evaluations per solve"},
    {"step_tolerance", "1e-10", "|delta_i| <= tol max(1, |x_i|)"},
};

// Each evaluation starts from the previous one's estimate; after the first
// trial nothing is allocated.
class TrajectoryMlRunner final : public RegistrationRunner {
 public:
  TrajectoryMlRunner(const model::RegistrationSetup& setup, const TrajectoryMlOptions& options)
      : solver_(setup, options) {}
  void reset() override { have_start_ = false; }
  const RegistrationEstimate& update(std::span<const model::Report> reports) override {
    const RegistrationEstimate& result = solver_.solve(reports, have_start_ ? &start_ : nullptr);
    if (result.summary.status != Status::singular && result.x.allFinite()) {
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

class ConfiguredTrajectoryMl final : public ConfiguredEstimator {
 public:
  explicit ConfiguredTrajectoryMl(const TrajectoryMlOptions& options) : options_(options) {}
  RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                        std::span<const model::Report> reports) const override {
    return estimate_trajectory_ml(setup, reports, options_);
  }
  std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                             std::size_t) const override {
    return std::make_unique<TrajectoryMlRunner>(setup, options_);
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    return {{"solver", std::string(to_string(options_.solver.kind))}};
  }

 private:
  TrajectoryMlOptions options_;
};

std::unique_ptr<ConfiguredEstimator> configure_trajectory_ml(OptionReader& reader) {
  TrajectoryMlOptions o;
  o.solver = read_solver_options(reader, o.solver, false);
  return std::make_unique<ConfiguredTrajectoryMl>(o);
}

}  // namespace

const EstimatorEntry kTrajectoryMlEstimator{
    "trajectory-ml",
    "trajectory maximum likelihood over every bias and target motion, targets eliminated by "
    "Schur complement (DESIGN G3)",
    kTrajectoryMlOptions, configure_trajectory_ml, kGeneralModel};

}  // namespace biasreg::est
