// Reading scenario files (model.md §5), disturbance traces (model.md §2.7) and empirical delay data
// (model.md §2.3). I/O lives here, at the edge: the core types know nothing of files.
// Every error is a debunch::Error naming the file, the key or line, and what is wrong.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "debunch/model/disturbance.hpp"
#include "debunch/scenario/scenario.hpp"

namespace debunch {

// One edit of a scenario before it is read: a dotted key as in scenarios/README.md
// ("service.headway", "stations.volume_cost", "disturbance.delay.std") and its value as
// text (an integer, a float, true/false, else a string). A [stations] field given one
// value gets it at every station; a `stations.volume_cost` edit replaces `volume_vc`.
// Missing tables are created. The edited scenario is validated like a file.
struct KeyEdit {
  std::string key;
  std::string value;
};

// Parses and validates a scenario from TOML text. `source` names the file in messages;
// relative paths inside it (the empirical delay file) are resolved against `base_dir`.
// `limits`: see validate().
// `edits` are applied to the TOML before it is read.
Scenario parse_scenario(std::string_view toml_text, const std::string& source,
                        const std::filesystem::path& base_dir = {}, const ScenarioLimits& limits = {},
                        const std::vector<KeyEdit>& edits = {});

// A built-in scenario by name, or else a TOML file by path.
Scenario load_scenario(const std::string& name_or_path, const ScenarioLimits& limits = {},
                       const std::vector<KeyEdit>& edits = {});

// The scenario as a TOML scenario file (model.md §5) with every key written out: parse_scenario
// reads it back to an equal Scenario (every field but `source`). An empirical delay model
// keeps its `file` key (the samples stay in that file, relative to the TOML's directory).
std::string format_scenario(const Scenario& scenario);

// Names of the built-in scenarios, sorted.
std::vector<std::string> builtin_scenario_names();

// Empirical delays: CSV with header `segment,delay`; returns the samples per segment
// (index = segment j in 0 ... segments-1). Every segment needs at least one row.
std::vector<std::vector<double>> load_empirical_delays(const std::filesystem::path& path,
                                                       int segments);
std::vector<std::vector<double>> parse_empirical_delays(std::string_view csv_text,
                                                        const std::string& source,
                                                        int segments);

// A disturbance trace for `schedule`'s scenario (model.md §2.7): header
// `bus,visit,delay,demand_noise`, one row per (bus, visit < L*N), any order.
Trace load_trace(const std::filesystem::path& path, const Scenario& scenario);
Trace parse_trace(std::string_view csv_text, const std::string& source, const Scenario& scenario);

// Writes a trace in the same format (rows sorted by bus, then visit).
std::string format_trace(const Trace& trace);

}  // namespace debunch
