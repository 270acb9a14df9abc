// `debunch scenario random`: a generated line written as a scenario file.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/scenario/scenario_random.hpp"

namespace debunch::cli {

namespace {

struct RandomArgs {
  uint64_t seed = 1;
  std::string stations = "8:30";
  int buses = 0;
  double correlation = 0.0;
  std::string out;
};

// "A:B" (or "A": exactly A stations).
void parse_station_range(const std::string& text, RandomScenarioOptions& o) {
  const size_t colon = text.find(':');
  auto whole = [&](const std::string& part) {
    size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(part, &used);
    } catch (const std::exception&) {
      used = std::string::npos;
    }
    if (part.empty() || used != part.size())
      throw Error("--stations: expected A:B (whole numbers, e.g. 8:30), got '" + text + "'");
    return v;
  };
  o.min_stations = whole(text.substr(0, colon));
  o.max_stations = colon == std::string::npos ? o.min_stations : whole(text.substr(colon + 1));
}

}  // namespace

void register_scenario(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("scenario", "Scenario tools: `scenario random` writes a generated line");
  cmd->require_subcommand(1);
  auto a = std::make_shared<RandomArgs>();
  CLI::App* rnd = cmd->add_subcommand(
      "random",
      "Write a valid, varied line drawn from --seed (ranges: docs/scenario-random.md); the same seed gives "
      "the same file on any machine");
  rnd->add_option("--seed", a->seed, "Generator seed")->capture_default_str()->check(non_negative_seed());
  rnd->add_option("--stations", a->stations, "Number of stations, drawn uniformly in A:B")->capture_default_str();
  rnd->add_option("--buses", a->buses, "Number of buses (default: drawn; with 2+ loops enough to cover the cycle)")
      ->check(CLI::Range(1, 1000));
  rnd->add_option("--correlation", a->correlation,
                  "[disturbance.delay].correlation PHI in [0, 1): correlation of consecutive buses' delays on "
                  "a segment (docs/model.md 2.3); 0 writes no key")
      ->capture_default_str();
  rnd->add_option("--out", a->out, "Scenario file to write (atomically); '-' or absent: standard output");
  rnd->callback([a, rnd] {
    RandomScenarioOptions o;
    parse_station_range(a->stations, o);
    if (rnd->get_option("--buses")->count() > 0) o.buses = a->buses;
    o.correlation = a->correlation;
    const Scenario s = random_scenario(a->seed, o);
    const std::string text = "# " + s.description + "\n" + format_scenario(s);
    if (a->out.empty() || a->out == "-") {
      std::fputs(text.c_str(), stdout);
    } else {
      write_file_atomic(a->out, text);
      std::fprintf(stderr, "scenario: %s, wrote %s\n", s.description.c_str(), a->out.c_str());
    }
  });
}

}  // namespace debunch::cli
