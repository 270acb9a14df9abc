#include "debunch/serve/service.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "../strict_json.hpp"
#include "debunch/error.hpp"
#include "debunch/scenario_io.hpp"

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
  if (id.is_string()) {
    out.event_id = id.get<std::string>();
  } else if (id.is_number_integer()) {
    out.event_id = id.dump();
  } else {
    throw ArrivalRefused("event_id", "\"event_id\" must be a string or an integer, not " + id.dump(), false);
  }
  if (out.event_id.empty() || out.event_id.size() > kMaxEventId) {
    throw ArrivalRefused("event_id", "\"event_id\" must have 1 to " + std::to_string(kMaxEventId) + " characters",
                         false);
  }
  for (const char* key : {"bus", "time"}) {
    if (!j.contains(key)) throw ArrivalRefused(key, std::string("\"") + key + "\" is missing", false);
  }
  constexpr long long kInt = std::numeric_limits<int>::max();
  out.event.bus = integer_field(j, "bus", 0, kInt);
  if (j.contains("visit")) out.event.visit = integer_field(j, "visit", 0, kInt);
  if (j.contains("station")) out.event.station = integer_field(j, "station", 0, kInt);
  out.event.time = number_field(j, "time");
  if (j.contains("dwell") && !j["dwell"].is_null()) out.event.dwell = number_field(j, "dwell");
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
  std::atomic<long long> decisions{0};                    // made by this process
  bool broken = false;  // a database write failed: the memory is ahead of the file

  Line(std::string n, Scenario s, std::unique_ptr<Controller> c, const SimulationOptions& base)
      : name(std::move(n)),
        scenario(std::move(s)),
        schedule(scenario),
        controller(std::move(c)),
        corridor(schedule, *controller, base),
        last(static_cast<std::size_t>(scenario.buses)) {}
};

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
    if (spec.name.empty() ||
        !std::all_of(spec.name.begin(), spec.name.end(), [](char ch) {
          return std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '_' || ch == '.';
        })) {
      throw Error("--line " + spec.name + ": a line name is letters, digits, '-', '_' or '.'");
    }
    for (const auto& l : lines_) {
      if (l->name == spec.name) throw Error("--line " + spec.name + " is given twice");
    }
    Scenario scenario = load_scenario(spec.scenario);
    hashes.push_back(scenario_hash(scenario));
    lines_.push_back(std::make_unique<Line>(spec.name, std::move(scenario), named.make(), base));
  }
  store_ = std::make_unique<Store>(config.db, config.durable);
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
      line.by_id.emplace(e.event_id, line.events.size());
      line.events.push_back(std::move(e));
    }
  }
}

Service::~Service() = default;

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
Reply unknown_line(std::string_view name) {
  return Service::error(404, "line", "unknown line \"" + std::string(name) + "\"");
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
  // A retry gets the stored decision, whatever the state is now (issue 15).
  if (const auto it = line->by_id.find(a.event_id); it != line->by_id.end()) {
    return {200, line->events[it->second].decision, "application/json"};
  }
  if (line->broken) return error(503, "", "a database write failed earlier; restart the service");
  LiveDecision d;
  try {
    d = line->corridor.arrive(a.event);
  } catch (const ArrivalRefused& e) {
    return error(e.conflict() ? 409 : 400, e.field(), e.what());
  }
  StoredEvent ev;
  ev.seq = static_cast<long long>(line->events.size()) + 1;
  ev.event_id = a.event_id;
  ev.bus = d.bus;
  ev.visit = d.visit;
  ev.time = d.time;
  ev.dwell = a.event.dwell;
  ev.decision = decision_json(line->name, a.event_id, ev.seq, d);
  try {
    store_->append(line->name, ev);  // durable before the reply (issue 15)
  } catch (const Error& e) {
    line->broken = true;
    return error(503, "", e.what());
  }
  line->last[static_cast<std::size_t>(d.bus)] = d;
  line->by_id.emplace(ev.event_id, line->events.size());
  line->events.push_back(std::move(ev));
  ++line->decisions;
  return {200, line->events.back().decision, "application/json"};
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
  json buses = json::array();
  for (int i = 0; i < s.buses; ++i) {
    const auto& d = line->last[static_cast<std::size_t>(i)];
    json b;
    b["bus"] = i;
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
  if (!since.empty()) {
    const auto [ptr, ec] = std::from_chars(since.data(), since.data() + since.size(), from);
    if (ec != std::errc() || ptr != since.data() + since.size() || from < 0) {
      return error(400, "since", "\"since\" must be an event number >= 0, not \"" + std::string(since) + "\"");
    }
  }
  const std::lock_guard lock(line->mutex);
  const auto total = static_cast<long long>(line->events.size());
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
    lines.push_back(std::move(j));
  }
  json j;
  j["lines"] = std::move(lines);
  return json_reply(200, j);
}

Reply Service::healthz() const {
  json j;
  j["status"] = "ok";
  j["lines"] = lines_.size();
  j["uptime_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  return json_reply(200, j);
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

}  // namespace debunch
