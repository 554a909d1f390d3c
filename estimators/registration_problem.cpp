// DESIGN G1-G4: whitened residuals, arrowhead normal equations, Schur solve.
#include "estimators/registration_problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "model/radar_model.hpp"

namespace biasreg::est {

RegistrationProblem::RegistrationProblem(const model::RegistrationSetup& setup,
                                         std::span<const model::Report> reports)
    : setup_(setup), reports_(reports), layout_(setup), sensors_(setup) {}

RegistrationProblem::Whitened RegistrationProblem::whiten(const model::Report& report,
                                                          const Eigen::VectorXd& x) const {
  const model::TargetSetup& target = setup_.targets[static_cast<std::size_t>(report.target)];
  const model::SensorModel& sensor = sensors_[report.sensor];
  model::MotionJacobian J_h_theta;  // zero rows past the dimension, filled by predict
  model::BiasJacobian J_h_b;
  const model::Measurement h =
      sensor.predict(target.kind, layout_.target_parameters(report.target, x), report.time_s,
                     layout_.sensor_biases(report.sensor, x), &J_h_theta, &J_h_b);
  Whitened w;
  w.residual = sensor.noise().whiten(report.value, h);  // DESIGN G3
  w.J_res_b = sensor.noise().whitened_jacobian(J_h_b);
  w.J_res_theta = sensor.noise().whitened_jacobian(J_h_theta);
  return w;
}

model::WhitenedResidual RegistrationProblem::residual(const model::Report& report,
                                                 const Eigen::VectorXd& x) const {
  const model::TargetSetup& target = setup_.targets[static_cast<std::size_t>(report.target)];
  const model::SensorModel& sensor = sensors_[report.sensor];
  return sensor.noise().whiten(
      report.value, sensor.predict(target.kind, layout_.target_parameters(report.target, x),
                                   report.time_s, layout_.sensor_biases(report.sensor, x)));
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

namespace {

// One report's terms with its sensor's R rows fixed at compile time: the
// whitened Jacobians are R x n, so a 2-row sensor pays nothing for the
// 3-row one beside it.
template <int R>
void accumulate_rows(const model::SensorModel& sensor, const model::Report& report,
                     const model::TargetSetup& target, const model::ParameterLayout& layout,
                     const Eigen::VectorXd& x, const RobustLoss& loss, double weight,
                     ArrowheadSystem& system) {
  model::MotionJacobian J_h_theta;
  model::BiasJacobian J_h_b;
  const model::Measurement h =
      sensor.predict(target.kind, layout.target_parameters(report.target, x), report.time_s,
                     layout.sensor_biases(report.sensor, x), &J_h_theta, &J_h_b);
  Eigen::Matrix<double, R, 1> residual =
      sensor.noise().whiten(report.value, h).template head<R>();  // DESIGN G3
  Eigen::Matrix<double, R, model::kBiasKinds> A_b = sensor.noise().whitened_rows<R>(J_h_b);
  Eigen::Matrix<double, R, model::kMaxMotionParameters> A_theta =
      sensor.noise().whitened_rows<R>(J_h_theta);
  const double s = residual.squaredNorm();
  // Each whitened residual is a difference of O(value / sigma) terms; a few
  // ulps of that, times 2 |residual|, bounds its share of the cost's rounding.
  system.cost_noise +=
      64.0 * std::numeric_limits<double>::epsilon() * (s + residual.cwiseAbs().sum() + 1.0);
  if (loss.robust()) {  // DESIGN D6: the rows weighted by rho'(s), the cost rho(s)
    const double root = std::sqrt(loss.weight(s));
    system.cost += loss.rho(s);
    residual *= root;
    A_b *= root;
    A_theta *= root;
  } else {
    system.cost += s;
  }
  if (weight != 1.0) {  // the expected information of a plot detected with probability weight
    const double root = std::sqrt(weight);
    residual *= root;
    A_b *= root;
    A_theta *= root;
  }
  const std::size_t j = static_cast<std::size_t>(report.target);
  const int m = layout.target_size(report.target);
  const auto A_t = A_theta.leftCols(m);
  system.target_target[j].noalias() += A_t.transpose() * A_t;
  system.target_gradient[j].noalias() += A_t.transpose() * residual;
  // The columns of the sensor's estimated biases, scattered into U, W_j, g_b.
  int kind[model::kBiasKinds], at[model::kBiasKinds];  // bias kind, its index in x
  int count = 0;
  for (int k = 0; k < model::kBiasKinds; ++k) {
    const int i = layout.sensor_bias_index(report.sensor, static_cast<model::BiasKind>(k));
    if (i >= 0) {
      kind[count] = k;
      at[count++] = i;
    }
  }
  for (int a = 0; a < count; ++a) {
    const auto column = A_b.col(kind[a]);
    for (int b = 0; b < count; ++b) {
      system.bias_bias(at[a], at[b]) += column.dot(A_b.col(kind[b]));
    }
    system.bias_gradient[at[a]] += column.dot(residual);
    system.bias_target[j].row(at[a]).noalias() += column.transpose() * A_t;
  }
}

}  // namespace

void RegistrationProblem::accumulate(const model::Report& report, const Eigen::VectorXd& x,
                                     ArrowheadSystem& system, double weight) const {
  const model::SensorModel& sensor = sensors_[report.sensor];
  const model::TargetSetup& target = setup_.targets[static_cast<std::size_t>(report.target)];
  static_assert(model::kMaxMeasurement == 3, "a dimension below has no case");
  if (sensor.dimension() == 2) {
    accumulate_rows<2>(sensor, report, target, layout_, x, loss_, weight, system);
  } else {
    accumulate_rows<3>(sensor, report, target, layout_, x, loss_, weight, system);
  }
}

void RegistrationProblem::linearize(const Eigen::VectorXd& x, ArrowheadSystem& system) const {
  clear(system);
  for (std::size_t k = 0; k < reports_.size(); ++k) {
    if (!dropped(k)) accumulate(reports_[k], x, system);
  }
}

double RegistrationProblem::cost(const Eigen::VectorXd& x) const {
  double cost = 0.0;
  for (std::size_t k = 0; k < reports_.size(); ++k) {
    if (dropped(k)) continue;
    const double s = residual(reports_[k], x).squaredNorm();
    cost += loss_.robust() ? loss_.rho(s) : s;
  }
  return cost;
}

double RegistrationProblem::squared_cost(const Eigen::VectorXd& x) const {
  double cost = 0.0;
  for (std::size_t k = 0; k < reports_.size(); ++k) {
    if (!dropped(k)) cost += residual(reports_[k], x).squaredNorm();
  }
  return cost;
}

int RegistrationProblem::seen_unknowns() const {
  std::vector<char>& seen = seen_;  // scratch: no allocation after the first call
  seen.assign(setup_.targets.size(), 0);
  for (std::size_t k = 0; k < reports_.size(); ++k) {
    if (!dropped(k)) seen[static_cast<std::size_t>(reports_[k].target)] = 1;
  }
  int unknowns = layout_.bias_count();
  for (std::size_t j = 0; j < seen.size(); ++j) {
    if (seen[j] != 0) unknowns += layout_.target_size(static_cast<int>(j));
  }
  return unknowns;
}

double RegistrationProblem::kept_rows() const {
  double rows = 0.0;
  for (std::size_t k = 0; k < reports_.size(); ++k) {
    if (!dropped(k)) rows += sensors_[reports_[k].sensor].dimension();
  }
  return rows;
}

int RegistrationProblem::gate(const Eigen::VectorXd& x) {
  if (dropped_.size() != reports_.size()) dropped_.assign(reports_.size(), 0);
  int count = 0;
  for (std::size_t k = 0; k < reports_.size(); ++k) {
    if (!dropped_[k] && loss_.beyond_gate(residual(reports_[k], x).squaredNorm())) dropped_[k] = 1;
    count += dropped_[k];
  }
  return count;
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

namespace {

// Whether a block's LDLT has every pivot above 1e-9 of its column's
// diagonal: D_i / V_ii is the squared sine of the angle between column i
// (in pivot order) and the span of the ones before it, a measure the units
// of the parameters do not change.  Below it the block is taken as singular
// (G5's threshold) and solved by its generalized inverse.
bool well_posed(const Eigen::LDLT<TargetMatrix>& block, const TargetMatrix& V) {
  const TargetVector diagonal = block.transpositionsP() * TargetVector(V.diagonal());
  const TargetVector& D = block.vectorD();
  for (Eigen::Index i = 0; i < D.size(); ++i) {
    if (!(D[i] > 1e-9 * diagonal[i]) || !(diagonal[i] > 0.0)) return false;
  }
  return true;
}

// A generalized inverse G of a positive semi-definite block (V G V = V): on
// its unit-diagonal scaling, the eigenvalues below 1e-9 of the largest (G5's
// threshold) are taken as 0.  The number of them, or -1 for a block that is
// not semi-definite or has no information at all.
int generalized_inverse(const TargetMatrix& V, TargetMatrix& G) {
  const Eigen::Index m = V.rows();
  TargetVector scale(m);
  for (Eigen::Index i = 0; i < m; ++i) scale[i] = V(i, i) > 0.0 ? 1.0 / std::sqrt(V(i, i)) : 0.0;
  const TargetMatrix C = scale.asDiagonal() * V * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<TargetMatrix> eigen(C);
  if (eigen.info() != Eigen::Success) return -1;
  const double largest = eigen.eigenvalues().maxCoeff();
  if (!(largest > 0.0) || eigen.eigenvalues().minCoeff() < -1e-9 * largest) return -1;
  TargetVector inverse(m);
  int lost = 0;
  for (Eigen::Index i = 0; i < m; ++i) {
    const bool kept = eigen.eigenvalues()[i] >= 1e-9 * largest;
    inverse[i] = kept ? 1.0 / eigen.eigenvalues()[i] : 0.0;
    lost += kept ? 0 : 1;
  }
  G = scale.asDiagonal() * eigen.eigenvectors() * inverse.asDiagonal() *
      eigen.eigenvectors().transpose() * scale.asDiagonal();
  return lost;
}

}  // namespace

bool solve_arrowhead(const ArrowheadSystem& system, const model::ParameterLayout& layout,
                     double damping, Eigen::VectorXd& delta, Eigen::MatrixXd* bias_covariance,
                     ArrowheadWorkspace& work) {
  const int nb = layout.bias_count();
  work.schur = system.bias_bias;
  if (damping > 0.0) work.schur.diagonal() += damping * system.bias_bias.diagonal();
  work.rhs = -system.bias_gradient;
  const std::size_t targets = system.target_target.size();
  work.blocks.resize(targets);
  work.v_inv_wt.resize(targets);
  work.unseen.assign(targets, 0);
  work.deficient.assign(targets, 0);
  work.generalized.resize(targets);
  work.rank_deficiency = 0;
  work.schur_complete = false;
  for (std::size_t j = 0; j < targets; ++j) {
    // A target no report touches (not yet there, out of coverage: T1-T4)
    // is not solved for: its parameters stay as they are.
    if (system.target_target[j].isZero(0.0)) {
      work.unseen[j] = 1;
      continue;
    }
    work.damped = system.target_target[j];
    if (damping > 0.0) work.damped.diagonal() += damping * system.target_target[j].diagonal();
    Eigen::LDLT<TargetMatrix>& block = work.blocks[j];
    block.compute(work.damped);
    if (block.info() != Eigen::Success || !well_posed(block, work.damped)) {
      // A target its reports leave partly undetermined (seen briefly, T1-T4).
      const int lost = generalized_inverse(work.damped, work.generalized[j]);
      if (lost < 0) return false;
      work.deficient[j] = 1;
      work.rank_deficiency += lost;
    }
    if (nb == 0) continue;  // no bias to couple (an LDLT solve of m x 0 binds a null reference)
    if (work.deficient[j] != 0) {
      work.v_inv_wt[j].noalias() = work.generalized[j] * system.bias_target[j].transpose();
    } else {
      work.v_inv_wt[j] = block.solve(system.bias_target[j].transpose());
    }
    work.schur.noalias() -= system.bias_target[j] * work.v_inv_wt[j];
    work.rhs.noalias() += work.v_inv_wt[j].transpose() * system.target_gradient[j];
  }
  work.schur_complete = true;
  if (nb > 0) {
    Eigen::LDLT<Eigen::MatrixXd>& schur = work.schur_ldlt;
    schur.compute(work.schur);
    if (schur.info() != Eigen::Success || !(schur.vectorD().minCoeff() > 0.0)) return false;
    delta.head(nb) = schur.solve(work.rhs);
    if (bias_covariance) *bias_covariance = schur.solve(Eigen::MatrixXd::Identity(nb, nb));
  } else if (bias_covariance) {
    bias_covariance->resize(0, 0);
  }
  for (std::size_t j = 0; j < targets; ++j) {
    const int o = layout.target_offset(static_cast<int>(j));
    if (work.unseen[j] != 0) {
      delta.segment(o, layout.target_size(static_cast<int>(j))).setZero();
      continue;
    }
    // V_j delta_j = -(g_j + W_j^T delta_b)
    work.target_rhs = -system.target_gradient[j];
    if (nb > 0) work.target_rhs.noalias() -= system.bias_target[j].transpose() * delta.head(nb);
    delta.segment(o, layout.target_size(static_cast<int>(j))) =
        work.deficient[j] != 0 ? TargetVector(work.generalized[j] * work.target_rhs)
                               : TargetVector(work.blocks[j].solve(work.target_rhs));
  }
  return delta.allFinite();
}

bool solve_arrowhead(const ArrowheadSystem& system, const model::ParameterLayout& layout,
                     double damping, Eigen::VectorXd& delta, Eigen::MatrixXd* bias_covariance) {
  ArrowheadWorkspace work;
  delta.setZero(layout.size());
  return solve_arrowhead(system, layout, damping, delta, bias_covariance, work);
}

}  // namespace biasreg::est
