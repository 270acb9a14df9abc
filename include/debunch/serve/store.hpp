// The durable state of `debunch serve`: every accepted arrival in SQLite (WAL,
// synchronous = FULL), committed before its reply is sent. A restart on the same file
// replays the events through the line's controller and so resumes its state.
#pragma once

#include <condition_variable>
#include <filesystem>
#include <utility>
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

// GTFS-realtime state of a line: the vehicle bound to a bus at its first arrival, and the
// service day fixed by the line's first GTFS-realtime arrival (its local date and the
// POSIX time of the line's t = 0).
struct VehicleBinding {
  std::string vehicle;
  int bus = 0;
};
struct ServiceDay {
  std::string date;     // YYYYMMDD, local
  long long origin = 0;  // POSIX s of t = 0
};

class Store {
 public:
  // Opens (creating, mode 0600) the database; throws debunch::Error naming the file on
  // failure, and then leaves no file it created behind. A file that is read-only (by its
  // mode, or to SQLite) is refused. `durable` = false skips the fsync of each commit
  // (synchronous = OFF): for fuzzing only.
  explicit Store(const std::filesystem::path& file, bool durable = true);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // The line's identity (scenario hash and controller): recorded the first time, and
  // afterwards must match, so a database is never resumed with another line.
  void check_line(const std::string& line, const std::string& scenario_hash, const std::string& controller);
  // The line's events in order.
  std::vector<StoredEvent> events(const std::string& line);
  // Appends one event; durable when this returns. Threads appending at the same time
  // share one transaction (group commit: one fsync for all of them), so the rate is not
  // bounded by the disk's fsyncs per second.
  // `vehicle` and `day`, when given, are stored in the same transaction.
  void append(const std::string& line, const StoredEvent& event, const VehicleBinding* vehicle = nullptr,
              const ServiceDay* day = nullptr);
  std::vector<VehicleBinding> vehicles(const std::string& line);
  std::optional<ServiceDay> service_day(const std::string& line);

  // True when this Store created the database file (it did not exist before).
  bool created() const { return created_; }
  // Why the database file is not the one opened (deleted, or replaced by another file: the
  // path's inode changed), else empty. Every commit checks it first and fails if not empty.
  std::string file_problem() const;
  // Removes a database file and its -wal, -shm and -journal files (errors ignored).
  static void remove_files(const std::filesystem::path& file);

 private:
  void open(bool durable);
  struct Pending {
    std::string line;
    const StoredEvent* event;
    const VehicleBinding* vehicle;
    const ServiceDay* day;
  };
  void exec(const char* sql);
  [[noreturn]] void fail(const std::string& what) const;
  void commit(const std::vector<Pending>& batch);  // throws debunch::Error

  std::filesystem::path file_;
  bool created_ = false;
  unsigned long long dev_ = 0, ino_ = 0;  // the file opened (stat)
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
  sqlite3_stmt* insert_vehicle_ = nullptr;
  sqlite3_stmt* insert_day_ = nullptr;
  std::mutex mutex_;
  std::condition_variable done_;
  std::vector<Pending> pending_;
  bool committing_ = false;
  unsigned long long enqueued_ = 0, committed_ = 0;
  struct Failure {
    unsigned long long first, last;  // the tickets of a batch whose commit failed
    std::string message;
  };
  std::vector<Failure> failed_;
};

}  // namespace debunch
