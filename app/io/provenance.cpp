#include "app/io/provenance.hpp"

#include <unistd.h>

#include <array>
#include <ctime>
#include <fstream>
#include <iterator>

#include <fmt/format.h>

#include "sim/vector_math.hpp"

#ifndef BIASREG_VERSION
#define BIASREG_VERSION "unknown"
#endif

namespace biasreg::app {

const char* program_version() { return BIASREG_VERSION; }

std::string version_line() {
  return fmt::format("biasreg {} (build {})", program_version(), program_build());
}

namespace {

std::string utc_now() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::array<char, 32> text{};
  const std::size_t n = std::strftime(text.data(), text.size(), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return {text.data(), n};
}

std::string host_name() {
  std::array<char, 256> name{};
  if (::gethostname(name.data(), name.size() - 1) != 0) return "";
  return {name.data()};
}

}  // namespace

nlohmann::ordered_json provenance_json(const ProvenanceInputs& inputs) {
  nlohmann::ordered_json p;
  p["program"] = "biasreg";
  p["version"] = program_version();
  p["build"] = program_build();
  if (!inputs.config_path.empty()) p["config_path"] = inputs.config_path;
  if (!inputs.config_path.empty() || !inputs.config_text.empty()) {
    p["config_text"] = inputs.config_text;
  }
  if (!inputs.input_path.empty()) p["input_path"] = inputs.input_path;
  if (inputs.trials > 0) {
    p["overrides"] = nlohmann::ordered_json::object();
    for (const auto& [key, value] : inputs.overrides) p["overrides"][key] = value;
    p["seed"] = inputs.seed;
    p["trials"] = inputs.trials;
    p["threads"] = inputs.threads;
    p["processes"] = inputs.processes;
  }
  p["vector_math"] = sim::to_string(sim::vector_math_in_use());
  p["date"] = utc_now();
  p["host"] = host_name();
  return p;
}

std::string config_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  return {std::istreambuf_iterator<char>(in), {}};
}

}  // namespace biasreg::app
