// Writing TOML by hand (internal): shared by format_scenario and the GTFS importer.
#pragma once

#include <string>
#include <vector>

namespace debunch::detail {

// A TOML basic string, quoted and escaped.
std::string toml_string(const std::string& s);
// `key = [a, b, ...]\n`, wrapped before 100 columns.
std::string toml_array_line(const std::string& key, const std::vector<std::string>& items);

}  // namespace debunch::detail
