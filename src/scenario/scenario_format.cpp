// Scenario -> TOML (model.md §5), the inverse of parse_scenario: every key written out, numbers
// in their shortest round-trip form, so that the file reads back to an equal Scenario.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "common/toml_write.hpp"

namespace debunch {

namespace {

// format_double, but -0 as the float -0.0 (the integer -0 would read back as +0).
std::string number(double x) { return x == 0 && std::signbit(x) ? "-0.0" : format_double(x); }


template <typename F>
std::string station_array(const Scenario& s, const std::string& key, F field) {
  std::vector<std::string> items;
  items.reserve(s.stations.size());
  for (const Station& st : s.stations) items.push_back(field(st));
  return detail::toml_array_line(key, items);
}

std::string numbers(const std::string& key, const std::vector<double>& v) {
  std::vector<std::string> items;
  items.reserve(v.size());
  for (double x : v) items.push_back(number(x));
  return detail::toml_array_line(key, items);
}

std::string strings(const std::string& key, const std::vector<std::string>& v) {
  std::vector<std::string> items;
  items.reserve(v.size());
  for (const std::string& x : v) items.push_back(detail::toml_string(x));
  return detail::toml_array_line(key, items);
}

std::string kv(const char* key, double v) { return std::string(key) + " = " + number(v) + "\n"; }

const char* delay_name(DelayDistribution d) {
  switch (d) {
    case DelayDistribution::TruncatedNormal: return "truncated_normal";
    case DelayDistribution::Uniform: return "uniform";
    case DelayDistribution::None: return "none";
    case DelayDistribution::Empirical: return "empirical";
  }
  return "none";
}

}  // namespace

std::string format_scenario(const Scenario& s) {
  const auto num = [](double x) { return number(x); };
  std::string t;
  t += "name = " + detail::toml_string(s.name) + "\n";
  t += "description = " + detail::toml_string(s.description) + "\n\n";

  t += "[service]\n";
  t += "buses = " + std::to_string(s.buses) + "\n";
  t += kv("headway", s.headway);
  t += "loops = " + std::to_string(s.loops) + "\n";
  t += std::string("terminal = ") + (s.terminal == TerminalRule::Schedule ? "\"schedule\"" : "\"layover\"") + "\n\n";

  t += "[stations]\n";
  t += station_array(s, "run_time", [&](const Station& st) { return num(st.run_time); });
  if (!s.passengers) t += station_array(s, "demand_rate", [&](const Station& st) { return num(st.demand_rate); });
  t += station_array(s, "slack", [&](const Station& st) { return num(st.slack); });
  t += station_array(s, "volume_cost", [&](const Station& st) { return num(st.volume_cost); });
  t += station_array(s, "signals", [](const Station& st) { return std::to_string(st.signals); });
  if (std::any_of(s.stations.begin(), s.stations.end(), [](const Station& st) { return st.timepoint; }))
    t += station_array(s, "timepoint", [](const Station& st) { return std::string(st.timepoint ? "true" : "false"); });
  t += station_array(s, "length", [&](const Station& st) { return num(st.length); });
  t += station_array(s, "speed_min", [&](const Station& st) { return num(st.speed_min); });
  t += station_array(s, "speed_max", [&](const Station& st) { return num(st.speed_max); });
  if (!s.labels.id.empty()) t += strings("id", s.labels.id);
  if (!s.labels.name.empty()) t += strings("name", s.labels.name);
  if (!s.labels.lat.empty()) t += numbers("lat", s.labels.lat);
  if (!s.labels.lon.empty()) t += numbers("lon", s.labels.lon);

  const DelayModel& d = s.delay;
  t += "\n[disturbance.delay]\n";
  t += std::string("distribution = \"") + delay_name(d.distribution) + "\"\n";
  t += kv("mean", d.mean) + kv("std", d.std) + kv("min", d.min) + kv("max", d.max);
  t += kv("volume_shift", d.volume_shift);
  if (d.correlation != 0) t += kv("correlation", d.correlation);  // absent: independent, as before
  if (d.distribution == DelayDistribution::Empirical) t += "file = " + detail::toml_string(d.file) + "\n";
  if (!s.passengers) {  // model.md §9: no demand noise in passenger mode
    t += "\n[disturbance.demand]\n";
    t += std::string("distribution = \"") +
         (s.demand.distribution == DemandDistribution::Uniform ? "uniform" : "none") + "\"\n";
    t += kv("min", s.demand.min) + kv("max", s.demand.max);
  }

  t += "\n[control]\n";
  t += kv("hold_max", s.control.hold_max) + kv("signal_max", s.control.signal_max);
  t += kv("volume_saturation", s.control.volume_saturation);

  t += "\n[reward]\n";
  t += kv("schedule", s.reward.schedule) + kv("headway", s.reward.headway) + kv("hold", s.reward.hold);
  t += kv("signal", s.reward.signal) + kv("cruise", s.reward.cruise);

  if (const Passengers* px = s.passengers ? &*s.passengers : nullptr) {
    t += "\n[passengers]\n";
    t += numbers("arrival_rate", px->arrival_rate);
    t += numbers("alight_share", px->alight_share);
    t += kv("board_time", px->board_time) + kv("alight_time", px->alight_time) + kv("dead_time", px->dead_time);
    t += std::string("doors = ") + (px->doors == DoorRule::Parallel ? "\"parallel\"" : "\"serial\"") + "\n";
    t += "capacity = " + std::to_string(px->capacity) + "\n";
  }
  if (!s.provenance.empty()) {
    t += "\n[source]\n";
    for (const SourceEntry& e : s.provenance) t += detail::toml_string(e.key) + " = " + detail::toml_string(e.value) + "\n";
  }
  return t;
}

namespace detail {

std::string toml_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

std::string toml_array_line(const std::string& key, const std::vector<std::string>& items) {
  std::string out = key + " = [";
  size_t col = out.size();
  for (size_t i = 0; i < items.size(); ++i) {
    const std::string item = items[i] + (i + 1 < items.size() ? "," : "");
    if (i > 0) {
      if (col + 1 + item.size() > 99) {
        out += "\n  ";
        col = 2;
      } else {
        out += ' ';
        ++col;
      }
    }
    out += item;
    col += item.size();
  }
  return out + "]\n";
}

}  // namespace detail

}  // namespace debunch
