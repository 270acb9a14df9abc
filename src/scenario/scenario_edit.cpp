// Dotted-key edits of a scenario's TOML (scenarios/README.md "Sweeps"): the value replaces
// the key's value in the file, then the file is read and validated as usual, so an edited
// scenario obeys every rule of model.md §5.
#include "scenario/scenario_edit.hpp"

#include <charconv>
#include <cstdint>
#include <string_view>

#include "debunch/common/error.hpp"

namespace debunch::detail {

namespace {

// The value as TOML: an integer, a float, a boolean, else a string.
void set_value(toml::table& t, std::string_view key, const std::string& text, size_t copies) {
  auto put = [&](auto v) {
    if (copies == 0) {
      t.insert_or_assign(key, v);
      return;
    }
    toml::array a;
    for (size_t i = 0; i < copies; ++i) a.push_back(v);
    t.insert_or_assign(key, std::move(a));
  };
  const char* b = text.data();
  const char* e = b + text.size();
  int64_t i = 0;
  if (auto r = std::from_chars(b + (!text.empty() && text[0] == '+'), e, i); r.ec == std::errc{} && r.ptr == e) {
    put(i);
    return;
  }
  double d = 0.0;
  if (auto r = std::from_chars(b + (!text.empty() && text[0] == '+'), e, d); r.ec == std::errc{} && r.ptr == e) {
    put(d);
    return;
  }
  if (text == "true" || text == "false") {
    put(text == "true");
    return;
  }
  put(text);
}

// The station count of [stations] from its first array field (0 if none).
size_t station_arrays(const toml::table& stations, std::string_view except) {
  for (auto&& [k, v] : stations)
    if (k.str() != except && k.str() != "volume_vc" && v.is_array()) return v.as_array()->size();
  return 0;
}

}  // namespace

void apply_edits(toml::table& root, const std::vector<KeyEdit>& edits, const std::string& source) {
  for (const KeyEdit& edit : edits) {
    toml::table* t = &root;
    std::string_view rest = edit.key;
    std::string path;
    for (size_t dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
      const std::string_view part = rest.substr(0, dot);
      path += (path.empty() ? "" : ".") + std::string(part);
      toml::node* n = t->get(part);
      if (!n) n = &t->insert_or_assign(part, toml::table{}).first->second;
      if (!n->is_table()) throw Error(source + ": " + edit.key + ": " + path + " is not a table");
      t = n->as_table();
      rest = rest.substr(dot + 1);
    }
    // A [stations] field given one value: that value at every station, as an array so
    // that the file's other fields still fix the station count.
    const bool station_field = path == "stations";
    const size_t copies = station_field ? station_arrays(*t, rest) : 0;
    set_value(*t, rest, edit.value, copies);
    // A volume cost replaces volume_vc (both at once are an error in a file).
    if (station_field && rest == "volume_cost") t->erase("volume_vc");
  }
}

}  // namespace debunch::detail
