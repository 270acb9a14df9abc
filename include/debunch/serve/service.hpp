// `debunch serve` without the network: the requests of the HTTP API as plain
// calls, so the rules (auth, validation, idempotency, durability) are tested and fuzzed
// without sockets. http.hpp puts it behind cpp-httplib.
//
// POST /v1/lines/{line}/arrivals: {"event_id", "bus", "visit" or "station", "time",
// "dwell"} -> the decision (LiveDecision as JSON). The event is in the database before the
// reply; a retried event_id returns the stored decision (looked up before any check of the
// line's state) when its arrival is the stored one, else it is 409; an arrival that
// contradicts the line's state (stale, seen, out of order) is 409. The limits of the
// fields: docs/model.md, "Limits of debunch serve".
//
// POST /v1/lines/{line}/gtfs-rt: a binary GTFS-realtime FeedMessage; each VehiclePosition
// STOPPED_AT a stop of the line becomes an arrival through the same path (README
// "GTFS-realtime in" has the mapping rules).
#pragma once

#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "debunch/control/controllers.hpp"
#include "debunch/sim/live_corridor.hpp"
#include "debunch/serve/store.hpp"

namespace debunch {

inline constexpr std::size_t kMaxRequestBody = 64 * 1024;  // larger bodies: 413

// Limits of an arrival (docs/model.md, "Limits of debunch serve"); outside them: 400
// naming the field. `time` is in [0, kMaxArrivalTime) s of the service day and at most
// kMaxLateness after the visit's scheduled arrival; `dwell` is in [0, kMaxDwell] s.
inline constexpr double kMaxArrivalTime = 2 * 86400.0;
inline constexpr double kMaxLateness = 3 * 3600.0;
inline constexpr double kMaxDwell = 3600.0;
// A line name (the {line} of the URLs): 1 to kMaxLineName of A-Z, a-z, 0-9, '_', '-'.
inline constexpr std::size_t kMaxLineName = 64;
bool valid_line_name(std::string_view name);

struct LineSpec {
  std::string name;      // the {line} of the URLs
  std::string scenario;  // built-in name or TOML file
};

struct ServeConfig {
  std::vector<LineSpec> lines;
  std::string controller = "none";
  ControllerOptions controller_options;
  int downstream = 5;
  std::filesystem::path db;
  std::string token;           // bearer token for writes (non-empty)
  bool private_reads = false;  // reads need the token too
  bool durable = true;         // fsync each event (false only for fuzzing)
  // GTFS-realtime: the agency's IANA time zone (empty: the lines' [source].timezone, else
  // UTC) and the local clock time of a line's t = 0, s after midnight (absent: the
  // scenario's [source].from, else 0). The time zone is set for the whole process.
  std::string timezone;
  std::optional<int> clock_origin;
};

struct Reply {
  int status = 200;
  std::string body;
  std::string content_type = "application/json";
};

// The token in a token file: its content with trailing newlines (\n, \r\n) stripped;
// refused when empty or holding other control characters or spaces.
std::string read_token_file(const std::filesystem::path& file);

// Constant-time equality (the time depends on the lengths only).
bool constant_time_equal(std::string_view a, std::string_view b);

class Service {
 public:
  // Loads the scenarios, opens the database and replays each line's stored events (so a
  // restart resumes the state); throws debunch::Error naming what is wrong.
  explicit Service(const ServeConfig& config);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  Reply post_arrival(std::string_view name, std::string_view body, std::string_view authorization);
  // A FeedMessage (Content-Type application/x-protobuf or application/octet-stream): one
  // entry per entity in the reply, each a decision, a retry, or the reason it was skipped.
  Reply post_gtfs_rt(std::string_view name, std::string_view body, std::string_view content_type,
                     std::string_view authorization);
  Reply get_state(std::string_view name, std::string_view authorization);
  Reply get_events(std::string_view name, std::string_view since, std::string_view authorization);
  Reply get_lines(std::string_view authorization);
  // 200 {"status": "ok"}, or 503 {"status": "unavailable", "reasons": [...]}: a database
  // write failed since the start, or the database file was deleted or replaced.
  Reply healthz() const;
  // Prometheus text format: requests by route and status, latency histogram, decisions by
  // line.
  Reply metrics() const;
  // Counts a request for /metrics (the HTTP layer calls it for every request).
  void record_request(const std::string& route, int status, double seconds);

  static Reply error(int status, const std::string& field, const std::string& message);

  // When this Service created its database file: closes and removes it (with its -wal and
  // -shm files) and returns true; the Service takes no more events. For a start that fails
  // after the Service is built (e.g. the port is in use). Else does nothing.
  bool abandon_new_database();

 private:
  struct Line;
  struct Accepted {
    Reply reply;
    bool retry = false;  // the event_id was known: the stored decision
  };
  Line* find(std::string_view name);
  // The one path of an arrival (line mutex held): a retried event_id gets its stored
  // decision, else the corridor decides and the event is stored before the reply.
  Accepted accept(Line& line, const std::string& event_id, const ArrivalEvent& event,
                  const VehicleBinding* vehicle = nullptr, const ServiceDay* day = nullptr);
  bool authorized(std::string_view authorization) const;

  ServeConfig config_;
  std::unique_ptr<Store> store_;
  std::vector<std::unique_ptr<Line>> lines_;
  std::chrono::steady_clock::time_point started_;
  std::string timezone_;  // of the GTFS-realtime timestamps
  std::atomic<bool> write_failed_{false};  // a database write failed since the start

  mutable std::mutex metrics_mutex_;
  std::map<std::pair<std::string, int>, long long> requests_;
  std::vector<long long> latency_buckets_;  // cumulative at the end only
  double latency_sum_ = 0.0;
  long long latency_count_ = 0;
};

}  // namespace debunch
