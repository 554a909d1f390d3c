// Polar regression on the general model.  DESIGN G6 (generalises P1).
//
// Local track.  For each radar report stamped t of a target that a reference
// reports, a weighted least-squares polynomial through the target's reference
// fixes f within half the radar's scan period of t (and at least the fixes
// bracketing t) gives the reference position p_g and velocity v_g at t:
//   p_g = sum_f c_f p_f,  v_g = sum_f d_f p_f,  variance of p_g per axis
//   v = sum_f s_f^2 c_f^2,
// with (c_f, d_f) from the fit's coefficients.  The polynomial is a constant
// for a stationary target, a line for a straight one and a parabola for a
// turning one (given at least three fixes, one more taken from either side if
// needed): a line through a turn of acceleration a is off by about a/2 times
// the window's mean squared time offset, the same bias for every stamp.
//
// Rows.  In the radar's polar frame (r_g, th_g, rdot_g, thdot_g; u the unit
// vector from the site to p_g, u_perp it turned by +90 degrees) the radar's
// biases enter linearly,
//   r_m - r_g        = dr + g r_g - rdot_g tau   (weight 1 / (s_r^2 + v)),
//   wrap(th_m - th_g) = dth - thdot_g tau         (weight 1 / (s_th^2 + v / r_g^2)),
// row a_k, weight w_k, with the known biases moved to the left.  Each radar's
// estimated biases solve its normal equations N beta = sum_k w_k a_k y_k
// (N = sum_k w_k a_k a_k^T): closed form, O(1) per report.
//
// Near a site.  The rows neglect 1/2 tau^2 times the second derivative of the
// range or bearing along the track, at most |v_g|^2 / r and |v_g|^2 / r^2 for
// r the least range over |tau| <= tau_max (r = r_g - |v_g| tau_max; tau_max =
// options.time_bias_bound_s, or the known |tau| of a radar that does not
// estimate it).  A row where that could exceed kLinearTolerance (0.1) of its
// sigma (with 1 mrad of bearing noise, a target at 200 m/s within about 14 km
// of the site for tau_max = 1 s) keeps its track instead and takes the exact
// model at the current biases,
//   h = ((1 + g) |q| + dr, atan2(q) + dth),  q = p_g - v_g tau - site,
// weights with the track's variance at t - tau (sum_f s_f^2 (c_f - tau d_f)^2)
// and |q|: each estimate runs Gauss-Newton over the linearised rows' normal
// equations and these rows from the closed form's solution, O(exact rows) per
// iteration.  A row whose target may come within kNearestInSigmas sigmas of
// its track from the site (r < 10 sqrt(v)) is not used: there the track's
// error is no longer a small angle.
//
// Covariance.  The rows' errors are not independent: a fix's error n_f
// (covariance s_f^2 I) reaches every row whose track used it, through
// p_g - v_g tau, as -(c_kf - tau d_kf) s_k^T n_f with s_k = u (range row) or
// u_perp / r_g (bearing row); so the rows of neighbouring stamps of one radar
// and of the other radars share errors, and the radars' estimates are
// correlated.  With every radar's estimated biases in x (N block-diagonal),
// x - x_hat = N^-1 sum_k w_k a_k e_k and the claimed covariance is the sandwich
//   C = N^-1 M N^-1,
//   M = sum_k w_k^2 s_radar,k^2 a_k a_k^T + sum_f s_f^2 G_f G_f^T,
//   G_f = sum_{k used f} w_k a_k (c_kf - tau d_kf) s_k^T = X_f - T Y_f,
// X_f = sum w a c s^T, Y_f = sum w a d s^T, T = diag(the time bias of each
// bias's radar: its estimate, or its known value).  The sum over fixes is kept
// as S_XX, S_XY, S_YY (S_AB = sum_f s_f^2 A_f B_f^T): a report adding x to
// X_f and y to Y_f adds X_f y^T + x Y_f^T + x y^T to S_XY (X_f, Y_f before
// it), so M = radar part + S_XX - T S_XY^T - S_XY T + T S_YY T at any prefix,
// for O(biases^2) per report.  An exact row enters N and M with its
// Jacobians at the solution in place of a_k and with s = (1 + g) u,
// u_perp / |q| at q; its shares of G_f are added fix by fix at each estimate.
// Neglected in the linearised rows: the range gain's share g u^T n_f, and the
// turn of u and change of r_g with n_f in the tau term (relative size
// |thdot_g tau| and |rdot_g tau| / r_g, small where those rows are used).
//
// On the earth (DESIGN A5) the fixes are taken to ECEF and fitted there; a
// plot's rows are its slant range and azimuth against the exact geometry at
// p_g (SiteFrame), s their gradients in ECEF, and a fix's covariance
// s_f^2 I + (s_v^2 - s_f^2) up_f up_f' enters S_XX, S_XY, S_YY along its own
// vertical.  An SSR's altitude is not a row, and a plot near a site whose
// rows would not hold is left out (use_earth says why).
//
// A report is used once a fix later than t + T/2 exists (its window is
// complete), if that fix is stamped within 60 s of t + T/2 (a reference gap
// that long leaves no local track through it), and a fix at or before t
// exists; reports of targets no reference reports are not used.  The
// approximations (interpolation, the neglected g tau, the time bias to first
// order away from the sites, the errors of v_g in the weights) are what the
// harness measures against G4.
//
// Streamed.  Reports come in stamp order: every report still to come of a
// target is stamped at or after t_min (the earliest of now and its waiting
// reports), so its window starts no earlier than one fix before the earlier
// of the last fix at or before t_min and the first at or after t_min -
// T_max/2.  The fixes before that are let go with their X_f, Y_f (S_XX,
// S_XY, S_YY already hold their terms); so is a report once used or once it
// can never be (before a target's first fix, past the longest wait).  Every
// minute of stamps the targets quiet for a minute give their room back.
// With the squared loss the memory is then flat in the recording's length
// (the fixes and reports in reach of a scan, the exact rows and the fixes
// they use); a robust loss keeps every report's rows and every fix to
// reweight them.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "estimators/estimator_registry.hpp"
#include "estimators/robust_loss.hpp"
#include "model/earth.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

/// Why polar regression does not apply to `setup` (empty when it does): a
/// radar with an estimated bias must see a target that a reference reports.
std::string polar_regression_unsupported(const model::RegistrationSetup& setup);

struct PolarRegressionOptions {
  /// The largest |tau| (s) for which a linearised row's neglected time-bias
  /// term must stay small (header); a radar whose time bias is known uses it.
  double time_bias_bound_s = 1.0;
  /// DESIGN D6: a report's two rows share its loss; with a robust loss the
  /// estimate is iteratively reweighted over the rows kept (robust_pass).
  RobustLoss loss;
};

/// The estimator over reports in stamp order, fed report by report.
class PolarRegression {
 public:
  /// `reports` sizes a robust loss's record of rows; the other buffers keep
  /// their room from trial to trial.  The setup's biases are the known values
  /// (estimated ones are ignored).
  PolarRegression(const model::RegistrationSetup& setup, std::size_t reports,
                  const PolarRegressionOptions& options = {});
  PolarRegression(const PolarRegression&) = delete;
  PolarRegression& operator=(const PolarRegression&) = delete;
  void reset();
  /// The next report; stamps must not decrease.
  void add(const model::Report& report);
  /// The estimate from the reports so far: x holds the biases only.
  const RegistrationEstimate& estimate();
  /// Streamed (header): the reference fixes and radar reports it holds now,
  /// and the bytes its per-target and per-pair buffers take (their capacity).
  std::size_t held_fixes() const;
  std::size_t held_reports() const;
  std::size_t buffer_bytes() const;

 private:
  struct Fix {
    double time_s;
    Eigen::Vector3d position_m;  // (x, y, 0) in the plane, ECEF on the earth
    double weight;               // 1 / sigma^2, the horizontal sigma on the earth
    // On the earth the fix's covariance is sigma^2 I + vertical_excess up up'
    // (sigma_height^2 - sigma^2 along its vertical); 0 in the plane.
    double vertical_excess = 0.0;
    Eigen::Vector3d up = Eigen::Vector3d::Zero();
    bool kept = false;  // an exact row's track uses it: kept when let go
  };
  // One target's fixes, by their index in the target's stream: those still in
  // reach of a window from `base` on, and those exact rows use before it.
  class TargetFixes {
   public:
    void clear(std::size_t stride);
    std::size_t end() const { return base_ + fixes_.size(); }
    std::size_t base() const { return base_; }
    bool empty() const { return fixes_.empty(); }
    const Fix& back() const { return fixes_.back(); }
    double first_time_s() const { return first_time_s_; }
    void push(const Fix& fix);
    const Fix& operator[](std::size_t f) const {
      return f >= base_ ? fixes_[f - base_] : kept_[kept_at(f)].fix;
    }
    void keep(std::size_t f) { (f >= base_ ? fixes_[f - base_] : kept_[kept_at(f)].fix).kept = true; }
    /// X_f, Y_f and the exact rows' share of fix f (stride doubles).
    double* share(std::size_t f) {
      return f >= base_ ? shares_.data() + (f - base_) * stride_
                        : kept_shares_.data() + kept_at(f) * stride_;
    }
    void zero_shares();
    /// Lets go of the fixes before `cut`, keeping those an exact row uses.
    void let_go(std::size_t cut);
    /// The first fix at or after time t, and the last at or before it (end() if none).
    std::size_t first_at_or_after(double t) const;
    std::size_t last_at_or_before(double t) const;
    std::size_t held() const { return fixes_.size() + kept_.size(); }
    std::size_t bytes() const;
    /// Gives back the room of a target gone quiet (its buffers at their size).
    void release();
    std::size_t next_look = 0;  // the held count at which to look for fixes to let go

   private:
    struct Kept {
      std::size_t index;
      Fix fix;
    };
    std::size_t kept_at(std::size_t f) const;  // f's place in kept_
    std::vector<Fix> fixes_;
    std::vector<double> shares_;
    std::vector<Kept> kept_;             // by index
    std::vector<double> kept_shares_;    // theirs, stride each
    std::size_t base_ = 0, stride_ = 0;
    double first_time_s_ = 0.0;
  };
  struct Pending {  // one (radar, target) pair's radar reports awaiting their window
    std::vector<model::Report> reports;
    std::size_t next = 0;  // the first not yet used or dropped
    std::size_t left = 0;  // a fix index at or before the window's start
  };
  // The local track at t from fixes lo..hi (DESIGN G6): p_g = sum c_f p_f, v_g = sum d_f p_f.
  struct LocalTrack {
    std::size_t lo = 0, hi = 0;
    double time_s = 0.0;
    Eigen::Matrix<double, 2, 3> to_track;  // rows 0, 1 of the fit's P^-1
    Eigen::Vector3d position_m, velocity_mps;
    // The covariance of position_m: variance I + vertical (vertical zero in
    // the plane, sum_f c_f^2 vertical_excess_f up_f up_f' on the earth).
    double variance = 0.0;
    Eigen::Matrix3d vertical = Eigen::Matrix3d::Zero();
    static Eigen::Vector3d powers(double s) { return {1.0, s, s * s}; }
    double position_coefficient(const Fix& f) const {
      return f.weight * to_track.row(0).dot(powers(f.time_s - time_s));
    }
    double velocity_coefficient(const Fix& f) const {
      return f.weight * to_track.row(1).dot(powers(f.time_s - time_s));
    }
  };
  struct RadarBlock {  // a radar's estimated biases in x
    int offset = 0, count = 0;
    int kind[model::kBiasKinds] = {};
  };
  struct ExactRow {  // a report near a site, for the exact model (header)
    int target;
    LocalTrack track;
    Eigen::Vector2d measured;  // r_m, th_m
    double cc, cd, dd;         // sum_f s_f^2 (c_f^2, c_f d_f, d_f^2)
    double weight = 1.0;       // DESIGN D6: rho'(s) of its residual
    bool dropped = false;      // beyond the gate
  };
  struct ExactRowAt {                    // an exact row at given biases
    Eigen::Vector4d J_range, J_bearing;  // dh / d(dr, dth, g, tau)
    Eigen::Vector2d residual;            // measured - h, the bearing wrapped
    double w_range, w_bearing;
    Eigen::Vector2d s_range, s_bearing;  // dh / dp_g
    double tau;
  };
  struct RadarSolution {
    bool informed = false, converged = false;
    int iterations = 1;
    Eigen::Vector4d beta = Eigen::Vector4d::Zero();  // the estimated biases, block order
    Eigen::Matrix4d covariance;                      // H^-1 over them
    Eigen::Matrix4d information = Eigen::Matrix4d::Zero();  // H, where it was last evaluated
    model::RadarBiases biases;                       // all four
    double cost = 0.0;
  };
  using Share = Eigen::MatrixXd;  // bias_count x the fixes' dimension (2 plane, 3 earth)
  using ShareMap = Eigen::Map<Share>;
  using RowShares = Eigen::Matrix<double, 4, Eigen::Dynamic, 0, 4, 3>;  // z over the four kinds
  struct Row {  // a linearised row over the four kinds, its datum, weight and sigma^2
    Eigen::Vector4d a;
    double y, w, s2;
  };
  // With a robust loss, a report's linearised rows and fix shares, kept to be
  // reweighted at each estimate (DESIGN D6).
  struct Record {
    int radar, target;
    LocalTrack track;
    std::array<Row, 2> rows;
    RowShares z;
    double weight = 1.0;
    bool dropped = false;
  };
  static LocalTrack fit_track(const TargetFixes& fixes, std::size_t lo, std::size_t hi, double t,
                              int degree);
  // Streamed (header): lets go of target j's fixes and reports out of reach
  // (when its held fixes have doubled, or always).
  void let_go(std::size_t target, double now_s, bool always = false);
  // Every target quiet for a while: what is out of reach let go, the room
  // given back, so that the aircraft gone take none.
  void sweep(double now_s);
  static void compact(Pending& pending, bool release);
  void drain(int radar, int target);
  void use(int radar, const model::Report& report, Pending& pending);
  void use_plane(int radar, const model::Report& report, const LocalTrack& track);
  void use_earth(int radar, const model::Report& report, const LocalTrack& track);
  double time_bias_bound(const model::RadarSetup& radar) const;
  void accumulate(std::size_t radar, const Row* rows, int count);
  // A report's rows and shares: into the sums, or with a robust loss kept.
  void take(int radar, int target, const LocalTrack& track, const Row* rows, const RowShares& z);
  // DESIGN D6: the sums rebuilt from the records at their weights.
  void rebuild(bool with_shares);
  // Each record's and exact row's squared whitened norm at the radars' solutions.
  double squared_norm(const Record& record) const;
  double squared_norm(const ExactRow& row, int radar) const;
  // Reweights the records and exact rows by `loss` until the weights settle.
  void reweight(const RobustLoss& loss);
  // The robust loss's estimate: reweighted, gated, reweighted; returns the
  // dropped count and leaves the sums at the final weights.
  int robust_pass();
  void share(int radar, int target, const LocalTrack& track, const RowShares& z_kinds);
  static ExactRowAt evaluate(const ExactRow& row, const model::RadarSetup& radar,
                             const model::RadarBiases& biases);
  static bool invert(const Eigen::Matrix4d& H, int m, Eigen::Matrix4d& inverse);
  model::RadarBiases biases_at(int radar, const Eigen::Vector4d& beta) const;
  RadarSolution solve(int radar) const;
  void add_exact_rows_to_middle();

  model::RegistrationSetup setup_;
  PolarRegressionOptions options_;
  model::ParameterLayout layout_;
  Eigen::Index dim_ = 2;                    // of a fix: 2 in the plane, 3 (ECEF) on the earth
  std::optional<model::EarthFrame> earth_;  // the centre's plane, on the earth
  std::vector<model::SiteFrame> sites_;     // per radar, on the earth
  std::vector<TargetFixes> fixes_;       // per target, in stamp order
  std::vector<bool> referenced_;         // per target
  std::vector<Pending> pending_;         // radar-major
  // Per radar: sum A^T W A, sum A^T W y, sum y^T W y over the four biases,
  // the known ones already moved into y.
  std::vector<Eigen::Matrix4d> normal_;
  std::vector<Eigen::Vector4d> rhs_;
  std::vector<double> yy_;
  std::vector<int> used_, rows_;  // reports and rows used
  std::vector<Eigen::Matrix4d> radar_noise_;  // sum w^2 s^2 a a^T
  std::vector<RadarBlock> blocks_;
  Eigen::Index bias_count_ = 0;
  // Per fix (in fixes_): X_f, Y_f, then the exact rows' share (zero between
  // estimates), bias_count x the fixes' dimension each, column-major.
  std::size_t share_stride_ = 0;
  bool streamed_ = true;       // with the squared loss (header)
  double last_time_s_ = 0.0;   // the stamp of the last report added
  double next_sweep_s_ = 0.0;  // the stamp of the next sweep
  double widest_half_s_ = 0.0; // the largest T/2 of the radars
  std::vector<std::vector<ExactRow>> exact_;  // per radar
  std::vector<Record> records_;               // with a robust loss
  std::vector<bool> solved_;                  // per radar, at the last estimate
  std::vector<model::RadarBiases> solution_biases_;
  Eigen::MatrixXd share_xx_, share_xy_, share_yy_;  // S_XX, S_XY, S_YY
  Share xc_, xd_, yc_, yd_;                         // share(): sums over a line's fixes
  Share fix_share_;                                 // X_f - T Y_f
  Eigen::VectorXd x_up_, y_up_;                     // share(): X_f up, Y_f up
  Eigen::MatrixXd inverse_normal_, middle_, work_;  // estimate(): H^-1, M
  Eigen::VectorXd tau_;                             // each bias's radar's time bias
  RegistrationEstimate result_;
};

/// The registry entry `polar-regression` (estimator_registry.hpp).
extern const EstimatorEntry kPolarRegressionEstimator;

}  // namespace biasreg::est
