#include "model/registration_setup.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace biasreg::model {

ParameterLayout::ParameterLayout(const RegistrationSetup& setup) : setup_(&setup) {
  for (std::size_t i = 0; i < setup.radars.size(); ++i) {
    std::array<int, kBiasKinds> index{};
    index.fill(-1);  // known
    for (int k = 0; k < kBiasKinds; ++k) {
      if (setup.radars[i].estimated[static_cast<std::size_t>(k)]) {
        index[static_cast<std::size_t>(k)] = static_cast<int>(biases_.size());
        biases_.push_back({static_cast<int>(i), static_cast<BiasKind>(k)});
      }
    }
    bias_index_.push_back(index);
  }
  size_ = static_cast<int>(biases_.size());
  for (const TargetSetup& target : setup.targets) {
    target_offset_.push_back(size_);
    target_size_.push_back(parameter_count(target.kind) +
                           (setup.world.earth ? vertical_parameter_count(target.kind) : 0));
    size_ += target_size_.back();
  }
}

std::string ParameterLayout::name(int index) const {
  if (index < bias_count()) {
    const BiasParameter& b = biases_[static_cast<std::size_t>(index)];
    return "radar '" + setup_->radars[static_cast<std::size_t>(b.radar)].name + "' " +
           std::string(setup_->bias_name(b.kind));
  }
  for (std::size_t j = 0; j < target_offset_.size(); ++j) {
    const int local = index - target_offset_[j];
    if (local >= 0 && local < target_size_[j]) {
      const MotionKind kind = setup_->targets[j].kind;
      const int plane = parameter_count(kind);
      return "target '" + setup_->targets[j].name + "' " +
             std::string(local < plane
                             ? parameter_names(kind)[static_cast<std::size_t>(local)]
                             : vertical_parameter_names(kind)[static_cast<std::size_t>(local - plane)]);
    }
  }
  return "parameter " + std::to_string(index);
}

Eigen::VectorXd ParameterLayout::pack(const RegistrationSetup& setup) const {
  Eigen::VectorXd x(size_);
  for (int i = 0; i < bias_count(); ++i) {
    const BiasParameter& b = biases_[static_cast<std::size_t>(i)];
    x[i] = setup.radars[static_cast<std::size_t>(b.radar)].biases[static_cast<int>(b.kind)];
  }
  for (std::size_t j = 0; j < setup.targets.size(); ++j) {
    x.segment(target_offset_[j], target_size_[j]) = setup.targets[j].theta.head(target_size_[j]);
  }
  return x;
}

RadarBiases ParameterLayout::radar_biases(int radar, const Eigen::VectorXd& x) const {
  RadarBiases b = setup_->radars[static_cast<std::size_t>(radar)].biases;
  for (int k = 0; k < kBiasKinds; ++k) {
    const int index = bias_index_[static_cast<std::size_t>(radar)][static_cast<std::size_t>(k)];
    if (index >= 0) b[k] = x[index];
  }
  return b;
}

RadarBiases ParameterLayout::sensor_biases(int sensor, const Eigen::VectorXd& x) const {
  const int radar = setup_->radar_of(sensor);
  return radar < 0 ? RadarBiases::Zero() : radar_biases(radar, x);
}

int RegistrationSetup::target_parameter_count(int target) const {
  const MotionKind kind = targets[static_cast<std::size_t>(target)].kind;
  return parameter_count(kind) + (world.earth ? vertical_parameter_count(kind) : 0);
}

const std::string& RegistrationSetup::sensor_name(int sensor) const {
  const int radar = radar_of(sensor);
  return radar >= 0 ? radars[static_cast<std::size_t>(radar)].name
                    : references[static_cast<std::size_t>(reference_of(sensor))].name;
}

MotionParameters ParameterLayout::target_parameters(int target, const Eigen::VectorXd& x) const {
  MotionParameters theta = MotionParameters::Zero();
  theta.head(target_size(target)) = x.segment(target_offset(target), target_size(target));
  return theta;
}

RegistrationSetup known_to_estimators(const RegistrationSetup& truth) {
  RegistrationSetup known = truth;
  for (RadarSetup& radar : known.radars) {
    for (int b = 0; b < kBiasKinds; ++b) {
      const std::size_t k = static_cast<std::size_t>(b);
      if (radar.estimated[k] || radar.neglected[k]) radar.biases[b] = 0.0;
    }
  }
  return known;
}

// Stamp, then sensor (radars before references) and target: a total order
// of distinct reports, so the rows' order in a file never changes a result.
bool stamp_order(const Report& a, const Report& b) {
  if (a.time_s != b.time_s) return a.time_s < b.time_s;
  if (a.sensor != b.sensor) return a.sensor < b.sensor;
  return a.target < b.target;
}

bool in_stamp_order(std::span<const Report> reports) {
  return std::is_sorted(reports.begin(), reports.end(), stamp_order);
}

std::vector<Report> sorted_by_stamp(std::vector<Report>&& reports) {
  std::vector<Report> sorted = std::move(reports);
  if (!in_stamp_order(sorted)) std::stable_sort(sorted.begin(), sorted.end(), stamp_order);
  return sorted;
}

std::vector<Report> sorted_by_stamp(std::span<const Report> reports) {
  return sorted_by_stamp(std::vector<Report>(reports.begin(), reports.end()));
}

Segmentation segmented(const RegistrationSetup& setup, std::span<const Report> reports,
                       double segment_s, bool replayed_only) {
  Segmentation out;
  out.setup = setup;
  out.setup.targets.clear();
  // The segments in target, then time order: the layout does not depend on
  // the reports' order.
  std::vector<std::vector<long>> segments(setup.targets.size());
  auto cut = [&](int target) {
    return !replayed_only || setup.targets[static_cast<std::size_t>(target)].replay != nullptr;
  };
  auto k_of = [&](const Report& r) {
    return cut(r.target) ? static_cast<long>(std::floor(r.time_s / segment_s)) : 0L;
  };
  for (const Report& r : reports) segments[static_cast<std::size_t>(r.target)].push_back(k_of(r));
  std::vector<std::vector<std::pair<long, int>>> index(setup.targets.size());
  for (std::size_t j = 0; j < segments.size(); ++j) {
    std::vector<long>& ks = segments[j];
    std::sort(ks.begin(), ks.end());
    ks.erase(std::unique(ks.begin(), ks.end()), ks.end());
    for (const long k : ks) {
      TargetSetup t = setup.targets[j];
      if (cut(static_cast<int>(j))) {
        const std::string number = std::to_string(k);
        t.name.push_back('#');
        t.name.append(number);
      }
      index[j].emplace_back(k, static_cast<int>(out.setup.targets.size()));
      out.setup.targets.push_back(std::move(t));
      out.target_of.push_back(static_cast<int>(j));
    }
  }
  for (ReferenceSetup& reference : out.setup.references) {
    std::vector<int> targets;
    for (const int j : reference.targets) {
      for (const auto& [k, segment] : index[static_cast<std::size_t>(j)]) targets.push_back(segment);
    }
    reference.targets = std::move(targets);
  }
  out.reports.assign(reports.begin(), reports.end());
  for (Report& r : out.reports) {
    const auto& of_target = index[static_cast<std::size_t>(r.target)];
    const long k = k_of(r);
    r.target = std::lower_bound(of_target.begin(), of_target.end(), std::make_pair(k, -1))->second;
  }
  return out;
}

TruthMotion truth_motion(const WorldSetup& world, const TargetSetup& target, double time_s) {
  if (!target.replay) return {target.kind, target.theta};
  Eigen::Vector3d p, v;
  target.replay->state(time_s, p, v);
  const EarthFrame frame = world.frame();
  const Geodetic g = geodetic_of(p);
  const Eigen::Vector2d xy = frame.plane_of(g.lat_deg, g.lon_deg);
  Eigen::Matrix3d J;  // d ECEF / d (x, y, h)
  frame.ecef_at(xy, g.height_m, &J);
  const Eigen::Vector3d rate = J.partialPivLu().solve(v);  // (vx, vy, climb)
  TruthMotion m{MotionKind::constant_velocity, MotionParameters::Zero()};
  m.theta << xy.x() - rate.x() * time_s, xy.y() - rate.y() * time_s, rate.x(), rate.y(),
      g.height_m - rate.z() * time_s, rate.z(), 0.0;
  return m;
}

Segmentation linearized_truth(const RegistrationSetup& truth, std::span<const Report> reports) {
  const bool replayed = std::any_of(truth.targets.begin(), truth.targets.end(),
                                    [](const TargetSetup& t) { return t.replay != nullptr; });
  if (!replayed) {
    Segmentation same{truth, {reports.begin(), reports.end()}, {}};
    for (std::size_t j = 0; j < truth.targets.size(); ++j) same.target_of.push_back(static_cast<int>(j));
    return same;
  }
  Segmentation out = segmented(truth, reports, kBoundSegment_s, true);
  std::vector<double> first(out.setup.targets.size(), std::numeric_limits<double>::infinity());
  std::vector<double> last(out.setup.targets.size(), -std::numeric_limits<double>::infinity());
  for (const Report& r : out.reports) {
    const auto j = static_cast<std::size_t>(r.target);
    first[j] = std::min(first[j], r.time_s);
    last[j] = std::max(last[j], r.time_s);
  }
  for (std::size_t j = 0; j < out.setup.targets.size(); ++j) {
    TargetSetup& t = out.setup.targets[j];
    if (!t.replay) continue;
    const TruthMotion m = truth_motion(truth.world, t, 0.5 * (first[j] + last[j]));
    t.kind = m.kind;
    t.theta = m.theta;
    t.replay = nullptr;
  }
  return out;
}

}  // namespace biasreg::model
