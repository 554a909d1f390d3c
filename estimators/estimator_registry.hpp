// The estimator registry: the extension point of estimators/ (STYLE 3b).
//
// Every estimator is an entry: a name, a one-line summary citing its DESIGN
// tags, the models it solves, an options schema (key, default, meaning) and a
// configure function that reads its options through an OptionReader and
// returns a configured estimator.  A configured estimator of the paper model
// (DESIGN 3, 6: one radar at the origin, range and bearing offsets, a GPS fix
// at every step) has a batch form over observations and a recursive form
// updated step by step; one of the general model (DESIGN 8) has a batch form
// over reports and a runner evaluated on growing prefixes of one trial's
// reports.  The config loaders, the command line, `biasreg estimators`, the
// benchmarks and the all-estimators tests iterate the registry; none of them
// names an estimator.
//
// Adding an estimator: one file pair that defines its EstimatorEntry and
// registers it with BIASREG_REGISTER_ESTIMATOR (the smallest is
// polar_wls.cpp), and one test; nothing else is edited.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "estimators/least_squares_solver.hpp"
#include "estimators/observation.hpp"
#include "estimators/recursive_estimator.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::est {

/// An estimator's options, key by key, from wherever they come (a config
/// table, the command line).  A read marks the key as taken; a value of the
/// wrong type, or out of range, ends in fail(), which does not return.
class OptionReader {
 public:
  virtual ~OptionReader() = default;
  virtual std::optional<std::string> string(std::string_view key) = 0;
  virtual std::optional<double> number(std::string_view key) = 0;
  virtual std::optional<long long> integer(std::string_view key) = 0;
  virtual std::optional<Eigen::Vector2d> vector2(std::string_view key) = 0;
  [[noreturn]] virtual void fail(std::string_view key, const std::string& message) = 0;

  /// Checked reads built on the above.
  double positive(std::string_view key, double fallback);
  double non_negative(std::string_view key, double fallback);
  /// A sigma: from 1e-9 (0 too with `zero_allowed`) to 1e6 in its unit, so
  /// that its square and its inverse stay finite.
  double sigma(std::string_view key, double fallback, bool zero_allowed = false);
  int integer_in(std::string_view key, int fallback, int minimum, int maximum);
  /// A name parsed by `parse` (e.g. parse_conversion); `expected` lists the names.
  template <class Enum>
  Enum choice(std::string_view key, Enum fallback, bool (*parse)(std::string_view, Enum&),
              std::string_view expected) {
    const auto name = string(key);
    if (!name) return fallback;
    Enum value = fallback;
    if (!parse(*name, value)) {
      fail(key, "unknown value '" + *name + "' (expected " + std::string(expected) + ")");
    }
    return value;
  }
};

/// The solver options every least-squares estimator takes (`solver`,
/// `max_iterations`, `step_tolerance`), read over `defaults`; steepest descent
/// only where the problem offers it.
LeastSquaresOptions read_solver_options(OptionReader& reader, LeastSquaresOptions defaults,
                                        bool steepest_descent);

/// An estimate of the general model (DESIGN 8).
struct RegistrationEstimate {
  /// The estimated biases, then, from an estimator that fits them, the
  /// targets' motion parameters (model::ParameterLayout); else the biases alone.
  Eigen::VectorXd x;
  Eigen::MatrixXd bias_covariance;  ///< of x.head(bias_count)
  LeastSquaresSummary summary;
  /// docs/DESIGN.md T5: the segments solved for (0: the tracks not cut).
  int segments = 0;
  /// From an estimator that takes its reports one at a time
  /// (GeneralModelForms::stream): the information its own model has of the
  /// estimated biases (layout order), of which DESIGN G5 and G9 are asked.
  Eigen::MatrixXd bias_information;
};

/// A general-model estimator fed one report at a time in stamp order
/// (model::stamp_order), holding only what it still needs: `biasreg
/// estimate` then reads a recording of any length in flat memory.
class ReportStream {
 public:
  virtual ~ReportStream() = default;
  virtual void add(const model::Report& report) = 0;
  /// The estimate from every report added, with its bias_information.
  virtual const RegistrationEstimate& estimate() = 0;
};

/// A general-model estimator over one trial: evaluated on growing prefixes of
/// the trial's reports (the reports stamped up to each evaluation time), free
/// to reuse what it computed for the shorter prefix.
class RegistrationRunner {
 public:
  virtual ~RegistrationRunner() = default;
  /// A new trial.
  virtual void reset() = 0;
  /// The estimate from `reports`, which extend the previous call's.
  virtual const RegistrationEstimate& update(std::span<const model::Report> reports) = 0;
};

/// The models an estimator solves (EstimatorEntry::models, a bit set).
enum ModelSupport : unsigned {
  kPaperModel = 1,    ///< DESIGN 3, 6; on a general config where DESIGN 8's last point allows
  kGeneralModel = 2,  ///< DESIGN 8
};

/// The two forms of the paper model, both to be written (pure virtual).
class PaperModelForms {
 public:
  virtual ~PaperModelForms() = default;
  /// All observations at once (`biasreg estimate`).
  virtual BiasEstimate estimate(std::span<const Observation> observations,
                                const SensorNoise& noise) const = 0;
  /// Steps 1..n, warm-started (the Monte-Carlo runner); sized for `steps`.
  virtual std::unique_ptr<RecursiveEstimator> recursive(const SensorNoise& noise,
                                                        int steps) const = 0;
};

/// The two forms of the general model, both to be written (pure virtual).
class GeneralModelForms {
 public:
  virtual ~GeneralModelForms() = default;
  /// Every report at once (`biasreg estimate --config`).  The setup's biases
  /// are the known values; estimated ones are ignored.
  virtual RegistrationEstimate estimate_general(const model::RegistrationSetup& setup,
                                                std::span<const model::Report> reports) const = 0;
  /// A runner for trials of up to `reports` reports of `setup`.
  virtual std::unique_ptr<RegistrationRunner> runner(const model::RegistrationSetup& setup,
                                                     std::size_t reports) const = 0;
  /// Optional: the estimator as a stream over `setup`'s reports, or null.
  /// One that offers it answers G5 and G9 from its own information
  /// (RegistrationEstimate::bias_information), not G3's at a start.
  virtual std::unique_ptr<ReportStream> stream(const model::RegistrationSetup& /*setup*/) const {
    return nullptr;
  }
};

/// An estimator with its options read: the forms of the models it solves.
class ConfiguredEstimator {
 public:
  virtual ~ConfiguredEstimator() = default;
  /// Its paper-model forms, or null when it does not solve the paper model.
  virtual const PaperModelForms* paper() const = 0;
  /// Its general-model forms, or null.
  virtual const GeneralModelForms* general() const = 0;
  /// The variant settings worth printing with a result, e.g. ("solver", "gauss-newton").
  virtual std::vector<std::pair<std::string, std::string>> settings() const { return {}; }
};

/// The base of an estimator that solves the models of `Forms`
/// (PaperModelForms, GeneralModelForms or both): each form of each is a pure
/// virtual, so one left out stops the build where the estimator is made.
template <class... Forms>
class EstimatorForms : public ConfiguredEstimator, public Forms... {
 public:
  static constexpr unsigned kModels =
      ((std::is_same_v<Forms, PaperModelForms> ? unsigned{kPaperModel} : 0u) | ... | 0u) |
      ((std::is_same_v<Forms, GeneralModelForms> ? unsigned{kGeneralModel} : 0u) | ... | 0u);
  const PaperModelForms* paper() const final {
    if constexpr ((kModels & kPaperModel) != 0) {
      return this;
    } else {
      return nullptr;
    }
  }
  const GeneralModelForms* general() const final {
    if constexpr ((kModels & kGeneralModel) != 0) {
      return this;
    } else {
      return nullptr;
    }
  }
};

struct OptionHelp {
  std::string_view key;
  std::string_view default_value;
  std::string_view meaning;
  /// "key=value": the other option under which default_value is the
  /// default (and the option applies at all); empty: always.
  std::string_view applies_with = {};
};

struct EstimatorEntry {
  std::string_view name;     ///< the config's `kind`, the command's `--estimator`
  std::string_view summary;  ///< one line, with its DESIGN tags
  std::span<const OptionHelp> options;
  std::unique_ptr<ConfiguredEstimator> (*configure)(OptionReader& options);
  /// What `configure` returns solves (write Configured::kModels).
  unsigned models = kPaperModel;
  /// General model: why the estimator does not apply to a setup (the known
  /// biases, references and targets of a config), or empty; null: it always does.
  std::string (*unsupported)(const model::RegistrationSetup& setup) = nullptr;
  /// General model: false for an estimator whose claimed covariance cannot be
  /// trusted along a weak direction (DESIGN G9), e.g. a filter that gains
  /// spurious information there from its linearisation points.  On a setup
  /// with a weak direction its results are `weak_geometry`, not converged.
  bool trusted_on_weak_geometry = true;

  bool solves_paper_model() const { return (models & kPaperModel) != 0; }
  bool solves_general_model() const { return (models & kGeneralModel) != 0; }
  /// "paper model", "general model" or "paper and general models".
  std::string_view models_text() const;
};

/// Registers `entry` (a const EstimatorEntry defined just above, at namespace
/// biasreg::est scope) at position `rank` of the registry.  The build reads
/// these lines from estimators/*.cpp and generates the registry's list
/// (estimators/CMakeLists.txt); an entry defined without one, or two entries
/// at one rank, stop the configuration with a message.
#define BIASREG_REGISTER_ESTIMATOR(entry, rank) \
  static_assert((rank) > 0, #entry ": a registry rank is positive")

/// Every registered estimator, in rank order (that of DESIGN 6).
std::span<const EstimatorEntry* const> estimator_registry();
/// nullptr when no estimator has that name.
const EstimatorEntry* find_estimator(std::string_view name);
/// "wnls, taylor, ...": for messages and help; `models` selects by ModelSupport.
std::string estimator_names(std::string_view separator = ", ",
                            unsigned models = kPaperModel | kGeneralModel);

}  // namespace biasreg::est
