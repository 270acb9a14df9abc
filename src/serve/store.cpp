#include "debunch/serve/store.hpp"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "debunch/common/error.hpp"

namespace debunch {

namespace {
// Finalizes a statement when it goes out of scope.
struct Statement {
  sqlite3_stmt* s = nullptr;
  ~Statement() { sqlite3_finalize(s); }
};

std::string fmt_mode(mode_t m) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(m & 07777));
  return buf;
}

// A text column by its byte length: the text may hold any byte, NUL included.
std::string column_string(sqlite3_stmt* s, int column) {
  const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s, column));
  const int n = sqlite3_column_bytes(s, column);  // after sqlite3_column_text: of the UTF-8 text
  return p == nullptr ? std::string() : std::string(p, static_cast<std::size_t>(n));
}
}  // namespace

void Store::remove_files(const std::filesystem::path& file) {
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    std::filesystem::remove(file.string() + suffix, ec);
  }
}

std::string Store::file_problem() const {
  struct stat st{};
  if (::stat(file_.c_str(), &st) != 0) {
    return errno == ENOENT ? "the database file " + file_.string() + " was deleted while the service ran"
                           : "cannot stat the database file " + file_.string() + ": " + std::strerror(errno);
  }
  if (st.st_dev != dev_ || st.st_ino != ino_) {
    return "the database file " + file_.string() + " was replaced by another file while the service ran";
  }
  return {};
}

void Store::fail(const std::string& what) const {
  throw Error(file_.string() + ": database: " + what + ": " + sqlite3_errmsg(db_));
}

void Store::exec(const char* sql) {
  if (sqlite3_exec(db_, sql, nullptr, nullptr, nullptr) != SQLITE_OK) fail(sql);
}

Store::Store(const std::filesystem::path& file, bool durable) : file_(file) {
  // A new database is created here, 0600 (owner only): SQLite gives its -wal and -shm
  // files the database file's permissions.
  const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd >= 0) {
    created_ = true;
    ::close(fd);
  } else if (errno != EEXIST) {
    throw Error(file.string() + ": cannot create the database: " + std::strerror(errno));
  }
  try {
    open(durable);
  } catch (...) {
    if (created_) remove_files(file_);  // a failed start leaves nothing behind
    throw;
  }
}

void Store::open(bool durable) {
  const std::filesystem::path& file = file_;
  // Refused before SQLite opens it (which would fall back to reading it only, and fail at
  // the first write): a file marked read-only, even for a user (root) who could write it.
  struct stat st{};
  if (::stat(file.c_str(), &st) != 0) {
    throw Error(file.string() + ": cannot open the database: " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) throw Error(file.string() + ": the database is not a regular file");
  if ((st.st_mode & (S_IWUSR | S_IWGRP | S_IWOTH)) == 0) {
    throw Error(file.string() + ": the database file is read-only (mode " +
                fmt_mode(st.st_mode) + "); serve needs to write it (chmod u+w, or another --db)");
  }
  dev_ = st.st_dev;
  ino_ = st.st_ino;
  if (sqlite3_open_v2(file.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_FULLMUTEX, nullptr) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(file.string() + ": cannot open the database: " + msg);
  }
  try {
    if (sqlite3_db_readonly(db_, "main") == 1) {
      throw Error(file.string() + ": the database can only be read (file or directory permissions, or a "
                  "read-only file system); serve needs to write it");
    }
    sqlite3_busy_timeout(db_, 5000);
    // WAL with synchronous = FULL: a committed event survives a crash of the process or
    // of the machine (nothing acknowledged is lost).
    exec("PRAGMA journal_mode=WAL");
    exec(durable ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=OFF");
    exec("CREATE TABLE IF NOT EXISTS lines (line TEXT PRIMARY KEY, scenario_hash TEXT NOT NULL, "
         "controller TEXT NOT NULL)");
    exec("CREATE TABLE IF NOT EXISTS events (line TEXT NOT NULL, seq INTEGER NOT NULL, event_id TEXT NOT NULL, "
         "bus INTEGER NOT NULL, visit INTEGER NOT NULL, time REAL NOT NULL, dwell REAL, decision TEXT NOT NULL, "
         "PRIMARY KEY (line, seq), UNIQUE (line, event_id))");
    // GTFS-realtime: vehicle -> bus, and the line's service day (README "GTFS-realtime in").
    exec("CREATE TABLE IF NOT EXISTS gtfs_rt_vehicles (line TEXT NOT NULL, vehicle TEXT NOT NULL, "
         "bus INTEGER NOT NULL, PRIMARY KEY (line, vehicle), UNIQUE (line, bus))");
    exec("CREATE TABLE IF NOT EXISTS gtfs_rt_days (line TEXT PRIMARY KEY, service_date TEXT NOT NULL, "
         "origin INTEGER NOT NULL)");
    if (sqlite3_prepare_v2(db_, "INSERT INTO events VALUES (?, ?, ?, ?, ?, ?, ?, ?)", -1, &insert_, nullptr) !=
            SQLITE_OK ||
        sqlite3_prepare_v2(db_, "INSERT INTO gtfs_rt_vehicles VALUES (?, ?, ?)", -1, &insert_vehicle_, nullptr) !=
            SQLITE_OK ||
        sqlite3_prepare_v2(db_, "INSERT OR IGNORE INTO gtfs_rt_days VALUES (?, ?, ?)", -1, &insert_day_, nullptr) !=
            SQLITE_OK) {
      fail("prepare insert");
    }
  } catch (...) {
    sqlite3_finalize(insert_);
    sqlite3_finalize(insert_vehicle_);
    sqlite3_finalize(insert_day_);
    insert_ = insert_vehicle_ = insert_day_ = nullptr;
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

Store::~Store() {
  sqlite3_finalize(insert_);
  sqlite3_finalize(insert_vehicle_);
  sqlite3_finalize(insert_day_);
  sqlite3_close(db_);
}

void Store::check_line(const std::string& line, const std::string& scenario_hash, const std::string& controller) {
  const std::lock_guard lock(mutex_);
  Statement q;
  if (sqlite3_prepare_v2(db_, "SELECT scenario_hash, controller FROM lines WHERE line = ?", -1, &q.s, nullptr) !=
      SQLITE_OK) {
    fail("prepare");
  }
  sqlite3_bind_text(q.s, 1, line.c_str(), static_cast<int>(line.size()), SQLITE_TRANSIENT);
  const int rc = sqlite3_step(q.s);
  if (rc == SQLITE_ROW) {
    const std::string hash = column_string(q.s, 0);
    const std::string ctl = column_string(q.s, 1);
    if (hash != scenario_hash || ctl != controller) {
      throw Error(file_.string() + ": line " + line + " was served with controller " + ctl +
                  " on scenario hash " + hash + ", not " + controller + " on " + scenario_hash +
                  "; use another --db (or the same --line and --controller)");
    }
    return;
  }
  if (rc != SQLITE_DONE) fail("select line");
  Statement ins;
  if (sqlite3_prepare_v2(db_, "INSERT INTO lines VALUES (?, ?, ?)", -1, &ins.s, nullptr) != SQLITE_OK) {
    fail("prepare");
  }
  sqlite3_bind_text(ins.s, 1, line.c_str(), static_cast<int>(line.size()), SQLITE_TRANSIENT);
  sqlite3_bind_text(ins.s, 2, scenario_hash.c_str(), static_cast<int>(scenario_hash.size()), SQLITE_TRANSIENT);
  sqlite3_bind_text(ins.s, 3, controller.c_str(), static_cast<int>(controller.size()), SQLITE_TRANSIENT);
  if (sqlite3_step(ins.s) != SQLITE_DONE) fail("insert line");
}

std::vector<StoredEvent> Store::events(const std::string& line) {
  const std::lock_guard lock(mutex_);
  Statement q;
  if (sqlite3_prepare_v2(db_, "SELECT seq, event_id, bus, visit, time, dwell, decision FROM events "
                              "WHERE line = ? ORDER BY seq", -1, &q.s, nullptr) != SQLITE_OK) {
    fail("prepare");
  }
  sqlite3_bind_text(q.s, 1, line.c_str(), static_cast<int>(line.size()), SQLITE_TRANSIENT);
  std::vector<StoredEvent> out;
  int rc = 0;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW) {
    StoredEvent e;
    e.seq = sqlite3_column_int64(q.s, 0);
    e.event_id = column_string(q.s, 1);
    e.bus = sqlite3_column_int(q.s, 2);
    e.visit = sqlite3_column_int(q.s, 3);
    e.time = sqlite3_column_double(q.s, 4);
    if (sqlite3_column_type(q.s, 5) != SQLITE_NULL) e.dwell = sqlite3_column_double(q.s, 5);
    e.decision = column_string(q.s, 6);
    out.push_back(std::move(e));
  }
  if (rc != SQLITE_DONE) fail("read events");
  return out;
}

void Store::commit(const std::vector<Pending>& batch) {
  // Into the file that was opened, not into a deleted or replaced one (whose events a
  // restart would not see).
  if (const std::string problem = file_problem(); !problem.empty()) throw Error(problem);
  exec("BEGIN IMMEDIATE");
  try {
    for (const Pending& p : batch) {
      const StoredEvent& e = *p.event;
      sqlite3_reset(insert_);
      sqlite3_clear_bindings(insert_);
      sqlite3_bind_text(insert_, 1, p.line.c_str(), static_cast<int>(p.line.size()), SQLITE_TRANSIENT);
      sqlite3_bind_int64(insert_, 2, e.seq);
      sqlite3_bind_text(insert_, 3, e.event_id.c_str(), static_cast<int>(e.event_id.size()), SQLITE_TRANSIENT);
      sqlite3_bind_int(insert_, 4, e.bus);
      sqlite3_bind_int(insert_, 5, e.visit);
      sqlite3_bind_double(insert_, 6, e.time);
      if (e.dwell) sqlite3_bind_double(insert_, 7, *e.dwell);
      else sqlite3_bind_null(insert_, 7);
      sqlite3_bind_text(insert_, 8, e.decision.c_str(), static_cast<int>(e.decision.size()), SQLITE_TRANSIENT);
      if (sqlite3_step(insert_) != SQLITE_DONE) fail("store event " + e.event_id);
      if (p.vehicle != nullptr) {
        sqlite3_reset(insert_vehicle_);
        sqlite3_bind_text(insert_vehicle_, 1, p.line.c_str(), static_cast<int>(p.line.size()), SQLITE_TRANSIENT);
        sqlite3_bind_text(insert_vehicle_, 2, p.vehicle->vehicle.c_str(), static_cast<int>(p.vehicle->vehicle.size()),
                          SQLITE_TRANSIENT);
        sqlite3_bind_int(insert_vehicle_, 3, p.vehicle->bus);
        if (sqlite3_step(insert_vehicle_) != SQLITE_DONE) fail("store vehicle " + p.vehicle->vehicle);
      }
      if (p.day != nullptr) {
        sqlite3_reset(insert_day_);
        sqlite3_bind_text(insert_day_, 1, p.line.c_str(), static_cast<int>(p.line.size()), SQLITE_TRANSIENT);
        sqlite3_bind_text(insert_day_, 2, p.day->date.c_str(), static_cast<int>(p.day->date.size()), SQLITE_TRANSIENT);
        sqlite3_bind_int64(insert_day_, 3, p.day->origin);
        if (sqlite3_step(insert_day_) != SQLITE_DONE) fail("store service day");
      }
    }
    exec("COMMIT");  // synchronous = FULL: durable once COMMIT returns
  } catch (const Error&) {
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<VehicleBinding> Store::vehicles(const std::string& line) {
  const std::lock_guard lock(mutex_);
  Statement q;
  if (sqlite3_prepare_v2(db_, "SELECT vehicle, bus FROM gtfs_rt_vehicles WHERE line = ? ORDER BY bus", -1, &q.s,
                         nullptr) != SQLITE_OK) {
    fail("prepare");
  }
  sqlite3_bind_text(q.s, 1, line.c_str(), static_cast<int>(line.size()), SQLITE_TRANSIENT);
  std::vector<VehicleBinding> out;
  int rc = 0;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW) {
    out.push_back({column_string(q.s, 0), sqlite3_column_int(q.s, 1)});
  }
  if (rc != SQLITE_DONE) fail("read vehicles");
  return out;
}

std::optional<ServiceDay> Store::service_day(const std::string& line) {
  const std::lock_guard lock(mutex_);
  Statement q;
  if (sqlite3_prepare_v2(db_, "SELECT service_date, origin FROM gtfs_rt_days WHERE line = ?", -1, &q.s, nullptr) !=
      SQLITE_OK) {
    fail("prepare");
  }
  sqlite3_bind_text(q.s, 1, line.c_str(), static_cast<int>(line.size()), SQLITE_TRANSIENT);
  const int rc = sqlite3_step(q.s);
  if (rc == SQLITE_ROW) {
    return ServiceDay{column_string(q.s, 0), sqlite3_column_int64(q.s, 1)};
  }
  if (rc != SQLITE_DONE) fail("read service day");
  return std::nullopt;
}

void Store::append(const std::string& line, const StoredEvent& e, const VehicleBinding* vehicle,
                   const ServiceDay* day) {
  std::unique_lock lock(mutex_);
  pending_.push_back({line, &e, vehicle, day});
  const unsigned long long ticket = ++enqueued_;
  // Leader/follower: whoever finds no commit running commits everything pending; the
  // others wait for it. Tickets are committed in order, in contiguous batches.
  while (committed_ < ticket) {
    if (committing_) {
      done_.wait(lock);
      continue;
    }
    committing_ = true;
    std::vector<Pending> batch;
    batch.swap(pending_);
    const unsigned long long first = committed_ + 1, last = enqueued_;
    lock.unlock();
    std::string error;
    try {
      commit(batch);
    } catch (const Error& err) {
      error = err.what();
    }
    lock.lock();
    if (!error.empty()) failed_.push_back({first, last, error});
    committed_ = last;
    committing_ = false;
    done_.notify_all();
  }
  for (const Failure& f : failed_) {
    if (ticket >= f.first && ticket <= f.last) throw Error(f.message);
  }
}

}  // namespace debunch
