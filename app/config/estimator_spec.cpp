#include "app/config/estimator_spec.hpp"

#include <fmt/format.h>

#include "app/config/option_readers.hpp"
#include "app/io/input_error.hpp"

namespace biasreg::app {

std::string option_keys(const est::EstimatorEntry& entry) {
  std::string out;
  for (const est::OptionHelp& o : entry.options) {
    if (!out.empty()) out += ", ";
    out += o.key;
  }
  return out;
}

std::string option_flag(std::string_view key) {
  std::string flag = "--" + std::string(key);
  for (char& c : flag) c = c == '_' ? '-' : c;
  return flag;
}

EstimatorSpec make_estimator(std::string_view kind, std::string name,
                             const std::vector<OptionText>& options) {
  const est::EstimatorEntry* entry = est::find_estimator(kind);
  if (!entry) {
    throw InputError("command line", 0, "--estimator",
                     fmt::format("unknown value '{}' (expected {})", kind, est::estimator_names()));
  }
  std::vector<TextOptionReader::Option> text;
  text.reserve(options.size());
  for (const OptionText& o : options) {
    text.push_back({o.key, o.value, o.source.empty() ? "--set " + o.key : o.source});
  }
  TextOptionReader reader(std::move(text));
  EstimatorSpec spec{name.empty() ? std::string(kind) : std::move(name), entry,
                     entry->configure(reader)};
  reader.finish(kind, option_keys(*entry));
  return spec;
}

est::BiasEstimate estimate_batch(const EstimatorSpec& spec,
                                 std::span<const est::Observation> observations,
                                 const est::SensorNoise& noise) {
  return spec.estimator->paper()->estimate(observations, noise);
}

std::unique_ptr<est::RecursiveEstimator> make_recursive(const EstimatorSpec& spec,
                                                        const est::SensorNoise& noise, int steps) {
  return spec.estimator->paper()->recursive(noise, steps);
}

}  // namespace biasreg::app
