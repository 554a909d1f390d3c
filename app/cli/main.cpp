// The `biasreg` command: `estimate` (recorded data), `run` (Monte Carlo),
// `simulate` (one trial as recorded data) and `decode` (ASTERIX recordings).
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
#include "app/cli/decode_command.hpp"
#include "app/cli/simulate_command.hpp"
#include "app/config/toml_reader.hpp"
#include "app/io/input_error.hpp"
#include "app/io/observation_csv.hpp"
#include "app/io/provenance.hpp"
#include "app/io/report_csv.hpp"
#include "estimators/estimator_registry.hpp"

namespace {

constexpr int kBadInput = biasreg::app::kBadInputStatus;

// CLI11 validator: a sigma, a finite number in [1e-9, 1e6].
const CLI::Validator kPositive(
    [](std::string& text) -> std::string {
      double value = 0.0;
      const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
      if (text.empty() || ec != std::errc() || end != text.data() + text.size()) {
        return fmt::format("not a number: '{}'", text);
      }
      if (!(value >= biasreg::app::kMinSigma && value <= 1e6)) {
        return fmt::format("must be a number from 1e-9 to 1e6, found '{}'", text);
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

// A message as the terminal should show it: a config's control characters
// (an escape sequence, say) shown as '?', never sent to the terminal.
std::string printable(std::string text) {
  for (char& c : text) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  }
  return text;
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

// `estimate`'s command line, parsed into these.
struct EstimateArgs {
  CLI::App* command = nullptr;
  biasreg::app::EstimateRequest request;
  std::string estimator_name = "wnls";  // with --config: trajectory-ml
  std::vector<std::string> settings;
  std::map<std::string, SchemaFlag, std::less<>> schema_flags;
  biasreg::app::GeneralEstimateRequest general;
  std::string earth = "model";
  double residual_band_km = 50.0;
};

void add_estimate_command(CLI::App& app, EstimateArgs& a) {
  auto* estimate = app.add_subcommand("estimate", "estimate the biases from a recorded CSV");
  a.command = estimate;
  estimate
      ->add_option("--input", a.request.input_path,
                   "CSV: " + std::string(biasreg::app::kObservationHeader) +
                       " (with --config: " + biasreg::app::kReportHeader + "; in wgs84: " +
                       biasreg::app::kEarthReportHeader + ")")
      ->required();
  estimate->add_option("--config", a.general.config_path,
                       "SENSORS.toml of the general model ([[radar]], [[reference]], [[target]]); "
                       "the estimator defaults to trajectory-ml");
  estimate
      ->add_option("--estimator", a.estimator_name,
                   "paper model: " + biasreg::est::estimator_names(", ", biasreg::est::kPaperModel) +
                       "; with --config: " +
                       biasreg::est::estimator_names(", ", biasreg::est::kGeneralModel) +
                       ", or one of the paper model where the sensors are the paper's case "
                       "(see `biasreg estimators`)")
      ->capture_default_str();
  // Every key of every estimator's options schema is a flag of its own.
  add_schema_flags(*estimate, a.schema_flags);
  estimate
      ->add_option("--earth", a.earth,
                   "with --config in wgs84: model (the earth's), or flat (slant range as ground "
                   "range on the centre's plane, DESIGN A6)")
      ->check(CLI::IsMember({"model", "flat"}))
      ->capture_default_str();
  estimate->add_option("--residuals", a.general.residuals_path,
                       "with --config: FILE.csv of each radar's residuals after the registration "
                       "by azimuth sector and range band (DESIGN D6)");
  estimate
      ->add_option("--sector-deg", a.general.residuals.sector_deg,
                   "with --residuals: the azimuth sectors' width (divides 360)")
      ->check(CLI::Range(1.0, 360.0))
      ->capture_default_str();
  estimate
      ->add_option("--band-km", a.residual_band_km, "with --residuals: the range bands' width")
      ->check(CLI::Range(0.1, 1e4))
      ->capture_default_str();
  estimate->add_option("--set", a.settings,
                       "KEY=VALUE: any option of the estimator (see `biasreg estimators`)");
  estimate->add_option("--sigma-range", a.request.noise.sigma_range_m, "radar range sigma (m)")
      ->check(kPositive)
      ->capture_default_str();
  estimate
      ->add_option("--sigma-bearing", a.request.noise.sigma_bearing_rad,
                   "radar bearing sigma (rad)")
      ->check(kPositive)
      ->capture_default_str();
  estimate->add_option("--sigma-gps", a.request.noise.sigma_gps_m, "GPS sigma per axis (m)")
      ->check(kPositive)
      ->capture_default_str();
}

// The options as text: each schema flag given, then each --set KEY=VALUE.
std::vector<biasreg::app::OptionText> estimate_options(const EstimateArgs& a) {
  std::vector<biasreg::app::OptionText> options;
  for (const auto& [key, flag] : a.schema_flags) {
    if (flag.value) options.push_back({key, *flag.value, biasreg::app::option_flag(key)});
  }
  for (const std::string& setting : a.settings) {
    const auto equals = setting.find('=');
    if (equals == std::string::npos || equals == 0) {
      throw biasreg::app::InputError("command line", 0, "--set",
                                     fmt::format("expected KEY=VALUE, found '{}'", setting));
    }
    options.push_back({setting.substr(0, equals), setting.substr(equals + 1)});
  }
  return options;
}

// The estimator fits the form: without --config one of the paper model; with
// it any (a paper-model one where the sensors are the paper's case), its
// sigmas from SENSORS.toml.
void check_estimator_form(EstimateArgs& a, bool with_config) {
  if (with_config && a.command->count("--estimator") == 0) a.estimator_name = "trajectory-ml";
  const biasreg::est::EstimatorEntry* entry = biasreg::est::find_estimator(a.estimator_name);
  if (entry && !with_config && !entry->solves_paper_model()) {
    throw biasreg::app::InputError(
        "command line", 0, "--estimator",
        fmt::format("'{}' solves the {} only: give the sensors with --config SENSORS.toml",
                    a.estimator_name, entry->models_text()));
  }
  if (!with_config && a.command->count("--earth") > 0) {
    throw biasreg::app::InputError("command line", 0, "--earth",
                                   "only with --config (the general model's sensors)");
  }
  for (const char* flag : {"--residuals", "--sector-deg", "--band-km"}) {
    if (!with_config && a.command->count(flag) > 0) {
      throw biasreg::app::InputError("command line", 0, flag,
                                     "only with --config (the general model's sensors)");
    }
  }
  if (with_config && a.general.residuals_path.empty()) {
    for (const char* flag : {"--sector-deg", "--band-km"}) {
      if (a.command->count(flag) > 0) {
        throw biasreg::app::InputError("command line", 0, flag, "only with --residuals FILE.csv");
      }
    }
  }
  if (with_config && a.command->count("--residuals") > 0 && a.general.residuals_path.empty()) {
    throw biasreg::app::InputError("command line", 0, "--residuals", "an empty name");
  }
  const double sectors = 360.0 / a.general.residuals.sector_deg;
  if (std::abs(sectors - std::round(sectors)) > 1e-9) {
    throw biasreg::app::InputError("command line", 0, "--sector-deg",
                                   fmt::format("{} does not divide 360", a.general.residuals.sector_deg));
  }
  a.general.residuals.band_m = a.residual_band_km * 1e3;
  if (!with_config) return;
  a.general.flat_earth = a.earth == "flat";
  for (const char* flag : {"--sigma-range", "--sigma-bearing", "--sigma-gps"}) {
    if (a.command->count(flag) > 0) {
      throw biasreg::app::InputError("command line", 0, flag,
                                     "with --config the sigmas come from SENSORS.toml");
    }
  }
}

int run_estimate_command(EstimateArgs& a) {
  const std::vector<biasreg::app::OptionText> options = estimate_options(a);
  const bool with_config = !a.general.config_path.empty();
  check_estimator_form(a, with_config);
  auto spec = biasreg::app::make_estimator(a.estimator_name, a.estimator_name, options);
  if (with_config) {
    a.general.input_path = a.request.input_path;
    a.general.estimator = std::move(spec);
    biasreg::app::run_general_estimate(a.general, std::cout);
  } else {
    a.request.estimator = std::move(spec);
    biasreg::app::run_estimate(a.request, std::cout);
  }
  return flushed_stdout();
}

int print_estimators() {
  for (const biasreg::est::EstimatorEntry* entry : biasreg::est::estimator_registry()) {
    std::cout << fmt::format("{}: {} [{}]\n", entry->name, entry->summary, entry->models_text());
    for (const biasreg::est::OptionHelp& o : entry->options) {
      std::cout << fmt::format("    {:<30} default {:<14} {}\n", o.key, o.default_value,
                               o.meaning);
    }
  }
  return flushed_stdout();
}

// `run`'s command line, parsed into these.
struct RunArgs {
  biasreg::app::RunRequest request;
  std::optional<std::string> trials, threads, seed, checkpoint_every;
};

void add_run_command(CLI::App& app, RunArgs& a) {
  auto* run = app.add_subcommand("run", "run the Monte Carlo of a TOML config");
  run->add_option("config", a.request.config_path, "TOML config (see configs/paper.toml)")
      ->required();
  run->add_option("--out", a.request.out_dir, "output directory (replaced atomically)")
      ->required();
  run->add_option("--trials", a.trials, "override run.trials");
  run->add_option("--threads", a.threads, "OpenMP threads (default: all cores)");
  run->add_option("--seed", a.seed, "override run.seed");
  run->add_flag("--force", a.request.force,
                "replace --out even if it holds files that are not a biasreg output");
  run->add_option("--checkpoint", a.request.checkpoint,
                  "save the merged statistics to FILE as the run goes, and resume from FILE "
                  "when it exists (same config, trials and seed)");
  run->add_flag("--yes", a.request.yes,
                "run even when the first block says the run would take more than a day "
                "(without it, or --checkpoint, such a run stops there)");
  run->add_option("--checkpoint-every", a.checkpoint_every,
                  "seconds of work between checkpoint saves (default 5, 0.001 to 1e6)");
}

int run_run_command(RunArgs& a) {
  biasreg::app::RunRequest& request = a.request;
  if (a.trials) request.trials = whole_number("--trials", *a.trials);
  if (a.checkpoint_every) {
    char* end = nullptr;
    const double seconds = std::strtod(a.checkpoint_every->c_str(), &end);
    if (a.checkpoint_every->empty() || *end != '\0' || !(seconds >= 0.001 && seconds <= 1e6)) {
      throw biasreg::app::InputError(
          "command line", 0, "--checkpoint-every",
          fmt::format("must be a number of seconds from 0.001 to 1e6, found '{}'",
                      *a.checkpoint_every));
    }
    if (!request.checkpoint) {
      throw biasreg::app::InputError("command line", 0, "--checkpoint-every",
                                     "needs --checkpoint FILE");
    }
    request.checkpoint_interval_s = seconds;
  }
  if (a.threads) request.threads = whole_number("--threads", *a.threads);
  if (a.seed) {
    const long long value = whole_number("--seed", *a.seed);
    if (value < 0) {
      throw biasreg::app::InputError("command line", 0, "--seed",
                                     fmt::format("must be >= 0, found {}", value));
    }
    request.seed = static_cast<std::uint64_t>(value);
  }
  return biasreg::app::run_monte_carlo_command(request);
}

// `simulate`'s command line, parsed into these.
struct SimulateArgs {
  CLI::App* command = nullptr;
  biasreg::app::SimulateRequest request;
  std::optional<std::string> trial;
};

void add_simulate_command(CLI::App& app, SimulateArgs& a) {
  auto* simulate = app.add_subcommand(
      "simulate", "write one trial of a TOML config as recorded data (reports.csv, truth.csv, "
                  "sensors.toml)");
  a.command = simulate;
  simulate->add_option("config", a.request.config_path, "TOML config of either form")
      ->required();
  simulate->add_option("--out", a.request.out_dir, "output directory (replaced atomically)")
      ->required();
  simulate->add_option("--scenario", a.request.scenario, "scenario name (default: the first)");
  simulate->add_option("--trial", a.trial, "trial number, as `run` numbers them (default 0)");
  simulate->add_option("--format", a.request.format,
                       "csv (reports.csv), or asterix (recording.ast: CAT048 and CAT021, wgs84)")
      ->default_str("csv");
  simulate->add_flag("--force", a.request.force,
                     "replace --out even if it holds files that are not a biasreg output");
}

int run_simulate(SimulateArgs& a) {
  if (a.trial) a.request.trial = whole_number("--trial", *a.trial);
  return biasreg::app::run_simulate_command(a.request);
}

}  // namespace

// `decode`'s command line.
struct DecodeArgs {
  CLI::App* command = nullptr;
  biasreg::app::DecodeRequest request;
};

void add_decode_command(CLI::App& app, DecodeArgs& a) {
  auto* decode = app.add_subcommand(
      "decode", "ASTERIX CAT048 and CAT021 target reports of recordings as CSV (DESIGN D)");
  a.command = decode;
  decode->add_option("recordings", a.request.recordings,
                     "raw streams of data blocks (.ast, .raw) or pcap / pcapng captures of UDP")
      ->required();
  decode->add_option("--out", a.request.out_path,
                     std::string("CSV file (replaced whole; default stdout): ") +
                         biasreg::app::kDecodeHeader);
}

static int run_main(int argc, char** argv) {
  CLI::App app{"biasreg: radar range and bearing bias estimation, Monte Carlo and benchmarks"};
  app.require_subcommand(1);
  app.set_version_flag("--version", biasreg::app::version_line());
  EstimateArgs estimate;
  add_estimate_command(app, estimate);
  auto* estimators = app.add_subcommand("estimators", "list the estimators and their options");
  RunArgs run;
  add_run_command(app, run);
  SimulateArgs simulate;
  add_simulate_command(app, simulate);
  DecodeArgs decode;
  add_decode_command(app, decode);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "biasreg: " << printable(e.what()) << "\n";
    return kBadInput;
  }
  try {
    if (estimators->parsed()) return print_estimators();
    if (estimate.command->parsed()) return run_estimate_command(estimate);
    if (simulate.command->parsed()) return run_simulate(simulate);
    if (decode.command->parsed()) return biasreg::app::run_decode_command(decode.request);
    return run_run_command(run);
  } catch (const biasreg::app::InputError& e) {
    std::cerr << "biasreg: " << printable(e.what()) << "\n";
    return kBadInput;
  } catch (const std::exception& e) {
    std::cerr << "biasreg: error: " << printable(e.what()) << "\n";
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
