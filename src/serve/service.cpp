#include "debunch/serve/service.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "common/strict_json.hpp"
#include "debunch/common/error.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/serve/gtfs_rt.hpp"

namespace debunch {

using json = nlohmann::ordered_json;

namespace {
constexpr std::size_t kMaxEventId = 128;
constexpr long long kEventsPage = 1000;  // events per GET .../events
// Latency histogram buckets of /metrics, seconds.
constexpr double kBuckets[] = {0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.5, 1.0};
constexpr std::size_t kBucketCount = std::size(kBuckets);

// Messages may quote the request's own bytes (a parse error shows where it stopped), which
// need not be UTF-8: those bytes are replaced (U+FFFD), never a reason to throw.
Reply json_reply(int status, const json& j) {
  return {status, j.dump(-1, ' ', false, json::error_handler_t::replace), "application/json"};
}

// The reply to an accepted arrival (and what a retry of its event_id gets back).
std::string decision_json(const std::string& line, const std::string& event_id, long long seq,
                          const LiveDecision& d) {
  json j;
  j["line"] = line;
  j["event_id"] = event_id;
  j["seq"] = seq;
  j["bus"] = d.bus;
  j["visit"] = d.visit;
  j["station"] = d.station;
  j["time"] = d.time;
  j["final"] = d.final;
  j["hold"] = d.u.hold;
  j["signal"] = d.u.signal;
  j["cruise"] = d.u.cruise;
  j["depart_at"] = d.depart_at;
  j["speed_advice"] = d.speed_advice;
  j["dwell"] = d.dwell;
  j["headway"] = d.headway;
  j["schedule_deviation"] = d.schedule_deviation;
  j["headway_deviation"] = d.headway_deviation;
  j["weighted_headway_deviation"] = d.weighted_headway_deviation;
  return j.dump();
}

// Well-formed UTF-8 (GTFS-realtime strings are; the event id made of them is stored as JSON).
bool valid_utf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t len = 0;
    unsigned cp = 0;
    if (c < 0x80) {
      ++i;
      continue;
    }
    if (c >= 0xC2 && c <= 0xDF) {
      len = 1;
      cp = c & 0x1FU;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 2;
      cp = c & 0x0FU;
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 3;
      cp = c & 0x07U;
    } else {
      return false;
    }
    if (i + len >= s.size()) return false;  // the sequence is cut off
    for (std::size_t k = 1; k <= len; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0U) != 0x80U) return false;
      cp = (cp << 6U) | (d & 0x3FU);
    }
    if ((len == 2 && cp < 0x800) || (len == 3 && (cp < 0x10000 || cp > 0x10FFFF)) || (cp >= 0xD800 && cp <= 0xDFFF)) {
      return false;
    }
    i += len + 1;
  }
  return true;
}

// No control characters: C0 (U+0000 ... U+001F), DEL (U+007F) and C1 (U+0080 ... U+009F,
// UTF-8 0xC2 0x80 ... 0xC2 0x9F). An id holding one is refused: a NUL cuts it short in
// tools that read C strings, and the others garble logs and terminals.
bool control_free(std::string_view s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7f) return false;
    if (c == 0xC2 && i + 1 < s.size() && static_cast<unsigned char>(s[i + 1]) >= 0x80 &&
        static_cast<unsigned char>(s[i + 1]) <= 0x9F) {
      return false;
    }
  }
  return true;
}

// An id as the service stores it: UTF-8 without control characters.
bool valid_id(std::string_view s) { return valid_utf8(s) && control_free(s); }

int integer_field(const json& j, const char* key, long long lo, long long hi) {
  const json& v = j.at(key);
  if (!v.is_number_integer()) {
    throw ArrivalRefused(key, std::string("\"") + key + "\" must be an integer, not " + v.dump(), false);
  }
  const bool neg = v.is_number_unsigned() ? false : v.get<long long>() < 0;
  if (!neg && v.is_number_unsigned() && v.get<unsigned long long>() > static_cast<unsigned long long>(hi)) {
    throw ArrivalRefused(key, std::string("\"") + key + "\" is out of range: " + v.dump(), false);
  }
  const long long x = v.is_number_unsigned() ? static_cast<long long>(v.get<unsigned long long>()) : v.get<long long>();
  if (x < lo || x > hi) {
    throw ArrivalRefused(key, std::string("\"") + key + "\" is out of range: " + v.dump(), false);
  }
  return static_cast<int>(x);
}

double number_field(const json& j, const char* key) {
  const json& v = j.at(key);
  if (!v.is_number()) {
    throw ArrivalRefused(key, std::string("\"") + key + "\" must be a number of seconds, not " + v.dump(), false);
  }
  return v.get<double>();
}

std::string seconds_text(double x) { return fmt::format("{:g}", x); }

// The limits of an arrival that need no line state (docs/model.md, "Limits of debunch
// serve"): time in [0, kMaxArrivalTime), dwell in [0, kMaxDwell]. Non-finite numbers are
// outside every range.
std::optional<ArrivalRefused> time_and_dwell_refusal(const ArrivalEvent& e) {
  if (!(e.time >= 0.0 && e.time < kMaxArrivalTime)) {
    return ArrivalRefused("time", "\"time\" must be in [0, " + seconds_text(kMaxArrivalTime) +
                                      ") s of the service day, not " + seconds_text(e.time), false);
  }
  if (e.dwell && !(*e.dwell >= 0.0 && *e.dwell <= kMaxDwell)) {
    return ArrivalRefused("dwell", "\"dwell\" must be in [0, " + seconds_text(kMaxDwell) + "] s, not " +
                                       seconds_text(*e.dwell), false);
  }
  return std::nullopt;
}

struct ParsedArrival {
  std::string event_id;
  ArrivalEvent event;
};

// The body of POST .../arrivals; every refusal names the field.
ParsedArrival parse_arrival(std::string_view body) {
  json j;
  try {
    j = parse_json_strict(body, "request body", "JSON");
  } catch (const Error& e) {
    throw ArrivalRefused("body", e.what(), false);
  }
  if (!j.is_object()) throw ArrivalRefused("body", "the body must be a JSON object", false);
  for (const auto& [key, value] : j.items()) {
    if (key != "event_id" && key != "bus" && key != "visit" && key != "station" && key != "time" &&
        key != "dwell") {
      throw ArrivalRefused(key, "unknown field \"" + key + "\" (known: event_id, bus, visit, station, time, dwell)",
                           false);
    }
  }
  ParsedArrival out;
  if (!j.contains("event_id")) throw ArrivalRefused("event_id", "\"event_id\" is missing", false);
  const json& id = j["event_id"];
  // A string only: 77 and "77" would otherwise be one id.
  if (!id.is_string()) {
    throw ArrivalRefused("event_id", "\"event_id\" must be a string, not " + id.dump(), false);
  }
  out.event_id = id.get<std::string>();
  if (out.event_id.empty() || out.event_id.size() > kMaxEventId) {
    throw ArrivalRefused("event_id", "\"event_id\" must have 1 to " + std::to_string(kMaxEventId) + " bytes",
                         false);
  }
  if (!valid_id(out.event_id)) {
    throw ArrivalRefused("event_id", "\"event_id\" must be UTF-8 without control characters (U+0000 ... U+001F, "
                         "U+007F ... U+009F)", false);
  }
  for (const char* key : {"bus", "time"}) {
    if (!j.contains(key)) throw ArrivalRefused(key, std::string("\"") + key + "\" is missing", false);
  }
  constexpr long long kInt = std::numeric_limits<int>::max();
  out.event.bus = integer_field(j, "bus", 0, kInt);
  if (j.contains("visit")) out.event.visit = integer_field(j, "visit", 0, kInt);
  if (j.contains("station")) out.event.station = integer_field(j, "station", 0, kInt);
  // Checked here too (not only by the corridor): a retry is compared field by field.
  if (!out.event.visit && !out.event.station) throw ArrivalRefused("visit", "give \"visit\" or \"station\"", false);
  out.event.time = number_field(j, "time");
  if (j.contains("dwell") && !j["dwell"].is_null()) out.event.dwell = number_field(j, "dwell");
  if (const auto bad = time_and_dwell_refusal(out.event)) throw *bad;
  return out;
}
}  // namespace

struct Service::Line {
  std::string name;
  Scenario scenario;
  Schedule schedule;
  std::unique_ptr<Controller> controller;
  LiveCorridor corridor;
  std::mutex mutex;
  std::vector<StoredEvent> events;
  std::map<std::string, std::size_t, std::less<>> by_id;  // event_id -> index in events
  std::vector<std::optional<LiveDecision>> last;          // by bus
  std::vector<std::optional<std::size_t>> last_event;     // by bus: index in events
  std::atomic<long long> decisions{0};                    // made by this process
  bool broken = false;  // a database write failed: the memory is ahead of the file

  // GTFS-realtime (README "GTFS-realtime in").
  std::map<std::string, std::vector<int>, std::less<>> stations_of_stop;  // [stations].id
  std::string route;      // [source].route
  int clock_origin = 0;   // local clock time of t = 0, s after midnight
  std::map<std::string, int, std::less<>> bus_of_vehicle;
  std::vector<std::string> vehicle_of_bus;  // empty: no vehicle yet
  int vehicles_bound = 0;
  std::optional<ServiceDay> day;

  Line(std::string n, Scenario s, std::unique_ptr<Controller> c, const SimulationOptions& base)
      : name(std::move(n)),
        scenario(std::move(s)),
        schedule(scenario),
        controller(std::move(c)),
        corridor(schedule, *controller, base),
        last(static_cast<std::size_t>(scenario.buses)),
        last_event(static_cast<std::size_t>(scenario.buses)),
        vehicle_of_bus(static_cast<std::size_t>(scenario.buses)) {}
};

namespace {
const std::string* source_value(const Scenario& s, const std::string& key) {
  for (const SourceEntry& e : s.provenance) {
    if (e.key == key) return &e.value;
  }
  return nullptr;
}

// "HH:MM" or "HH:MM:SS" (hours 0 ... 47) in seconds; -1 when malformed.
int clock_seconds(std::string_view t) {
  const auto two = [&t](std::size_t at, int& out) {
    if (at + 2 > t.size() || !std::isdigit(static_cast<unsigned char>(t[at])) ||
        !std::isdigit(static_cast<unsigned char>(t[at + 1]))) {
      return false;
    }
    out = (t[at] - '0') * 10 + (t[at + 1] - '0');
    return true;
  };
  int h = 0, m = 0, sec = 0;
  if (t.size() != 5 && t.size() != 8) return -1;
  if (!two(0, h) || t[2] != ':' || !two(3, m) || h > 47 || m > 59) return -1;
  if (t.size() == 8 && (t[5] != ':' || !two(6, sec) || sec > 59)) return -1;
  return h * 3600 + m * 60 + sec;
}

// An IANA zone of the tz database (a file under TZDIR or /usr/share/zoneinfo), or UTC.
void check_timezone(const std::string& tz) {
  const bool plain = !tz.empty() && tz.front() != '/' && tz.find("..") == std::string::npos &&
                     std::all_of(tz.begin(), tz.end(), [](char ch) {
                       return std::isalnum(static_cast<unsigned char>(ch)) || ch == '/' || ch == '_' || ch == '-' ||
                              ch == '+';
                     });
  const char* dir = std::getenv("TZDIR");
  const std::filesystem::path base = dir != nullptr && *dir != '\0' ? dir : "/usr/share/zoneinfo";
  std::error_code ec;
  if (tz == "UTC") return;  // glibc's own default, with or without the tz database installed
  if (!plain || !std::filesystem::is_regular_file(base / tz, ec)) {
    throw Error("--timezone " + tz + ": not a time zone of the tz database (e.g. America/New_York, Europe/Paris, "
                "UTC; looked in " + base.string() + ")");
  }
}
}  // namespace

std::string read_token_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file.string() + ": cannot read the token file");
  std::ostringstream ss;
  ss << in.rdbuf();
  std::string t = ss.str();
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
  if (t.empty()) throw Error(file.string() + ": the token file is empty");
  for (const char ch : t) {
    const auto u = static_cast<unsigned char>(ch);
    if (u <= 0x20 || u == 0x7f) {
      throw Error(file.string() + ": the token must be one line of printable characters without spaces");
    }
  }
  return t;
}

bool valid_line_name(std::string_view name) {
  return !name.empty() && name.size() <= kMaxLineName && std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '-' || ch == '_';
  });
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  const std::size_t n = std::max(a.size(), b.size());
  unsigned diff = a.size() == b.size() ? 0U : 1U;
  for (std::size_t i = 0; i < n; ++i) {
    const auto x = static_cast<unsigned char>(i < a.size() ? a[i] : 0);
    const auto y = static_cast<unsigned char>(i < b.size() ? b[i] : 0);
    diff |= static_cast<unsigned>(x ^ y);
  }
  return diff == 0;
}

Reply Service::error(int status, const std::string& field, const std::string& message) {
  json j;
  j["status"] = status;
  if (!field.empty()) j["field"] = field;
  j["error"] = message;
  return json_reply(status, j);
}

Service::Service(const ServeConfig& config)
    : config_(config), started_(std::chrono::steady_clock::now()), latency_buckets_(kBucketCount + 1, 0) {
  if (config.lines.empty()) throw Error("serve: give at least one --line NAME=SCENARIO");
  if (config.token.empty()) throw Error("serve: the bearer token is empty");
  const NamedController named = make_controller(config.controller, config.controller_options);
  SimulationOptions base;
  base.downstream = config.downstream;
  std::vector<std::string> hashes;
  // Every line and the controller are checked before the database file is created.
  for (const LineSpec& spec : config.lines) {
    if (!valid_line_name(spec.name)) {
      throw Error("--line " + spec.name + ": a line name is 1 to " + std::to_string(kMaxLineName) +
                  " ASCII letters, digits, '-' or '_'");
    }
    for (const auto& l : lines_) {
      if (l->name == spec.name) throw Error("--line " + spec.name + " is given twice");
    }
    Scenario scenario = load_scenario(spec.scenario);
    hashes.push_back(scenario_hash(scenario));
    lines_.push_back(std::make_unique<Line>(spec.name, std::move(scenario), named.make(), base));
  }
  // GTFS-realtime: stop ids, route, clock (README "GTFS-realtime in").
  std::string tz = config.timezone;
  for (const auto& l : lines_) {
    const Scenario& sc = l->scenario;
    for (std::size_t j = 0; j < sc.labels.id.size(); ++j) l->stations_of_stop[sc.labels.id[j]].push_back(static_cast<int>(j));
    if (const std::string* r = source_value(sc, "route")) l->route = *r;
    if (config.clock_origin) {
      l->clock_origin = *config.clock_origin;
    } else if (const std::string* from = source_value(sc, "from")) {
      l->clock_origin = clock_seconds(*from);
      if (l->clock_origin < 0) {
        throw Error(sc.source + ": [source].from \"" + *from + "\" is not HH:MM (give --clock-origin)");
      }
    }
    if (config.timezone.empty()) {
      if (const std::string* t = source_value(sc, "timezone")) {
        if (!tz.empty() && tz != *t) {
          throw Error("--line " + l->name + ": [source].timezone " + *t + " differs from another line's " + tz +
                      "; serve them in separate processes or give --timezone");
        }
        tz = *t;
      }
    }
  }
  if (tz.empty()) tz = "UTC";
  check_timezone(tz);
  // The process's local time is the agency's: the service day of a GTFS-realtime
  // timestamp is its local date (set once, before any thread is started).
  setenv("TZ", tz.c_str(), 1);
  tzset();

  store_ = std::make_unique<Store>(config.db, config.durable);
  try {
    for (std::size_t k = 0; k < lines_.size(); ++k) {
      Line& line = *lines_[k];
      store_->check_line(line.name, hashes[k], named.name);
      // Resume: the stored events through the same controller give the same decisions.
      for (StoredEvent& e : store_->events(line.name)) {
        ArrivalEvent ev;
        ev.bus = e.bus;
        ev.visit = e.visit;
        ev.time = e.time;
        ev.dwell = e.dwell;
        LiveDecision d;
        try {
          d = line.corridor.arrive(ev);
        } catch (const Error& err) {
          throw Error(config.db.string() + ": line " + line.name + ": stored event " + e.event_id +
                      " does not replay: " + err.what());
        }
        if (decision_json(line.name, e.event_id, e.seq, d) != e.decision) {
          throw Error(config.db.string() + ": line " + line.name + ": stored event " + e.event_id +
                      " replays to another decision than the one sent (another controller build or model?)");
        }
        line.last[static_cast<std::size_t>(d.bus)] = d;
        line.last_event[static_cast<std::size_t>(d.bus)] = line.events.size();
        line.by_id.emplace(e.event_id, line.events.size());
        line.events.push_back(std::move(e));
      }
      for (const VehicleBinding& v : store_->vehicles(line.name)) {
        if (v.bus < 0 || v.bus >= line.scenario.buses) {
          throw Error(config.db.string() + ": line " + line.name + ": vehicle " + v.vehicle + " is bound to bus " +
                      std::to_string(v.bus) + ", which the line does not have");
        }
        line.bus_of_vehicle[v.vehicle] = v.bus;
        line.vehicle_of_bus[static_cast<std::size_t>(v.bus)] = v.vehicle;
        ++line.vehicles_bound;
      }
      line.day = store_->service_day(line.name);
    }
  } catch (...) {
    // A start that fails leaves no database it created behind.
    abandon_new_database();
    throw;
  }
  timezone_ = tz;
}

Service::~Service() = default;

bool Service::abandon_new_database() {
  if (!store_ || !store_->created()) return false;
  store_.reset();  // closed first: SQLite writes nothing after this
  Store::remove_files(config_.db);
  return true;
}

Service::Line* Service::find(std::string_view name) {
  for (const auto& l : lines_) {
    if (l->name == name) return l.get();
  }
  return nullptr;
}

bool Service::authorized(std::string_view authorization) const {
  constexpr std::string_view kBearer = "Bearer ";
  if (authorization.size() < kBearer.size() || authorization.substr(0, kBearer.size()) != kBearer) return false;
  return constant_time_equal(authorization.substr(kBearer.size()), config_.token);
}

namespace {
Reply unauthorized() {
  Reply r = Service::error(401, "Authorization", "missing or wrong bearer token (Authorization: Bearer <token>)");
  return r;
}
// 400 for a name no line can have, 404 for one no line has.
Reply unknown_line(std::string_view name) {
  const std::string shown(name.substr(0, kMaxLineName + 1));
  if (!valid_line_name(name)) {
    return Service::error(400, "line", "\"" + shown + (name.size() > shown.size() ? "..." : "") +
                                           "\" is not a line name (1 to " + std::to_string(kMaxLineName) +
                                           " ASCII letters, digits, '-' or '_')");
  }
  return Service::error(404, "line", "unknown line \"" + shown + "\"");
}
}  // namespace

Reply Service::post_arrival(std::string_view name, std::string_view body, std::string_view authorization) {
  if (!authorized(authorization)) return unauthorized();
  Line* line = find(name);
  if (line == nullptr) return unknown_line(name);
  if (body.size() > kMaxRequestBody) {
    return error(413, "body", "the body is larger than " + std::to_string(kMaxRequestBody) + " bytes");
  }
  ParsedArrival a;
  try {
    a = parse_arrival(body);
  } catch (const ArrivalRefused& e) {
    return error(400, e.field(), e.what());
  }
  const std::lock_guard lock(line->mutex);
  return accept(*line, a.event_id, a.event).reply;
}

namespace {
// Why a request under a stored event_id is not a retry of that event: the first field
// whose parsed value differs, or empty when it is the same arrival.
std::string retry_difference(const StoredEvent& stored, const ArrivalEvent& e, int stations) {
  if (e.bus != stored.bus) return "bus";
  if (e.visit && *e.visit != stored.visit) return "visit";
  if (e.station && *e.station != stored.visit % stations) return "station";
  if (e.time != stored.time) return "time";
  if (e.dwell.has_value() != stored.dwell.has_value() || (e.dwell && *e.dwell != *stored.dwell)) return "dwell";
  return {};
}

std::string stored_text(const StoredEvent& e) {
  std::string t = "bus " + std::to_string(e.bus) + ", visit " + std::to_string(e.visit) + ", time " +
                  seconds_text(e.time) + " s";
  t += e.dwell ? ", dwell " + seconds_text(*e.dwell) + " s" : ", no dwell";
  return t;
}

bool finite_decision(const LiveDecision& d) {
  for (const double x : {d.time, d.headway, d.schedule_deviation, d.headway_deviation, d.weighted_headway_deviation,
                         d.dwell, d.u.hold, d.u.signal, d.u.cruise, d.depart_at, d.speed_advice}) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

// What a 503 says: the details (the database file, SQLite's message) go to the log only.
Reply unavailable() {
  return Service::error(503, "", "the service cannot store events now (a database write failed; see the "
                                 "service's log); restart it");
}
}  // namespace

Service::Accepted Service::accept(Line& line, const std::string& event_id, const ArrivalEvent& event,
                                  const VehicleBinding* vehicle, const ServiceDay* day) {
  const int stations = line.schedule.stations();
  // A retry gets the stored decision, whatever the state is now; the same
  // event_id with another arrival is a conflict.
  if (const auto it = line.by_id.find(event_id); it != line.by_id.end()) {
    const StoredEvent& stored = line.events[it->second];
    if (const std::string field = retry_difference(stored, event, stations); !field.empty()) {
      return {error(409, "event_id",
                    "event_id " + json(event_id).dump(-1, ' ', false, json::error_handler_t::replace) +
                        " is event " + std::to_string(stored.seq) + " already (" + stored_text(stored) +
                        "); this request differs in \"" + field + "\": give the new arrival a new event_id"),
              false};
    }
    return {{200, stored.decision, "application/json"}, true};
  }
  if (line.broken) return {unavailable(), false};
  if (const auto bad = time_and_dwell_refusal(event)) return {error(400, bad->field(), bad->what()), false};
  // At most kMaxLateness after the scheduled arrival of the visit, resolved as the corridor
  // does (the given visit, else the bus's next one); a bus or visit the line does not have
  // is left to the corridor to refuse.
  const Scenario& sc = line.scenario;
  if (event.bus >= 0 && event.bus < sc.buses) {
    const auto& last = line.last[static_cast<std::size_t>(event.bus)];
    const int visit = event.visit ? *event.visit : (last ? last->visit + 1 : 0);
    if (visit >= 0 && visit < line.schedule.visits_per_bus()) {
      const double scheduled = line.schedule.arrival(event.bus, visit);
      if (event.time > scheduled + kMaxLateness) {
        return {error(400, "time",
                      "\"time\" " + seconds_text(event.time) + " s is more than " + seconds_text(kMaxLateness) +
                          " s after bus " + std::to_string(event.bus) + "'s scheduled arrival at visit " +
                          std::to_string(visit) + " (" + seconds_text(scheduled) + " s)"),
                false};
      }
    }
  }
  LiveDecision d;
  try {
    d = line.corridor.arrive(event);
  } catch (const ArrivalRefused& e) {
    return {error(e.conflict() ? 409 : 400, e.field(), e.what()), false};
  }
  if (!finite_decision(d)) {
    // Never with the limits above; if it were, JSON would show null. The corridor has
    // recorded the arrival, so the line stops taking events until a restart.
    line.broken = true;
    fmt::print(stderr,
               "debunch serve: line {}: event {} gave a decision that is not finite; the line takes no more "
               "events until a restart\n",
               line.name, json(event_id).dump(-1, ' ', false, json::error_handler_t::replace));
    return {error(500, "", "the decision is not a finite number; the line takes no more events until a restart"),
            false};
  }
  StoredEvent ev;
  ev.seq = static_cast<long long>(line.events.size()) + 1;
  ev.event_id = event_id;
  ev.bus = d.bus;
  ev.visit = d.visit;
  ev.time = d.time;
  ev.dwell = event.dwell;
  ev.decision = decision_json(line.name, event_id, ev.seq, d);
  try {
    store_->append(line.name, ev, vehicle, day);  // durable before the reply
  } catch (const Error& e) {
    line.broken = true;
    write_failed_ = true;
    fmt::print(stderr, "debunch serve: line {}: {}\n", line.name, e.what());
    return {unavailable(), false};
  }
  line.last[static_cast<std::size_t>(d.bus)] = d;
  line.last_event[static_cast<std::size_t>(d.bus)] = line.events.size();
  line.by_id.emplace(ev.event_id, line.events.size());
  line.events.push_back(std::move(ev));
  ++line.decisions;
  return {{200, line.events.back().decision, "application/json"}, false};
}

Reply Service::get_state(std::string_view name, std::string_view authorization) {
  if (config_.private_reads && !authorized(authorization)) return unauthorized();
  Line* line = find(name);
  if (line == nullptr) return unknown_line(name);
  const std::lock_guard lock(line->mutex);
  const Scenario& s = line->scenario;
  json j;
  j["line"] = line->name;
  j["scenario"] = s.name;
  j["controller"] = line->controller->name();
  j["headway"] = s.headway;
  j["stations"] = line->schedule.stations();
  j["visits_per_bus"] = line->schedule.visits_per_bus();
  j["events"] = line->events.size();
  if (line->day) j["service_date"] = line->day->date;  // of the GTFS-realtime timestamps
  json buses = json::array();
  for (int i = 0; i < s.buses; ++i) {
    const auto& d = line->last[static_cast<std::size_t>(i)];
    json b;
    b["bus"] = i;
    if (const std::string& v = line->vehicle_of_bus[static_cast<std::size_t>(i)]; !v.empty()) b["vehicle"] = v;
    if (d) {
      b["visit"] = d->visit;
      b["station"] = d->station;
      b["time"] = d->time;
      b["final"] = d->final;
      b["headway"] = d->headway;
      b["headway_deviation"] = d->headway_deviation;
      b["schedule_deviation"] = d->schedule_deviation;
      b["weighted_headway_deviation"] = d->weighted_headway_deviation;
      b["hold"] = d->u.hold;
      b["signal"] = d->u.signal;
      b["cruise"] = d->u.cruise;
      b["depart_at"] = d->depart_at;
    } else {
      b["visit"] = nullptr;
    }
    buses.push_back(std::move(b));
  }
  j["buses"] = std::move(buses);
  return json_reply(200, j);
}

Reply Service::get_events(std::string_view name, std::string_view since, std::string_view authorization) {
  if (config_.private_reads && !authorized(authorization)) return unauthorized();
  Line* line = find(name);
  if (line == nullptr) return unknown_line(name);
  long long from = 0;
  const std::string shown(since.substr(0, 32));
  if (!since.empty()) {
    const auto [ptr, ec] = std::from_chars(since.data(), since.data() + since.size(), from);
    if (ec != std::errc() || ptr != since.data() + since.size() || from < 0) {
      return error(400, "since", "\"since\" must be an event number >= 0, not \"" + shown +
                                     (since.size() > shown.size() ? "..." : "") + "\"");
    }
  }
  const std::lock_guard lock(line->mutex);
  const auto total = static_cast<long long>(line->events.size());
  // At most the number of events stored: `next` of a reply is never past it, and from + a
  // page cannot overflow.
  if (from > total) {
    return error(400, "since", "\"since\" " + shown + " is past the line's last event (" + std::to_string(total) +
                                   " stored); give a \"next\" this service returned");
  }
  const long long end = std::min(total, from + kEventsPage);
  std::string body = "{\"line\":" + json(line->name).dump() + ",\"events\":[";
  for (long long k = from; k < end; ++k) {
    if (k > from) body += ',';
    body += line->events[static_cast<std::size_t>(k)].decision;
  }
  body += "],\"next\":" + std::to_string(std::max(from, end)) + ",\"more\":" + (end < total ? "true" : "false") + "}";
  return {200, body, "application/json"};
}

Reply Service::get_lines(std::string_view authorization) {
  if (config_.private_reads && !authorized(authorization)) return unauthorized();
  json lines = json::array();
  for (const auto& l : lines_) {
    json j;
    j["line"] = l->name;
    j["scenario"] = l->scenario.name;
    j["buses"] = l->scenario.buses;
    j["stations"] = l->schedule.stations();
    j["headway"] = l->scenario.headway;
    j["controller"] = l->controller->name();
    j["gtfs_rt"] = !l->stations_of_stop.empty();  // has stop ids: POST .../gtfs-rt works
    lines.push_back(std::move(j));
  }
  json j;
  j["lines"] = std::move(lines);
  return json_reply(200, j);
}

Reply Service::healthz() const {
  json reasons = json::array();
  if (write_failed_.load()) {
    reasons.push_back("a database write failed since the start: writes are refused until a restart");
  }
  if (store_) {
    if (const std::string p = store_->file_problem(); !p.empty()) reasons.push_back(p);
  } else {
    reasons.push_back("no database");
  }
  json j;
  j["status"] = reasons.empty() ? "ok" : "unavailable";
  if (!reasons.empty()) j["reasons"] = std::move(reasons);
  j["lines"] = lines_.size();
  j["uptime_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  return json_reply(j.contains("reasons") ? 503 : 200, j);
}

void Service::record_request(const std::string& route, int status, double seconds) {
  const std::lock_guard lock(metrics_mutex_);
  ++requests_[{route, status}];
  std::size_t b = 0;
  while (b < kBucketCount && seconds > kBuckets[b]) ++b;
  ++latency_buckets_[b];
  latency_sum_ += seconds;
  ++latency_count_;
}

Reply Service::metrics() const {
  std::string out;
  out += "# HELP debunch_requests_total HTTP requests by route and status.\n";
  out += "# TYPE debunch_requests_total counter\n";
  {
    const std::lock_guard lock(metrics_mutex_);
    for (const auto& [key, n] : requests_) {
      out += fmt::format("debunch_requests_total{{route=\"{}\",code=\"{}\"}} {}\n", key.first, key.second, n);
    }
    out += "# HELP debunch_request_duration_seconds Time to answer a request.\n";
    out += "# TYPE debunch_request_duration_seconds histogram\n";
    long long cumulative = 0;
    for (std::size_t b = 0; b < kBucketCount; ++b) {
      cumulative += latency_buckets_[b];
      out += fmt::format("debunch_request_duration_seconds_bucket{{le=\"{}\"}} {}\n", kBuckets[b], cumulative);
    }
    cumulative += latency_buckets_[kBucketCount];
    out += fmt::format("debunch_request_duration_seconds_bucket{{le=\"+Inf\"}} {}\n", cumulative);
    out += fmt::format("debunch_request_duration_seconds_sum {}\n", latency_sum_);
    out += fmt::format("debunch_request_duration_seconds_count {}\n", latency_count_);
  }
  out += "# HELP debunch_decisions_total Decisions made by this process, by line.\n";
  out += "# TYPE debunch_decisions_total counter\n";
  for (const auto& l : lines_) out += fmt::format("debunch_decisions_total{{line=\"{}\"}} {}\n", l->name, l->decisions.load());
  return {200, out, "text/plain; version=0.0.4"};
}

// --- GTFS-realtime in (README "GTFS-realtime in") -----------------------------------------

namespace {
constexpr std::size_t kMaxFeedId = 48;          // vehicle and stop ids in an event id (<= 128)
constexpr auto kMaxServiceDay = static_cast<long long>(kMaxArrivalTime);  // from here on: not the line's day
constexpr unsigned long long kMaxTimestamp = 253402300799ULL;  // 9999-12-31T23:59:59Z

// The media types a binary protocol buffer is sent with; parameters (";...") ignored.
bool protobuf_media_type(std::string_view content_type) {
  std::string t(content_type.substr(0, content_type.find(';')));
  while (!t.empty() && (t.back() == ' ' || t.back() == '\t')) t.pop_back();
  std::size_t b = 0;
  while (b < t.size() && (t[b] == ' ' || t[b] == '\t')) ++b;
  t = t.substr(b);
  std::transform(t.begin(), t.end(), t.begin(), [](char ch) { return static_cast<char>(std::tolower(static_cast<unsigned char>(ch))); });
  return t == "application/x-protobuf" || t == "application/octet-stream" || t == "application/protobuf" ||
         t == "application/vnd.google.protobuf";
}

// The service day a POSIX time falls in: its local calendar date, and t = 0 of the line on
// it, the POSIX time of that date's noon minus 12 h (GTFS's day start, right across a DST
// change) plus the line's clock origin. Nullopt when the C library cannot say.
std::optional<ServiceDay> service_day_of(long long ts, int clock_origin) {
  const auto t = static_cast<std::time_t>(ts);
  std::tm local{};
  if (localtime_r(&t, &local) == nullptr) return std::nullopt;
  std::tm noon{};
  noon.tm_year = local.tm_year;
  noon.tm_mon = local.tm_mon;
  noon.tm_mday = local.tm_mday;
  noon.tm_hour = 12;
  noon.tm_isdst = -1;
  const std::time_t n = std::mktime(&noon);
  if (n == static_cast<std::time_t>(-1)) return std::nullopt;
  ServiceDay d;
  d.date = fmt::format("{:04d}{:02d}{:02d}", local.tm_year + 1900, local.tm_mon + 1, local.tm_mday);
  d.origin = static_cast<long long>(n) - 43200 + clock_origin;
  return d;
}

const char* status_name(int status) {
  switch (status) {
    case 0: return "INCOMING_AT";
    case 1: return "STOPPED_AT";
    case 2: return "IN_TRANSIT_TO";
    default: return "unknown";
  }
}

std::string clock_text(int s) { return fmt::format("{:02d}:{:02d}:{:02d}", s / 3600, s / 60 % 60, s % 60); }
}  // namespace

Reply Service::post_gtfs_rt(std::string_view name, std::string_view body, std::string_view content_type,
                            std::string_view authorization) {
  if (!authorized(authorization)) return unauthorized();
  Line* line = find(name);
  if (line == nullptr) return unknown_line(name);
  if (body.size() > kMaxFeedBody) {
    return error(413, "body", "the FeedMessage is larger than " + std::to_string(kMaxFeedBody) + " bytes");
  }
  if (!protobuf_media_type(content_type)) {
    return error(415, "Content-Type",
                 "a GTFS-realtime FeedMessage is sent as Content-Type application/x-protobuf or "
                 "application/octet-stream, not \"" + std::string(content_type) + "\"");
  }
  if (line->stations_of_stop.empty()) {
    return error(400, "line", "line " + line->name + "'s scenario has no [stations].id: GTFS-realtime stop ids need "
                              "a scenario imported from the line's GTFS feed (debunch import-gtfs)");
  }
  Feed feed;
  try {
    feed = decode_feed(body);
  } catch (const ArrivalRefused& e) {
    return error(400, e.field(), e.what());
  }

  // Each entity's entry; the arrivals among them are decided in time order.
  const std::size_t n = feed.entities.size();
  std::vector<json> entries(n);
  struct Candidate {
    std::size_t index;
    std::string vehicle;
    unsigned long long timestamp;
  };
  std::vector<Candidate> arrivals;
  arrivals.reserve(n);
  long long skipped = 0;
  const auto skip = [&](std::size_t k, const std::string& reason) {
    entries[k]["result"] = "skipped";
    entries[k]["reason"] = reason;
    ++skipped;
  };
  for (std::size_t k = 0; k < n; ++k) {
    const FeedVehicle& v = feed.entities[k];
    json& e = entries[k];
    e["entity"] = v.entity_id;
    const std::string& vehicle = v.vehicle_id.empty() ? v.vehicle_label : v.vehicle_id;
    if (!vehicle.empty()) e["vehicle"] = vehicle;
    if (v.stop_id) e["stop_id"] = *v.stop_id;
    if (v.timestamp) e["timestamp"] = *v.timestamp;
    if (v.deleted) {
      skip(k, "is_deleted");
    } else if (!v.has_vehicle) {
      skip(k, v.has_trip_update ? "a TripUpdate: this endpoint reads VehiclePositions" : "no VehiclePosition");
    } else if (v.current_status != kStoppedAt) {
      skip(k, std::string("current_status ") + status_name(v.current_status) + ", not STOPPED_AT");
    } else if (!v.stop_id || v.stop_id->empty()) {
      skip(k, "no stop_id");
    } else if (!v.timestamp) {
      skip(k, "no timestamp (the time the position was measured)");
    } else if (*v.timestamp > kMaxTimestamp) {
      skip(k, "timestamp " + std::to_string(*v.timestamp) + " is not a POSIX time in seconds");
    } else if (vehicle.empty()) {
      skip(k, "no vehicle id or label");
    } else if (vehicle.size() > kMaxFeedId || v.stop_id->size() > kMaxFeedId) {
      skip(k, "vehicle id and stop_id may have at most " + std::to_string(kMaxFeedId) + " bytes each");
    } else if (!valid_utf8(vehicle) || !valid_utf8(*v.stop_id)) {
      skip(k, "vehicle id or stop_id is not UTF-8");
    } else if (!control_free(vehicle) || !control_free(*v.stop_id)) {
      skip(k, "vehicle id or stop_id holds a control character (U+0000 ... U+001F, U+007F ... U+009F)");
    } else if (!line->route.empty() && !v.route_id.empty() && v.route_id != line->route) {
      skip(k, "a trip of route " + v.route_id + ", not of the line's route " + line->route);
    } else if (line->stations_of_stop.find(*v.stop_id) == line->stations_of_stop.end()) {
      skip(k, "stop_id " + *v.stop_id + " is not a station of line " + line->name + " ([stations].id)");
    } else {
      arrivals.push_back({k, vehicle, *v.timestamp});
    }
  }
  std::stable_sort(arrivals.begin(), arrivals.end(),
                   [](const Candidate& a, const Candidate& b) { return a.timestamp < b.timestamp; });

  long long decided = 0, retries = 0, dwelling = 0, refused = 0;
  const std::lock_guard lock(line->mutex);
  const Scenario& sc = line->scenario;
  const int stations = line->schedule.stations();
  for (const Candidate& c : arrivals) {
    json& e = entries[c.index];
    const std::string& stop = *feed.entities[c.index].stop_id;
    // The same position in the next poll is a retry (looked up before any other check).
    const std::string event_id = "gtfs-rt:" + c.vehicle + ":" + stop + ":" + std::to_string(c.timestamp);
    if (const auto it = line->by_id.find(event_id); it != line->by_id.end()) {
      e["result"] = "retry";
      e["decision"] = json::parse(line->events[it->second].decision);
      ++retries;
      continue;
    }
    const std::vector<int>& at = line->stations_of_stop.find(stop)->second;
    const auto has = [&at](int j) { return std::find(at.begin(), at.end(), j) != at.end(); };
    // Vehicle -> bus: bound at its first arrival at the terminal, in the order they come.
    int bus = -1;
    std::optional<VehicleBinding> binding;
    if (const auto it = line->bus_of_vehicle.find(c.vehicle); it != line->bus_of_vehicle.end()) {
      bus = it->second;
    } else if (!has(0)) {
      skip(c.index, "vehicle " + c.vehicle + " is not on the line yet: a vehicle joins it at its first arrival at "
                    "the terminal, station 0 (stop_id " + sc.labels.id[0] + ")");
      continue;
    } else if (line->vehicles_bound >= sc.buses) {
      skip(c.index, "all " + std::to_string(sc.buses) + " buses of the line are bound to vehicles already");
      continue;
    } else {
      bus = line->vehicles_bound;
      binding = VehicleBinding{c.vehicle, bus};
    }
    const auto b = static_cast<std::size_t>(bus);
    // Still at the stop of its last arrival (a later report of the same stop): that arrival.
    if (const auto& last = line->last[b]; last && has(last->station)) {
      e["result"] = "dwelling";
      e["bus"] = bus;
      e["reason"] = "bus " + std::to_string(bus) + " arrived at this stop already (visit " +
                    std::to_string(last->visit) + "): its arrival is the first STOPPED_AT report";
      e["decision"] = json::parse(line->events[*line->last_event[b]].decision);
      ++dwelling;
      continue;
    }
    // The station: the bus's next one when the stop is served twice on the loop.
    const int next = line->last[b] ? (line->last[b]->visit + 1) % stations : 0;
    const int station = has(next) ? next : at.front();
    // Time of the service day (its start fixed by the line's first GTFS-realtime arrival).
    std::optional<ServiceDay> day = line->day;
    const bool new_day = !day;
    if (new_day) day = service_day_of(static_cast<long long>(c.timestamp), line->clock_origin);
    if (!day) {
      skip(c.index, "timestamp " + std::to_string(c.timestamp) + " has no local date in time zone " + timezone_);
      continue;
    }
    const long long t = static_cast<long long>(c.timestamp) - day->origin;
    if (t < 0 || t >= kMaxServiceDay) {
      skip(c.index, "timestamp " + std::to_string(c.timestamp) + " is " + std::to_string(t) +
                        " s from the line's t = 0 (" + day->date + " " + clock_text(line->clock_origin) + " " +
                        timezone_ + "): outside its service day");
      continue;
    }
    ArrivalEvent ev;
    ev.bus = bus;
    ev.station = station;
    ev.time = static_cast<double>(t);
    const Accepted a = accept(*line, event_id, ev, binding ? &*binding : nullptr, new_day ? &*day : nullptr);
    e["bus"] = bus;
    if (a.reply.status != 200) {
      const json err = json::parse(a.reply.body);
      e["result"] = "refused";
      e["status"] = a.reply.status;
      if (err.contains("field")) e["field"] = err["field"];
      e["reason"] = err.value("error", "");
      ++refused;
      continue;
    }
    e["result"] = a.retry ? "retry" : "decision";
    e["decision"] = json::parse(a.reply.body);
    ++(a.retry ? retries : decided);
    if (binding) {
      line->bus_of_vehicle[binding->vehicle] = bus;
      line->vehicle_of_bus[b] = binding->vehicle;
      ++line->vehicles_bound;
    }
    if (new_day) line->day = day;
  }
  json j;
  j["line"] = line->name;
  j["gtfs_realtime_version"] = feed.version;
  if (feed.timestamp) j["timestamp"] = *feed.timestamp;
  j["entities"] = n;
  j["decisions"] = decided;
  j["retries"] = retries;
  j["dwelling"] = dwelling;
  j["refused"] = refused;
  j["skipped"] = skipped;
  if (line->day) {
    j["service_date"] = line->day->date;
    j["origin"] = line->day->origin;
  }
  j["results"] = std::move(entries);
  return json_reply(200, j);
}

}  // namespace debunch
