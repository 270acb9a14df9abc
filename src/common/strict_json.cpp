#include "common/strict_json.hpp"

#include <set>
#include <vector>

#include "debunch/common/error.hpp"

namespace debunch {

nlohmann::ordered_json parse_json_strict(std::string_view text, const std::string& source,
                                         const std::string& what) {
  using Json = nlohmann::ordered_json;
  std::vector<std::set<std::string>> keys;  // per open object, the keys seen so far
  std::vector<std::string> path;            // the key being read in each open object
  auto where = [&] {
    std::string p;
    for (const auto& k : path)
      if (!k.empty()) p += (p.empty() ? "" : ".") + k;
    return p.empty() ? std::string() : " at '" + p + "'";
  };
  const Json::parser_callback_t check = [&](int depth, Json::parse_event_t event, Json& parsed) {
    if (depth > kMaxJsonDepth)
      throw Error(source + ": " + what + ": nesting deeper than " + std::to_string(kMaxJsonDepth) +
                  " levels" + where());
    switch (event) {
      case Json::parse_event_t::object_start:
        keys.emplace_back();
        path.emplace_back();
        break;
      case Json::parse_event_t::object_end:
        if (!keys.empty()) keys.pop_back();
        if (!path.empty()) path.pop_back();
        break;
      case Json::parse_event_t::key: {
        const std::string k = parsed.get<std::string>();
        if (!keys.empty() && !keys.back().insert(k).second) {
          path.back() = k;
          throw Error(source + ": " + what + ": duplicate key" + where());
        }
        if (!path.empty()) path.back() = k;
        break;
      }
      default:
        break;
    }
    return true;
  };
  try {
    return Json::parse(text.begin(), text.end(), check);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(source + ": truncated or corrupted " + what + " (not valid JSON: " + e.what() + ")" + where());
  } catch (const nlohmann::json::exception& e) {  // out_of_range: a number beyond a double
    throw Error(source + ": " + what + ": " + e.what() + where());
  }
}

}  // namespace debunch
