// `debunch import-gtfs`: one route of a GTFS feed -> a corridor scenario (model.md §10).
// Only the chosen route's stop_times rows are kept (the file is streamed); every other
// trip that shares a block with the route keeps two numbers (first departure, last arrival).
#include "debunch/gtfs/import.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <tuple>
#include <unordered_map>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "common/toml_write.hpp"

namespace debunch::gtfs {

namespace fs = std::filesystem;

namespace {

constexpr double kEarthRadius = 6371000.0;  // model.md §10

struct Stop {
  std::string id, name, parent;
  double lat = NAN, lon = NAN;
};

struct StopTime {
  int stop = -1;
  long seq = 0;
  int arr = -1, dep = -1;  // s; -1: not given
  double dist = NAN;       // shape_dist_traveled, feed units
  bool timepoint = true;   // stop_times.timepoint: 1, or empty or no column (GTFS); 0 is approximate
};

struct Frequency {
  int start = 0, end = 0, headway = 0;
};

struct Trip {
  std::string id, service, block, shape;
  int route = -1;
  int direction = 0;
  bool of_route = false;  // a trip of the chosen route running on the date
  // From stop_times (every tracked trip): the rows of the lowest and highest stop_sequence.
  long first_seq = LONG_MAX, last_seq = LONG_MIN;
  int first_dep = -1, last_arr = -1;
  std::vector<StopTime> rows;  // the route's trips only; after finish(): one per stop
  std::vector<Frequency> freqs;
  int start = 0;  // first departure, or the start of the first frequency entry in the window
  bool in_window = false;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

std::string hhmm(int s) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%02d:%02d", s / 3600, (s / 60) % 60);
  std::string out = buf;
  if (s % 60) {
    std::snprintf(buf, sizeof buf, ":%02d", s % 60);
    out += buf;
  }
  return out;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

int weekday_of(int yyyymmdd) {  // 0 = Monday
  const long days = days_from_civil(yyyymmdd / 10000, (yyyymmdd / 100) % 100, yyyymmdd % 100);
  return static_cast<int>(((days % 7) + 7 + 3) % 7);  // 1970-01-01 was a Thursday
}

constexpr const char* kWeekdays[] = {"monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday"};

long parse_long(const CsvReader& r, int col, const char* what) {
  const std::string_view f = trim(r.field(col));
  long v = 0;
  const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
  if (f.empty() || ec != std::errc{} || end != f.data() + f.size())
    r.fail(col, std::string("expected ") + what + ", got \"" + std::string(r.field(col)) + "\"");
  return v;
}

double parse_real(const CsvReader& r, int col, const char* what) {
  const std::string_view f = trim(r.field(col));
  double v = 0;
  const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
  if (f.empty() || ec != std::errc{} || end != f.data() + f.size() || !std::isfinite(v))
    r.fail(col, std::string("expected ") + what + ", got \"" + std::string(r.field(col)) + "\"");
  return v;
}

int time_field(const CsvReader& r, int col) {
  const int t = parse_time(r.field(col));
  if (t == -2) r.fail(col, "malformed time \"" + std::string(r.field(col)) + "\" (expected H:MM:SS)");
  return t;
}

// The feed, read as far as one route needs it.
class Loader {
 public:
  Loader(const fs::path& path, const FeedLimits& limits) : feed_(path, limits) {}

  Feed feed_;
  std::vector<Stop> stops;
  std::unordered_map<std::string, int> stop_index;
  struct Route {
    std::string id, short_name, long_name;
  };
  std::vector<Route> routes;
  std::vector<Trip> trips;  // tracked trips: the route's and those sharing a block with them
  std::unordered_map<std::string, int> trip_index;
  bool has_shape_dist = false;
  bool read_timepoints = false;  // --timepoints feed: stop_times.timepoint is read (and checked)

  void read_stops() {
    CsvReader r = feed_.open("stops.txt");
    const int c_id = r.required_column("stop_id"), c_name = r.column("stop_name");
    const int c_lat = r.column("stop_lat"), c_lon = r.column("stop_lon"), c_parent = r.column("parent_station");
    while (r.next()) {
      Stop s;
      s.id = std::string(r.field(c_id));
      s.name = std::string(trim(r.field(c_name)));
      s.parent = std::string(r.field(c_parent));
      if (!trim(r.field(c_lat)).empty() || !trim(r.field(c_lon)).empty()) {
        s.lat = parse_real(r, c_lat, "a latitude");
        s.lon = parse_real(r, c_lon, "a longitude");
        if (std::fabs(s.lat) > 90) r.fail(c_lat, "latitude out of [-90, 90]");
        if (std::fabs(s.lon) > 180) r.fail(c_lon, "longitude out of [-180, 180]");
      }
      if (!stop_index.emplace(s.id, static_cast<int>(stops.size())).second)
        r.fail(c_id, "stop_id \"" + s.id + "\" appears twice");
      stops.push_back(std::move(s));
    }
  }

  void read_routes() {
    CsvReader r = feed_.open("routes.txt");
    const int c_id = r.required_column("route_id"), c_short = r.column("route_short_name");
    const int c_long = r.column("route_long_name");
    while (r.next())
      routes.push_back({std::string(r.field(c_id)), std::string(trim(r.field(c_short))),
                        std::string(trim(r.field(c_long)))});
  }

  // The route by route_id, else by route_short_name; unknown: an error with near matches.
  int find_route(const std::string& name) const {
    for (size_t i = 0; i < routes.size(); ++i)
      if (routes[i].id == name) return static_cast<int>(i);
    std::vector<int> by_short;
    for (size_t i = 0; i < routes.size(); ++i)
      if (routes[i].short_name == name) by_short.push_back(static_cast<int>(i));
    if (by_short.size() == 1) return by_short[0];
    if (by_short.size() > 1) {
      std::string ids;
      for (int i : by_short) ids += (ids.empty() ? "" : ", ") + routes[static_cast<size_t>(i)].id;
      throw Error("routes.txt: route_short_name \"" + name + "\" names several routes (route_id " + ids +
                  "); give the route_id");
    }
    std::vector<std::pair<size_t, std::string>> near;
    const std::string l = lower(name);
    for (const Route& rt : routes) {
      size_t best = SIZE_MAX;
      for (const std::string& cand : {rt.id, rt.short_name, rt.long_name}) {
        if (cand.empty()) continue;
        const std::string lc = lower(cand);
        if (lc == l || (l.size() >= 2 && lc.find(l) != std::string::npos)) best = 0;
        else best = std::min(best, edit_distance(l, lc));
      }
      if (best <= 2) near.emplace_back(best, rt.id + (rt.short_name.empty() ? "" : " (" + rt.short_name + ")"));
    }
    std::sort(near.begin(), near.end());
    std::string list;
    for (size_t i = 0; i < near.size() && i < 8; ++i) list += (list.empty() ? "" : ", ") + near[i].second;
    throw Error("routes.txt: no route with route_id or route_short_name \"" + name + "\"" +
                (list.empty() ? "; `import-gtfs FEED --list` lists the routes" : "; near matches: " + list));
  }

  // Services running on `date` (calendar.txt weekday and range, then calendar_dates.txt).
  std::set<std::string> services_on(int date) const {
    std::set<std::string> on;
    const bool cal = feed_.has("calendar.txt"), dates = feed_.has("calendar_dates.txt");
    if (!cal && !dates) feed_.open("calendar.txt");  // the missing-file error
    if (cal) {
      CsvReader r = feed_.open("calendar.txt");
      const int c_id = r.required_column("service_id");
      const int c_day = r.required_column(kWeekdays[weekday_of(date)]);
      const int c_start = r.required_column("start_date"), c_end = r.required_column("end_date");
      while (r.next()) {
        const long start = parse_long(r, c_start, "a date YYYYMMDD"), end = parse_long(r, c_end, "a date YYYYMMDD");
        if (trim(r.field(c_day)) == "1" && start <= date && date <= end) on.emplace(r.field(c_id));
      }
    }
    if (dates) {
      CsvReader r = feed_.open("calendar_dates.txt");
      const int c_id = r.required_column("service_id"), c_date = r.required_column("date");
      const int c_type = r.required_column("exception_type");
      while (r.next()) {
        if (parse_long(r, c_date, "a date YYYYMMDD") != date) continue;
        const long type = parse_long(r, c_type, "exception_type 1 or 2");
        if (type == 1) on.emplace(r.field(c_id));
        else if (type == 2) on.erase(std::string(r.field(c_id)));
        else r.fail(c_type, "expected 1 (added) or 2 (removed), got " + std::to_string(type));
      }
    }
    return on;
  }

  // The route's trips on the date, and every trip of the date sharing a block with them.
  void read_trips(int route, const std::set<std::string>& services) {
    CsvReader r = feed_.open("trips.txt");
    const int c_route = r.required_column("route_id"), c_service = r.required_column("service_id");
    const int c_trip = r.required_column("trip_id"), c_dir = r.column("direction_id");
    const int c_block = r.column("block_id"), c_shape = r.column("shape_id");
    std::vector<Trip> others;  // trips of the date with a block_id, not of the route
    const std::string& rid = routes[static_cast<size_t>(route)].id;
    while (r.next()) {
      if (!services.count(std::string(r.field(c_service)))) continue;
      Trip t;
      t.id = std::string(r.field(c_trip));
      t.block = std::string(r.field(c_block));
      t.of_route = r.field(c_route) == rid;
      if (!t.of_route) {
        if (!t.block.empty()) others.push_back(std::move(t));
        continue;
      }
      t.route = route;
      t.shape = std::string(r.field(c_shape));
      const std::string_view d = trim(r.field(c_dir));
      if (d == "1") t.direction = 1;
      else if (!d.empty() && d != "0") r.fail(c_dir, "expected 0 or 1, got \"" + std::string(d) + "\"");
      if (!trip_index.emplace(t.id, static_cast<int>(trips.size())).second)
        r.fail(c_trip, "trip_id \"" + t.id + "\" appears twice");
      trips.push_back(std::move(t));
    }
    std::set<std::string> blocks;
    for (const Trip& t : trips)
      if (!t.block.empty()) blocks.insert(t.block);
    for (Trip& t : others)
      if (blocks.count(t.block) && trip_index.emplace(t.id, static_cast<int>(trips.size())).second)
        trips.push_back(std::move(t));
  }

  void read_frequencies() {
    if (!feed_.has("frequencies.txt")) return;
    CsvReader r = feed_.open("frequencies.txt");
    const int c_trip = r.required_column("trip_id"), c_start = r.required_column("start_time");
    const int c_end = r.required_column("end_time"), c_head = r.required_column("headway_secs");
    while (r.next()) {
      const auto it = trip_index.find(std::string(r.field(c_trip)));
      if (it == trip_index.end() || !trips[static_cast<size_t>(it->second)].of_route) continue;
      Frequency f;
      f.start = time_field(r, c_start);
      f.end = time_field(r, c_end);
      if (f.start < 0) r.fail(c_start, "missing");
      if (f.end < 0) r.fail(c_end, "missing");
      const long h = parse_long(r, c_head, "a number of seconds");
      if (h <= 0 || h > 86400) r.fail(c_head, "must be in [1, 86400] s, got " + std::to_string(h));
      f.headway = static_cast<int>(h);
      trips[static_cast<size_t>(it->second)].freqs.push_back(f);
    }
  }

  // Streams stop_times.txt: rows of the route's trips are kept, the block's other trips keep
  // their first departure and last arrival.
  void read_stop_times() {
    CsvReader r = feed_.open("stop_times.txt");
    const int c_trip = r.required_column("trip_id"), c_arr = r.required_column("arrival_time");
    const int c_dep = r.required_column("departure_time"), c_stop = r.required_column("stop_id");
    const int c_seq = r.required_column("stop_sequence"), c_dist = r.column("shape_dist_traveled");
    const int c_tp = read_timepoints ? r.column("timepoint") : -1;
    std::string last;
    Trip* cur = nullptr;
    bool first = true;
    while (r.next()) {
      const std::string_view id = r.field(c_trip);
      if (first || id != last) {
        first = false;
        last.assign(id);
        const auto it = trip_index.find(last);
        cur = it == trip_index.end() ? nullptr : &trips[static_cast<size_t>(it->second)];
      }
      if (!cur) continue;
      StopTime st;
      st.seq = parse_long(r, c_seq, "a stop_sequence (whole number)");
      st.arr = time_field(r, c_arr);
      st.dep = time_field(r, c_dep);
      if (st.seq < cur->first_seq) {
        cur->first_seq = st.seq;
        cur->first_dep = st.dep >= 0 ? st.dep : st.arr;
      }
      if (st.seq > cur->last_seq) {
        cur->last_seq = st.seq;
        cur->last_arr = st.arr >= 0 ? st.arr : st.dep;
      }
      if (!cur->of_route) continue;
      const auto s = stop_index.find(std::string(r.field(c_stop)));
      if (s == stop_index.end())
        r.fail(c_stop, "stop_id \"" + std::string(r.field(c_stop)) + "\" is not in stops.txt");
      st.stop = s->second;
      if (c_dist >= 0 && !trim(r.field(c_dist)).empty()) {
        st.dist = parse_real(r, c_dist, "a distance");
        has_shape_dist = true;
      }
      if (c_tp >= 0) {  // GTFS: empty means 1 (exact)
        const std::string_view tp = trim(r.field(c_tp));
        if (tp == "0") st.timepoint = false;
        else if (!tp.empty() && tp != "1") r.fail(c_tp, "expected 0 or 1, got \"" + std::string(r.field(c_tp)) + "\"");
      }
      cur->rows.push_back(st);
    }
  }

  // Sorts each route trip's rows, merges repeated consecutive stops and fills missing
  // times (linearly between the timed stops around them).
  void finish_trips() {
    for (Trip& t : trips) {
      if (!t.of_route || t.rows.empty()) continue;
      std::vector<StopTime>& v = t.rows;
      std::stable_sort(v.begin(), v.end(), [](const StopTime& a, const StopTime& b) { return a.seq < b.seq; });
      for (size_t i = 1; i < v.size(); ++i)
        if (v[i].seq == v[i - 1].seq)
          throw Error("stop_times.txt: trip " + t.id + " has stop_sequence " + std::to_string(v[i].seq) + " twice");
      for (StopTime& s : v) {  // one of the two times stands for the other
        if (s.arr < 0) s.arr = s.dep;
        if (s.dep < 0) s.dep = s.arr;
      }
      if (v.front().dep < 0 || v.back().arr < 0)
        throw Error("stop_times.txt: trip " + t.id + " has no time at its first or last stop");
      for (size_t i = 1; i + 1 < v.size(); ++i) {
        if (v[i].arr >= 0) continue;
        size_t k = i;
        while (v[k].arr < 0) ++k;
        const double t0 = v[i - 1].dep, t1 = v[k].arr;
        for (size_t m = i; m < k; ++m) {
          const double f = static_cast<double>(m - i + 1) / static_cast<double>(k - i + 1);
          v[m].arr = v[m].dep = static_cast<int>(std::lround(t0 + f * (t1 - t0)));
        }
      }
      std::vector<StopTime> merged;
      for (const StopTime& s : v) {
        if (!merged.empty() && merged.back().stop == s.stop) {
          merged.back().dep = s.dep;  // arrival of the first, departure of the last
          merged.back().timepoint = s.timepoint;  // the last row decides (model.md §10 step 7)
          continue;
        }
        merged.push_back(s);
      }
      v = std::move(merged);
      for (size_t i = 1; i < v.size(); ++i)
        if (v[i].arr < v[i - 1].dep || v[i].dep < v[i].arr)
          throw Error("stop_times.txt: trip " + t.id + " goes back in time at stop_sequence " +
                      std::to_string(v[i].seq));
    }
  }

  // Shape points of the given shapes, cumulative great-circle metres, in sequence order.
  std::map<std::string, std::vector<std::array<double, 3>>> read_shapes(const std::set<std::string>& ids) const {
    std::map<std::string, std::vector<std::pair<long, std::array<double, 3>>>> raw;
    CsvReader r = feed_.open("shapes.txt");
    const int c_id = r.required_column("shape_id"), c_lat = r.required_column("shape_pt_lat");
    const int c_lon = r.required_column("shape_pt_lon"), c_seq = r.required_column("shape_pt_sequence");
    while (r.next()) {
      const std::string id(r.field(c_id));
      if (!ids.count(id)) continue;
      raw[id].push_back({parse_long(r, c_seq, "a shape_pt_sequence"),
                         {parse_real(r, c_lat, "a latitude"), parse_real(r, c_lon, "a longitude"), 0.0}});
    }
    std::map<std::string, std::vector<std::array<double, 3>>> out;
    for (auto& [id, pts] : raw) {
      std::stable_sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      std::vector<std::array<double, 3>>& o = out[id];
      for (const auto& p : pts) {
        std::array<double, 3> q = p.second;
        q[2] = o.empty() ? 0.0 : o.back()[2] + great_circle_m(o.back()[0], o.back()[1], q[0], q[1]);
        o.push_back(q);
      }
    }
    return out;
  }
};

// Distance along a shape of each stop, projected in order (each at or after the previous).
std::vector<double> project_on_shape(const std::vector<std::array<double, 3>>& shape, const std::vector<const Stop*>& stops) {
  std::vector<double> at;
  size_t seg = 0;
  double last = 0.0;
  for (const Stop* s : stops) {
    double best = INFINITY, best_d = last;
    size_t best_seg = seg;
    for (size_t k = seg; k + 1 < shape.size(); ++k) {
      const auto& a = shape[k];
      const auto& b = shape[k + 1];
      // Local plane around a: x east, y north, metres.
      const double cl = std::cos(a[0] * std::numbers::pi / 180);
      const double bx = (b[1] - a[1]) * cl, by = b[0] - a[0];
      const double px = (s->lon - a[1]) * cl, py = s->lat - a[0];
      const double len2 = bx * bx + by * by;
      double f = len2 > 0 ? (px * bx + py * by) / len2 : 0.0;
      f = std::clamp(f, 0.0, 1.0);
      if (k == seg) {  // not behind the previous stop on its own segment
        const double seg_len = b[2] - a[2];
        if (seg_len > 0) f = std::max(f, (last - a[2]) / seg_len);
      }
      const double lat = a[0] + f * by, lon = a[1] + f * (b[1] - a[1]);
      const double d = great_circle_m(s->lat, s->lon, lat, lon);
      if (d < best) {
        best = d;
        best_seg = k;
        best_d = a[2] + f * (b[2] - a[2]);
      }
      // Stop searching once the shape has run far beyond the best match.
      if (a[2] - best_d > 2000.0 + 3 * best) break;
    }
    at.push_back(best_d);
    seg = best_seg;
    last = best_d;
  }
  return at;
}

using detail::toml_string;

// `key = [a, b, ...]`, each item formatted by `fmt`, wrapped before 100 columns.
template <typename T, typename F>
std::string toml_array(const std::string& key, const std::vector<T>& v, F fmt) {
  std::vector<std::string> items;
  items.reserve(v.size());
  for (const T& x : v) items.push_back(fmt(x));
  return detail::toml_array_line(key, items);
}

struct StationDef {
  enum Kind { Terminal, Dwell, Joint } kind = Dwell;
  int stop = -1;
  int dir = 0, k = 0;  // Dwell: position k of direction index dir
  int joint = -1;      // Joint
};

struct SegmentDef {
  bool gap = false;
  int dir = 0, from = 0, to = 0;  // inner: positions of direction index dir
  int joint = -1;                 // gap
};

struct JointDef {
  int from_dir = 0, to_dir = 0;  // direction indices
  int stop_a = -1, stop_b = -1;
  bool merged = false;
  std::string how;            // same stop / same parent station / N m apart / not the same place
  std::vector<double> gaps;   // per later-direction pattern trip with a matching trip
  int trips = 0;              // later-direction pattern trips
  // Timepoints (model.md §10 step 7), filled when the slack and run times are computed.
  bool layover_from_flag = false;  // merged, no matching trip: the layover is --joint-time
  double gap_median = 0;           // gap joint: the whole gap (matching trips, else --joint-time)
  double deadhead = -1, deadhead_m = 0;  // gap joint split into deadhead + layover; -1: not split
  std::string deadhead_how;
  bool deadhead_clipped = false;   // the deadhead estimate exceeded the gap
  int timepoint_station = -1;      // gap joint: the later direction's first station
};

struct Direction {
  int id = 0;                      // direction_id
  std::vector<int> pattern;        // stop indices
  std::vector<const Trip*> trips;  // pattern trips, by start
  int window_trips = 0;
};

}  // namespace

double great_circle_m(double lat1, double lon1, double lat2, double lon2) {
  const double r = std::numbers::pi / 180;
  const double dlat = (lat2 - lat1) * r, dlon = (lon2 - lon1) * r;
  const double a = std::sin(dlat / 2) * std::sin(dlat / 2) +
                   std::cos(lat1 * r) * std::cos(lat2 * r) * std::sin(dlon / 2) * std::sin(dlon / 2);
  return 2 * kEarthRadius * std::asin(std::min(1.0, std::sqrt(a)));
}

TimepointMode parse_timepoint_mode(const std::string& text, const std::string& what) {
  if (text == "joints") return TimepointMode::Joints;
  if (text == "feed") return TimepointMode::Feed;
  if (text == "none") return TimepointMode::None;
  throw Error(what + ": expected joints, feed or none, got \"" + text + "\"");
}

int parse_clock(const std::string& text, const std::string& what) {
  const int t = parse_time(text.size() <= 5 ? text + ":00" : text);
  if (t < 0 || t > 48 * 3600) throw Error(what + ": expected HH:MM (00:00 to 48:00), got \"" + text + "\"");
  return t;
}

int parse_date(const std::string& text, const std::string& what) {
  if (text.size() != 8 || !std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; }))
    throw Error(what + ": expected a date YYYYMMDD, got \"" + text + "\"");
  const int v = std::stoi(text), y = v / 10000, m = (v / 100) % 100, d = v % 100;
  static constexpr int kDays[] = {31, 29, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  const bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
  if (m < 1 || m > 12 || d < 1 || d > kDays[m - 1] || (m == 2 && d == 29 && !leap))
    throw Error(what + ": not a calendar date: \"" + text + "\"");
  return v;
}

ImportResult import_route(const fs::path& feed_path, const ImportOptions& o) {
  if (!(o.to > o.from)) throw Error("--to must be later than --from");
  if (!(o.demand_rate >= 0 && o.demand_rate < 1)) throw Error("--demand-rate must be in [0, 1)");
  if (!(o.speed_min_ratio > 0 && o.speed_min_ratio <= 1 && o.speed_max_ratio >= 1))
    throw Error("the speed band needs 0 < --speed-min-ratio <= 1 <= --speed-max-ratio");
  if (!(o.same_place_radius >= 0)) throw Error("--same-place-radius must be >= 0");
  if (o.joint_time && !(*o.joint_time > 0 && *o.joint_time <= kMaxSeconds))
    throw Error("--joint-time must be in (0, " + format_double(kMaxSeconds) + "] s");

  Loader L(feed_path, o.limits);
  L.read_stops();
  L.read_routes();
  const int route = L.find_route(o.route);
  const auto& rt = L.routes[static_cast<size_t>(route)];
  const std::set<std::string> services = L.services_on(o.date);
  L.read_trips(route, services);
  L.read_frequencies();
  L.read_timepoints = o.timepoints == TimepointMode::Feed;
  L.read_stop_times();
  L.finish_trips();
  std::string date_text = std::to_string(o.date);
  const std::string window = hhmm(o.from) + "-" + hhmm(o.to);

  // Trips in the window (model.md §10): first departure in [from, to), or a frequency entry
  // overlapping it.
  std::map<int, std::vector<const Trip*>> by_dir;
  int route_trips_today = 0;
  for (Trip& t : L.trips) {
    if (!t.of_route || t.rows.empty()) continue;
    ++route_trips_today;
    if (t.freqs.empty()) {
      t.start = t.rows.front().dep;
      t.in_window = o.from <= t.start && t.start < o.to;
    } else {
      int best = INT_MAX;
      for (const Frequency& f : t.freqs)
        if (f.start < o.to && f.end > o.from) best = std::min(best, f.start);
      t.in_window = best != INT_MAX;
      t.start = best;
    }
    if (t.in_window) by_dir[t.direction].push_back(&t);
  }
  const std::string route_label = rt.id + (rt.short_name.empty() || rt.short_name == rt.id ? "" : " (" + rt.short_name + ")");
  if (by_dir.empty())
    throw Error("route " + route_label + ": no trips on " + date_text + " with a first departure in " + window +
                " (" + std::to_string(route_trips_today) + " trips that day)");

  std::vector<int> dir_ids;
  if (o.direction.empty()) {
    for (const auto& [d, v] : by_dir) dir_ids.push_back(d);
  } else if (o.direction == "both") {
    dir_ids = {0, 1};
  } else if (o.direction == "0" || o.direction == "1") {
    dir_ids = {o.direction == "1" ? 1 : 0};
  } else {
    throw Error("--direction must be 0, 1 or both, got \"" + o.direction + "\"");
  }
  for (int d : dir_ids)
    if (!by_dir.count(d))
      throw Error("route " + route_label + ": no trips in direction " + std::to_string(d) + " on " + date_text +
                  " in " + window);

  // Pattern of each direction: the most frequent stop sequence (ties: more stops, then the
  // earliest first trip).
  std::vector<Direction> dirs;
  for (int d : dir_ids) {
    std::vector<const Trip*>& v = by_dir[d];
    std::stable_sort(v.begin(), v.end(), [](const Trip* a, const Trip* b) { return a->start < b->start; });
    std::map<std::vector<int>, std::pair<int, int>> count;  // pattern -> (trips, earliest start)
    for (const Trip* t : v) {
      std::vector<int> seq;
      for (const StopTime& s : t->rows) seq.push_back(s.stop);
      auto [it, fresh] = count.emplace(seq, std::pair{0, t->start});
      ++it->second.first;
    }
    const std::vector<int>* best = nullptr;
    std::tuple<int, size_t, int> best_key{-1, 0, 0};
    for (const auto& [seq, c] : count) {
      const std::tuple<int, size_t, int> key{c.first, seq.size(), -c.second};
      if (key > best_key) {
        best_key = key;
        best = &seq;
      }
    }
    Direction dir;
    dir.id = d;
    dir.pattern = *best;
    dir.window_trips = static_cast<int>(v.size());
    for (const Trip* t : v) {
      std::vector<int> seq;
      for (const StopTime& s : t->rows) seq.push_back(s.stop);
      if (seq == dir.pattern) dir.trips.push_back(t);
    }
    if (dir.pattern.size() < 2)
      throw Error("route " + route_label + " direction " + std::to_string(d) + ": its pattern has " +
                  std::to_string(dir.pattern.size()) + " station (at least 2 are needed)");
    dirs.push_back(std::move(dir));
  }
  const auto stop = [&](int i) -> const Stop& { return L.stops[static_cast<size_t>(i)]; };
  const auto stop_label = [&](int i) { return stop(i).id + (stop(i).name.empty() ? "" : " " + stop(i).name); };
  for (const Direction& d : dirs)
    for (int s : d.pattern)
      if (std::isnan(stop(s).lat))
        throw Error("stops.txt: stop " + stop(s).id + " (served by route " + route_label + ") has no coordinates");

  // Same place (model.md §10): same stop, same parent station, or within the radius.
  const auto same_place = [&](int a, int b, std::string& how) {
    const Stop& x = stop(a);
    const Stop& y = stop(b);
    const double m = great_circle_m(x.lat, x.lon, y.lat, y.lon);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.0f m apart", m);
    if (a == b) how = "same stop";
    else if (!x.parent.empty() && (x.parent == y.parent || x.parent == y.id)) how = "same parent station " + x.parent;
    else if (!y.parent.empty() && y.parent == x.id) how = "same parent station " + y.parent;
    else if (m <= o.same_place_radius) how = std::string(buf) + " (within " + format_double(o.same_place_radius) + " m)";
    else {
      how = std::string(buf);
      return false;
    }
    return true;
  };

  // Joints: the end of each direction to the start of the next (cyclically).
  std::vector<JointDef> joints;
  const int nd = static_cast<int>(dirs.size());
  for (int di = 0; di < nd; ++di) {
    JointDef j;
    j.from_dir = di;
    j.to_dir = (di + 1) % nd;
    j.stop_a = dirs[static_cast<size_t>(di)].pattern.back();
    j.stop_b = dirs[static_cast<size_t>(j.to_dir)].pattern.front();
    j.merged = same_place(j.stop_a, j.stop_b, j.how);
    if (nd == 1 && !j.merged)
      throw Error("route " + route_label + " direction " + std::to_string(dirs[0].id) + " ends at " +
                  stop_label(j.stop_a) + ", not where it starts (" + stop_label(j.stop_b) + ", " + j.how +
                  "): not a loop; try --direction both");
    // Matching trips (model.md §10): the same block's previous trip that day, when it is a trip of
    // this route in the earlier direction.
    const Direction& later = dirs[static_cast<size_t>(j.to_dir)];
    const int earlier_id = dirs[static_cast<size_t>(di)].id;
    for (const Trip* t : later.trips) {
      ++j.trips;
      if (t->block.empty() || !t->freqs.empty()) continue;
      const Trip* prev = nullptr;
      for (const Trip& u : L.trips)
        if (&u != t && u.block == t->block && u.first_dep >= 0 && u.first_dep < t->first_dep &&
            (!prev || u.first_dep > prev->first_dep))
          prev = &u;
      if (prev && prev->of_route && prev->direction == earlier_id && prev->freqs.empty() && prev->last_arr >= 0)
        j.gaps.push_back(static_cast<double>(t->first_dep - prev->last_arr));
    }
    joints.push_back(std::move(j));
  }

  // Stations and segments, in route order.
  std::vector<StationDef> st;
  std::vector<SegmentDef> seg;
  for (int di = 0; di < nd; ++di) {
    const Direction& d = dirs[static_cast<size_t>(di)];
    const int n = static_cast<int>(d.pattern.size());
    if (di == 0) st.push_back({StationDef::Terminal, d.pattern[0], di, 0, -1});
    else if (!joints[static_cast<size_t>(di - 1)].merged) st.push_back({StationDef::Dwell, d.pattern[0], di, 0, -1});
    for (int k = 1; k < n; ++k) {
      seg.push_back({false, di, k - 1, k, -1});
      if (k < n - 1) {
        st.push_back({StationDef::Dwell, d.pattern[static_cast<size_t>(k)], di, k, -1});
        continue;
      }
      const JointDef& j = joints[static_cast<size_t>(di)];
      const bool closing = di == nd - 1;
      if (j.merged) {
        if (!closing) st.push_back({StationDef::Joint, d.pattern[static_cast<size_t>(k)], di, k, di});
      } else {
        st.push_back({StationDef::Dwell, d.pattern[static_cast<size_t>(k)], di, k, -1});
        seg.push_back({true, 0, 0, 0, di});
      }
    }
  }
  const size_t n = st.size();
  if (n < 2) throw Error("route " + route_label + ": the line has " + std::to_string(n) + " station (at least 2 are needed)");

  // Demand (model.md §10): --demand-rate as beta_j, or --boardings as passenger mode's lambda_j
  // (model.md §9; the run-time rule then uses beta_j = lambda_j b).
  std::vector<double> beta(n, o.demand_rate), lambda(n, 0.0);
  std::vector<std::string> no_boardings;
  if (!o.boardings_file.empty()) {
    std::unordered_map<std::string, double> per_hour;
    CsvReader r = open_csv_file(o.boardings_file, o.limits);
    const int c_stop = r.required_column("stop_id"), c_b = r.required_column("boardings_per_hour");
    while (r.next()) {
      const double b = parse_real(r, c_b, "boardings per hour");
      if (b < 0) r.fail(c_b, "must be >= 0");
      per_hour[std::string(r.field(c_stop))] = b;
    }
    for (size_t j = 0; j < n; ++j) {
      const auto it = per_hour.find(stop(st[j].stop).id);
      lambda[j] = it == per_hour.end() ? 0.0 : it->second / 3600.0;
      beta[j] = lambda[j] * o.board_time;
      if (it == per_hour.end()) no_boardings.push_back(stop(st[j].stop).id);
      if (beta[j] >= 1)
        throw Error(o.boardings_file + ": stop " + stop(st[j].stop).id + ": boardings give a demand rate >= 1");
    }
  }

  // Headway (model.md §10), from the first direction's pattern trips.
  const Direction& d0 = dirs[0];
  double headway = 0;
  std::string headway_how;
  bool freq_mode = false;
  for (const Trip* t : d0.trips) freq_mode = freq_mode || !t->freqs.empty();
  if (freq_mode) {
    const Frequency* cover = nullptr;
    const Frequency* first = nullptr;
    for (const Trip* t : d0.trips)
      for (const Frequency& f : t->freqs) {
        if (f.start <= o.from && o.from < f.end && !cover) cover = &f;
        if (f.start < o.to && f.end > o.from && (!first || f.start < first->start)) first = &f;
      }
    const Frequency* f = cover ? cover : first;
    headway = f->headway;
    headway_how = "frequencies.txt, the entry " + hhmm(f->start) + "-" + hhmm(f->end) +
                  (cover ? " covering " + hhmm(o.from) : " (first in the window; none covers " + hhmm(o.from) + ")");
  } else {
    if (d0.trips.size() < 2)
      throw Error("route " + route_label + " direction " + std::to_string(d0.id) + ": only one pattern trip in " +
                  window + "; a headway needs two (widen --from/--to)");
    std::vector<double> gaps;
    for (size_t i = 1; i < d0.trips.size(); ++i) gaps.push_back(d0.trips[i]->start - d0.trips[i - 1]->start);
    headway = median(gaps);
    headway_how = "median of " + std::to_string(gaps.size()) + " gaps between first departures";
    if (!(headway > 0)) throw Error("route " + route_label + ": the median headway is 0 s (duplicate trips?)");
  }

  const auto pos_of = [&](const Trip* t, int k) -> const StopTime& { return t->rows[static_cast<size_t>(k)]; };
  std::vector<double> length(n, 0.0);
  // Segment lengths: shape_dist_traveled (unit detected), else shapes.txt, else straight line.
  // Straight line between the segment's two stops (for an inner segment, the stops its trips
  // serve: the last one may be a bay of the terminal other than station 0's).
  const auto straight = [&](size_t j) {
    const SegmentDef& g = seg[j];
    const Direction* d = g.gap ? nullptr : &dirs[static_cast<size_t>(g.dir)];
    const Stop& a = stop(d ? d->pattern[static_cast<size_t>(g.from)] : st[j].stop);
    const Stop& b = stop(d ? d->pattern[static_cast<size_t>(g.to)] : st[(j + 1) % n].stop);
    return great_circle_m(a.lat, a.lon, b.lat, b.lon);
  };
  std::vector<std::string> length_how(dirs.size());
  std::vector<std::vector<double>> along(dirs.size());  // metres along the route per pattern position
  std::set<std::string> shape_ids;
  for (const Direction& d : dirs)
    if (!d.trips[0]->shape.empty()) shape_ids.insert(d.trips[0]->shape);
  std::map<std::string, std::vector<std::array<double, 3>>> shapes;
  for (size_t di = 0; di < dirs.size(); ++di) {
    const Direction& d = dirs[di];
    const Trip* t = d.trips[0];
    bool dist = L.has_shape_dist;
    for (const StopTime& s : t->rows) dist = dist && !std::isnan(s.dist);
    double line = 0;
    for (size_t k = 1; k < d.pattern.size(); ++k) {
      const Stop& a = stop(d.pattern[k - 1]);
      const Stop& b = stop(d.pattern[k]);
      line += great_circle_m(a.lat, a.lon, b.lat, b.lon);
    }
    if (dist && line > 0) {
      // The unit whose distance is closest to 1.2 times the straight line (roads bend).
      const double span = t->rows.back().dist - t->rows.front().dist;
      static constexpr std::pair<const char*, double> kUnits[] = {
          {"metres", 1.0}, {"kilometres", 1000.0}, {"feet", 0.3048}, {"miles", 1609.344}};
      const std::pair<const char*, double>* best = &kUnits[0];
      for (const auto& u : kUnits)
        if (std::fabs(std::log(span * u.second / line / 1.2)) < std::fabs(std::log(span * best->second / line / 1.2)))
          best = &u;
      for (const StopTime& s : t->rows) along[di].push_back(s.dist * best->second);
      char buf[200];
      std::snprintf(buf, sizeof buf, "shape_dist_traveled of trip %s, read as %s (%.0f m along vs %.0f m straight-line)",
                    t->id.c_str(), best->first, span * best->second, line);
      length_how[di] = buf;
    } else if (!t->shape.empty() && L.feed_.has("shapes.txt")) {
      if (shapes.empty()) shapes = L.read_shapes(shape_ids);
      const auto it = shapes.find(t->shape);
      if (it != shapes.end() && it->second.size() >= 2) {
        std::vector<const Stop*> ps;
        for (int s : d.pattern) ps.push_back(&stop(s));
        along[di] = project_on_shape(it->second, ps);
        length_how[di] = "shapes.txt, shape " + t->shape + " (stops projected on it)";
      }
    }
    if (length_how[di].empty()) length_how[di] = "straight line between stops (no shape_dist_traveled, no shapes.txt)";
  }
  std::vector<std::string> length_fallback;
  for (size_t j = 0; j < n; ++j) {
    const SegmentDef& g = seg[j];
    double len = -1;
    if (!g.gap && !along[static_cast<size_t>(g.dir)].empty()) {
      const auto& a = along[static_cast<size_t>(g.dir)];
      len = a[static_cast<size_t>(g.to)] - a[static_cast<size_t>(g.from)];
      if (!(len > 0)) length_fallback.push_back(stop(st[j].stop).id);
    }
    if (!(len > 0)) len = straight(j);
    length[j] = std::max(len, 1.0);  // stops at one point: 1 m, so that speeds stay defined
  }

  // Slack, run times and timepoints (model.md §10 steps 6 and 7).
  // Median scheduled time of each segment, arrival(j+1) - departure(j); a gap segment's is
  // the median gap between a matching trip's last arrival and the later trip's first departure.
  std::vector<double> slack(n, 0.0), run(n, 0.0), sched(n, 0.0);
  std::vector<char> timepoint(n, 0);
  const bool tp_on = o.timepoints != TimepointMode::None;
  for (size_t j = 0; j < n; ++j) {
    const SegmentDef& g = seg[j];
    if (g.gap) continue;
    std::vector<double> v;
    for (const Trip* t : dirs[static_cast<size_t>(g.dir)].trips) v.push_back(pos_of(t, g.to).arr - pos_of(t, g.from).dep);
    sched[j] = median(v);
  }
  // The route's median scheduled speed, over its inner segments with a positive time: the
  // speed at which a deadhead between two directions is driven (model.md §10 step 7).
  double route_speed = 0;
  {
    std::vector<double> v;
    for (size_t j = 0; j < n; ++j)
      if (!seg[j].gap && sched[j] > 0) v.push_back(length[j] / sched[j]);
    if (!v.empty()) route_speed = median(v);
  }
  for (size_t j = 0; j < n; ++j) {
    const StationDef& s = st[j];
    if (s.kind == StationDef::Dwell) {
      std::vector<double> w;
      for (const Trip* t : dirs[static_cast<size_t>(s.dir)].trips) w.push_back(pos_of(t, s.k).dep - pos_of(t, s.k).arr);
      slack[j] = median(w);
    } else if (s.kind == StationDef::Joint) {
      // A merged joint: the layover of the later direction (model.md §10 step 7), a timepoint.
      JointDef& jd = joints[static_cast<size_t>(s.joint)];
      if (!jd.gaps.empty()) slack[j] = median(jd.gaps);
      else if (!tp_on) slack[j] = 0.0;  // imports before timepoints: 0, said in the summary
      else if (o.joint_time) {
        slack[j] = *o.joint_time;
        jd.layover_from_flag = true;
      } else
        throw Error("route " + route_label + ": at the joint " + stop_label(jd.stop_a) + " -> " +
                    stop_label(jd.stop_b) + " (" + jd.how + ") no trip of direction " +
                    std::to_string(dirs[static_cast<size_t>(jd.to_dir)].id) +
                    " has a matching trip (same block_id, previous trip of the day in direction " +
                    std::to_string(dirs[static_cast<size_t>(jd.from_dir)].id) +
                    "), so its layover is unknown; give --joint-time SECONDS (or --timepoints none)");
      if (tp_on) timepoint[j] = 1;
    }
  }
  for (size_t j = 0; j < n; ++j) {
    const SegmentDef& g = seg[j];
    if (!g.gap) continue;
    JointDef& jd = joints[static_cast<size_t>(g.joint)];
    if (!jd.gaps.empty()) sched[j] = median(jd.gaps);
    else if (o.joint_time) sched[j] = *o.joint_time;
    else
      throw Error("route " + route_label + ": the joint from " + stop_label(jd.stop_a) + " to " +
                  stop_label(jd.stop_b) + " is not the same place (" + jd.how + ") and no trip of direction " +
                  std::to_string(dirs[static_cast<size_t>(jd.to_dir)].id) +
                  " has a matching trip (same block_id, previous trip of the day in direction " +
                  std::to_string(dirs[static_cast<size_t>(jd.from_dir)].id) + "); give --joint-time SECONDS");
    jd.gap_median = sched[j];
    // A block-gap joint that does not close the loop (model.md §10 step 7): the segment keeps
    // the deadhead, the rest of the gap is the layover at the later direction's first station,
    // which becomes a timepoint. The closing gap leads to station 0, the terminal (§2.2): kept whole.
    const bool closing = jd.from_dir == nd - 1;
    if (!tp_on || closing) continue;
    const size_t k = (j + 1) % n;  // the later direction's first station
    if (o.joint_time) {
      jd.deadhead = *o.joint_time;
      jd.deadhead_how = "--joint-time";
    } else {
      const Stop& a = stop(st[j].stop);
      const Stop& b = stop(st[k].stop);
      jd.deadhead_m = great_circle_m(a.lat, a.lon, b.lat, b.lon);
      // Rounded to the second, as the timetable's times are.
      jd.deadhead = route_speed > 0 ? std::max(60.0, std::round(jd.deadhead_m / route_speed)) : sched[j];
      char buf[160];
      std::snprintf(buf, sizeof buf, "%.0f m at the route's median scheduled speed %.2f m/s, at least 60 s",
                    jd.deadhead_m, route_speed);
      jd.deadhead_how = buf;
    }
    if (jd.gaps.empty()) {
      // No matching trip: --joint-time is the whole gap and the deadhead; the station keeps its
      // own scheduled wait (a measured gap would already contain it).
      sched[j] = *o.joint_time;
    } else {
      if (jd.deadhead > sched[j]) {
        jd.deadhead_clipped = true;
        jd.deadhead = sched[j];
      }
      slack[k] = sched[j] - jd.deadhead;
      sched[j] = jd.deadhead;
    }
    jd.timepoint_station = static_cast<int>(k);
    timepoint[k] = 1;
  }
  // --timepoints feed: also every station j != 0 with a positive median slack whose
  // stop_times.timepoint is 1 on at least half of its direction's pattern trips.
  std::vector<std::string> feed_marked(n);  // "k of m" trips, for the summary
  if (o.timepoints == TimepointMode::Feed)
    for (size_t j = 1; j < n; ++j) {
      const StationDef& s = st[j];
      if (timepoint[j] || s.kind != StationDef::Dwell || !(slack[j] > 0)) continue;
      const auto& trips = dirs[static_cast<size_t>(s.dir)].trips;
      size_t exact = 0;
      for (const Trip* t : trips) exact += pos_of(t, s.k).timepoint ? 1 : 0;
      if (2 * exact >= trips.size()) {
        timepoint[j] = 2;  // marked from the feed
        feed_marked[j] = std::to_string(exact) + " of " + std::to_string(trips.size());
      }
    }
  std::vector<std::string> capped;
  for (size_t j = 0; j < n; ++j) {
    const double m = sched[j];
    const double dwell = beta[j] * headway;
    if (m / 2 < dwell) capped.push_back(stop(st[j].stop).id);
    run[j] = m - std::min(dwell, m / 2);
  }

  // The scenario, with signals lowered where a move could not stay positive (model.md §10).
  Scenario s;
  s.name = o.name.empty() ? "gtfs-" + lower(rt.short_name.empty() ? rt.id : rt.short_name) : o.name;
  s.headway = headway;
  s.stations.resize(n);
  std::vector<std::string> lowered;
  double cycle = 0;
  for (size_t j = 0; j < n; ++j) {
    Station& x = s.stations[j];
    x.run_time = run[j];
    x.demand_rate = beta[j];
    x.slack = slack[j];
    x.timepoint = timepoint[j] != 0;
    x.volume_cost = o.volume_cost;
    x.length = length[j];
    const double v = length[j] / run[j];
    x.speed_min = o.speed_min_ratio * v;
    x.speed_max = o.speed_max_ratio * v;
    x.signals = o.signals ? *o.signals : static_cast<int>(std::lround(length[j] / 1000 * o.signals_per_km));
    const int asked = x.signals;
    const std::string a = stop_label(st[j].stop), b = stop_label(st[(j + 1) % n].stop);
    if (!(run[j] > 0))
      throw Error("route " + route_label + ": the segment from " + a + " to " + b + " has a scheduled run time of " +
                  format_double(run[j]) + " s; a move must take > 0 s");
    while (x.signals > 0 && !(shortest_move_before_delay(s, static_cast<int>(j)) + s.delay.min > 0)) --x.signals;
    if (!(shortest_move_before_delay(s, static_cast<int>(j)) + s.delay.min > 0))
      throw Error("route " + route_label + ": the segment from " + a + " to " + b + " (run time " +
                  format_double(run[j]) + " s) is too short for a positive move even without a signal");
    if (x.signals < asked) lowered.push_back(stop(st[j].stop).id + " (" + std::to_string(asked) + " -> " + std::to_string(x.signals) + ")");
    cycle += beta[j] * headway + slack[j] + run[j];
  }
  s.buses = static_cast<int>(std::ceil(cycle / headway * (1 - 1e-12)));
  s.loops = std::max(1, static_cast<int>(std::floor((o.to - o.from) / (s.buses * headway) + 0.5)));
  for (size_t j = 0; j < n; ++j) {
    const Stop& x = stop(st[j].stop);
    s.labels.id.push_back(x.id);
    s.labels.name.push_back(x.name);
    s.labels.lat.push_back(x.lat);
    s.labels.lon.push_back(x.lon);
  }

  // What the feed does not say (model.md §10: the description names the defaults).
  std::string dir_text;
  for (const Direction& d : dirs) dir_text += (dir_text.empty() ? "" : ",") + std::to_string(d.id);
  std::string feed_version;
  if (L.feed_.has("feed_info.txt")) {
    CsvReader r = L.feed_.open("feed_info.txt");
    const int c = r.column("feed_version");
    if (r.next()) feed_version = std::string(trim(r.field(c)));
  }
  std::vector<std::string> defaults;
  if (o.boardings_file.empty()) defaults.push_back("demand_rate " + format_double(o.demand_rate));
  else defaults.push_back("alight_share " + format_double(o.alight_share) + ", board_time " + format_double(o.board_time));
  defaults.push_back("volume_cost " + format_double(o.volume_cost));
  defaults.push_back(o.signals ? "signals " + std::to_string(*o.signals) + " per segment"
                               : "signals " + format_double(o.signals_per_km) + " per km");
  defaults.push_back("speed band " + format_double(o.speed_min_ratio) + "-" + format_double(o.speed_max_ratio) +
                     " of length/run_time");
  if (std::any_of(along.begin(), along.end(), [](const auto& a) { return a.empty(); }))
    defaults.emplace_back("straight-line segment lengths");
  defaults.emplace_back("disturbance, control and reward of model.md §5");
  std::string defaults_text;
  for (const std::string& d : defaults) defaults_text += (defaults_text.empty() ? "" : ", ") + d;
  s.description = "Route " + route_label + (rt.long_name.empty() ? "" : " " + rt.long_name) + ", direction" +
                  (dirs.size() > 1 ? "s " : " ") + dir_text + ", " + date_text + " " + window +
                  ", imported from GTFS " + feed_path.filename().string() + ". Defaults (not in the feed): " +
                  defaults_text + ".";

  // The importer's flags, so that [source] says how to regenerate the file.
  std::string flags = "--direction " + (o.direction.empty() ? std::string(dirs.size() > 1 ? "both" : dir_text) : o.direction);
  if (o.boardings_file.empty()) flags += " --demand-rate " + format_double(o.demand_rate);
  else
    flags += " --boardings " + fs::path(o.boardings_file).filename().string() + " --alight-share " +
             format_double(o.alight_share);
  flags += " --volume-cost " + format_double(o.volume_cost);
  flags += o.signals ? " --signals " + std::to_string(*o.signals) : " --signals-per-km " + format_double(o.signals_per_km);
  flags += " --speed-band " + format_double(o.speed_min_ratio) + "," + format_double(o.speed_max_ratio);
  flags += " --same-place-radius " + format_double(o.same_place_radius);
  if (o.joint_time) flags += " --joint-time " + format_double(*o.joint_time);
  // Only when not the default, so that files imported before timepoints regenerate unchanged.
  if (o.timepoints == TimepointMode::Feed) flags += " --timepoints feed";
  if (o.timepoints == TimepointMode::None) flags += " --timepoints none";
  if (!o.name.empty()) flags += " --name " + o.name;

  std::string t;
  t += "# Imported by `debunch import-gtfs` (model.md §10); regenerate it with the command in [source].\n";
  t += "name = " + toml_string(s.name) + "\n";
  t += "description = " + toml_string(s.description) + "\n\n";
  t += "[service]\nbuses = " + std::to_string(s.buses) + "\nheadway = " + format_double(headway) +
       "\nloops = " + std::to_string(s.loops) + "\nterminal = \"schedule\"\n\n[stations]\n";
  const auto num = [](double x) { return format_double(x); };
  const auto str = [](const std::string& x) { return toml_string(x); };
  const auto field = [&](auto get) {
    std::vector<double> v;
    for (const Station& x : s.stations) v.push_back(get(x));
    return v;
  };
  t += toml_array("id", s.labels.id, str);
  t += toml_array("name", s.labels.name, str);
  t += toml_array("lat", s.labels.lat, num);
  t += toml_array("lon", s.labels.lon, num);
  t += toml_array("run_time", run, num);
  if (o.boardings_file.empty()) t += toml_array("demand_rate", beta, num);  // else [passengers]
  t += toml_array("slack", slack, num);
  if (std::any_of(timepoint.begin(), timepoint.end(), [](char x) { return x != 0; }))  // model.md §2.4, 5
    t += toml_array("timepoint", timepoint, [](char x) { return std::string(x ? "true" : "false"); });
  t += toml_array("length", length, num);
  t += toml_array("speed_min", field([](const Station& x) { return x.speed_min; }), num);
  t += toml_array("speed_max", field([](const Station& x) { return x.speed_max; }), num);
  t += toml_array("signals", field([](const Station& x) { return static_cast<double>(x.signals); }), num);
  t += "volume_cost = " + format_double(o.volume_cost) + "\n\n";
  if (!o.boardings_file.empty()) {  // passenger mode (model.md §9): riders from the boardings
    t += "[passengers]\n";
    t += toml_array("arrival_rate", lambda, num);
    t += "alight_share = " + format_double(o.alight_share) + "\nboard_time = " + format_double(o.board_time) + "\n\n";
  }
  t += "[source]\n";
  t += "feed = " + toml_string(feed_path.filename().string()) + "\n";
  t += "sha256 = " + toml_string(L.feed_.sha256()) + "\n";
  if (!feed_version.empty()) t += "feed_version = " + toml_string(feed_version) + "\n";
  t += "route = " + toml_string(rt.id) + "\n";
  t += "directions = " + toml_string(dir_text) + "\n";
  t += "date = " + toml_string(date_text) + "\n";
  t += "from = " + toml_string(hhmm(o.from)) + "\n";
  t += "to = " + toml_string(hhmm(o.to)) + "\n";
  t += "flags = " + toml_string(flags) + "\n";

  // The file must read back as a valid scenario before anything is written.
  const Scenario back = parse_scenario(t, "imported scenario");
  (void)back;

  // Summary.
  std::string sum;
  char buf[256];
  sum += "route " + route_label + (rt.long_name.empty() ? "" : " " + rt.long_name) + ", " + date_text + " " + window + "\n";
  for (const Direction& d : dirs)
    sum += "  direction " + std::to_string(d.id) + ": " + std::to_string(d.pattern.size()) + " stops, " +
           std::to_string(d.trips.size()) + " of " + std::to_string(d.window_trips) +
           " trips in the window follow its pattern\n";
  std::snprintf(buf, sizeof buf, "  stations: %zu; cycle run time C = %s s; headway H = %s s (%s)\n", n,
                format_double(cycle).c_str(), format_double(headway).c_str(), headway_how.c_str());
  sum += buf;
  sum += "  buses M = ceil(C / H) = " + std::to_string(s.buses) + "; loops L = " + std::to_string(s.loops) + "\n";
  for (size_t di = 0; di < dirs.size(); ++di)
    sum += "  lengths, direction " + std::to_string(dirs[di].id) + ": " + length_how[di] + "\n";
  if (!length_fallback.empty()) {
    std::string l;
    for (const std::string& x : length_fallback) l += (l.empty() ? "" : ", ") + x;
    sum += "  lengths not increasing after stops " + l + ": straight line there\n";
  }
  for (const JointDef& j : joints) {
    const std::string a = stop_label(j.stop_a), b = stop_label(j.stop_b);
    sum += "  joint " + a + " -> " + b + ": ";
    if (nd == 1) {
      sum += "loop as it stands (" + j.how + ")\n";
      continue;
    }
    const bool closing = j.from_dir == nd - 1;
    const std::string match = std::to_string(j.gaps.size()) + " of " + std::to_string(j.trips) + " trips with a matching trip";
    if (j.merged) {
      sum += "one station (" + j.how + ")";
      if (closing) sum += ", the terminal (its slack is 0)\n";
      else if (!j.gaps.empty()) sum += ", slack " + format_double(median(j.gaps)) + " s, median over " + match + "\n";
      else if (j.layover_from_flag) sum += ", slack " + format_double(*o.joint_time) + " s from --joint-time: no matching trip\n";
      else sum += ", slack 0: no matching trip\n";
      continue;
    }
    sum += "not the same place (" + j.how + "), a segment of ";
    const std::string gap = j.gaps.empty() ? format_double(*o.joint_time) + " s from --joint-time: no matching trip"
                                           : format_double(j.gap_median) + " s, median over " + match;
    if (j.timepoint_station < 0) {
      sum += gap + "\n";
      continue;
    }
    const size_t k = static_cast<size_t>(j.timepoint_station);
    sum += format_double(j.deadhead) + " s deadhead (" +
           (j.deadhead_clipped ? "longer than the gap, so the whole gap" : j.deadhead_how) +
           "), and the layover " + format_double(slack[k]) + " s at " + stop_label(st[k].stop) + "; the gap is " +
           gap + "\n";
  }
  // The timepoints (model.md §2.4, §10 step 7).
  {
    std::string l;
    for (size_t j = 0; j < n; ++j) {
      if (!timepoint[j]) continue;
      l += (l.empty() ? "" : "; ") + std::to_string(j) + " " + stop_label(st[j].stop) + " (slack " + format_double(slack[j]) + " s";
      if (timepoint[j] == 2) l += ", stop_times.timepoint 1 on " + feed_marked[j] + " trips";
      l += ")";
    }
    if (o.timepoints == TimepointMode::None) sum += "  timepoints: none (--timepoints none)\n";
    else if (l.empty()) sum += "  timepoints: none (no joint but the terminal" + std::string(o.timepoints == TimepointMode::Feed ? ", none marked in the feed)\n" : ")\n");
    else sum += "  timepoints: " + l + "\n";
  }
  if (!capped.empty()) {
    std::string l;
    for (const std::string& x : capped) l += (l.empty() ? "" : ", ") + x;
    sum += "  planned dwell capped at half the median run time after stops " + l + "\n";
  }
  if (!lowered.empty()) {
    std::string l;
    for (const std::string& x : lowered) l += (l.empty() ? "" : ", ") + x;
    sum += "  signals lowered (segment too short) after stops " + l + "\n";
  }
  if (!no_boardings.empty()) {
    std::string l;
    for (const std::string& x : no_boardings) l += (l.empty() ? "" : ", ") + x;
    sum += "  no boardings given for stops " + l + " (demand rate 0)\n";
  }
  sum += "  defaults: " + defaults_text + "\n";
  return {t, sum};
}

std::string list_routes(const fs::path& feed_path, const FeedLimits& limits) {
  Loader L(feed_path, limits);
  L.read_routes();
  // service -> weekday flags; services only in calendar_dates.txt count their dates.
  std::unordered_map<std::string, std::array<bool, 7>> days;
  std::unordered_map<std::string, int> added_dates;
  if (L.feed_.has("calendar.txt")) {
    CsvReader r = L.feed_.open("calendar.txt");
    const int c_id = r.required_column("service_id");
    std::array<int, 7> c{};
    for (int d = 0; d < 7; ++d) c[static_cast<size_t>(d)] = r.required_column(kWeekdays[d]);
    while (r.next()) {
      std::array<bool, 7>& f = days[std::string(r.field(c_id))];
      for (int d = 0; d < 7; ++d) f[static_cast<size_t>(d)] = trim(r.field(c[static_cast<size_t>(d)])) == "1";
    }
  }
  if (L.feed_.has("calendar_dates.txt")) {
    CsvReader r = L.feed_.open("calendar_dates.txt");
    const int c_id = r.required_column("service_id"), c_type = r.required_column("exception_type");
    while (r.next())
      if (trim(r.field(c_type)) == "1") ++added_dates[std::string(r.field(c_id))];
  }
  std::unordered_map<std::string, size_t> route_of;
  for (size_t i = 0; i < L.routes.size(); ++i) route_of[L.routes[i].id] = i;
  std::vector<std::array<int, 8>> count(L.routes.size(), std::array<int, 8>{});
  CsvReader r = L.feed_.open("trips.txt");
  const int c_route = r.required_column("route_id"), c_service = r.required_column("service_id");
  while (r.next()) {
    const auto it = route_of.find(std::string(r.field(c_route)));
    if (it == route_of.end()) continue;
    const std::string sid(r.field(c_service));
    const auto d = days.find(sid);
    if (d != days.end())
      for (size_t k = 0; k < 7; ++k) count[it->second][k] += d->second[k];
    const auto a = added_dates.find(sid);
    if (a != added_dates.end()) count[it->second][7] += a->second;
  }
  std::string out = "route_id\tshort_name\tMon\tTue\tWed\tThu\tFri\tSat\tSun\textra_dates\tlong_name\n";
  for (size_t i = 0; i < L.routes.size(); ++i) {
    out += L.routes[i].id + "\t" + L.routes[i].short_name;
    for (int c : count[i]) out += "\t" + std::to_string(c);
    out += "\t" + L.routes[i].long_name + "\n";
  }
  return out;
}

}  // namespace debunch::gtfs
