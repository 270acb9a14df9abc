#include "debunch/serve/replay.hpp"

#include <fmt/format.h>
#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {
constexpr double kTolerance = 1e-9;
constexpr std::size_t kMaxProblems = 10;

struct Planned {
  std::string body;
  const VisitRecord* record = nullptr;
  int bus = 0, visit = 0;
};

// One line's day: its offline records and the requests in event order (time, ties by
// bus: the simulator's order, model.md §2.4).
struct Day {
  std::string line;
  std::vector<VisitRecord> records;
  std::vector<Planned> requests;
};

Day plan_day(const std::string& line, const Schedule& schedule, const NamedController& named,
             const SimulationOptions& base, unsigned long long seed, long long limit) {
  Day day;
  day.line = line;
  const Trace trace = DisturbanceModel(schedule).sample(seed);
  auto ctl = named.make();
  day.records = simulate(schedule, trace, *ctl, base);
  const int buses = schedule.scenario().buses, visits = schedule.visits_per_bus();
  for (int i = 0; i < buses; ++i)
    for (int p = 0; p < visits; ++p) {
      Planned q;
      q.bus = i;
      q.visit = p;
      q.record = &day.records[static_cast<std::size_t>(i) * static_cast<std::size_t>(visits) + static_cast<std::size_t>(p)];
      day.requests.push_back(q);
    }
  std::sort(day.requests.begin(), day.requests.end(), [](const Planned& x, const Planned& y) {
    const double a = x.record->arrival, b = y.record->arrival;
    return a < b || (a == b && x.bus < y.bus);
  });
  if (limit > 0 && static_cast<long long>(day.requests.size()) > limit) day.requests.resize(static_cast<std::size_t>(limit));
  for (Planned& q : day.requests) {
    json j;
    j["event_id"] = "replay-" + std::to_string(seed) + "-" + std::to_string(q.bus) + "-" + std::to_string(q.visit);
    j["bus"] = q.bus;
    j["visit"] = q.visit;
    j["time"] = q.record->arrival;
    if (q.record->has_move) j["dwell"] = q.record->dwell;
    q.body = j.dump();
  }
  return day;
}

// The largest difference between an answer and the offline decision (infinite when a
// field is missing or not a number).
double difference(const json& a, const VisitRecord& r) {
  double worst = 0.0;
  const auto cmp = [&](const char* key, double want) {
    if (!a.contains(key) || !a[key].is_number()) {
      worst = INFINITY;
      return;
    }
    worst = std::max(worst, std::abs(a[key].get<double>() - want));
  };
  cmp("headway", r.headway);
  cmp("schedule_deviation", r.schedule_deviation);
  cmp("weighted_headway_deviation", r.weighted_headway_deviation);
  if (r.has_move) {
    cmp("hold", r.u.hold);
    cmp("signal", r.u.signal);
    cmp("cruise", r.u.cruise);
    cmp("depart_at", r.departure);
  }
  return worst;
}

double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}
}  // namespace

ReplayReport replay(const ReplayOptions& o) {
  if (o.lines.empty()) throw Error("replay: give --line");
  if (o.connections < 1) throw Error("replay: --connections must be at least 1");
  if (!(o.rate >= 0.0) || !std::isfinite(o.rate)) {
    throw Error("replay: --rate must be a finite number >= 0 (requests/s), not " + fmt::format("{}", o.rate));
  }
  // NaN compares false both ways: it would retry forever or never.
  if (!(o.retry_seconds >= 0.0) || !std::isfinite(o.retry_seconds)) {
    throw Error("replay: --retry-seconds must be a finite number >= 0, not " + fmt::format("{}", o.retry_seconds));
  }
  if (o.retry_seconds > 86400.0) throw Error("replay: --retry-seconds must be at most 86400 (a day)");
  if (o.limit < 0) throw Error("replay: --limit must be >= 0 (0: all), not " + std::to_string(o.limit));
  if (o.downstream < 1) throw Error("replay: --downstream must be at least 1");
  const Scenario scenario = load_scenario(o.scenario);
  const Schedule schedule(scenario);
  const NamedController named = make_controller(o.controller, o.controller_options);
  SimulationOptions base;
  base.downstream = o.downstream;
  std::vector<Day> days;
  for (std::size_t l = 0; l < o.lines.size(); ++l) {
    days.push_back(plan_day(o.lines[l], schedule, named, base, o.seed + l, o.limit));
  }
  long long total = 0;
  for (const Day& d : days) total += static_cast<long long>(d.requests.size());
  // Pacing: request n of the whole replay is sent no earlier than start + n / rate.
  const double per_connection_rate = o.rate > 0 ? o.rate / std::min<double>(o.connections, static_cast<double>(days.size())) : 0.0;

  ReplayReport report;
  std::mutex mutex;
  std::vector<double> latencies;
  latencies.reserve(static_cast<std::size_t>(total));
  std::string fatal;
  const auto start = Clock::now();
  const auto worker = [&](int k) {
    httplib::Client cli(o.url);
    cli.set_keep_alive(true);
    cli.set_tcp_nodelay(true);
    cli.set_connection_timeout(2, 0);
    cli.set_read_timeout(10, 0);
    cli.set_write_timeout(10, 0);
    const httplib::Headers headers = {{"Authorization", "Bearer " + o.token}};
    std::vector<double> mine;
    long long sent = 0, retries = 0, mismatches = 0;
    double worst = 0.0;
    std::vector<std::string> problems;
    for (std::size_t l = static_cast<std::size_t>(k); l < days.size(); l += static_cast<std::size_t>(o.connections)) {
      const Day& day = days[l];
      const std::string path = "/v1/lines/" + day.line + "/arrivals";
      for (const Planned& q : day.requests) {
        if (per_connection_rate > 0) {
          std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                    std::chrono::duration<double>(static_cast<double>(sent) / per_connection_rate)));
        }
        ++sent;
        const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.retry_seconds));
        for (;;) {
          const auto t0 = Clock::now();
          const httplib::Result res = cli.Post(path, headers, q.body, "application/json");
          const auto t1 = Clock::now();
          if (res && res->status != 503) {
            mine.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
            double diff = INFINITY;
            std::string what;
            if (res->status == 200) {
              const json a = json::parse(res->body, nullptr, false);
              diff = a.is_discarded() ? INFINITY : difference(a, *q.record);
              what = "answer " + res->body;
            } else {
              what = "status " + std::to_string(res->status) + " " + res->body;
            }
            worst = std::max(worst, diff);
            if (!(diff <= kTolerance)) {
              ++mismatches;
              if (problems.size() < kMaxProblems) {
                problems.push_back(day.line + " bus " + std::to_string(q.bus) + " visit " + std::to_string(q.visit) + ": " + what);
              }
            }
            break;
          }
          if (Clock::now() > deadline) {
            const std::lock_guard lock(mutex);
            fatal = "replay: " + o.url + path + " did not answer for " + std::to_string(o.retry_seconds) + " s (" +
                    (res ? "status " + std::to_string(res->status) : httplib::to_string(res.error())) + ")";
            return;
          }
          ++retries;  // the same event_id again: the service answers a retry from its store
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
      }
    }
    const std::lock_guard lock(mutex);
    report.decisions += static_cast<long long>(mine.size());
    report.mismatches += mismatches;
    report.retries += retries;
    report.max_difference = std::max(report.max_difference, worst);
    latencies.insert(latencies.end(), mine.begin(), mine.end());
    for (auto& p : problems) {
      if (report.problems.size() < kMaxProblems) report.problems.push_back(std::move(p));
    }
  };
  std::vector<std::thread> threads;
  const int k = std::min<int>(o.connections, static_cast<int>(days.size()));
  threads.reserve(static_cast<std::size_t>(k));
  for (int c = 0; c < k; ++c) threads.emplace_back(worker, c);
  for (auto& t : threads) t.join();
  report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (!fatal.empty()) throw Error(fatal);
  report.p50_ms = percentile(latencies, 0.50);
  report.p95_ms = percentile(latencies, 0.95);
  report.p99_ms = percentile(latencies, 0.99);
  report.max_ms = latencies.empty() ? 0.0 : *std::max_element(latencies.begin(), latencies.end());
  return report;
}

}  // namespace debunch
