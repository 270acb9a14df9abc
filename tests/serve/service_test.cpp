// The rules of `debunch serve` without the network: auth, bad input, retries,
// stale events, durability across a restart, /metrics.
#include "debunch/serve/service.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "debunch/common/error.hpp"
#include "serve_support.hpp"

namespace debunch {
namespace {

using json = nlohmann::json;
const std::string kAuth = "Bearer s3cret-token";

ServeConfig config(const testing::TempDir& dir, const std::string& controller = "headway") {
  ServeConfig c;
  c.lines = {{"a", "beijing-line-16-train"}, {"b", "beijing-line-16-train"}};
  c.controller = controller;
  c.db = dir / "state.db";
  c.token = "s3cret-token";
  return c;
}

std::string arrival(const std::string& id, int bus, int visit, double time) {
  return json{{"event_id", id}, {"bus", bus}, {"visit", visit}, {"time", time}}.dump();
}

json body(const Reply& r) { return json::parse(r.body); }

TEST(ServeAuth, ConstantTimeEqualCompares) {
  EXPECT_TRUE(constant_time_equal("abc", "abc"));
  EXPECT_FALSE(constant_time_equal("abc", "abd"));
  EXPECT_FALSE(constant_time_equal("abc", "abcd"));
  EXPECT_FALSE(constant_time_equal("", "a"));
  EXPECT_TRUE(constant_time_equal("", ""));
}

TEST(ServeAuth, TokenFileIsStrippedOfTrailingNewlinesAndCheck) {
  testing::TempDir dir("token");
  testing::write_text(dir / "t", "s3cret\r\n\n");
  EXPECT_EQ(read_token_file(dir / "t"), "s3cret");
  testing::write_text(dir / "empty", "\n");
  EXPECT_THROW(read_token_file(dir / "empty"), Error);
  testing::write_text(dir / "space", "a b\n");
  EXPECT_THROW(read_token_file(dir / "space"), Error);
  EXPECT_THROW(read_token_file(dir / "missing"), Error);
}

TEST(ServeAuth, WritesNeedTheTokenReadsAreOpenUnlessPrivate) {
  testing::TempDir dir("auth");
  {
    Service s(config(dir));
    const std::string b = arrival("e1", 0, 0, 0.0);
    EXPECT_EQ(s.post_arrival("a", b, "").status, 401);
    EXPECT_EQ(s.post_arrival("a", b, "Bearer wrong").status, 401);
    EXPECT_EQ(s.post_arrival("a", b, "Bearer s3cret-token2").status, 401);
    EXPECT_EQ(s.post_arrival("a", b, "Basic s3cret-token").status, 401);
    EXPECT_EQ(s.post_arrival("a", b, "s3cret-token").status, 401);
    EXPECT_EQ(body(s.post_arrival("a", b, "")).value("field", ""), "Authorization");
    EXPECT_EQ(s.get_events("a", "", "").status, 200);
    EXPECT_EQ(body(s.get_events("a", "", "")).at("events").size(), 0U);  // nothing stored
    EXPECT_EQ(s.post_arrival("a", b, kAuth).status, 200);
    EXPECT_EQ(s.get_state("a", "").status, 200);
    EXPECT_EQ(s.get_events("a", "", "").status, 200);
    EXPECT_EQ(s.get_lines("").status, 200);
  }
  ServeConfig c = config(dir);
  c.private_reads = true;
  Service s(c);
  EXPECT_EQ(s.get_state("a", "").status, 401);
  EXPECT_EQ(s.get_events("a", "0", "Bearer nope").status, 401);
  EXPECT_EQ(s.get_lines("").status, 401);
  EXPECT_EQ(s.get_state("a", kAuth).status, 200);
  EXPECT_EQ(s.healthz().status, 200);
}

// The first arrival of the day against the dummy bus (model.md §2.4): h = H = 300 s, e = 0;
// dwell beta_0 h = 0.08 * 300 = 24 s; headway holding u_b = s + g (H - h) = 10 s; the
// departure 0 + 24 + 10 = 34 s is also the scheduled one (t + beta H + s, R = 0 on one loop).
TEST(ServeArrivals, DecisionFieldsOfTheFirstArrival) {
  testing::TempDir dir("first");
  Service s(config(dir));
  const Reply r = s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth);
  ASSERT_EQ(r.status, 200) << r.body;
  const json j = body(r);
  EXPECT_DOUBLE_EQ(j.at("headway").get<double>(), 300.0);
  EXPECT_DOUBLE_EQ(j.at("schedule_deviation").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j.at("weighted_headway_deviation").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j.at("dwell").get<double>(), 24.0);
  EXPECT_DOUBLE_EQ(j.at("hold").get<double>(), 10.0);
  EXPECT_DOUBLE_EQ(j.at("signal").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j.at("cruise").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j.at("depart_at").get<double>(), 34.0);
  EXPECT_DOUBLE_EQ(j.at("speed_advice").get<double>(), 4.0);  // l = 4 r, no cruise change
  EXPECT_EQ(j.at("seq").get<int>(), 1);
  EXPECT_EQ(j.at("event_id").get<std::string>(), "e1");
}

struct BadCase {
  std::string body;
  int status;
  std::string field;
};

TEST(ServeArrivals, EachBadInputIsAClear4xxNamingTheField) {
  testing::TempDir dir("bad");
  Service s(config(dir));
  const std::vector<BadCase> cases = {
      {"{", 400, "body"},
      {"", 400, "body"},
      {"[1, 2]", 400, "body"},
      {R"({"bus": 0, "visit": 0, "time": 0})", 400, "event_id"},
      {R"({"event_id": true, "bus": 0, "visit": 0, "time": 0})", 400, "event_id"},
      {R"({"event_id": "", "bus": 0, "visit": 0, "time": 0})", 400, "event_id"},
      {R"({"event_id": ")" + std::string(200, 'x') + R"(", "bus": 0, "visit": 0, "time": 0})", 400, "event_id"},
      {R"({"event_id": "x", "visit": 0, "time": 0})", 400, "bus"},
      {R"({"event_id": "x", "bus": "0", "visit": 0, "time": 0})", 400, "bus"},
      {R"({"event_id": "x", "bus": 0.5, "visit": 0, "time": 0})", 400, "bus"},
      {R"({"event_id": "x", "bus": -1, "visit": 0, "time": 0})", 400, "bus"},
      {R"({"event_id": "x", "bus": 6, "visit": 0, "time": 0})", 400, "bus"},  // 6 buses: 0 ... 5
      {R"({"event_id": "x", "bus": 99999999999, "visit": 0, "time": 0})", 400, "bus"},
      {R"({"event_id": "x", "bus": 0, "visit": 0})", 400, "time"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "time": "noon"})", 400, "time"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "time": -1})", 400, "time"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "time": 1e999})", 400, "body"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "time": 0, "dwell": -3})", 400, "dwell"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "time": 0, "dwell": "long"})", 400, "dwell"},
      {R"({"event_id": "x", "bus": 0, "visit": 21, "time": 0})", 400, "visit"},  // 21 visits: 0 ... 20
      {R"({"event_id": "x", "bus": 0, "station": 20, "time": 0})", 400, "station"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "station": 3, "time": 0})", 400, "station"},
      {R"({"event_id": "x", "bus": 0, "time": 0})", 400, "visit"},
      {R"({"event_id": "x", "bus": 0, "visit": 0, "time": 0, "dwel": 3})", 400, "dwel"},
      {R"({"event_id": "x", "bus": 0, "bus": 1, "visit": 0, "time": 0})", 400, "body"},
      {R"({"event_id": "x", "bus": 0, "visit": 1, "time": 10})", 409, "visit"},  // visit 0 first
      {std::string(kMaxRequestBody + 1, ' '), 413, "body"},
      // A byte that is not UTF-8 where the parser stops: its message quotes it (fuzz finding).
      {"{\"event_id\": \"x\", \"bus\": 0, \"visit\": 0, \"time\": 3\x89.5}", 400, "body"},
      {"{\"event_id\": \"x\xff\", \"bus\": 0, \"visit\": 0, \"time\": 0}", 400, "body"},
  };
  for (const BadCase& c : cases) {
    const Reply r = s.post_arrival("a", c.body, kAuth);
    EXPECT_EQ(r.status, c.status) << c.body.substr(0, 100) << " -> " << r.body;
    const json j = json::parse(r.body, nullptr, false);
    ASSERT_TRUE(j.is_object()) << r.body;
    EXPECT_EQ(j.value("field", ""), c.field) << c.body.substr(0, 100) << " -> " << r.body;
    EXPECT_FALSE(j.value("error", "").empty());
  }
  EXPECT_EQ(body(s.get_state("a", "")).at("events").get<int>(), 0);  // none was stored
  EXPECT_EQ(s.post_arrival("nope", arrival("x", 0, 0, 0), kAuth).status, 404);
  EXPECT_EQ(s.get_state("nope", "").status, 404);
  EXPECT_EQ(s.get_events("a", "x", "").status, 400);
  EXPECT_EQ(s.get_events("a", "-1", "").status, 400);
  EXPECT_EQ(body(s.get_events("a", "1x", "")).value("field", ""), "since");
  // And the service still answers.
  EXPECT_EQ(s.post_arrival("a", arrival("ok", 0, 0, 0.0), kAuth).status, 200);
}

TEST(ServeArrivals, RetriedEventIdReturnsTheStoredDecisionOnceCountedEvenIfNowStale) {
  testing::TempDir dir("retry");
  Service s(config(dir));
  const Reply first = s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth);
  ASSERT_EQ(first.status, 200);
  ASSERT_EQ(s.post_arrival("a", arrival("e2", 1, 0, 300.0), kAuth).status, 200);
  // e1 again: would be stale now (bus 0 visit 0 is done), but is a retry.
  const Reply again = s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth);
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(again.body, first.body);
  // The same arrival under a new id is a conflict.
  const Reply dup = s.post_arrival("a", arrival("e1-new", 0, 0, 0.0), kAuth);
  EXPECT_EQ(dup.status, 409);
  const json ev = body(s.get_events("a", "", ""));
  EXPECT_EQ(ev.at("events").size(), 2U);
  EXPECT_EQ(ev.at("next").get<int>(), 2);
  EXPECT_EQ(body(s.get_events("a", "1", "")).at("events").at(0).at("event_id"), "e2");
  // Event ids are per line.
  EXPECT_EQ(body(s.post_arrival("b", arrival("e1", 0, 0, 5.0), kAuth)).at("time").get<double>(), 5.0);
}

TEST(ServeArrivals, StaleEventIs409SayingWhy) {
  testing::TempDir dir("stale");
  Service s(config(dir));
  ASSERT_EQ(s.post_arrival("a", arrival("e1", 0, 0, 0.0), kAuth).status, 200);
  ASSERT_EQ(s.post_arrival("a", arrival("e2", 0, 1, 600.0), kAuth).status, 200);  // bus 0 at station 1
  ASSERT_EQ(s.post_arrival("a", arrival("e3", 1, 0, 300.0), kAuth).status, 200);
  // Bus 1 at station 1 at 550 s: after its own 300 s, before the 600 s processed there.
  const Reply r = s.post_arrival("a", arrival("e4", 1, 1, 550.0), kAuth);
  EXPECT_EQ(r.status, 409);
  const json j = body(r);
  EXPECT_EQ(j.at("field"), "time");
  EXPECT_NE(j.at("error").get<std::string>().find("stale"), std::string::npos) << r.body;
  EXPECT_NE(j.at("error").get<std::string>().find("600"), std::string::npos) << r.body;
  EXPECT_EQ(s.post_arrival("a", arrival("e5", 1, 1, 600.0), kAuth).status, 200);  // a tie is fine
}

// Feeds events to a service and returns the replies.
std::vector<std::string> feed(Service& s, int from, int to) {
  std::vector<std::string> out;
  for (int k = from; k < to; ++k) {
    // Bus k % 6 at visit k / 6, spaced so that every arrival is in order.
    const int bus = k % 6, visit = k / 6;
    out.push_back(s.post_arrival("a", arrival("e" + std::to_string(k), bus, visit, 300.0 * bus + 280.0 * visit + 3.0 * k), kAuth).body);
  }
  return out;
}

TEST(ServeDurability, RestartOnTheSameDatabaseResumesTheLine) {
  testing::TempDir dir("restart"), other("uninterrupted");
  std::vector<std::string> resumed, straight;
  {
    Service s(config(dir, "mpc"));
    resumed = feed(s, 0, 20);
  }
  {
    Service s(config(dir, "mpc"));  // restart
    EXPECT_EQ(body(s.get_state("a", "")).at("events").get<int>(), 20);
    EXPECT_EQ(s.post_arrival("a", arrival("e3", 3, 0, 909.0), kAuth).body, resumed[3]);  // a retry of e3
    const auto more = feed(s, 20, 40);
    resumed.insert(resumed.end(), more.begin(), more.end());
  }
  Service u(config(other, "mpc"));
  straight = feed(u, 0, 40);
  EXPECT_EQ(resumed, straight);
  Service again(config(dir, "mpc"));
  EXPECT_EQ(body(again.get_state("a", "")), body(u.get_state("a", "")));
  for (const auto& r : straight) EXPECT_EQ(json::parse(r).count("error"), 0U) << r;
}

TEST(ServeDurability, ADatabaseOfAnotherControllerIsRefused) {
  testing::TempDir dir("other");
  { Service s(config(dir, "headway")); }
  try {
    Service s(config(dir, "schedule"));
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("headway"), std::string::npos) << e.what();
  }
}

TEST(ServeMetrics, PrometheusTextCountsRequestsAndDecisions) {
  testing::TempDir dir("metrics");
  Service s(config(dir));
  feed(s, 0, 3);
  s.record_request("arrivals", 200, 0.0007);
  s.record_request("arrivals", 409, 0.02);
  const std::string m = s.metrics().body;
  EXPECT_NE(m.find("debunch_decisions_total{line=\"a\"} 3\n"), std::string::npos) << m;
  EXPECT_NE(m.find("debunch_decisions_total{line=\"b\"} 0\n"), std::string::npos) << m;
  EXPECT_NE(m.find("debunch_requests_total{route=\"arrivals\",code=\"409\"} 1\n"), std::string::npos) << m;
  EXPECT_NE(m.find("debunch_request_duration_seconds_bucket{le=\"0.001\"} 1\n"), std::string::npos) << m;
  EXPECT_NE(m.find("debunch_request_duration_seconds_bucket{le=\"0.01\"} 1\n"), std::string::npos) << m;
  EXPECT_NE(m.find("debunch_request_duration_seconds_bucket{le=\"0.05\"} 2\n"), std::string::npos) << m;
  EXPECT_NE(m.find("debunch_request_duration_seconds_count 2\n"), std::string::npos) << m;
}

}  // namespace
}  // namespace debunch
