// GTFS-realtime in: POST /v1/lines/{line}/gtfs-rt with FeedMessages built with
// the generated classes. The decisions equal those of the JSON arrivals endpoint for the
// same arrivals; the mapping rules (stop_id -> station, vehicle -> bus, timestamp -> s of
// the service day) are checked against values worked out here; repeated feeds are retries;
// bad bodies are clear 4xx; auth applies; a restart keeps the vehicles and the day.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "debunch/scenario/scenario_io.hpp"
#include "debunch/serve/gtfs_rt.hpp"
#include "debunch/serve/service.hpp"
#include "gtfs-realtime.pb.h"
#include "serve_support.hpp"

namespace debunch {
namespace {

using json = nlohmann::json;
namespace rt = transit_realtime;

const std::string kAuth = "Bearer s3cret-token";
const std::string kPb = "application/x-protobuf";
// usf-bullrunner-d: 4 buses, H = 600 s, 35 stations, 5 loops, [source].from = "07:00".
// Its t = 0 on 2026-12-17 in UTC: `date -u -d '2026-12-17 07:00' +%s`.
constexpr long long kOrigin = 1797490800;

ServeConfig config(const testing::TempDir& dir, const std::string& db, const std::string& timezone = "UTC") {
  ServeConfig c;
  c.lines = {{"d", "usf-bullrunner-d"}, {"l16", "beijing-line-16-train"}};
  c.controller = "headway";
  c.db = dir / db;
  c.token = "s3cret-token";
  c.timezone = timezone;
  return c;
}

const std::vector<std::string>& stop_ids() {
  static const std::vector<std::string> ids = load_scenario("usf-bullrunner-d").labels.id;
  return ids;
}

struct Position {
  std::string vehicle;
  std::string stop;
  long long timestamp = 0;
  rt::VehiclePosition::VehicleStopStatus status = rt::VehiclePosition::STOPPED_AT;
  std::string route = "D";
};

std::string feed(const std::vector<Position>& positions, const std::string& version = "2.0") {
  rt::FeedMessage m;
  m.mutable_header()->set_gtfs_realtime_version(version);
  m.mutable_header()->set_timestamp(positions.empty() ? kOrigin : positions.back().timestamp + 5);
  int k = 0;
  for (const Position& p : positions) {
    rt::FeedEntity* e = m.add_entity();
    e->set_id(std::string("e").append(std::to_string(k++)));
    rt::VehiclePosition* v = e->mutable_vehicle();
    v->mutable_vehicle()->set_id(p.vehicle);
    v->mutable_vehicle()->set_label("label-" + p.vehicle);
    v->set_stop_id(p.stop);
    v->set_current_status(p.status);
    v->set_timestamp(static_cast<std::uint64_t>(p.timestamp));
    v->mutable_trip()->set_route_id(p.route);
    v->mutable_position()->set_latitude(28.06F);
    v->mutable_position()->set_longitude(-82.41F);
  }
  return m.SerializeAsString();
}

json body(const Reply& r) { return json::parse(r.body); }

// The vehicles of the day, bus by bus (bus b is the b-th to reach the terminal).
const std::vector<std::string> kVehicles = {"1703", "0311", "4201", "0899"};

struct Arrival {
  int bus, visit;
  long long time;  // s of the service day
};

// The first `visits` visits of every bus, in time order: bus b at visit p at
// 600 b + 150 p + a jitter of 0 ... 39 s, so that headways and deviations vary.
std::vector<Arrival> day(int visits) {
  std::vector<Arrival> out;
  for (int b = 0; b < 4; ++b) {
    for (int p = 0; p < visits; ++p) out.push_back({b, p, 600LL * b + 150LL * p + (7 * b + 13 * p) % 40});
  }
  std::sort(out.begin(), out.end(), [](const Arrival& x, const Arrival& y) { return x.time < y.time; });
  return out;
}

// A poll: the arriving bus STOPPED_AT its stop, every other bus of the day in transit.
std::string poll(const Arrival& a) {
  std::vector<Position> ps;
  for (int b = 0; b < 4; ++b) {
    if (b == a.bus) continue;
    ps.push_back({kVehicles[static_cast<std::size_t>(b)], stop_ids()[1], kOrigin + a.time - 3,
                  rt::VehiclePosition::IN_TRANSIT_TO});
  }
  ps.push_back({kVehicles[static_cast<std::size_t>(a.bus)], stop_ids()[static_cast<std::size_t>(a.visit % 35)],
                kOrigin + a.time});
  return feed(ps);
}

json without_id(json d) {
  d.erase("event_id");
  return d;
}

TEST(ServeGtfsRt, DecisionsEqualTheJsonEndpointsAndARestartKeepsVehiclesAndDay) {
  testing::TempDir dir("gtfs-rt-equal");
  const std::vector<Arrival> arrivals = day(40);  // 160 arrivals, past the first loop
  std::vector<json> expected;
  {
    Service s(config(dir, "json.db"));
    for (std::size_t k = 0; k < arrivals.size(); ++k) {
      const Arrival& a = arrivals[k];
      const json req = {{"event_id", std::string("j").append(std::to_string(k))}, {"bus", a.bus}, {"visit", a.visit}, {"time", a.time}};
      const Reply r = s.post_arrival("d", req.dump(), kAuth);
      ASSERT_EQ(r.status, 200) << r.body;
      expected.push_back(without_id(body(r)));
    }
  }
  std::vector<json> got;
  const std::size_t half = arrivals.size() / 2;
  for (const auto& [from, to] : {std::pair{std::size_t{0}, half}, std::pair{half, arrivals.size()}}) {
    Service s(config(dir, "rt.db"));  // the second one is a restart on the same database
    for (std::size_t k = from; k < to; ++k) {
      const Arrival& a = arrivals[k];
      const Reply r = s.post_gtfs_rt("d", poll(a), kPb, kAuth);
      ASSERT_EQ(r.status, 200) << r.body;
      const json j = body(r);
      ASSERT_EQ(j.at("decisions"), 1) << r.body;
      EXPECT_EQ(j.at("skipped"), 3) << r.body;  // the buses in transit
      const json& e = j.at("results").back();
      ASSERT_EQ(e.at("result"), "decision") << e.dump();
      EXPECT_EQ(e.at("bus"), a.bus);
      const json& d = e.at("decision");
      EXPECT_EQ(d.at("event_id"), "gtfs-rt:" + kVehicles[static_cast<std::size_t>(a.bus)] + ":" +
                                      stop_ids()[static_cast<std::size_t>(a.visit % 35)] + ":" +
                                      std::to_string(kOrigin + a.time));
      EXPECT_EQ(d.at("visit"), a.visit);
      EXPECT_EQ(d.at("time").get<double>(), static_cast<double>(a.time));
      got.push_back(without_id(d));
      for (std::size_t i = 0; i + 1 < j.at("results").size(); ++i) {
        EXPECT_EQ(j.at("results").at(i).at("reason"), "current_status IN_TRANSIT_TO, not STOPPED_AT");
      }
      EXPECT_EQ(j.at("service_date"), "20261217");
    }
    const json state = body(s.get_state("d", ""));
    for (int b = 0; b < 4; ++b) EXPECT_EQ(state.at("buses").at(b).at("vehicle"), kVehicles[static_cast<std::size_t>(b)]);
  }
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t k = 0; k < got.size(); ++k) EXPECT_EQ(got[k], expected[k]) << "arrival " << k;
}

TEST(ServeGtfsRt, ARepeatedFeedIsRetriesAndALaterReportAtTheSameStopIsTheSameArrival) {
  testing::TempDir dir("gtfs-rt-repeat");
  Service s(config(dir, "s.db"));
  const std::vector<Arrival> arrivals = day(3);
  std::vector<Reply> first;
  for (const Arrival& a : arrivals) first.push_back(s.post_gtfs_rt("d", poll(a), kPb, kAuth));
  const Arrival& last = arrivals.back();
  const Reply again = s.post_gtfs_rt("d", poll(last), kPb, kAuth);
  ASSERT_EQ(again.status, 200);
  const json j = body(again);
  EXPECT_EQ(j.at("decisions"), 0);
  EXPECT_EQ(j.at("retries"), 1);
  EXPECT_EQ(j.at("results").back().at("result"), "retry");
  EXPECT_EQ(j.at("results").back().at("decision"), body(first.back()).at("results").back().at("decision"));
  // 30 s later, still STOPPED_AT the same stop: the arrival already made, not a new one.
  const std::string stop = stop_ids()[static_cast<std::size_t>(last.visit % 35)];
  const json dwell = body(s.post_gtfs_rt("d", feed({{kVehicles[static_cast<std::size_t>(last.bus)], stop,
                                                       kOrigin + last.time + 30}}), kPb, kAuth));
  EXPECT_EQ(dwell.at("results").at(0).at("result"), "dwelling") << dwell.dump();
  EXPECT_EQ(dwell.at("results").at(0).at("decision"), body(first.back()).at("results").back().at("decision"));
  EXPECT_EQ(dwell.at("decisions"), 0);
  // Nothing was counted twice: one event per arrival, and the metrics agree.
  EXPECT_EQ(body(s.get_state("d", "")).at("events").get<std::size_t>(), arrivals.size());
  EXPECT_NE(s.metrics().body.find("debunch_decisions_total{line=\"d\"} " + std::to_string(arrivals.size()) + "\n"),
            std::string::npos);
}

TEST(ServeGtfsRt, EntitiesAreDecidedInTimeOrderAndEachSkipSaysWhy) {
  testing::TempDir dir("gtfs-rt-skip");
  Service s(config(dir, "s.db"));
  const auto& ids = stop_ids();
  std::vector<Position> ps = {
      {"B", ids[0], kOrigin + 600},                 // second at the terminal: bus 1
      {"A", ids[0], kOrigin + 0},                   // first at the terminal: bus 0
      {"C", "no-such-stop", kOrigin + 700},         // not a stop of the line
      {"D", ids[5], kOrigin + 800},                 // not at the terminal first
      {"E", ids[0], kOrigin + 900, rt::VehiclePosition::STOPPED_AT, "X"},  // another route
      {"F", ids[0], kOrigin - 60},                  // before the line's t = 0
      {"G", ids[0], kOrigin + 1000, rt::VehiclePosition::INCOMING_AT},
  };
  const std::string bytes = feed(ps);
  const Reply r = s.post_gtfs_rt("d", bytes, kPb, kAuth);
  ASSERT_EQ(r.status, 200) << r.body;
  const json j = body(r);
  const json& e = j.at("results");
  ASSERT_EQ(e.size(), ps.size());
  EXPECT_EQ(j.at("decisions"), 2);
  EXPECT_EQ(j.at("skipped"), 5);
  EXPECT_EQ(e[0].at("result"), "decision");
  EXPECT_EQ(e[0].at("bus"), 1);
  EXPECT_EQ(e[0].at("decision").at("headway").get<double>(), 600.0);  // after bus 0 at 0 s
  EXPECT_EQ(e[1].at("result"), "decision");
  EXPECT_EQ(e[1].at("bus"), 0);
  EXPECT_EQ(e[1].at("entity"), "e1");
  for (int k = 2; k < 7; ++k) EXPECT_EQ(e[static_cast<std::size_t>(k)].at("result"), "skipped") << e[static_cast<std::size_t>(k)];
  EXPECT_NE(e[2].at("reason").get<std::string>().find("stop_id no-such-stop is not a station"), std::string::npos);
  EXPECT_NE(e[3].at("reason").get<std::string>().find("not on the line yet"), std::string::npos);
  EXPECT_NE(e[4].at("reason").get<std::string>().find("route X"), std::string::npos);
  EXPECT_NE(e[5].at("reason").get<std::string>().find("outside its service day"), std::string::npos);
  EXPECT_EQ(e[6].at("reason"), "current_status INCOMING_AT, not STOPPED_AT");
  // Two buses at the next stop in one feed: both decided.
  const json stale = body(s.post_gtfs_rt("d", feed({{"A", ids[1], kOrigin + 500}, {"B", ids[1], kOrigin + 499 + 600}}),
                                          kPb, kAuth));
  EXPECT_EQ(stale.at("decisions"), 2) << stale.dump();
  const json late = body(s.post_gtfs_rt("d", feed({{"H", ids[0], kOrigin + 1200}, {"H", ids[1], kOrigin + 1000}}),
                                         kPb, kAuth));
  // H joins at the terminal as bus 2 (1200 s) but its 1000 s report comes first: not on the line yet.
  EXPECT_EQ(late.at("results").at(1).at("result"), "skipped") << late.dump();
  EXPECT_EQ(late.at("results").at(0).at("bus"), 2) << late.dump();
  const json refused = body(s.post_gtfs_rt("d", feed({{"H", ids[1], kOrigin + 1050}}), kPb, kAuth));
  EXPECT_EQ(refused.at("results").at(0).at("result"), "refused") << refused.dump();
  EXPECT_EQ(refused.at("results").at(0).at("status"), 409);
  EXPECT_EQ(refused.at("results").at(0).at("field"), "time");
}

TEST(ServeGtfsRt, TheServiceDayIsTheLocalDateOfTheAgencysTimeZone) {
  testing::TempDir dir("gtfs-rt-tz");
  Service s(config(dir, "s.db", "America/New_York"));
  // 2026-07-01 07:00 EDT = 11:00 UTC: `date -u -d '2026-07-01 11:00' +%s`.
  constexpr long long kNewYork = 1782903600;
  const auto& ids = stop_ids();
  const json early = body(s.post_gtfs_rt("d", feed({{"A", ids[0], kNewYork - 1}}), kPb, kAuth));
  EXPECT_EQ(early.at("results").at(0).at("result"), "skipped") << early.dump();
  const json j = body(s.post_gtfs_rt("d", feed({{"A", ids[0], kNewYork + 90}}), kPb, kAuth));
  ASSERT_EQ(j.at("results").at(0).at("result"), "decision") << j.dump();
  EXPECT_EQ(j.at("results").at(0).at("decision").at("time").get<double>(), 90.0);
  EXPECT_EQ(j.at("service_date"), "20260701");
  EXPECT_EQ(j.at("origin"), kNewYork);
  // 19 h later is 68,490 s of the day, more than 3 h after bus 1's scheduled arrival at
  // visit 0: refused as the arrivals endpoint refuses it (docs/model.md, limits of serve).
  const json night = body(s.post_gtfs_rt("d", feed({{"B", ids[0], kNewYork + 19 * 3600 + 90}}), kPb, kAuth));
  EXPECT_EQ(night.at("results").at(0).at("result"), "refused") << night.dump();
  EXPECT_EQ(night.at("results").at(0).at("field"), "time") << night.dump();
  {
    // Past midnight the day goes on (GTFS times past 24:00): with t = 0 at 23:00 local,
    // 00:30 the next day is 5,400 s of the same service day.
    testing::TempDir late("gtfs-rt-tz-late");
    ServeConfig c = config(late, "s.db", "America/New_York");
    c.clock_origin = 23 * 3600;
    Service n(c);
    const long long k23 = kNewYork + 16 * 3600;  // 2026-07-01 23:00 EDT
    ASSERT_EQ(body(n.post_gtfs_rt("d", feed({{"A", ids[0], k23 + 90}}), kPb, kAuth)).at("decisions"), 1);
    const json after = body(n.post_gtfs_rt("d", feed({{"B", ids[0], k23 + 5400}}), kPb, kAuth));
    ASSERT_EQ(after.at("results").at(0).at("result"), "decision") << after.dump();
    EXPECT_EQ(after.at("results").at(0).at("decision").at("time").get<double>(), 5400.0);
    EXPECT_EQ(after.at("service_date"), "20260701");
  }
  testing::TempDir other("gtfs-rt-tz-bad");
  EXPECT_THROW(Service(config(other, "s.db", "Mars/Olympus_Mons")), Error);
  EXPECT_THROW(Service(config(other, "s.db", "../../etc/passwd")), Error);
}

struct BadBody {
  std::string body;
  std::string content_type;
  int status;
  std::string field;
};

TEST(ServeGtfsRt, BadBodiesAreClear4xxAndAuthApplies) {
  testing::TempDir dir("gtfs-rt-bad");
  Service s(config(dir, "s.db"));
  const std::string ok = feed({{"A", stop_ids()[0], kOrigin}});
  rt::FeedMessage no_header;
  no_header.add_entity()->set_id("x");
  const std::vector<BadBody> cases = {
      {"this is not a protocol buffer", kPb, 400, "body"},
      {std::string("\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff", 11), kPb, 400, "body"},
      {R"({"event_id": "x", "bus": 0})", kPb, 400, "body"},
      {"", kPb, 400, "header"},
      {no_header.SerializePartialAsString(), kPb, 400, "header"},
      {feed({{"A", stop_ids()[0], kOrigin}}, "3.0"), kPb, 400, "header.gtfs_realtime_version"},
      {feed({{"A", stop_ids()[0], kOrigin}}, "two"), kPb, 400, "header.gtfs_realtime_version"},
      {ok, "application/json", 415, "Content-Type"},
      {ok, "", 415, "Content-Type"},
      {std::string(kMaxFeedBody + 1, '\0'), kPb, 413, "body"},
  };
  for (const BadBody& c : cases) {
    const Reply r = s.post_gtfs_rt("d", c.body, c.content_type, kAuth);
    EXPECT_EQ(r.status, c.status) << c.body.substr(0, 40) << " -> " << r.body;
    const json j = json::parse(r.body, nullptr, false);
    ASSERT_TRUE(j.is_object()) << r.body;
    EXPECT_EQ(j.value("field", ""), c.field) << r.body;
    EXPECT_FALSE(j.value("error", "").empty());
  }
  EXPECT_NE(body(s.post_gtfs_rt("d", R"({"a": 1})", kPb, kAuth)).at("error").get<std::string>().find("JSON"),
            std::string::npos);
  EXPECT_EQ(s.post_gtfs_rt("d", ok, kPb, "").status, 401);
  EXPECT_EQ(s.post_gtfs_rt("d", ok, kPb, "Bearer wrong").status, 401);
  EXPECT_EQ(body(s.post_gtfs_rt("d", ok, kPb, "Basic s3cret-token")).at("field"), "Authorization");
  EXPECT_EQ(s.post_gtfs_rt("nope", ok, kPb, kAuth).status, 404);
  // A line without stop ids cannot read GTFS-realtime.
  const Reply l16 = s.post_gtfs_rt("l16", ok, kPb, kAuth);
  EXPECT_EQ(l16.status, 400);
  EXPECT_EQ(body(l16).at("field"), "line");
  EXPECT_EQ(body(s.get_state("d", "")).at("events"), 0);  // none of them stored anything
  // And the service still answers; parameters of the media type are ignored.
  const Reply r = s.post_gtfs_rt("d", ok, "Application/Octet-Stream; charset=binary", kAuth);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body(r).at("decisions"), 1);
  // A vehicle id that is not UTF-8 (a cut-off two-byte sequence) is skipped, not stored.
  const json bad = body(s.post_gtfs_rt("d", feed({{"bus\xc3", stop_ids()[0], kOrigin + 600}}), kPb, kAuth));
  EXPECT_EQ(bad.at("results").at(0).at("reason"), "vehicle id or stop_id is not UTF-8") << bad.dump();
  EXPECT_EQ(body(s.get_state("d", "")).at("events"), 1);
}

// A vehicle id or stop_id with a control character (a NUL cut the id short when the store
// read it back, so the next start failed) is skipped, not stored; the next start resumes.
TEST(ServeGtfsRt, AVehicleIdWithAControlCharacterIsSkippedAndTheNextStartResumes) {
  testing::TempDir dir("gtfs-rt-nul");
  {
    Service s(config(dir, "s.db"));
    for (const std::string& vehicle :
         std::vector<std::string>{std::string("bus\0A", 5), "bus\x1b[2J", "bus\xc2\x85"}) {
      const Reply r = s.post_gtfs_rt("d", feed({{vehicle, stop_ids()[0], kOrigin + 600}}), kPb, kAuth);
      ASSERT_EQ(r.status, 200) << r.body;
      const json j = body(r);
      EXPECT_EQ(j.at("skipped"), 1) << r.body;
      EXPECT_NE(j.at("results").at(0).at("reason").get<std::string>().find("control character"), std::string::npos)
          << r.body;
    }
    EXPECT_EQ(body(s.get_state("d", "")).at("events"), 0);
    ASSERT_EQ(body(s.post_gtfs_rt("d", feed({{"1703", stop_ids()[0], kOrigin + 600}}), kPb, kAuth)).at("decisions"), 1);
  }
  Service again(config(dir, "s.db"));
  EXPECT_EQ(body(again.get_state("d", "")).at("events"), 1);
}

}  // namespace
}  // namespace debunch
