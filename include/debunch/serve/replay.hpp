// `debunch replay`: simulates a day of a line offline, sends its arrivals to a
// running `debunch serve` in time order and checks that every answer is the decision the
// offline run took (same controller, same draws) to 1e-9; measures throughput and latency.
#pragma once

#include <string>
#include <vector>

#include "debunch/control/controllers.hpp"

namespace debunch {

struct ReplayOptions {
  std::string url = "http://127.0.0.1:8080";
  std::vector<std::string> lines;  // each replays its own day: seed, seed + 1, ...
  std::string scenario = "beijing-line-16";
  std::string controller = "none";
  ControllerOptions controller_options;
  int downstream = 5;
  unsigned long long seed = 0;
  double rate = 0.0;    // requests/s over all connections; 0: as fast as answered
  int connections = 1;  // line l goes over connection l mod K (a line's events stay in order)
  std::string token;
  double retry_seconds = 30.0;  // a failed request (refused, reset) is retried this long
  long long limit = 0;          // send only the first `limit` events of each line (0: all)
};

struct ReplayReport {
  long long decisions = 0;
  long long mismatches = 0;
  double max_difference = 0.0;
  long long retries = 0;
  double seconds = 0.0;
  double p50_ms = 0.0, p95_ms = 0.0, p99_ms = 0.0, max_ms = 0.0;
  std::vector<std::string> problems;  // the first few mismatches or refusals, for the user
};

// Throws debunch::Error for bad options and when the service stays unreachable.
ReplayReport replay(const ReplayOptions& options);

}  // namespace debunch
