// The subcommands of the `debunch` executable: a thin layer over the library.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

namespace debunch::cli {

void register_simulate(CLI::App& app);
void register_evaluate(CLI::App& app);
void register_bound(CLI::App& app);

// Adds --model NAME=FILE / --model FILE (repeatable) and returns its storage.
std::vector<std::string>& add_model_option(CLI::App& cmd);

}  // namespace debunch::cli

// Defined in their own files by the learning and experiment modules.
void register_train(CLI::App& app);
void register_reproduce(CLI::App& app);
