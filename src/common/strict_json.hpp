// Strict JSON reading for the files the tool writes itself (models, checkpoints): the
// parser of nlohmann-json with the checks it lacks, so a bad file is a clear refusal.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>

namespace debunch {

inline constexpr int kMaxJsonDepth = 64;

// Parses `text`, refusing (debunch::Error "<source>: <what> ...") invalid JSON, a key
// given twice in one object, nesting deeper than kMaxJsonDepth and numbers beyond the
// range of a double; the message names the key path where it went wrong.
nlohmann::ordered_json parse_json_strict(std::string_view text, const std::string& source,
                                         const std::string& what);

}  // namespace debunch
