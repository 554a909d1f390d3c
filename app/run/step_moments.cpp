// DESIGN M1-M4, C1.
#include "app/run/step_moments.hpp"

#include "estimators/crlb.hpp"
#include "estimators/error_model.hpp"
#include "model/motion_model.hpp"
#include "model/radar_model.hpp"

namespace biasreg::app {

StepMoments::StepMoments(const model::RegistrationSetup& setup, std::span<const double> times_s)
    : range_bias_m(setup.radars.front().biases[0]),
      sigma_range_m(setup.radars.front().sigma_range_m),
      bearing_bias_unit(est::unit(setup.radars.front().biases[1])),
      factors(setup.radars.front().sigma_bearing_rad) {
  const model::RadarSetup& radar = setup.radars.front();
  const model::TargetSetup& target = setup.targets.front();
  const est::Bias beta(radar.biases[0], radar.biases[1]);
  est::CrlbAccumulator crlb(
      {radar.sigma_range_m, radar.sigma_bearing_rad, setup.references.front().sigma_m});
  for (const double t : times_s) {
    const Eigen::Vector2d p = model::motion_position(target.kind, target.theta, t);
    // The unbiased, noise-free measurement from the origin (DESIGN G1).
    const Eigen::Vector2d z =
        model::radar_measurement(Eigen::Vector2d::Zero(), p, model::RadarBiases::Zero());
    truth.push_back({t, p, z[0], z[1]});
    crlb.add(z[0]);
    crlb_variance.push_back(crlb.variance());
    model_mean.push_back(est::true_error_mean(z[0], z[1], beta, factors));
    model_covariance.push_back(
        est::true_error_covariance(z[0] + beta[0], z[1] + beta[1], radar.sigma_range_m, factors));
  }
  moments.resize(times_s.size());
}

void StepMoments::record(std::size_t k, const est::Observation& report,
                         MomentRecord& out) const {
  const Eigen::Vector2d& u = report.bearing_unit;
  out.error = report.range_m * u - truth[k].position_m;
  out.cond_mean =
      est::conditional_error_mean(report.range_m, u, range_bias_m, bearing_bias_unit, factors);
  const Eigen::Matrix2d P =
      est::conditional_error_covariance(report.range_m, u, sigma_range_m, factors);
  out.cond_covariance << P(0, 0), P(0, 1), P(1, 1);
}

void StepMoments::clear() {
  for (MomentStepStats& m : moments) m = {};
}

void StepMoments::save(FlatWriter& out) const {
  for (const MomentStepStats& m : moments) {
    m.error.save(out);
    m.cond_mean.save(out);
    m.cond_covariance.save(out);
  }
}

void StepMoments::load(FlatReader& in) {
  for (MomentStepStats& m : moments) {
    m.error.load(in);
    m.cond_mean.load(in);
    m.cond_covariance.load(in);
  }
}

void StepMoments::merge(const StepMoments& block) {
  for (std::size_t k = 0; k < moments.size(); ++k) {
    moments[k].error.merge(block.moments[k].error);
    moments[k].cond_mean.merge(block.moments[k].cond_mean);
    moments[k].cond_covariance.merge(block.moments[k].cond_covariance);
  }
}

}  // namespace biasreg::app
