#include <CLI/CLI.hpp>
void register_train(CLI::App&) {}
