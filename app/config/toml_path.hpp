// The sweep's TOML path editor: a number set at a dotted key path of a
// parsed document (DESIGN 8: `[sweep] parameter = "radar[0].sigma_range_m"`).
#pragma once

#include <string>

#include "app/config/toml_reader.hpp"

namespace biasreg::app {

/// A document as TOML text (a config given as a dict, for its provenance).
std::string toml_text(const toml::table& root);

/// Sets the number at a dotted key path (segments `key`, `key[index]`, or
/// `key[*]` for every table of the array) of a TOML document, adding the key
/// to an existing table if it is absent.
/// An integer value (`integer`, e.g. from `values = [3]`) stays an integer.
/// Returns an error text (empty on success).
std::string set_numeric_key(toml::table& root, const std::string& path, double value,
                            bool integer = false);

}  // namespace biasreg::app
