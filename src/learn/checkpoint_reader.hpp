// Strict reading of a training checkpoint's JSON (the DPPO trainer's and the ES trainer's):
// every error names the file and the key; integers must be written as integers.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <vector>

#include "debunch/common/error.hpp"

namespace debunch::detail {

struct CheckpointReader {
  using Json = nlohmann::ordered_json;
  const std::string& source;
  const char* kind = "a checkpoint";  // in "not a checkpoint (expected a JSON object)"

  [[noreturn]] void fail(const std::string& what) const { throw Error(source + ": " + what); }
  const Json& at(const Json& j, const char* key) const {
    if (!j.is_object()) fail(std::string("not ") + kind + " (expected a JSON object)");
    auto it = j.find(key);
    if (it == j.end()) fail("checkpoint lacks '" + std::string(key) + "'");
    return *it;
  }
  template <class T>
  T get(const Json& j, const char* key) const {
    const Json& v = at(j, key);
    // nlohmann converts a float to an integer type unchecked (undefined behaviour when it
    // does not fit): integers must be written as integers.
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      if (!v.is_number_integer()) fail("checkpoint entry '" + std::string(key) + "' must be an integer");
    }
    try {
      return v.get<T>();
    } catch (const nlohmann::json::exception&) {
      fail("checkpoint entry '" + std::string(key) + "' has the wrong type");
    }
  }
  Eigen::VectorXd vec(const Json& j, const char* key, Eigen::Index size) const {
    const auto v = get<std::vector<double>>(j, key);
    if (static_cast<Eigen::Index>(v.size()) != size) {
      fail("checkpoint entry '" + std::string(key) + "' has " + std::to_string(v.size()) + " values, expected " +
           std::to_string(size));
    }
    return Eigen::Map<const Eigen::VectorXd>(v.data(), size);
  }
};

}  // namespace debunch::detail
