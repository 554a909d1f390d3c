// DESIGN A6.
#include "estimators/flat_earth.hpp"

#include <numbers>

#include "model/angles.hpp"

namespace biasreg::est {
namespace {

constexpr int kAngle = static_cast<int>(model::BiasKind::bearing_bias);

std::vector<model::Report> flat_reports(const model::RegistrationSetup& earth,
                                        std::span<const model::Report> reports) {
  std::vector<model::Report> flat;
  flat.reserve(reports.size());
  for (const model::Report& r : reports) flat.push_back(flat_earth_report(earth, r));
  return flat;
}

class FlatEarthRunner final : public RegistrationRunner {
 public:
  FlatEarthRunner(const model::RegistrationSetup& earth, const GeneralModelForms& inner,
                  std::size_t reports)
      : earth_(earth), flat_(flat_earth_setup(earth)), inner_(inner.runner(flat_, reports)) {
    reports_.reserve(reports);
  }
  void reset() override {
    reports_.clear();
    inner_->reset();
  }
  const RegistrationEstimate& update(std::span<const model::Report> reports) override {
    // The prefix grows: only the new reports are turned.
    if (reports.size() < reports_.size()) reports_.clear();
    for (std::size_t k = reports_.size(); k < reports.size(); ++k) {
      reports_.push_back(flat_earth_report(earth_, reports[k]));
    }
    result_ = from_flat_earth(earth_, inner_->update(reports_));
    return result_;
  }

 private:
  const model::RegistrationSetup& earth_;
  model::RegistrationSetup flat_;
  std::unique_ptr<RegistrationRunner> inner_;
  std::vector<model::Report> reports_;
  RegistrationEstimate result_;
};

class FlatEarth final : public EstimatorForms<GeneralModelForms> {
 public:
  explicit FlatEarth(std::shared_ptr<const ConfiguredEstimator> inner) : inner_(std::move(inner)) {}
  RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                        std::span<const model::Report> reports) const override {
    return from_flat_earth(setup, inner_->general()->estimate_general(
                                      flat_earth_setup(setup), flat_reports(setup, reports)));
  }
  std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                             std::size_t reports) const override {
    return std::make_unique<FlatEarthRunner>(setup, *inner_->general(), reports);
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    auto settings = inner_->settings();
    settings.emplace_back("earth", "flat");
    return settings;
  }

 private:
  std::shared_ptr<const ConfiguredEstimator> inner_;
};

}  // namespace

model::RegistrationSetup flat_earth_setup(const model::RegistrationSetup& earth) {
  model::RegistrationSetup flat = earth;
  flat.world = {};
  for (model::RadarSetup& radar : flat.radars) {
    radar.biases[kAngle] = -radar.biases[kAngle];
    radar.reports_altitude = false;
  }
  for (std::size_t j = 0; j < flat.targets.size(); ++j) {
    model::TargetSetup& target = flat.targets[j];
    const int n = model::parameter_count(target.kind);
    target.theta.tail(model::kMaxMotionParameters - n).setZero();
  }
  return flat;
}

model::Report flat_earth_report(const model::RegistrationSetup& earth,
                                const model::Report& report) {
  model::Report flat = report;
  if (earth.radar_of(report.sensor) >= 0) {  // slant range as ground range, the plane's bearing
    flat.value = Eigen::Vector2d(report.value[0],
                                 model::wrap_angle(0.5 * std::numbers::pi - report.value[1]));
  } else {  // the fix's plane point, no height
    flat.value = report.value.head<2>();
  }
  return flat;
}

RegistrationEstimate from_flat_earth(const model::RegistrationSetup& earth,
                                     const RegistrationEstimate& flat) {
  const model::ParameterLayout layout(earth);
  const int nb = layout.bias_count();
  RegistrationEstimate out;
  out.summary = flat.summary;
  out.x = flat.x.head(std::min<Eigen::Index>(nb, flat.x.size()));
  out.bias_covariance = flat.bias_covariance;
  for (int i = 0; i < static_cast<int>(out.x.size()); ++i) {
    if (layout.biases()[static_cast<std::size_t>(i)].kind != model::BiasKind::bearing_bias) continue;
    out.x[i] = -out.x[i];
    if (out.bias_covariance.rows() == nb) {
      out.bias_covariance.row(i) *= -1.0;
      out.bias_covariance.col(i) *= -1.0;
    }
  }
  return out;
}

std::shared_ptr<const ConfiguredEstimator> on_flat_earth(
    std::shared_ptr<const ConfiguredEstimator> inner) {
  return std::make_shared<FlatEarth>(std::move(inner));
}

}  // namespace biasreg::est
