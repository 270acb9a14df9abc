// The limits of `debunch serve` (docs/model.md, "Limits of debunch serve"), each found by an
// attack: ids are strings of UTF-8 without control characters and read back by byte
// length; a reused event_id with another arrival is a conflict; `since` is bounded; line
// names are [A-Za-z0-9_-]{1,64}; time and dwell are bounded; the database is 0600, a
// read-only one is refused, and one deleted, replaced or failing while the service runs
// makes writes and /healthz 503 without showing the file or SQLite's text.
#include <sqlite3.h>
#include <sys/stat.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/model/schedule.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/serve/replay.hpp"
#include "debunch/serve/service.hpp"
#include "debunch/serve/store.hpp"
#include "serve_support.hpp"

namespace debunch {
namespace {

using json = nlohmann::json;
const std::string kAuth = "Bearer s3cret-token";

ServeConfig config(const testing::TempDir& dir, const std::vector<std::string>& names = {"a"}) {
  ServeConfig c;
  for (const auto& n : names) c.lines.push_back({n, "beijing-line-16-train"});
  c.controller = "headway";
  c.db = dir / "state.db";
  c.token = "s3cret-token";
  return c;
}

std::string arrival(const json& id, int bus, int visit, double time) {
  return json{{"event_id", id}, {"bus", bus}, {"visit", visit}, {"time", time}}.dump();
}

json body(const Reply& r) { return json::parse(r.body); }

int events(Service& s) { return body(s.get_state("a", "")).at("events").get<int>(); }

unsigned mode_of(const std::filesystem::path& f) {
  struct stat st{};
  if (::stat(f.c_str(), &st) != 0) return 0;
  return static_cast<unsigned>(st.st_mode & 07777);
}

TEST(ServeLimits, AnEventIdWithAControlCharacterIs400AndNothingIsStored) {
  testing::TempDir dir("ctl-id");
  {
    Service s(config(dir));
    // \u0000 cut the id short when it was read back, so the next start failed.
    for (const std::string raw : {R"("n\u0000ul")", R"("tab\there")", R"("del\u007f")", R"("c1\u0085")",
                                  R"("nl\n")"}) {
      const std::string b = R"({"event_id": )" + raw + R"(, "bus": 0, "visit": 0, "time": 0})";
      const Reply r = s.post_arrival("a", b, kAuth);
      EXPECT_EQ(r.status, 400) << raw << " -> " << r.body;
      EXPECT_EQ(body(r).value("field", ""), "event_id") << raw;
    }
    EXPECT_EQ(events(s), 0);
    // Other UTF-8 is an id.
    EXPECT_EQ(s.post_arrival("a", arrival("bus-\xc3\xa9t\xc3\xa9-1", 0, 0, 0.0), kAuth).status, 200);
  }
  Service again(config(dir));  // and the next start resumes
  EXPECT_EQ(events(again), 1);
}

// The store reads text by its byte length: an id holding a NUL (stored by an older build,
// or by hand) comes back whole, and so does the line's resume.
TEST(ServeLimits, TheStoreReadsTextByByteLength) {
  testing::TempDir dir("nul-store");
  const std::string id("n\0ul", 4), vehicle("bus\0A", 5);
  {
    Store store(dir / "s.db");
    StoredEvent e;
    e.seq = 1;
    e.event_id = id;
    e.decision = std::string("{\"x\":\"a\0b\"}", 11);
    const VehicleBinding v{vehicle, 0};
    store.append("a", e, &v);
  }
  Store store(dir / "s.db");
  const auto stored = store.events("a");
  ASSERT_EQ(stored.size(), 1U);
  EXPECT_EQ(stored[0].event_id, id);
  EXPECT_EQ(stored[0].event_id.size(), 4U);
  EXPECT_EQ(stored[0].decision.size(), 11U);
  const auto vehicles = store.vehicles("a");
  ASSERT_EQ(vehicles.size(), 1U);
  EXPECT_EQ(vehicles[0].vehicle, vehicle);
}

TEST(ServeLimits, AnEventIdIsAStringOnly) {
  testing::TempDir dir("string-id");
  Service s(config(dir));
  for (const json& id : {json(77), json(-1), json(1.5), json::array({"a"}), json::object(), json(nullptr)}) {
    const Reply r = s.post_arrival("a", arrival(id, 0, 0, 0.0), kAuth);
    EXPECT_EQ(r.status, 400) << id.dump() << " -> " << r.body;
    EXPECT_EQ(body(r).value("field", ""), "event_id") << id.dump();
  }
  ASSERT_EQ(s.post_arrival("a", arrival("77", 0, 0, 0.0), kAuth).status, 200);
  EXPECT_EQ(s.post_arrival("a", arrival(77, 0, 0, 0.0), kAuth).status, 400);  // not the same id as "77"
  EXPECT_EQ(events(s), 1);
}

TEST(ServeLimits, AReusedEventIdWithAnotherArrivalIs409NamingTheStoredEvent) {
  testing::TempDir dir("reuse");
  Service s(config(dir));
  const std::string first = json{{"event_id", "e1"}, {"bus", 0}, {"visit", 0}, {"time", 5.0}, {"dwell", 20.0}}.dump();
  const Reply r1 = s.post_arrival("a", first, kAuth);
  ASSERT_EQ(r1.status, 200) << r1.body;
  ASSERT_EQ(s.post_arrival("a", arrival("e2", 1, 0, 300.0), kAuth).status, 200);
  struct Case {
    json body;
    std::string differs;
  };
  const std::vector<Case> cases = {
      {{{"event_id", "e1"}, {"bus", 1}, {"visit", 0}, {"time", 5.0}, {"dwell", 20.0}}, "bus"},
      {{{"event_id", "e1"}, {"bus", 0}, {"visit", 1}, {"time", 5.0}, {"dwell", 20.0}}, "visit"},
      {{{"event_id", "e1"}, {"bus", 0}, {"station", 1}, {"time", 5.0}, {"dwell", 20.0}}, "station"},
      {{{"event_id", "e1"}, {"bus", 0}, {"visit", 0}, {"time", 5.5}, {"dwell", 20.0}}, "time"},
      {{{"event_id", "e1"}, {"bus", 0}, {"visit", 0}, {"time", 5.0}, {"dwell", 21.0}}, "dwell"},
      {{{"event_id", "e1"}, {"bus", 0}, {"visit", 0}, {"time", 5.0}}, "dwell"},
      {{{"event_id", "e1"}, {"bus", 0}, {"visit", 0}, {"station", 0}, {"time", 5.0}}, "dwell"},
      // e2 was stored without a dwell.
      {{{"event_id", "e2"}, {"bus", 1}, {"visit", 0}, {"time", 300.0}, {"dwell", 3.0}}, "dwell"},
  };
  for (const Case& c : cases) {
    const Reply r = s.post_arrival("a", c.body.dump(), kAuth);
    EXPECT_EQ(r.status, 409) << c.body.dump() << " -> " << r.body;
    const json j = body(r);
    EXPECT_EQ(j.value("field", ""), "event_id") << r.body;
    const std::string e = j.value("error", "");
    EXPECT_NE(e.find("event " + std::string(c.body.at("event_id") == "e1" ? "1" : "2")), std::string::npos) << e;
    EXPECT_NE(e.find('"' + c.differs + '"'), std::string::npos) << e;
  }
  // Neither visit nor station: refused as it would be for a new id.
  const Reply neither = s.post_arrival("a", R"({"event_id": "e1", "bus": 0, "time": 5.0, "dwell": 20.0})", kAuth);
  EXPECT_EQ(neither.status, 400) << neither.body;
  EXPECT_EQ(body(neither).value("field", ""), "visit");
  // The same arrival is a retry, given by its visit or by its station.
  EXPECT_EQ(s.post_arrival("a", first, kAuth).body, r1.body);
  const std::string by_station =
      json{{"event_id", "e1"}, {"bus", 0}, {"station", 0}, {"time", 5.0}, {"dwell", 20.0}}.dump();
  EXPECT_EQ(s.post_arrival("a", by_station, kAuth).body, r1.body);
  EXPECT_EQ(events(s), 2);
}

TEST(ServeLimits, SinceIsBoundedAndNextAdvances) {
  testing::TempDir dir("since");
  Service s(config(dir));
  ASSERT_EQ(s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth).status, 200);
  ASSERT_EQ(s.post_arrival("a", arrival("e2", 1, 0, 300.0), kAuth).status, 200);
  for (const std::string since : {"9223372036854775807", "9223372036854775806", "3", "99999999999999999999"}) {
    const Reply r = s.get_events("a", since, "");
    EXPECT_EQ(r.status, 400) << since << " -> " << r.body;
    EXPECT_EQ(body(r).value("field", ""), "since") << since;
  }
  for (int since = 0; since <= 2; ++since) {
    const json j = body(s.get_events("a", std::to_string(since), ""));
    EXPECT_EQ(j.at("events").size(), static_cast<std::size_t>(2 - since));
    EXPECT_EQ(j.at("next").get<int>(), 2);
    EXPECT_FALSE(j.at("more").get<bool>());
  }
}

TEST(ServeLimits, LineNamesAreRefusedAtStartAndInUrls) {
  testing::TempDir dir("names");
  for (const std::string& name :
       std::vector<std::string>{".", "..", "a.b", "a/b", "a b", "\xc3\xa9", std::string(65, 'x')}) {
    try {
      Service s(config(dir, {name}));
      ADD_FAILURE() << "line name \"" << name << "\" accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--line " + name), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "state.db")) << name;  // refused before the database
  }
  Service s(config(dir, {"Line_16-b", std::string(64, 'x')}));
  EXPECT_EQ(s.get_state("Line_16-b", "").status, 200);
  EXPECT_EQ(s.get_state(std::string(64, 'x'), "").status, 200);
  EXPECT_EQ(s.get_state("zz", "").status, 404);
  for (const std::string& name :
       std::vector<std::string>{".", "..", "a.b", "%2e", std::string(65, 'x'), std::string("a\0b", 3)}) {
    for (const Reply& r : {s.get_state(name, ""), s.get_events(name, "", ""),
                           s.post_arrival(name, arrival("e", 0, 0, 0.0), kAuth)}) {
      EXPECT_EQ(r.status, 400) << name << " -> " << r.body;
      EXPECT_EQ(body(r).value("field", ""), "line");
    }
  }
}

TEST(ServeLimits, TimeAndDwellAreBoundedAndNoDecisionHoldsNull) {
  testing::TempDir dir("time");
  Service s(config(dir));
  const Schedule schedule(load_scenario("beijing-line-16-train"));
  const double late = schedule.arrival(1, 0) + 10800.0;  // bus 1's visit 0, 3 h late
  struct Case {
    std::string body;
    std::string field;
  };
  const auto with = [](double time, std::optional<double> dwell, int bus = 0) {
    json j{{"event_id", "x"}, {"bus", bus}, {"visit", 0}, {"time", time}};
    if (dwell) j["dwell"] = *dwell;
    return j.dump();
  };
  const std::vector<Case> cases = {
      {with(172800.0, std::nullopt), "time"},
      {with(1e300, std::nullopt), "time"},
      {with(1.7976931348623157e308, 1.7976931348623157e308), "time"},
      {with(10800.5, std::nullopt), "time"},  // bus 0 is scheduled at visit 0 at 0 s
      {with(std::nextafter(late, 1e9), std::nullopt, 1), "time"},
      {R"({"event_id": "x", "bus": 1, "station": 0, "time": )" + json(late + 1.0).dump() + "}", "time"},
      {with(0.0, 3600.5), "dwell"},
      {with(0.0, 1e308), "dwell"},
      {with(0.0, 1.7976931348623157e308), "dwell"},
  };
  for (const Case& c : cases) {
    const Reply r = s.post_arrival("a", c.body, kAuth);
    EXPECT_EQ(r.status, 400) << c.body << " -> " << r.body;
    EXPECT_EQ(body(r).value("field", ""), c.field) << c.body << " -> " << r.body;
  }
  EXPECT_EQ(events(s), 0);
  // At the limits: accepted, every number finite (none is JSON null).
  int k = 0;
  for (const std::string& b : {with(10800.0, 3600.0), with(late, 0.0, 1)}) {
    json j = json::parse(b);
    j["event_id"] = "ok" + std::to_string(k++);
    const Reply r = s.post_arrival("a", j.dump(), kAuth);
    ASSERT_EQ(r.status, 200) << b << " -> " << r.body;
    const json d = body(r);
    for (const auto& [key, value] : d.items()) EXPECT_FALSE(value.is_null()) << key << " in " << r.body;
  }
  // Bus 1's next visit is 1 (by station): 3 h after its own scheduled arrival.
  const double late1 = schedule.arrival(1, 1) + 10800.0;
  const Reply r = s.post_arrival(
      "a", R"({"event_id": "y", "bus": 1, "station": 1, "time": )" + json(late1 + 0.25).dump() + "}", kAuth);
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(body(r).value("field", ""), "time");
  const json state = body(s.get_state("a", ""));
  for (const json& b : state.at("buses")) {
    if (b.at("visit").is_null()) continue;  // no arrival yet
    for (const auto& [key, value] : b.items()) EXPECT_FALSE(value.is_null()) << key << " in " << b.dump();
  }
}

TEST(ServeLimits, TheDatabaseAndItsWalAndShmAreCreated0600) {
  testing::TempDir dir("mode");
  Service s(config(dir));
  ASSERT_EQ(s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth).status, 200);
  EXPECT_EQ(mode_of(dir / "state.db"), 0600U);
  ASSERT_TRUE(std::filesystem::exists(dir / "state.db-wal"));
  EXPECT_EQ(mode_of(dir / "state.db-wal"), 0600U);
  EXPECT_EQ(mode_of(dir / "state.db-shm"), 0600U);
}

TEST(ServeLimits, AReadOnlyDatabaseIsRefusedAtStart) {
  testing::TempDir dir("read-only");
  {
    Service s(config(dir));
    ASSERT_EQ(s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth).status, 200);
  }
  namespace fs = std::filesystem;
  fs::permissions(dir / "state.db", fs::perms::owner_read | fs::perms::group_read);
  try {
    Service s(config(dir));
    ADD_FAILURE() << "a read-only database was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("read-only"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("state.db"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "state.db"));  // left as it was
  EXPECT_EQ(mode_of(dir / "state.db"), 0440U);
}

// A database file deleted, or replaced by another, while the service runs: writes are 503
// (not acknowledged into a file no restart reads) and so is /healthz; retries of stored
// events still get their decisions. The 503 body shows neither the file nor SQLite's text.
TEST(ServeLimits, ADeletedOrReplacedDatabaseMakesWritesAndHealthz503) {
  for (const bool replace : {false, true}) {
    SCOPED_TRACE(replace ? "replaced" : "deleted");
    testing::TempDir dir(replace ? "replaced" : "deleted");
    Service s(config(dir, {"a", "b"}));
    EXPECT_EQ(s.healthz().status, 200);
    EXPECT_EQ(body(s.healthz()).at("status"), "ok");
    const Reply first = s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth);
    ASSERT_EQ(first.status, 200);
    if (replace) {
      testing::write_text(dir / "other", "not the database");
      std::filesystem::rename(dir / "other", dir / "state.db");
    } else {
      std::filesystem::remove(dir / "state.db");
    }
    const Reply h = s.healthz();
    EXPECT_EQ(h.status, 503) << h.body;
    EXPECT_NE(h.body.find(replace ? "replaced" : "deleted"), std::string::npos) << h.body;
    for (const char* line : {"a", "b"}) {
      const Reply r = s.post_arrival(line, arrival("e2", 1, 0, 300.0), kAuth);
      EXPECT_EQ(r.status, 503) << r.body;
      EXPECT_EQ(r.body.find(dir.path().string()), std::string::npos) << r.body;
      EXPECT_EQ(r.body.find("state.db"), std::string::npos) << r.body;
    }
    EXPECT_EQ(s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth).body, first.body);  // a retry
    EXPECT_EQ(events(s), 1);
  }
}

// SQLite's own message (here a trigger's) and the file are logged, not sent.
TEST(ServeLimits, A503BodyShowsNeitherTheDatabaseNorSqlitesText) {
  testing::TempDir dir("fail");
  Service s(config(dir));
  ASSERT_EQ(s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth).status, 200);
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "state.db").c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "CREATE TRIGGER boom BEFORE INSERT ON events BEGIN SELECT RAISE(ABORT, 'sqlite-secret'); "
                         "END",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  const Reply r = s.post_arrival("a", arrival("e2", 1, 0, 300.0), kAuth);
  EXPECT_EQ(r.status, 503) << r.body;
  EXPECT_EQ(r.body.find("sqlite-secret"), std::string::npos) << r.body;
  EXPECT_EQ(r.body.find("state.db"), std::string::npos) << r.body;
  EXPECT_EQ(r.body.find(dir.path().string()), std::string::npos) << r.body;
  EXPECT_FALSE(body(r).value("error", "").empty());
  const Reply h = s.healthz();
  EXPECT_EQ(h.status, 503) << h.body;
  EXPECT_EQ(h.body.find("sqlite-secret"), std::string::npos) << h.body;
}

TEST(ServeLimits, ReplayRefusesNonFiniteOrNegativeOptions) {
  const auto refused = [](const std::function<void(ReplayOptions&)>& edit, const std::string& option) {
    ReplayOptions o;
    o.url = "http://127.0.0.1:1";  // never reached: the options are refused first
    o.lines = {"a"};
    o.scenario = "beijing-line-16-train";
    o.token = "t";
    o.retry_seconds = 0.0;
    edit(o);
    try {
      replay(o);
      ADD_FAILURE() << option << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(option), std::string::npos) << e.what();
    }
  };
  refused([](ReplayOptions& o) { o.retry_seconds = std::nan(""); }, "--retry-seconds");
  refused([](ReplayOptions& o) { o.retry_seconds = INFINITY; }, "--retry-seconds");
  refused([](ReplayOptions& o) { o.retry_seconds = -1.0; }, "--retry-seconds");
  refused([](ReplayOptions& o) { o.rate = std::nan(""); }, "--rate");
  refused([](ReplayOptions& o) { o.rate = -INFINITY; }, "--rate");
  refused([](ReplayOptions& o) { o.limit = -1; }, "--limit");
}

}  // namespace
}  // namespace debunch
