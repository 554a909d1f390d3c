#include "estimators/trajectory_ml.hpp"

#include <Eigen/LU>

#include "estimators/registration_bound.hpp"
#include "ml_against_bound.hpp"
#include "registration_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::est {
namespace {

// The start uses no truth: zero biases, targets fitted to their fixes; with
// noise-free reports the solve recovers every bias.
TEST(TrajectoryMl, RecoversEveryBiasFromNoiseFreeReports) {
  model::RegistrationSetup truth = test::atc_setup();
  const auto reports = sim::report_schedule(truth, 240.0);
  for (SolverKind kind : {SolverKind::gauss_newton, SolverKind::levenberg_marquardt}) {
    TrajectoryMlOptions options;
    options.solver.kind = kind;
    const RegistrationEstimate r = estimate_trajectory_ml(truth, reports, options);
    ASSERT_EQ(r.summary.status, Status::converged) << to_string(kind);
    const Eigen::VectorXd x_true = model::ParameterLayout(truth).pack(truth);
    EXPECT_VEC_NEAR(r.x, x_true, 1e-6 * (1.0 + x_true.cwiseAbs().maxCoeff())) << to_string(kind);
    EXPECT_LT(r.summary.final_cost, 1e-12);
    EXPECT_GT(r.summary.initial_cost, 1e3) << "the start is not the truth";
  }
}

// One reference fix per target (a reference every 500 s, 240 s of reports)
// does not determine a target's motion: the start fits the radar plots
// instead, and the solve recovers every bias from noise-free reports.
TEST(TrajectoryMl, OneFixPerTargetStartsFromTheRadarPlots) {
  model::RegistrationSetup truth = test::atc_setup();
  truth.references[0].period_s = 500.0;
  const auto reports = sim::report_schedule(truth, 240.0);
  model::RegistrationSetup known = truth;
  for (model::RadarSetup& radar : known.radars) radar.biases.setZero();
  const RegistrationEstimate r = estimate_trajectory_ml(known, reports, {});
  ASSERT_EQ(r.summary.status, Status::converged);
  const Eigen::VectorXd x_true = model::ParameterLayout(truth).pack(truth);
  for (int i = 0; i < 8; ++i)
    EXPECT_NEAR(r.x[i], x_true[i], 1e-6 * (1.0 + std::abs(x_true[i]))) << i;
}

// A target that loops more than once (8 rad at 0.02 rad/s over 400 s): the
// start must still find the turn rate, or the solve ends in a far minimum.
TEST(TrajectoryMl, FitMotionRecoversALoopingTurn) {
  const model::MotionParameters truth = test::motion({30000.0, 0.0, 150.0, 0.4, 0.02});
  std::vector<double> t;
  std::vector<Eigen::Vector2d> p;
  for (int k = 0; k <= 400; ++k) {
    t.push_back(static_cast<double>(k));
    p.push_back(model::motion_position(model::MotionKind::constant_turn, truth, t.back()));
  }
  const model::MotionParameters fit = fit_motion(model::MotionKind::constant_turn, t, p);
  EXPECT_NEAR(fit[4], truth[4], 0.02 * truth[4]);
  EXPECT_NEAR(fit[2], truth[2], 0.05 * truth[2]);
  EXPECT_NEAR(model::wrap_angle(fit[3] - truth[3]), 0.0, 0.05);
}

TEST(TrajectoryMl, FitMotionRecoversATurn) {
  const model::MotionParameters truth = test::motion({100.0, -50.0, 200.0, 1.0, 0.01});
  std::vector<double> t;
  std::vector<Eigen::Vector2d> p;
  for (int k = 0; k <= 60; ++k) {
    t.push_back(4.0 * k);
    p.push_back(model::motion_position(model::MotionKind::constant_turn, truth, t.back()));
  }
  const model::MotionParameters fit = fit_motion(model::MotionKind::constant_turn, t, p);
  EXPECT_NEAR(fit[4], truth[4], 1e-3 * truth[4]);  // closed form, refined by the solver later
  EXPECT_NEAR(fit[2], truth[2], 0.05 * truth[2]);
}

// Monte Carlo against the bound (DESIGN G3, G4) on the two-radar air-traffic
// case with all four biases per radar.  M = 60 trials: RMSE^2 / G4 per
// parameter ~ chi2(60)/60, whose 1e-4 quantiles are 0.32 and 1.68, so the
// efficiency lies in [0.57, 1.30]; the mean NEES over 8 parameters has sd
// sqrt(2 x 8 / 60) = 0.52, band 8 +- 3.9 x 0.52.
TEST(TrajectoryMl, ReachesTheBoundOnTheAirTrafficCase) {
  constexpr int kTrials = 60;
  const model::RegistrationSetup truth = test::atc_setup();
  const model::ParameterLayout layout(truth);
  ASSERT_EQ(layout.bias_count(), 8);
  const test::AgainstBound r = test::trajectory_ml_against_bound(truth, 240.0, 11, kTrials);
  test::expect_at_bound(r, layout);
}

}  // namespace
}  // namespace biasreg::est

namespace biasreg::est {
namespace {

struct RelativeTrial {
  model::RegistrationSetup truth, known;
  std::vector<model::Report> reports;
  RelativeTrial(double bearing_bias_rad, std::uint64_t trial)
      : truth(test::relative_setup(bearing_bias_rad)), known(model::known_to_estimators(truth)) {
    const auto schedule = sim::report_schedule(truth, test::kRelativeDuration);
    reports.resize(schedule.size());
    sim::generate_reports(truth, schedule, 77, 0, trial, reports);
  }
  // The NEES of the estimated biases against the estimate's own covariance.
  double nees(const RegistrationEstimate& r) const {
    const model::ParameterLayout layout(truth);
    Eigen::VectorXd error =
        r.x.head(layout.bias_count()) - layout.pack(truth).head(layout.bias_count());
    for (int i = 0; i < layout.bias_count(); ++i) {
      if (layout.biases()[static_cast<std::size_t>(i)].kind == model::BiasKind::bearing_bias) {
        error[i] = model::wrap_angle(error[i]);
      }
    }
    return error.dot(r.bias_covariance.lu().solve(error));
  }
};

// DESIGN G8: two radars, no reference, a bearing bias of 1 rad and a turning
// aircraft.  From zero biases Gauss-Newton ends in a far minimum (cost ~10^5
// on ~250 residuals, estimates tens of sigma off); the aligned start finds the
// right one in every trial: converged, its NEES below chi2_4's 1e-4 quantile
// (23.5; all 20 trials pass with probability 0.998).
TEST(TrajectoryMl, AlignedStartFindsTheRightMinimumWithoutAReference) {
  for (std::uint64_t trial = 0; trial < 20; ++trial) {
    const RelativeTrial c(1.0, trial);
    const RegistrationEstimate r = estimate_trajectory_ml(c.known, c.reports, {});
    ASSERT_EQ(r.summary.status, Status::converged) << "trial " << trial;
    EXPECT_LT(c.nees(r), 23.5) << "trial " << trial;
    EXPECT_LE(r.summary.fit.cost, r.summary.fit.threshold);
    EXPECT_EQ(r.summary.fit.degrees_of_freedom,
              2.0 * static_cast<double>(c.reports.size()) - model::ParameterLayout(c.known).size());
  }
}

// The far minimum itself fails the fit test.  On the first evaluation's
// reports (40 s) Gauss-Newton from zero biases ends there (the old start,
// which the runner then carried forward); the solve rejects it and restarts
// from the aligned start, which is right.
TEST(TrajectoryMl, LocalMinimumIsRejectedAndRestarted) {
  int rejected = 0;
  for (std::uint64_t trial = 0; trial < 10; ++trial) {
    const RelativeTrial c(1.0, trial);
    std::size_t n = 0;
    while (n < c.reports.size() && c.reports[n].time_s <= 40.0) ++n;
    const std::span<const model::Report> first(c.reports.data(), n);
    const RegistrationProblem problem(c.known, first);
    Eigen::VectorXd zero_start = Eigen::VectorXd::Zero(problem.layout().size());
    StartScratch scratch;
    fit_targets(problem, zero_start, scratch);  // the start before alignment
    TrajectoryMlSolver solver(c.known, {});
    const RegistrationEstimate& r = solver.solve(first, &zero_start);
    EXPECT_EQ(r.summary.status, Status::converged) << "trial " << trial;
    EXPECT_LT(c.nees(r), 23.5) << "trial " << trial;
    rejected += r.summary.attempts >= 2;
  }
  EXPECT_GE(rejected, 5) << "the zero start's far minimum was accepted";
}

// Reports three times noisier than the estimator is told fail G8 from every
// start (cost ~9 times its degrees of freedom).  With a reference meeting
// every radar the aligned start saw the bearings' common rotation, so no
// turned start is tried: one attempt from a cold start, two from a warm
// one.  Without a reference the three turns follow.
TEST(TrajectoryMl, TurnedStartsOnlyWhereNoReferenceSawTheRotation) {
  auto understated = [](model::RegistrationSetup setup) {
    for (model::RadarSetup& radar : setup.radars) {
      radar.sigma_range_m /= 3.0;
      radar.sigma_bearing_rad /= 3.0;
    }
    for (model::ReferenceSetup& reference : setup.references) reference.sigma_m /= 3.0;
    return setup;
  };
  const model::RegistrationSetup atc = test::atc_setup();
  const auto schedule = sim::report_schedule(atc, 240.0);
  std::vector<model::Report> reports(schedule.size());
  sim::generate_reports(atc, schedule, 5, 0, 0, reports);
  TrajectoryMlSolver with_reference(understated(model::known_to_estimators(atc)), {});
  const RegistrationEstimate cold = with_reference.solve(reports, nullptr);
  EXPECT_EQ(cold.summary.status, Status::poor_fit);
  EXPECT_EQ(cold.summary.attempts, 1);
  const RegistrationEstimate warm = with_reference.solve(reports, &cold.x);
  EXPECT_EQ(warm.summary.status, Status::poor_fit);
  EXPECT_EQ(warm.summary.attempts, 2);

  const RelativeTrial c(1.0, 3);
  TrajectoryMlSolver without_reference(understated(c.known), {});
  const RegistrationEstimate& r = without_reference.solve(c.reports, nullptr);
  EXPECT_EQ(r.summary.status, Status::poor_fit);
  EXPECT_EQ(r.summary.attempts, 1 + static_cast<int>(TrajectoryMlSolver::kTurns.size()));
}

// Every common turn of the bearings: the alignment recovers a bias anywhere
// on the circle, so the solve ends at the truth from -3 to 3 rad.
TEST(TrajectoryMl, AlignmentFindsBearingBiasesAroundTheCircle) {
  for (double bias : {-3.0, -2.0, -0.5, 0.5, 2.0, 3.0}) {
    const RelativeTrial c(bias, 1);
    const RegistrationProblem problem(c.known, c.reports);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(problem.layout().size());
    StartScratch scratch;
    align_bearings(problem, x, scratch);
    const model::ParameterLayout& layout = problem.layout();
    // The start is within 0.05 rad of both radars' bearing biases.
    for (int i = 0; i < 2; ++i) {
      const int at = layout.bias_index(i, model::BiasKind::bearing_bias);
      EXPECT_NEAR(model::wrap_angle(x[at] - c.truth.radars[static_cast<std::size_t>(i)].biases[1]),
                  0.0, 0.05)
          << "bias " << bias << " radar " << i;
    }
    const RegistrationEstimate r = estimate_trajectory_ml(c.known, c.reports, {});
    EXPECT_EQ(r.summary.status, Status::converged) << bias;
    EXPECT_LT(c.nees(r), 23.5) << bias;
  }
}

}  // namespace
}  // namespace biasreg::est

namespace biasreg::est {
namespace {

// DESIGN D6: the air-traffic case with 5 % clutter on each radar and 3 % of
// the fixes given another aircraft.  Least squares is pulled kilometres off
// and says so (poor_fit); huber and cauchy converge, drop the outliers (all
// but those the clutter put within the gate by chance, and no more than a
// few clean reports: 5 sigma of a 2-row report is exceeded with probability
// 4e-6), and put every bias within 5 of their sigmas of the truth.
TEST(TrajectoryMl, RobustLossesSurviveOutliers) {
  const test::OutlierCase c(0.05, 0.03, 31);
  const int outliers = c.clutter + c.wrong;
  ASSERT_GT(outliers, 20);
  const model::RegistrationSetup& truth = c.truth;
  const model::RegistrationSetup& known = c.known;
  const std::vector<model::Report>& reports = c.reports;
  const model::ParameterLayout layout(truth);
  const Eigen::VectorXd beta = layout.pack(truth).head(layout.bias_count());

  const RegistrationEstimate plain = estimate_trajectory_ml(known, reports, {});
  EXPECT_EQ(plain.summary.status, Status::poor_fit);
  EXPECT_EQ(plain.summary.dropped, 0);

  for (LossKind kind : {LossKind::huber, LossKind::cauchy}) {
    TrajectoryMlOptions options;
    options.loss.kind = kind;
    options.loss.gate_sigma = kDefaultGateSigma;
    const RegistrationEstimate r = estimate_trajectory_ml(known, reports, options);
    ASSERT_EQ(r.summary.status, Status::converged) << to_string(kind);
    EXPECT_GE(r.summary.dropped, outliers * 9 / 10) << to_string(kind);
    EXPECT_LE(r.summary.dropped, outliers + 3) << to_string(kind);
    // G8 tests the squares of the reports kept, not the loss: above sum rho(s)
    // (strictly for cauchy, whose rho is below s everywhere).
    if (kind == LossKind::cauchy) {
      EXPECT_GT(r.summary.fit.cost, r.summary.final_cost);
    } else {
      EXPECT_GE(r.summary.fit.cost, r.summary.final_cost);
    }
    // Every report of the plane has two rows; G8 counts those kept.
    EXPECT_EQ(r.summary.fit.degrees_of_freedom,
              2.0 * static_cast<double>(reports.size() - static_cast<std::size_t>(r.summary.dropped)) -
                  layout.size())
        << to_string(kind);
    double worst_plain = 0.0;
    for (int i = 0; i < layout.bias_count(); ++i) {
      const double sigma = std::sqrt(r.bias_covariance(i, i));
      EXPECT_NEAR(r.x[i], beta[i], 5.0 * sigma) << to_string(kind) << " " << layout.name(i);
      worst_plain = std::max(worst_plain, std::abs(plain.x[i] - beta[i]) / sigma);
    }
    EXPECT_GT(worst_plain, 10.0) << "least squares is as good: the outliers test nothing";
  }
}

}  // namespace
}  // namespace biasreg::est
