// The durable state of `debunch serve` (issue 15): every accepted arrival in SQLite (WAL,
// synchronous = FULL), committed before its reply is sent. A restart on the same file
// replays the events through the line's controller and so resumes its state.
#pragma once

#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace debunch {

struct StoredEvent {
  long long seq = 0;  // 1, 2, ... within the line
  std::string event_id;
  int bus = 0;
  int visit = 0;
  double time = 0.0;
  std::optional<double> dwell;  // as received (absent: the planned dwell)
  std::string decision;         // the reply, JSON
};

class Store {
 public:
  // Opens (creating) the database; throws debunch::Error naming the file on failure.
  // `durable` = false skips the fsync of each commit (synchronous = OFF): for fuzzing only.
  explicit Store(const std::filesystem::path& file, bool durable = true);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // The line's identity (scenario hash and controller): recorded the first time, and
  // afterwards must match, so a database is never resumed with another line.
  void check_line(const std::string& line, const std::string& scenario_hash, const std::string& controller);
  // The line's events in order.
  std::vector<StoredEvent> events(const std::string& line);
  // Appends one event in its own transaction (durable when this returns).
  void append(const std::string& line, const StoredEvent& event);

 private:
  void exec(const char* sql);
  [[noreturn]] void fail(const std::string& what) const;

  std::filesystem::path file_;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
  std::mutex mutex_;
};

}  // namespace debunch
