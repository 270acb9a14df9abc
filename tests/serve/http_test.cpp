// `debunch serve` over HTTP on 127.0.0.1: the service as a child process, the
// replay equality, status codes on the wire, 413 without a reset, SIGTERM, and the crash
// test (kill -9 under load, restart, the client retries: the same decisions and state as
// an uninterrupted run). All traffic goes to 127.0.0.1, bounded in count and time.
// Eigen (through policy.hpp) before httplib.h: <resolv.h>, which httplib pulls in,
// defines a macro `_res` that breaks Eigen's headers.
#include "debunch/learn/policy.hpp"
// The generated GTFS-realtime classes before httplib.h too: <netdb.h> defines NO_DATA.
#include "gtfs-realtime.pb.h"

#include <httplib.h>
#include <gtest/gtest.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <thread>

#include "debunch/common/random.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/serve/gtfs_rt.hpp"
#include "debunch/serve/replay.hpp"
#include "debunch/serve/service.hpp"
#include "serve_support.hpp"
#include "support/cli_support.hpp"

namespace debunch {
namespace {

using json = nlohmann::json;
const std::string kToken = "t0k3n";

std::vector<std::string> serve_args(const testing::TempDir& dir, const std::string& db, const std::string& controller,
                                    const std::vector<std::string>& lines = {"a"}) {
  testing::write_text(dir / "token", kToken + "\n");
  std::vector<std::string> args;
  for (const auto& l : lines) {
    args.push_back("--line");
    args.push_back(l + "=beijing-line-16-train");
  }
  args.insert(args.end(), {"--controller", controller, "--db", (dir / db).string(), "--token-file",
                           (dir / "token").string(), "--threads", "8", "--timeout", "2"});
  return args;
}

ReplayOptions replay_options(const std::string& url, const std::string& controller,
                             const std::vector<std::string>& lines = {"a"}) {
  ReplayOptions o;
  o.url = url;
  o.lines = lines;
  o.scenario = "beijing-line-16-train";
  o.controller = controller;
  o.seed = 3;
  o.token = kToken;
  o.retry_seconds = 20;
  return o;
}

TEST(ServeHttp, StatusCodesOnTheWireAnd413KeepsTheConnection) {
  testing::TempDir dir("http");
  testing::ServeProcess server(serve_args(dir, "s.db", "headway"));
  httplib::Client cli(server.url());
  cli.set_keep_alive(true);
  cli.set_read_timeout(10, 0);
  const httplib::Headers auth = {{"Authorization", "Bearer " + kToken}};
  auto r = cli.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const std::string ok = R"({"event_id":"1","bus":0,"visit":0,"time":0})";
  r = cli.Post("/v1/lines/a/arrivals", ok, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  r = cli.Post("/v1/lines/zz/arrivals", auth, ok, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  r = cli.Post("/v1/lines/a/arrivals", auth, "{nope", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_EQ(json::parse(r->body).at("field"), "body");
  r = cli.Post("/v1/lines/a/arrivals", auth, std::string(100 * 1024, 'x'), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_EQ(json::parse(r->body).at("field"), "body");
  r = cli.Post("/v1/lines/a/arrivals", auth, ok, "application/json");  // the same client goes on
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_DOUBLE_EQ(json::parse(r->body).at("hold").get<double>(), 10.0);  // service_test's worked case
  r = cli.Get("/v1/lines/a/state");
  ASSERT_TRUE(r);
  EXPECT_EQ(json::parse(r->body).at("events").get<int>(), 1);
  r = cli.Get("/metrics");
  ASSERT_TRUE(r);
  EXPECT_NE(r->body.find("debunch_decisions_total{line=\"a\"} 1"), std::string::npos);
  r = cli.Get("/no/such/route");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  r = cli.Get("/");
  ASSERT_TRUE(r);
  EXPECT_NE(r->body.find("<svg id=\"ts\""), std::string::npos);
  EXPECT_EQ(server.terminate(), 0);  // SIGTERM drains and exits cleanly
}

// A known path asked with a method it does not answer is 405 with an Allow header (not
// 404); the dashboard has its security headers; /healthz says "ok".
TEST(ServeHttp, WrongMethodIs405WithAllowAndTheDashboardHasSecurityHeaders) {
  testing::TempDir dir("http-405");
  testing::ServeProcess server(serve_args(dir, "s.db", "headway"));
  httplib::Client cli(server.url());
  cli.set_read_timeout(10, 0);
  const httplib::Headers auth = {{"Authorization", "Bearer " + kToken}};
  struct Case {
    std::string method, path, allow;
  };
  const std::vector<Case> cases = {
      {"GET", "/v1/lines/a/arrivals", "POST"},     {"PUT", "/v1/lines/a/arrivals", "POST"},
      {"DELETE", "/v1/lines/a/gtfs-rt", "POST"},   {"POST", "/v1/lines/a/state", "GET, HEAD"},
      {"POST", "/v1/lines/a/events", "GET, HEAD"}, {"DELETE", "/v1/lines", "GET, HEAD"},
      {"POST", "/healthz", "GET, HEAD"},           {"PATCH", "/metrics", "GET, HEAD"},
      {"POST", "/", "GET, HEAD"},                  {"OPTIONS", "/v1/lines/a/arrivals", "POST"},
  };
  for (const Case& c : cases) {
    httplib::Request req;
    req.method = c.method;
    req.path = c.path;
    req.headers = auth;
    if (c.method != "GET" && c.method != "OPTIONS") req.body = "{}";
    const auto r = cli.send(req);
    ASSERT_TRUE(r) << c.method << " " << c.path;
    EXPECT_EQ(r->status, 405) << c.method << " " << c.path << " -> " << r->body;
    EXPECT_EQ(r->get_header_value("Allow"), c.allow) << c.method << " " << c.path;
    const json j = json::parse(r->body, nullptr, false);
    ASSERT_TRUE(j.is_object()) << r->body;
    EXPECT_EQ(j.value("field", ""), "method");
  }
  auto r = cli.Get("/no/such/route");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  r = cli.Post("/no/such/route", auth, "{}", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  r = cli.Get("/v1/lines/a/state");  // the right method still works
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  r = cli.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body).at("status"), "ok");
  r = cli.Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const std::string csp = r->get_header_value("Content-Security-Policy");
  EXPECT_NE(csp.find("default-src 'none'"), std::string::npos) << csp;
  EXPECT_NE(csp.find("script-src 'sha256-"), std::string::npos) << csp;
  EXPECT_NE(csp.find("frame-ancestors 'none'"), std::string::npos) << csp;
  EXPECT_EQ(csp.find("unsafe"), std::string::npos) << csp;
  EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff");
  EXPECT_EQ(r->get_header_value("X-Frame-Options"), "DENY");
  EXPECT_EQ(server.terminate(), 0);
}

// A start that fails (a bad --cert, the port in use) exits 2 and leaves no database.
TEST(ServeHttp, AFailedStartLeavesNoDatabaseBehind) {
  testing::TempDir dir("no-db");
  testing::write_text(dir / "token", kToken + "\n");
  testing::write_text(dir / "cert.pem", "not a certificate\n");
  const std::string common = "serve --line a=beijing-line-16-train --token-file " + (dir / "token").string();
  auto r = testing::run_cli(common + " --db " + (dir / "tls.db").string() + " --port 0 --cert " +
                            (dir / "cert.pem").string() + " --key " + (dir / "cert.pem").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("cert"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "tls.db")) << r.output;
  // The port is taken by a listener of this test.
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(fd, 1), 0);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  r = testing::run_cli(common + " --db " + (dir / "port.db").string() + " --port " + std::to_string(ntohs(a.sin_port)));
  close(fd);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "port.db")) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "port.db-wal")) << r.output;
  // A database that was there before is never removed.
  {
    ServeConfig c;
    c.lines = {{"a", "beijing-line-16-train"}};
    c.db = dir / "kept.db";
    c.token = kToken;
    Service s(c);
  }
  r = testing::run_cli(common + " --db " + (dir / "kept.db").string() + " --port 0 --cert " +
                       (dir / "cert.pem").string() + " --key " + (dir / "cert.pem").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "kept.db"));
}

// replay's numeric options: a NaN, an infinity or a negative number is refused, exit 2.
TEST(ServeHttp, ReplayRefusesANanRetrySecondsWithExit2) {
  testing::TempDir dir("replay-nan");
  testing::write_text(dir / "token", kToken + "\n");
  for (const std::string option : {"--retry-seconds nan", "--retry-seconds -1", "--limit -3"}) {
    const auto r = testing::run_cli("replay --url http://127.0.0.1:1 --line a --scenario beijing-line-16-train "
                                    "--token-file " + (dir / "token").string() + " " + option);
    EXPECT_EQ(r.status, 2) << option << ": " << r.output;
    EXPECT_NE(r.output.find(option.substr(0, option.find(' '))), std::string::npos) << option << ": " << r.output;
  }
}

// POST .../gtfs-rt on the wire: a FeedMessage in, the decision out; the same auth and
// status rules; a body over the feed limit is 413 and the connection stays usable.
TEST(ServeHttp, GtfsRealtimeFeedOnTheWire) {
  testing::TempDir dir("gtfs-rt-http");
  testing::write_text(dir / "token", kToken + "\n");
  testing::ServeProcess server({"--line", "d=usf-bullrunner-d", "--controller", "headway", "--db",
                                (dir / "s.db").string(), "--token-file", (dir / "token").string(), "--timezone",
                                "America/New_York", "--clock-origin", "06:30", "--threads", "4", "--timeout", "2"});
  transit_realtime::FeedMessage m;
  m.mutable_header()->set_gtfs_realtime_version("2.0");
  auto* v = m.add_entity();
  v->set_id("1");
  v->mutable_vehicle()->mutable_vehicle()->set_label("Bull 7");  // no id: the label names the vehicle
  v->mutable_vehicle()->set_stop_id("302");                       // station 0 of usf-bullrunner-d
  v->mutable_vehicle()->set_current_status(transit_realtime::VehiclePosition::STOPPED_AT);
  // 2026-12-17 06:30 EST + 75 s: `date -u -d '2026-12-17 11:31:15' +%s`.
  v->mutable_vehicle()->set_timestamp(1797507075ULL);
  const std::string feed = m.SerializeAsString();
  httplib::Client cli(server.url());
  cli.set_keep_alive(true);
  cli.set_read_timeout(10, 0);
  const httplib::Headers auth = {{"Authorization", "Bearer " + kToken}};
  auto r = cli.Post("/v1/lines/d/gtfs-rt", feed, "application/x-protobuf");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  r = cli.Post("/v1/lines/d/gtfs-rt", auth, "garbage", "application/x-protobuf");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_EQ(json::parse(r->body).at("field"), "body");
  r = cli.Post("/v1/lines/d/gtfs-rt", auth, std::string(kMaxFeedBody + 100, '\0'), "application/x-protobuf");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  r = cli.Post("/v1/lines/d/gtfs-rt", auth, feed, "application/octet-stream");  // the same client goes on
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json j = json::parse(r->body);
  EXPECT_EQ(j.at("decisions"), 1) << r->body;
  const json& d = j.at("results").at(0).at("decision");
  EXPECT_EQ(d.at("event_id"), "gtfs-rt:Bull 7:302:1797507075");
  EXPECT_DOUBLE_EQ(d.at("time").get<double>(), 75.0);
  EXPECT_EQ(d.at("bus"), 0);
  r = cli.Post("/v1/lines/d/gtfs-rt", auth, feed, "application/x-protobuf");  // the next poll: a retry
  ASSERT_TRUE(r);
  EXPECT_EQ(json::parse(r->body).at("retries"), 1);
  r = cli.Get("/metrics");
  ASSERT_TRUE(r);
  EXPECT_NE(r->body.find("debunch_requests_total{route=\"gtfs-rt\",code=\"200\"} 2"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("debunch_decisions_total{line=\"d\"} 1"), std::string::npos);
  EXPECT_EQ(server.terminate(), 0);
}

// An untrained but valid drl model for the training scenario, as `debunch train` writes.
std::string save_test_model(const testing::TempDir& dir) {
  const Scenario sc = load_scenario("beijing-line-16-train");
  PolicyModel m;
  m.policy = GaussianPolicy({8, 8});
  Rng rng(5);
  m.policy.initialize(rng);
  m.critic = Mlp(kStateSize, {8, 8}, 1);
  m.critic.initialize_orthogonal(rng, 1.0, 1.0);
  m.downstream = 3;
  m.scenario_name = sc.name;
  m.scenario_hash = scenario_hash(sc);
  m.episodes = 1;
  const std::string file = (dir / "model.json").string();
  save_model(file, m);
  return file;
}

TEST(ServeHttp, ReplayOfEveryControllerEqualsTheOfflineDecisions) {
  testing::TempDir dir("replay");
  const std::string model = save_test_model(dir);
  for (const std::string controller : {"none", "schedule", "backward", "two-way", "mpc", "drl"}) {
    SCOPED_TRACE(controller);
    std::vector<std::string> args = serve_args(dir, controller + ".db", controller, {"a", "b"});
    if (controller == "drl") args.insert(args.end(), {"--model", model});
    testing::ServeProcess server(args);
    ReplayOptions o = replay_options(server.url(), controller, {"a", "b"});
    if (controller == "drl") o.controller_options.models[""] = model;
    o.connections = 2;
    const ReplayReport r = replay(o);
    EXPECT_EQ(r.decisions, 2 * 6 * 21);
    EXPECT_EQ(r.mismatches, 0) << (r.problems.empty() ? "" : r.problems.front());
    EXPECT_LE(r.max_difference, 1e-9);
    // A second replay of the same day is all retries: the stored decisions, nothing new.
    const ReplayReport again = replay(o);
    EXPECT_EQ(again.mismatches, 0);
    httplib::Client cli(server.url());
    EXPECT_EQ(json::parse(cli.Get("/v1/lines/a/state")->body).at("events").get<int>(), 6 * 21);
  }
}

// kill -9 while the replay runs; the replay keeps retrying the same event ids while the
// service is restarted on the same database and port. Every decision must still equal
// the offline one and the final state must equal an uninterrupted run's.
TEST(ServeHttp, CrashUnderLoadLosesNothing) {
  testing::TempDir dir("crash");
  const int port = testing::free_port();
  auto server = std::make_unique<testing::ServeProcess>(serve_args(dir, "crash.db", "mpc"), port);
  ReplayOptions o = replay_options(server->url(), "mpc");
  o.rate = 400;  // about 0.3 s for the day of 126 arrivals
  std::atomic<bool> finished{false};
  ReplayReport report;
  std::string failure;
  std::thread client([&] {
    try {
      report = replay(o);
    } catch (const std::exception& e) {
      failure = e.what();
    }
    finished = true;
  });
  // Kill once a third of the day is stored, then restart on the same database and port.
  httplib::Client probe(server->url());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    auto r = probe.Get("/v1/lines/a/state");
    if (r && json::parse(r->body).at("events").get<int>() >= 40) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  server->kill9();
  EXPECT_FALSE(finished.load());
  server = std::make_unique<testing::ServeProcess>(serve_args(dir, "crash.db", "mpc"), port);
  client.join();
  ASSERT_TRUE(failure.empty()) << failure;
  EXPECT_EQ(report.mismatches, 0) << (report.problems.empty() ? "" : report.problems.front());
  EXPECT_EQ(report.decisions, 6 * 21);
  EXPECT_GT(report.retries, 0);

  testing::ServeProcess straight(serve_args(dir, "straight.db", "mpc"));
  ASSERT_EQ(replay(replay_options(straight.url(), "mpc")).mismatches, 0);
  httplib::Client a(server->url()), b(straight.url());
  EXPECT_EQ(json::parse(a.Get("/v1/lines/a/state")->body), json::parse(b.Get("/v1/lines/a/state")->body));
  EXPECT_EQ(json::parse(a.Get("/v1/lines/a/events")->body), json::parse(b.Get("/v1/lines/a/events")->body));
}

}  // namespace
}  // namespace debunch

namespace debunch {
namespace {

// The dashboard in a real browser (headless Chromium, Debian `chromium`): after a replay
// of the 6-bus training day, the rendered page has one trace per bus, one headway row per
// bus and the last 12 decisions.
TEST(ServeDashboard, RendersOneTracePerBusInHeadlessChromium) {
  testing::TempDir dir("dashboard");
  testing::ServeProcess server(serve_args(dir, "d.db", "headway"));
  ReplayOptions o = replay_options(server.url(), "headway");
  o.limit = 60;  // visits 0 ... 9 of the 6 buses
  ASSERT_EQ(replay(o).mismatches, 0);
  const std::string cmd = "timeout 120 chromium --headless --no-sandbox --disable-gpu --user-data-dir=" +
                          (dir / "profile").string() + " --virtual-time-budget=5000 --dump-dom " + server.url() +
                          "/ 2>/dev/null";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string dom;
  char buf[4096];
  size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) dom.append(buf, n);
  ASSERT_EQ(pclose(pipe), 0) << "chromium failed (scripts/setup.sh installs it)";
  const auto count = [&dom](const std::string& what) {
    size_t k = 0;
    for (size_t at = dom.find(what); at != std::string::npos; at = dom.find(what, at + 1)) ++k;
    return k;
  };
  EXPECT_EQ(count("class=\"trace\""), 6U) << dom.substr(0, 2000);
  EXPECT_EQ(count("<tr class=\"decision\">"), 12U);
  EXPECT_EQ(count("class=\"bar\""), 6U);
  EXPECT_NE(dom.find("60 events"), std::string::npos);
  // The newest decision is the first row: event 60.
  EXPECT_NE(dom.find("<tr class=\"decision\"><td>60</td>"), std::string::npos);
}

}  // namespace
}  // namespace debunch
