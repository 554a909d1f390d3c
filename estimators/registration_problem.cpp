// DESIGN G1-G4: whitened residuals, arrowhead normal equations, Schur solve.
#include "estimators/registration_problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "model/radar_model.hpp"

namespace biasreg::est {

RegistrationProblem::RegistrationProblem(const model::RegistrationSetup& setup,
                                         std::span<const model::Report> reports)
    : setup_(setup), reports_(reports), layout_(setup) {}

RegistrationProblem::Whitened RegistrationProblem::whiten(const model::Report& report,
                                                          const Eigen::VectorXd& x) const {
  Whitened w;
  const int j = report.target;
  const model::TargetSetup& target = setup_.targets[static_cast<std::size_t>(j)];
  const model::MotionParameters theta = layout_.target_parameters(j, x);
  if (report.from_radar) {
    const model::RadarSetup& radar = setup_.radars[static_cast<std::size_t>(report.sensor)];
    const model::ReportPrediction h = model::predict_report(
        radar.site_m, target.kind, theta, report.time_s, layout_.radar_biases(report.sensor, x));
    const Eigen::Vector2d inverse_sigma(1.0 / radar.sigma_range_m, 1.0 / radar.sigma_bearing_rad);
    w.residual << (report.value[0] - h.z[0]) * inverse_sigma[0],
        model::wrap_angle(report.value[1] - h.z[1]) * inverse_sigma[1];  // DESIGN G3
    w.J_res_b = -(inverse_sigma.asDiagonal() * h.J_z_b);
    w.J_res_theta = -(inverse_sigma.asDiagonal() * h.J_z_theta);
  } else {
    const double inverse_sigma =
        1.0 / setup_.references[static_cast<std::size_t>(report.sensor)].sigma_m;
    const model::MotionState s = model::evaluate_motion(target.kind, theta, report.time_s);
    w.residual = (report.value - s.position_m) * inverse_sigma;  // DESIGN G2, G3
    w.J_res_b.setZero();
    w.J_res_theta = -inverse_sigma * s.J_p_theta;
  }
  return w;
}

void RegistrationProblem::clear(ArrowheadSystem& system) const {
  const int nb = layout_.bias_count();
  const std::size_t targets = setup_.targets.size();
  system.bias_bias.setZero(nb, nb);
  system.bias_gradient.setZero(nb);
  system.target_target.resize(targets);
  system.bias_target.resize(targets);
  system.target_gradient.resize(targets);
  for (std::size_t j = 0; j < targets; ++j) {
    const int m = layout_.target_size(static_cast<int>(j));
    system.target_target[j].setZero(m, m);
    system.bias_target[j].setZero(nb, m);
    system.target_gradient[j].setZero(m);
  }
  system.cost = 0.0;
  system.cost_noise = 0.0;
}

void RegistrationProblem::accumulate(const model::Report& report, const Eigen::VectorXd& x,
                                     ArrowheadSystem& system) const {
  const Whitened w = whiten(report, x);
  const std::size_t j = static_cast<std::size_t>(report.target);
  const int m = layout_.target_size(report.target);
  const auto A_t = w.J_res_theta.leftCols(m);
  Eigen::Matrix<double, 2, Eigen::Dynamic> A_b = Eigen::MatrixXd::Zero(2, layout_.bias_count());
  if (report.from_radar) {
    for (int k = 0; k < model::kBiasKinds; ++k) {
      const int index = layout_.bias_index(report.sensor, static_cast<model::BiasKind>(k));
      if (index >= 0) A_b.col(index) = w.J_res_b.col(k);
    }
  }
  system.bias_bias.noalias() += A_b.transpose() * A_b;
  system.bias_gradient.noalias() += A_b.transpose() * w.residual;
  system.target_target[j].noalias() += A_t.transpose() * A_t;
  system.bias_target[j].noalias() += A_b.transpose() * A_t;
  system.target_gradient[j].noalias() += A_t.transpose() * w.residual;
  system.cost += w.residual.squaredNorm();
  // Each whitened residual is a difference of O(value / sigma) terms; a few
  // ulps of that, times 2 |residual|, bounds its share of the cost's rounding.
  system.cost_noise += 64.0 * std::numeric_limits<double>::epsilon() *
                       (w.residual.squaredNorm() + w.residual.cwiseAbs().sum() + 1.0);
}

void RegistrationProblem::linearize(const Eigen::VectorXd& x, ArrowheadSystem& system) const {
  clear(system);
  for (const model::Report& report : reports_) accumulate(report, x, system);
}

double RegistrationProblem::cost(const Eigen::VectorXd& x) const {
  double cost = 0.0;
  for (const model::Report& report : reports_) cost += whiten(report, x).residual.squaredNorm();
  return cost;
}

void RegistrationProblem::dense(const ArrowheadSystem& system, Eigen::MatrixXd& H,
                                Eigen::VectorXd& g) const {
  const int nb = layout_.bias_count();
  H.setZero(layout_.size(), layout_.size());
  g.setZero(layout_.size());
  H.topLeftCorner(nb, nb) = system.bias_bias;
  g.head(nb) = system.bias_gradient;
  for (std::size_t j = 0; j < system.target_target.size(); ++j) {
    const int o = layout_.target_offset(static_cast<int>(j));
    const int m = layout_.target_size(static_cast<int>(j));
    H.block(o, o, m, m) = system.target_target[j];
    H.block(0, o, nb, m) = system.bias_target[j];
    H.block(o, 0, m, nb) = system.bias_target[j].transpose();
    g.segment(o, m) = system.target_gradient[j];
  }
}

bool solve_arrowhead(const ArrowheadSystem& system, const model::ParameterLayout& layout,
                     double damping, Eigen::VectorXd& delta, Eigen::MatrixXd* bias_covariance) {
  const int nb = layout.bias_count();
  Eigen::MatrixXd S = system.bias_bias;
  if (damping > 0.0) S.diagonal() += damping * system.bias_bias.diagonal();
  Eigen::VectorXd rhs = -system.bias_gradient;
  const std::size_t targets = system.target_target.size();
  std::vector<Eigen::LDLT<Eigen::MatrixXd>> blocks(targets);
  for (std::size_t j = 0; j < targets; ++j) {
    Eigen::MatrixXd V = system.target_target[j];
    if (damping > 0.0) V.diagonal() += damping * system.target_target[j].diagonal();
    blocks[j].compute(V);
    if (blocks[j].info() != Eigen::Success || !(blocks[j].vectorD().minCoeff() > 0.0)) return false;
    const Eigen::MatrixXd V_inv_Wt = blocks[j].solve(system.bias_target[j].transpose());
    S.noalias() -= system.bias_target[j] * V_inv_Wt;
    rhs.noalias() += V_inv_Wt.transpose() * system.target_gradient[j];
  }
  delta.setZero(layout.size());
  if (nb > 0) {
    const Eigen::LDLT<Eigen::MatrixXd> schur(S);
    if (schur.info() != Eigen::Success || !(schur.vectorD().minCoeff() > 0.0)) return false;
    delta.head(nb) = schur.solve(rhs);
    if (bias_covariance) *bias_covariance = schur.solve(Eigen::MatrixXd::Identity(nb, nb));
  } else if (bias_covariance) {
    bias_covariance->resize(0, 0);
  }
  for (std::size_t j = 0; j < targets; ++j) {
    const int o = layout.target_offset(static_cast<int>(j));
    // V_j delta_j = -(g_j + W_j^T delta_b)
    delta.segment(o, layout.target_size(static_cast<int>(j))) = blocks[j].solve(
        -(system.target_gradient[j] + system.bias_target[j].transpose() * delta.head(nb)));
  }
  return delta.allFinite();
}

}  // namespace biasreg::est
