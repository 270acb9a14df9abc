// The subcommands of the `debunch` executable: a thin layer over the library.
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "debunch/controllers.hpp"

namespace debunch::cli {

void register_simulate(CLI::App& app);
void register_evaluate(CLI::App& app);
void register_bound(CLI::App& app);

// `debunch serve` and `debunch replay` (cmd_serve.cpp; built when cpp-httplib and SQLite
// are found, DEBUNCH_HAVE_SERVE).
void register_serve(CLI::App& app);
void register_replay(CLI::App& app);

// --model values (FILE, or NAME=FILE per learned controller) into o.models.
void add_model_files(ControllerOptions& o, const std::vector<std::string>& models);

// Adds --max-visits N: the scenario's visit limit (ScenarioLimits), stored in `max_visits`.
void add_max_visits_option(CLI::App& cmd, long long& max_visits);

}  // namespace debunch::cli

// Defined in their own files by the learning and experiment modules.
void register_train(CLI::App& app);
void register_reproduce(CLI::App& app);
