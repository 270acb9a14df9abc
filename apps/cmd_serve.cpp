// `debunch serve` and `debunch replay`: live control advice for a running line.
#include <fmt/format.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/serve/http.hpp"
#include "debunch/serve/replay.hpp"
#include "debunch/serve/service.hpp"

namespace debunch::cli {

namespace {
struct ControllerArgs {
  std::string controller = "none";
  ControllerOptions options;  // --gain, --backward-gain, --two-way-gain, --horizon, --model
  int downstream = 5;
};

// --controller, the controller flags every command shares, --downstream.
void add_serve_controller_options(CLI::App* cmd, ControllerArgs& c) {
  std::string names;
  for (const auto& n : controller_names()) names += (names.empty() ? "" : ", ") + n;
  cmd->add_option("--controller,-c", c.controller, "Controller: " + names)->capture_default_str();
  add_controller_options(*cmd, c.options);
  cmd->add_option("--downstream,-k", c.downstream, "Downstream buses k (Eq. 9-10); a drl model uses its own")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
}

// --clock-origin HH:MM or HH:MM:SS (hours 0 ... 47) in seconds after midnight.
int parse_clock_origin(const std::string& t) {
  const auto digit = [&t](std::size_t i) { return i < t.size() && t[i] >= '0' && t[i] <= '9'; };
  const bool shape = (t.size() == 5 || t.size() == 8) && digit(0) && digit(1) && t[2] == ':' && digit(3) &&
                     digit(4) && (t.size() == 5 || (t[5] == ':' && digit(6) && digit(7)));
  const int h = shape ? std::stoi(t.substr(0, 2)) : 0, m = shape ? std::stoi(t.substr(3, 2)) : 0;
  const int s = shape && t.size() == 8 ? std::stoi(t.substr(6, 2)) : 0;
  if (!shape || h > 47 || m > 59 || s > 59) throw Error("--clock-origin " + t + ": expected HH:MM or HH:MM:SS");
  return h * 3600 + m * 60 + s;
}

}  // namespace

void register_serve(CLI::App& app) {
  auto c = std::make_shared<ControllerArgs>();
  auto lines = std::make_shared<std::vector<std::string>>();
  auto db = std::make_shared<std::string>();
  auto token_file = std::make_shared<std::string>();
  auto priv = std::make_shared<bool>(false);
  auto http = std::make_shared<HttpOptions>();
  auto timezone = std::make_shared<std::string>();
  auto clock_origin = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "serve",
      "Serve live control advice over HTTP: POST /v1/lines/LINE/arrivals with each bus arrival, get the "
      "hold, signal and cruise decision (or POST /v1/lines/LINE/gtfs-rt with a GTFS-realtime FeedMessage); "
      "state in a SQLite database; dashboard at /");
  cmd->add_option("--line", *lines, "NAME=SCENARIO (built-in name or TOML file); repeatable")->required();
  add_serve_controller_options(cmd, *c);
  cmd->add_option("--db", *db, "SQLite database of the lines' events (created; a restart resumes from it)")
      ->required();
  cmd->add_option("--token-file", *token_file, "File holding the bearer token that writes need")->required();
  cmd->add_flag("--private", *priv, "Reads need the token too");
  cmd->add_option("--host", http->host, "Address to listen on")->capture_default_str();
  cmd->add_option("--port", http->port, "Port (0: any free port, printed)")
      ->capture_default_str()
      ->check(CLI::Range(0, 65535));
  cmd->add_option("--threads", http->threads, "Connections served at once (one thread each)")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  cmd->add_option("--timeout", http->timeout_s, "Read, write and keep-alive timeout, s")
      ->capture_default_str()
      ->check(CLI::Range(1, 3600));
  cmd->add_option("--timezone", *timezone,
                  "GTFS-realtime: the agency's time zone, e.g. America/New_York (default: the scenario's "
                  "[source].timezone, else UTC)");
  cmd->add_option("--clock-origin", *clock_origin,
                  "GTFS-realtime: local clock time HH:MM[:SS] of the lines' t = 0 (default: the scenario's "
                  "[source].from, else 00:00)");
  cmd->add_option("--cert", http->cert, "TLS certificate (PEM); with --key");
  cmd->add_option("--key", http->key, "TLS private key (PEM); with --cert");
  cmd->callback([=] {
    ServeConfig config;
    for (const std::string& l : *lines) {
      const auto eq = l.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == l.size()) {
        throw Error("--line " + l + ": expected NAME=SCENARIO");
      }
      config.lines.push_back({l.substr(0, eq), l.substr(eq + 1)});
    }
    config.controller = c->controller;
    config.controller_options = c->options;
    config.downstream = c->downstream;
    config.db = *db;
    config.token = read_token_file(*token_file);
    config.private_reads = *priv;
    config.timezone = *timezone;
    if (!clock_origin->empty()) config.clock_origin = parse_clock_origin(*clock_origin);
    check_tls(*http);  // before the database is created: a failed start leaves nothing behind
    Service service(config);
    bool listening = false;
    try {
      serve_http(service, *http, [&](int port) {
        listening = true;
        std::string names;
        for (const auto& l : config.lines) names += (names.empty() ? "" : ", ") + l.name;
        fmt::print("debunch serve: listening on {}://{}:{} (lines {}; controller {})\n",
                   http->cert.empty() ? "http" : "https", http->host, port, names, config.controller);
        std::fflush(stdout);
      });
    } catch (...) {
      if (!listening) service.abandon_new_database();  // e.g. the port is in use
      throw;
    }
    fmt::print("debunch serve: stopped\n");
  });
}

void register_replay(CLI::App& app) {
  auto c = std::make_shared<ControllerArgs>();
  auto o = std::make_shared<ReplayOptions>();
  auto token_file = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "replay",
      "Simulate a day offline, send its arrivals to a running `debunch serve` in time order, check every "
      "answer equals the offline decision (1e-9), report throughput and latency");
  cmd->add_option("--url", o->url, "The service")->capture_default_str();
  cmd->add_option("--line", o->lines, "Line NAME; repeatable: line l replays seed + l")->required();
  cmd->add_option("--scenario", o->scenario, "The lines' scenario (as given to serve)")->capture_default_str();
  add_serve_controller_options(cmd, *c);
  cmd->add_option("--seed", o->seed, "Random seed of the day")->capture_default_str();
  cmd->add_option("--rate", o->rate, "Requests per second over all connections (0: as fast as answered)")
      ->capture_default_str();
  cmd->add_option("--connections", o->connections, "Connections; each carries whole lines, in order")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  cmd->add_option("--token-file", *token_file, "File holding the bearer token")->required();
  cmd->add_option("--retry-seconds", o->retry_seconds, "Retry a failed request (same event_id) this long")
      ->capture_default_str();
  cmd->add_option("--limit", o->limit, "Send only the first N arrivals of each line (0: all)")
      ->capture_default_str();
  cmd->callback([=] {
    ReplayOptions opts = *o;
    opts.controller = c->controller;
    opts.controller_options = c->options;
    opts.downstream = c->downstream;
    opts.token = read_token_file(*token_file);
    const ReplayReport r = replay(opts);
    fmt::print("replayed {} decisions on {} line(s) in {:.2f} s: {:.0f} decisions/s; latency p50 {:.3f} ms, "
               "p95 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms; {} retries\n",
               r.decisions, opts.lines.size(), r.seconds, static_cast<double>(r.decisions) / r.seconds, r.p50_ms,
               r.p95_ms, r.p99_ms, r.max_ms, r.retries);
    if (r.mismatches > 0) {
      for (const auto& p : r.problems) fmt::print(stderr, "  {}\n", p);
      throw Error(std::to_string(r.mismatches) + " answers differ from the offline decisions (largest difference " +
                  fmt::format("{:g}", r.max_difference) + ")");
    }
    fmt::print("every answer equals the offline decision (largest difference {:g})\n", r.max_difference);
  });
}

}  // namespace debunch::cli
