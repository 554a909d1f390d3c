// The Cramér-Rao bound of the general model and its observability test.
// DESIGN G4, G5.
//
// G4: J = A^T A, the Gauss-Newton information of the whitened residuals at the
// truth (A their Jacobian with respect to every unknown of G3: biases and the
// targets' motion parameters); the bound of the biases is the bias block of
// J^-1, i.e. the inverse Schur complement of the arrowhead.  On the paper's
// stationary target it equals C1.
//
// G5: scale J to unit diagonal, C = D^-1/2 J D^-1/2; an eigenvalue of C below
// 1e-9 is a direction the data cannot see (a parameter with no information at
// all, a zero diagonal, counts as one too).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>
#include <vector>

#include "estimators/registration_problem.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

/// G4 at the setup's values (the truth) for the given reports (their values
/// are not used: the information depends only on the geometry).  Empty when
/// the information is singular (see unobservable_directions).  A radar's
/// plot counts with its detection probability P_d (T3): the bound is the
/// inverse of the expected information over the missed plots, a lower bound
/// on the mean square error by Jensen's inequality, not the mean of each
/// trial's own bound.
Eigen::MatrixXd registration_bound(const model::RegistrationSetup& truth,
                                   std::span<const model::Report> reports);

/// G4 after each of a growing set of reports, O(1) per report plus the bias
/// block's cube per bound(): for bounds at every step of a long run.
class RegistrationBoundAccumulator {
 public:
  explicit RegistrationBoundAccumulator(const model::RegistrationSetup& truth);
  // It keeps a problem that refers to its own copy of the setup.
  RegistrationBoundAccumulator(const RegistrationBoundAccumulator&) = delete;
  RegistrationBoundAccumulator& operator=(const RegistrationBoundAccumulator&) = delete;
  void add(const model::Report& report);
  /// The bias block of J^-1 over the reports added so far; empty if singular.
  Eigen::MatrixXd bound() const;

 private:
  model::RegistrationSetup truth_;
  std::unique_ptr<RegistrationProblem> problem_;
  Eigen::VectorXd x_;
  ArrowheadSystem system_;
  std::vector<double> detection_;  ///< by sensor: P_d (1 for a reference)
};

struct UnobservableDirection {
  double eigenvalue;  ///< of the unit-diagonal information (0 for no information)
  /// Indices into model::ParameterLayout, largest eigenvector component first;
  /// those within half of the largest.
  std::vector<int> parameters;
  Eigen::VectorXd direction;  ///< the unit eigenvector (scaled coordinates)
};

/// G5 at the setup's values; empty when everything is observable.  Beyond
/// kDenseObservability unknowns (an hour of traffic in segments) the targets
/// are eliminated first: the directions are those of the biases' Schur
/// complement S, scaled by the biases' own information to unit diagonal, an
/// eigenvalue below the threshold a bias direction that no motion of the
/// targets' makes visible (the direction's target part is left 0).
inline constexpr int kDenseObservability = 2000;
/// G5's threshold: a direction below it is not observable.  Those of a
/// larger threshold begin with the same directions, in ascending order.
inline constexpr double kUnobservableEigenvalue = 1e-9;
std::vector<UnobservableDirection> unobservable_directions(
    const model::RegistrationSetup& setup, std::span<const model::Report> reports,
    double threshold = kUnobservableEigenvalue);
/// The Schur-complement form of it on a linearised system, whatever its
/// size.  A target block the elimination cannot invert (not finite) leaves
/// nothing to say: one direction of eigenvalue 0 on parameter 0.
std::vector<UnobservableDirection> bias_directions(const ArrowheadSystem& system,
                                                   const model::ParameterLayout& layout,
                                                   double threshold);
/// G5's test of an information matrix of the biases alone (an estimator's
/// own, RegistrationEstimate::bias_information), scaled by its diagonal.
std::vector<UnobservableDirection> information_directions(const Eigen::MatrixXd& information,
                                                          const model::ParameterLayout& layout,
                                                          double threshold);

}  // namespace biasreg::est
