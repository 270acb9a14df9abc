// Observed arrivals -> empirical segment delays (model.md §2.3; format in scenarios/README.md).
#include "debunch/gtfs/avl.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <unordered_map>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"

namespace debunch::gtfs {

namespace {

bool digits(std::string_view s, size_t at, size_t n, int& out) {
  if (at + n > s.size()) return false;
  out = 0;
  for (size_t i = at; i < at + n; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    out = out * 10 + (s[i] - '0');
  }
  return true;
}

}  // namespace

double parse_log_time(std::string_view text) {
  const std::string_view t = trim(text);
  if (t.size() >= 19 && t[4] == '-' && t[7] == '-' && (t[10] == 'T' || t[10] == ' ')) {
    int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0;
    if (!digits(t, 0, 4, y) || !digits(t, 5, 2, mo) || !digits(t, 8, 2, d) || !digits(t, 11, 2, h) ||
        t[13] != ':' || !digits(t, 14, 2, mi) || t[16] != ':' || !digits(t, 17, 2, s))
      return NAN;
    if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 60) return NAN;
    double sec = static_cast<double>(days_from_civil(y, mo, d)) * 86400 + h * 3600 + mi * 60 + s;
    size_t i = 19;
    if (i < t.size() && t[i] == '.') {
      double scale = 0.1;
      for (++i; i < t.size() && t[i] >= '0' && t[i] <= '9'; ++i, scale /= 10) sec += (t[i] - '0') * scale;
    }
    if (i < t.size() && t[i] == 'Z') ++i;
    else if (i < t.size() && (t[i] == '+' || t[i] == '-')) {
      int oh = 0, om = 0;
      if (!digits(t, i + 1, 2, oh) || i + 3 >= t.size() || t[i + 3] != ':' || !digits(t, i + 4, 2, om)) return NAN;
      const double off = oh * 3600 + om * 60;
      sec += t[i] == '+' ? -off : off;  // local time - offset = UTC
      i += 6;
    }
    return i == t.size() ? sec : NAN;
  }
  if (t.find(':') != std::string_view::npos) {
    const int s = parse_time(t);
    return s >= 0 ? s : NAN;
  }
  double v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc{} || end != t.data() + t.size() || !std::isfinite(v)) return NAN;
  return v;
}

AvlResult import_avl(const std::filesystem::path& log, const Scenario& s, bool fill_missing, const FeedLimits& limits) {
  const int n = s.station_count();
  if (s.labels.id.empty())
    throw Error(s.source + ": [stations].id is missing; import-avl maps the log's stop ids to stations by it");
  struct Obs {
    double t;
    int stop;  // index into `ids`
    size_t line;
  };
  std::unordered_map<std::string, int> ids;
  std::vector<std::string> names;
  for (const std::string& id : s.labels.id)
    if (ids.emplace(id, static_cast<int>(names.size())).second) names.push_back(id);
  // Segments by (stop of j, stop of j+1).
  std::map<std::pair<int, int>, std::vector<int>> segment_of;
  for (int j = 0; j < n; ++j)
    segment_of[{ids[s.labels.id[static_cast<size_t>(j)]], ids[s.labels.id[static_cast<size_t>((j + 1) % n)]]}].push_back(j);

  CsvReader r = open_csv_file(log, limits);
  const int c_trip = r.required_column("trip_id"), c_stop = r.required_column("stop_id");
  const int c_time = r.required_column("arrival_time"), c_vehicle = r.column("vehicle_id"), c_date = r.column("date");
  std::map<std::string, std::vector<Obs>> runs;
  size_t rows = 0, unknown_stop = 0;
  while (r.next()) {
    ++rows;
    const double t = parse_log_time(r.field(c_time));
    if (std::isnan(t))
      r.fail(c_time, "malformed time \"" + std::string(r.field(c_time)) +
                         "\" (HH:MM:SS, ISO 8601 YYYY-MM-DDTHH:MM:SS[Z|+HH:MM] or seconds)");
    const auto it = ids.find(std::string(r.field(c_stop)));
    if (it == ids.end()) {
      ++unknown_stop;
      continue;
    }
    const std::string_view vehicle = r.field(c_vehicle);
    std::string key = std::string(r.field(c_date)) + '\x1f' + std::string(vehicle.empty() ? r.field(c_trip) : vehicle);
    runs[key].push_back({t, it->second, r.line()});
  }

  std::vector<std::vector<double>> delays(static_cast<size_t>(n));
  size_t used = 0, clipped = 0, unmatched = 0;
  for (auto& [key, obs] : runs) {
    std::stable_sort(obs.begin(), obs.end(), [](const Obs& a, const Obs& b) { return a.t < b.t; });
    int prev = -1;
    for (size_t k = 1; k < obs.size(); ++k) {
      const auto it = segment_of.find({obs[k - 1].stop, obs[k].stop});
      if (it == segment_of.end()) {
        ++unmatched;
        prev = -1;
        continue;
      }
      // A stop pair served twice on the loop: the segment after the previous one, if it is one.
      int j = it->second.front();
      for (int c : it->second)
        if (prev >= 0 && c == (prev + 1) % n) j = c;
      prev = j;
      const Station& x = s.stations[static_cast<size_t>(j)];
      const double scheduled = x.demand_rate * s.headway + x.slack + x.run_time;  // without the layover R
      double w = (obs[k].t - obs[k - 1].t) - scheduled;
      // A delay the model cannot run (a move of <= 0 s, model.md §2.4) or beyond the input limit is clipped.
      const double lo = 1.0 - shortest_move_before_delay(s, j);
      if (w < lo || w > kMaxSeconds) {
        w = std::clamp(w, lo, kMaxSeconds);
        ++clipped;
      }
      delays[static_cast<size_t>(j)].push_back(w);
      ++used;
    }
  }
  std::string missing;
  for (int j = 0; j < n; ++j)
    if (delays[static_cast<size_t>(j)].empty()) {
      missing += (missing.empty() ? "" : ", ") + std::to_string(j);
      if (fill_missing) delays[static_cast<size_t>(j)].push_back(0.0);
    }
  if (!missing.empty() && !fill_missing)
    throw Error(log.string() + ": no observed pair of consecutive stations for segments " + missing +
                " (stop ids as in [stations].id; segments across two trips need vehicle_id); --fill-missing "
                "gives them a delay of 0 s");
  AvlResult out;
  out.csv = "segment,delay\n";
  for (int j = 0; j < n; ++j)
    for (double w : delays[static_cast<size_t>(j)]) out.csv += std::to_string(j) + "," + format_double(w) + "\n";
  out.summary = std::to_string(rows) + " rows, " + std::to_string(runs.size()) + " runs; " + std::to_string(used) +
                " segment delays; " + std::to_string(unmatched) + " consecutive pairs matching no segment; " +
                std::to_string(unknown_stop) + " rows with a stop not on the line; " + std::to_string(clipped) +
                " delays clipped to the model's range\n";
  if (!missing.empty()) out.summary += "segments without observations (delay 0 s): " + missing + "\n";
  return out;
}

}  // namespace debunch::gtfs
