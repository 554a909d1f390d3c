// DESIGN X2.
#include "estimators/ekf.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>

#include "estimators/goodness_of_fit.hpp"
#include "estimators/registration_ekf.hpp"
#include "model/radar_model.hpp"

namespace biasreg::est {
namespace {

// The paper's radar as the general model's (DESIGN G1): at the origin, with
// the state's offsets (x_4, x_5) as its only biases.
model::RadarPrediction predict(const RecursiveEkf::State& x) {
  return model::predict_radar(Eigen::Vector2d::Zero(), x.head<2>(), x.segment<2>(2),
                              model::RadarBiases(x[4], x[5], 0.0, 0.0));
}

}  // namespace

RecursiveEkf::RecursiveEkf(const SensorNoise& noise, const EkfOptions& options)
    : noise_(noise), options_(options) {}

void RecursiveEkf::predict(double dt_s) {
  if (dt_s <= 0.0) return;
  Covariance F = Covariance::Identity();
  F(0, 2) = dt_s;
  F(1, 3) = dt_s;
  x_ = F * x_;
  const double q = options_.accel_sigma_mps2 * options_.accel_sigma_mps2;
  const double dt2 = dt_s * dt_s;
  Covariance Q = Covariance::Zero();
  for (int axis = 0; axis < 2; ++axis) {
    Q(axis, axis) = q * dt2 * dt2 / 4.0;
    Q(axis, axis + 2) = Q(axis + 2, axis) = q * dt2 * dt_s / 2.0;
    Q(axis + 2, axis + 2) = q * dt2;
  }
  P_ = F * P_ * F.transpose() + Q;
}

template <int Rows>
void RecursiveEkf::correct(const Eigen::Matrix<double, Rows, 1>& innovation,
                           const Eigen::Matrix<double, Rows, 6>& H,
                           const Eigen::Matrix<double, Rows, Rows>& R) {
  const Eigen::Matrix<double, Rows, Rows> S = H * P_ * H.transpose() + R;
  const Eigen::Matrix<double, Rows, Rows> S_inverse = S.inverse();
  innovation_cost_ += innovation.dot(S_inverse * innovation);  // DESIGN G8
  innovation_dof_ += Rows;
  const Eigen::Matrix<double, 6, Rows> K = P_ * H.transpose() * S_inverse;
  x_ += K * innovation;
  const Covariance I_KH = Covariance::Identity() - K * H;
  P_ = I_KH * P_ * I_KH.transpose() + K * R * K.transpose();  // Joseph form
  P_ = 0.5 * (P_ + P_.transpose()).eval();
}

void RecursiveEkf::correct_radar_unscented(const Observation& obs) {
  constexpr int n = 6;
  constexpr int points = 2 * n + 1;
  // alpha = 1, beta = 2, kappa = 0: lambda = 0, mean weights 0 and 1/(2n),
  // covariance weights 2 and 1/(2n).
  const Eigen::LLT<Covariance> llt(static_cast<double>(n) * P_);
  if (llt.info() != Eigen::Success) return;
  const Covariance L = llt.matrixL();
  Eigen::Matrix<double, n, points> chi;
  chi.col(0) = x_;
  for (int i = 0; i < n; ++i) {
    chi.col(1 + i) = x_ + L.col(i);
    chi.col(1 + n + i) = x_ - L.col(i);
  }
  auto h = [](const State& x) { return est::predict(x).z; };
  const Eigen::Vector2d centre = h(x_);
  Eigen::Matrix<double, 2, points> z;
  Eigen::Vector2d z_mean = Eigen::Vector2d::Zero();
  const double w = 1.0 / (2.0 * n);
  for (int i = 0; i < points; ++i) {
    const Eigen::Vector2d zi = h(chi.col(i));
    z.col(i) << zi[0], centre[1] + wrap_angle(zi[1] - centre[1]);
    if (i > 0) z_mean += w * z.col(i);
  }
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  S(0, 0) = noise_.sigma_range_m * noise_.sigma_range_m;
  S(1, 1) = noise_.sigma_bearing_rad * noise_.sigma_bearing_rad;
  Eigen::Matrix<double, n, 2> Pxz = Eigen::Matrix<double, n, 2>::Zero();
  for (int i = 0; i < points; ++i) {
    const double wc = i == 0 ? 2.0 : w;
    const Eigen::Vector2d dz = z.col(i) - z_mean;
    S += wc * dz * dz.transpose();
    Pxz += wc * (chi.col(i) - x_) * dz.transpose();
  }
  const Eigen::Matrix2d S_inverse = S.inverse();
  const Eigen::Matrix<double, n, 2> K = Pxz * S_inverse;
  const Eigen::Vector2d innovation(obs.range_m - z_mean[0],
                                   wrap_angle(obs.bearing_rad - z_mean[1]));
  innovation_cost_ += innovation.dot(S_inverse * innovation);  // DESIGN G8
  innovation_dof_ += 2.0;
  x_ += K * innovation;
  P_ -= K * S * K.transpose();
  P_ = 0.5 * (P_ + P_.transpose()).eval();
}

BiasEstimate RecursiveEkf::update(const Observation& obs) {
  const double gps_var = noise_.sigma_gps_m * noise_.sigma_gps_m;
  if (steps_ == 0) {
    innovation_cost_ = innovation_dof_ = 0.0;
    x_ << obs.gps_m, 0.0, 0.0, options_.initial;
    P_.setZero();
    P_(0, 0) = P_(1, 1) = gps_var;
    P_(2, 2) = P_(3, 3) = options_.initial_velocity_sigma_mps * options_.initial_velocity_sigma_mps;
    P_(4, 4) = options_.prior_range_bias_sigma_m * options_.prior_range_bias_sigma_m;
    P_(5, 5) = options_.prior_bearing_bias_sigma_rad * options_.prior_bearing_bias_sigma_rad;
  } else {
    predict(obs.time_s - last_time_s_);
    // GPS: z = p + n_g.
    Eigen::Matrix<double, 2, 6> H_gps = Eigen::Matrix<double, 2, 6>::Zero();
    H_gps(0, 0) = H_gps(1, 1) = 1.0;
    const Eigen::Vector2d gps_innovation = obs.gps_m - x_.head<2>();
    correct<2>(gps_innovation, H_gps, gps_var * Eigen::Matrix2d::Identity());
  }
  // Radar: z = (|p| + dr, atan2(p) + dth) + w.
  if (options_.unscented) {
    correct_radar_unscented(obs);
    return finish_step(obs);
  }
  const model::RadarPrediction h = est::predict(x_);
  Eigen::Matrix<double, 2, 6> H_radar = Eigen::Matrix<double, 2, 6>::Zero();
  H_radar.leftCols<2>() = h.J_z_p;
  H_radar.rightCols<2>() = h.J_z_b.leftCols<2>();
  const Eigen::Vector2d radar_innovation(obs.range_m - h.z[0],
                                         wrap_angle(obs.bearing_rad - h.z[1]));
  Eigen::Matrix2d R_radar = Eigen::Matrix2d::Zero();
  R_radar(0, 0) = noise_.sigma_range_m * noise_.sigma_range_m;
  R_radar(1, 1) = noise_.sigma_bearing_rad * noise_.sigma_bearing_rad;
  correct<2>(radar_innovation, H_radar, R_radar);
  return finish_step(obs);
}

BiasEstimate RecursiveEkf::finish_step(const Observation& obs) {
  last_time_s_ = obs.time_s;
  ++steps_;
  BiasEstimate result;
  result.bias << x_[4], wrap_angle(x_[5]);
  result.covariance = P_.block<2, 2>(4, 4);
  result.iterations = 1;
  // A filter minimises no cost: its normalised innovations squared over the
  // run, against their dimensions, are its fit (DESIGN G8).
  result.final_cost = innovation_cost_;
  result.fit = fit_test(innovation_cost_, innovation_dof_);
  result.status = judged(Status::converged, result.fit);
  return result;
}

BiasEstimate estimate_ekf(std::span<const Observation> observations, const SensorNoise& noise,
                          const EkfOptions& options) {
  RecursiveEkf filter(noise, options);
  BiasEstimate result;
  result.status = Status::singular;
  for (const Observation& obs : observations) result = filter.update(obs);
  return result;
}

namespace {

constexpr OptionHelp kEkfOwnOptions[] = {
    {"update", "extended", "unscented: the radar update by the unscented transform (UKF)"},
    {"accel_sigma_mps2", "1.5", "white-acceleration sigma of the NCV model"},
    {"initial_velocity_sigma_mps", "50", "initial velocity uncertainty (paper model)"},
    {"prior_range_bias_sigma_m", "100", "range-bias prior sigma"},
    {"prior_bearing_bias_sigma_rad", "1", "bearing-bias prior sigma"},
    {"prior_range_gain_sigma", "0.01", "range-gain prior sigma (general model)"},
    {"prior_time_bias_sigma_s", "2", "time-bias prior sigma (general model)"},
    {"initial", "[0, 0]", "bias prior mean (paper model)"},
};
// The loss of each innovation (general model, DESIGN D6).
constexpr auto kEkfOptions = with_loss_options(kEkfOwnOptions);

RegistrationEkfOptions general_options(const EkfOptions& o) {
  RegistrationEkfOptions g;
  g.unscented = o.unscented;
  g.accel_sigma_mps2 = o.accel_sigma_mps2;
  g.prior_bias_sigma << o.prior_range_bias_sigma_m, o.prior_bearing_bias_sigma_rad,
      o.prior_range_gain_sigma, o.prior_time_bias_sigma_s;
  g.loss = o.loss;
  return g;
}

bool parse_update(std::string_view name, bool& unscented) {
  if (name != "extended" && name != "unscented") return false;
  unscented = name == "unscented";
  return true;
}

class ConfiguredEkf final : public EstimatorForms<PaperModelForms, GeneralModelForms> {
 public:
  explicit ConfiguredEkf(const EkfOptions& options) : options_(options) {}
  BiasEstimate estimate(std::span<const Observation> observations,
                        const SensorNoise& noise) const override {
    return estimate_ekf(observations, noise, options_);
  }
  std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise, int) const override {
    return std::make_unique<RecursiveEkf>(noise, options_);
  }
  RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                        std::span<const model::Report> reports) const override {
    return estimate_registration_ekf(setup, reports, general_options(options_));
  }
  std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                             std::size_t) const override {
    return make_registration_ekf_runner(setup, general_options(options_));
  }
  std::vector<std::pair<std::string, std::string>> settings() const override {
    auto settings = options_.loss.settings();
    settings.insert(settings.begin(), {"update", options_.unscented ? "unscented" : "extended"});
    return settings;
  }

 private:
  EkfOptions options_;
};

std::unique_ptr<ConfiguredEstimator> configure_ekf(OptionReader& reader) {
  EkfOptions o;
  o.unscented = reader.choice("update", o.unscented, parse_update, "extended, unscented");
  o.accel_sigma_mps2 = reader.sigma("accel_sigma_mps2", o.accel_sigma_mps2, true);
  o.initial_velocity_sigma_mps =
      reader.sigma("initial_velocity_sigma_mps", o.initial_velocity_sigma_mps);
  o.prior_range_bias_sigma_m = reader.sigma("prior_range_bias_sigma_m", o.prior_range_bias_sigma_m);
  o.prior_bearing_bias_sigma_rad =
      reader.sigma("prior_bearing_bias_sigma_rad", o.prior_bearing_bias_sigma_rad);
  o.prior_range_gain_sigma = reader.sigma("prior_range_gain_sigma", o.prior_range_gain_sigma);
  o.prior_time_bias_sigma_s = reader.sigma("prior_time_bias_sigma_s", o.prior_time_bias_sigma_s);
  o.initial = reader.vector2("initial").value_or(Bias::Zero());
  o.loss = read_loss_options(reader);
  return std::make_unique<ConfiguredEkf>(o);
}

}  // namespace

const EstimatorEntry kEkfEstimator{
    "ekf",
    "augmented-state EKF / UKF, the biases in the filter state (DESIGN X2; general model G7)",
    kEkfOptions,
    configure_ekf,
    ConfiguredEkf::kModels,
    nullptr,
    false};  // overconfident along weak directions (DESIGN G9): NEES 29-166 against 4
BIASREG_REGISTER_ESTIMATOR(kEkfEstimator, 50);

}  // namespace biasreg::est
