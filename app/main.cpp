// The `biasreg` command: `estimate` (recorded data) and `run` (Monte Carlo).
// DESIGN 6.  Bad input: one message on stderr, exit status 2, nothing written.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>
#include <optional>

#include "app/estimate_command.hpp"
#include "app/input_error.hpp"
#include "app/observation_csv.hpp"
#include "app/report_csv.hpp"
#include "app/run_command.hpp"

namespace {

using biasreg::app::EstimatorKind;

constexpr int kBadInput = 2;

// CLI11 validator: a finite number > 0.
const CLI::Validator kPositive(
    [](std::string& text) -> std::string {
      double value = 0.0;
      try {
        value = std::stod(text);
      } catch (...) {
        return fmt::format("not a number: '{}'", text);
      }
      if (!std::isfinite(value) || value <= 0.0) {
        return fmt::format("must be a finite number > 0, found '{}'", text);
      }
      return {};
    },
    "POSITIVE");

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"biasreg: radar range and bearing bias estimation, Monte Carlo and benchmarks"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "biasreg 0.1.0");

  // ---- estimate
  auto* estimate = app.add_subcommand("estimate", "estimate the biases from a recorded CSV");
  biasreg::app::EstimateRequest request;
  std::string estimator_name = "wnls";
  std::string solver = "gauss-newton";
  std::string conversion = "conditional";
  std::string weights = "measured";
  biasreg::app::GeneralEstimateRequest general;
  estimate
      ->add_option("--input", request.input_path,
                   "CSV: " + std::string(biasreg::app::kObservationHeader) +
                       " (with --config: " + biasreg::app::kReportHeader + ")")
      ->required();
  estimate->add_option("--config", general.config_path,
                       "SENSORS.toml of the general model ([[radar]], [[reference]], [[target]]); "
                       "implies --estimator trajectory-ml");
  estimate
      ->add_option("--estimator", estimator_name,
                   std::string("one of ") + biasreg::app::kEstimatorKinds)
      ->capture_default_str();
  estimate
      ->add_option("--solver", solver,
                   "wnls/exact-ml: gauss-newton|levenberg-marquardt|steepest-descent")
      ->capture_default_str();
  estimate->add_option("--conversion", conversion, "wnls: " + biasreg::est::conversion_names("|"))
      ->capture_default_str();
  estimate->add_option("--weights", weights, "wnls: measured|corrected")->capture_default_str();
  estimate->add_option("--sigma-range", request.noise.sigma_range_m, "radar range sigma (m)")
      ->check(kPositive)
      ->capture_default_str();
  estimate
      ->add_option("--sigma-bearing", request.noise.sigma_bearing_rad, "radar bearing sigma (rad)")
      ->check(kPositive)
      ->capture_default_str();
  estimate->add_option("--sigma-gps", request.noise.sigma_gps_m, "GPS sigma per axis (m)")
      ->check(kPositive)
      ->capture_default_str();

  // ---- run
  auto* run = app.add_subcommand("run", "run the Monte Carlo of a TOML config");
  biasreg::app::RunRequest run_request;
  std::optional<long> trials, threads;
  std::optional<std::uint64_t> seed;
  run->add_option("config", run_request.config_path, "TOML config (see configs/paper.toml)")
      ->required();
  run->add_option("--out", run_request.out_dir, "output directory (replaced atomically)")
      ->required();
  run->add_option("--trials", trials, "override run.trials");
  run->add_option("--threads", threads, "OpenMP threads (default: all cores)");
  run->add_option("--seed", seed, "override run.seed");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "biasreg: " << e.what() << "\n";
    return kBadInput;
  }

  try {
    if (estimate->parsed()) {
      auto fail = [](const std::string& option, const std::string& value,
                     std::string_view expected) {
        throw biasreg::app::InputError(
            "command line", 0, option,
            fmt::format("unknown value '{}' (expected {})", value, expected));
      };
      if (!general.config_path.empty() || estimator_name == "trajectory-ml") {
        if (general.config_path.empty()) {
          fail("--estimator", estimator_name, "a paper-form estimator without --config");
        }
        if (estimate->count("--estimator") > 0 && estimator_name != "trajectory-ml") {
          fail("--estimator", estimator_name, "trajectory-ml with --config");
        }
        if (solver == "levenberg-marquardt") {
          general.options.solver.kind = biasreg::est::SolverKind::levenberg_marquardt;
        } else if (solver != "gauss-newton") {
          fail("--solver", solver, "gauss-newton or levenberg-marquardt for trajectory-ml");
        }
        general.input_path = request.input_path;
        biasreg::app::run_general_estimate(general, std::cout);
        return 0;
      }
      auto& spec = request.estimator;
      spec.name = estimator_name;
      if (!biasreg::app::parse_estimator_kind(estimator_name, spec.kind)) {
        fail("--estimator", estimator_name, biasreg::app::kEstimatorKinds);
      }
      if (!biasreg::est::parse_solver_kind(solver, spec.wnls.solver.kind)) {
        fail("--solver", solver, "gauss-newton, levenberg-marquardt, steepest-descent");
      }
      spec.exact_ml.solver = spec.wnls.solver.kind;
      if (spec.kind == EstimatorKind::exact_ml &&
          spec.exact_ml.solver == biasreg::est::SolverKind::steepest_descent) {
        fail("--solver", solver, "gauss-newton or levenberg-marquardt for exact-ml");
      }
      if (!biasreg::est::parse_conversion(conversion, spec.wnls.conversion)) {
        fail("--conversion", conversion, biasreg::est::conversion_names());
      }
      if (!biasreg::est::parse_weighting(weights, spec.wnls.weights)) {
        fail("--weights", weights, "measured, corrected");
      }
      biasreg::app::run_estimate(request, std::cout);
      return 0;
    }
    if (trials) run_request.trials = *trials;
    if (threads) run_request.threads = *threads;
    if (seed) run_request.seed = *seed;
    return biasreg::app::run_monte_carlo_command(run_request);
  } catch (const biasreg::app::InputError& e) {
    std::cerr << "biasreg: " << e.what() << "\n";
    return kBadInput;
  } catch (const std::exception& e) {
    std::cerr << "biasreg: error: " << e.what() << "\n";
    return 1;
  }
}
