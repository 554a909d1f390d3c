// The `biasreg` command: `estimate` (recorded data) and `run` (Monte Carlo).
// DESIGN 6.  Bad input: one message on stderr, exit status 2, nothing written.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "app/cli/estimate_command.hpp"
#include "app/cli/run_command.hpp"
#include "app/io/input_error.hpp"
#include "app/io/observation_csv.hpp"
#include "app/io/report_csv.hpp"
#include "estimators/estimator_registry.hpp"

namespace {

constexpr int kBadInput = 2;

// CLI11 validator: a finite number > 0.
const CLI::Validator kPositive(
    [](std::string& text) -> std::string {
      double value = 0.0;
      const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
      if (text.empty() || ec != std::errc() || end != text.data() + text.size()) {
        return fmt::format("not a number: '{}'", text);
      }
      if (!std::isfinite(value) || value <= 0.0 || value > 1e6) {
        return fmt::format("must be a number in (0, 1e6], found '{}'", text);
      }
      return {};
    },
    "POSITIVE");

// A whole number as the config reads one: no wrap-around, no silent clamping.
long long whole_number(const char* option, const std::string& text) {
  long long value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc() || end != text.data() + text.size()) {
    throw biasreg::app::InputError(
        "command line", 0, option,
        fmt::format("expected a whole number between -2^63 and 2^63 - 1, found '{}'", text));
  }
  return value;
}

// 0 once stdout holds everything printed; 1 with a message if it could not
// (e.g. `> /dev/full`).
int flushed_stdout() {
  std::cout.flush();
  if (std::cout) return 0;
  std::cerr << "biasreg: error: cannot write the result to standard output\n";
  return 1;
}

// A flag of `estimate` for one options-schema key, its help the estimators
// that take the key, what it means to each and its default there.
struct SchemaFlag {
  std::string help;
  std::optional<std::string> value;
};

void add_schema_flags(CLI::App& estimate, std::map<std::string, SchemaFlag, std::less<>>& flags) {
  for (const biasreg::est::EstimatorEntry* entry : biasreg::est::estimator_registry()) {
    for (const biasreg::est::OptionHelp& o : entry->options) {
      SchemaFlag& flag = flags[std::string(o.key)];
      if (!flag.help.empty()) flag.help += "; ";
      flag.help += fmt::format("{}: {} (default {})", entry->name, o.meaning, o.default_value);
    }
  }
  for (auto& [key, flag] : flags) {
    estimate.add_option(biasreg::app::option_flag(key), flag.value, flag.help);
  }
}

}  // namespace

static int run_main(int argc, char** argv) {
  CLI::App app{"biasreg: radar range and bearing bias estimation, Monte Carlo and benchmarks"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "biasreg 0.1.0");

  // ---- estimate
  auto* estimate = app.add_subcommand("estimate", "estimate the biases from a recorded CSV");
  biasreg::app::EstimateRequest request;
  std::string estimator_name = "wnls";  // with --config: trajectory-ml
  std::vector<std::string> settings;
  biasreg::app::GeneralEstimateRequest general;
  estimate
      ->add_option("--input", request.input_path,
                   "CSV: " + std::string(biasreg::app::kObservationHeader) +
                       " (with --config: " + biasreg::app::kReportHeader + ")")
      ->required();
  estimate->add_option("--config", general.config_path,
                       "SENSORS.toml of the general model ([[radar]], [[reference]], [[target]]); "
                       "the estimator defaults to trajectory-ml");
  estimate
      ->add_option("--estimator", estimator_name,
                   "paper model: " + biasreg::est::estimator_names(", ", biasreg::est::kPaperModel) +
                       "; with --config: " +
                       biasreg::est::estimator_names(", ", biasreg::est::kGeneralModel) +
                       " (see `biasreg estimators`)")
      ->capture_default_str();
  // Every key of every estimator's options schema is a flag of its own.
  std::map<std::string, SchemaFlag, std::less<>> schema_flags;
  add_schema_flags(*estimate, schema_flags);
  estimate->add_option("--set", settings,
                       "KEY=VALUE: any option of the estimator (see `biasreg estimators`)");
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

  // ---- estimators
  auto* estimators = app.add_subcommand("estimators", "list the estimators and their options");

  // ---- run
  auto* run = app.add_subcommand("run", "run the Monte Carlo of a TOML config");
  biasreg::app::RunRequest run_request;
  std::optional<std::string> trials, threads, seed;
  run->add_option("config", run_request.config_path, "TOML config (see configs/paper.toml)")
      ->required();
  run->add_option("--out", run_request.out_dir, "output directory (replaced atomically)")
      ->required();
  run->add_option("--trials", trials, "override run.trials");
  run->add_option("--threads", threads, "OpenMP threads (default: all cores)");
  run->add_option("--seed", seed, "override run.seed");
  run->add_flag("--force", run_request.force,
                "replace --out even if it holds files that are not a biasreg output");
  run->add_option("--checkpoint", run_request.checkpoint,
                  "save the merged statistics to FILE as the run goes, and resume from FILE "
                  "when it exists (same config, trials and seed)");
  std::optional<std::string> checkpoint_every;
  run->add_option("--checkpoint-every", checkpoint_every,
                  "seconds of work between checkpoint saves (default 5, 0.001 to 1e6)");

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
    if (estimators->parsed()) {
      for (const biasreg::est::EstimatorEntry* entry : biasreg::est::estimator_registry()) {
        std::cout << fmt::format("{}: {} [{}]\n", entry->name, entry->summary,
                                 entry->models_text());
        for (const biasreg::est::OptionHelp& o : entry->options) {
          std::cout << fmt::format("    {:<30} default {:<14} {}\n", o.key, o.default_value,
                                   o.meaning);
        }
      }
      return flushed_stdout();
    }
    if (estimate->parsed()) {
      auto fail = [](const std::string& option, const std::string& value,
                     std::string_view expected) {
        throw biasreg::app::InputError(
            "command line", 0, option,
            fmt::format("unknown value '{}' (expected {})", value, expected));
      };
      std::vector<biasreg::app::OptionText> options;
      for (const auto& [key, flag] : schema_flags) {
        if (flag.value) options.push_back({key, *flag.value, biasreg::app::option_flag(key)});
      }
      for (const std::string& setting : settings) {
        const auto equals = setting.find('=');
        if (equals == std::string::npos || equals == 0) {
          throw biasreg::app::InputError("command line", 0, "--set",
                                         fmt::format("expected KEY=VALUE, found '{}'", setting));
        }
        options.push_back({setting.substr(0, equals), setting.substr(equals + 1)});
      }
      const bool with_config = !general.config_path.empty();
      if (with_config && estimate->count("--estimator") == 0) estimator_name = "trajectory-ml";
      const biasreg::est::EstimatorEntry* entry = biasreg::est::find_estimator(estimator_name);
      if (entry && with_config && !entry->solves_general_model()) {
        fail("--estimator", estimator_name,
             "with --config an estimator of the general model: " +
                 biasreg::est::estimator_names(", ", biasreg::est::kGeneralModel));
      }
      if (entry && !with_config && !entry->solves_paper_model()) {
        throw biasreg::app::InputError(
            "command line", 0, "--estimator",
            fmt::format("'{}' solves the {} only: give the sensors with --config SENSORS.toml",
                        estimator_name, entry->models_text()));
      }
      if (with_config) {
        for (const char* flag : {"--sigma-range", "--sigma-bearing", "--sigma-gps"}) {
          if (estimate->count(flag) > 0) {
            throw biasreg::app::InputError("command line", 0, flag,
                                           "with --config the sigmas come from SENSORS.toml");
          }
        }
      }
      auto spec = biasreg::app::make_estimator(estimator_name, estimator_name, options);
      if (with_config) {
        general.input_path = request.input_path;
        general.estimator = std::move(spec);
        biasreg::app::run_general_estimate(general, std::cout);
      } else {
        request.estimator = std::move(spec);
        biasreg::app::run_estimate(request, std::cout);
      }
      return flushed_stdout();
    }
    if (trials) run_request.trials = whole_number("--trials", *trials);
    if (checkpoint_every) {
      char* end = nullptr;
      const double seconds = std::strtod(checkpoint_every->c_str(), &end);
      if (checkpoint_every->empty() || *end != '\0' || !(seconds >= 0.001 && seconds <= 1e6)) {
        throw biasreg::app::InputError(
            "command line", 0, "--checkpoint-every",
            fmt::format("must be a number of seconds from 0.001 to 1e6, found '{}'",
                        *checkpoint_every));
      }
      if (!run_request.checkpoint) {
        throw biasreg::app::InputError("command line", 0, "--checkpoint-every",
                                       "needs --checkpoint FILE");
      }
      run_request.checkpoint_interval_s = seconds;
    }
    if (threads) run_request.threads = whole_number("--threads", *threads);
    if (seed) {
      const long long value = whole_number("--seed", *seed);
      if (value < 0) {
        throw biasreg::app::InputError("command line", 0, "--seed",
                                       fmt::format("must be >= 0, found {}", value));
      }
      run_request.seed = static_cast<std::uint64_t>(value);
    }
    return biasreg::app::run_monte_carlo_command(run_request);
  } catch (const biasreg::app::InputError& e) {
    std::cerr << "biasreg: " << e.what() << "\n";
    return kBadInput;
  } catch (const std::exception& e) {
    std::cerr << "biasreg: error: " << e.what() << "\n";
    return 1;
  }
}

int main(int argc, char** argv) {
  try {
    return run_main(argc, argv);
  } catch (...) {  // setting up the command line itself failed (e.g. out of memory)
    std::fputs("biasreg: error: cannot start\n", stderr);
    return 1;
  }
}
