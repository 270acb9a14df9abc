// The subcommands of the `debunch` executable: a thin layer over the library.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "debunch/control/controllers.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/scenario/scenario.hpp"
#include "debunch/sumo/network.hpp"
#include "options.hpp"

namespace debunch::cli {

// The flags simulate, evaluate, bound and sweep share.
struct Common {
  std::string scenario = "beijing-line-16";
  uint64_t seed = 0;
  std::string out;
  int downstream = 5;
  ControllerOptions controller;  // --gain, --backward-gain, --two-way-gain, --horizon, --model
  long long max_visits = kMaxVisits;
};
void add_common(CLI::App* cmd, Common& c);
ControllerOptions controller_options(const Common& c);
Scenario load_scenario(const Common& c);
std::string controller_list();
std::vector<std::string> split(const std::string& s);

// "42s", "3m05s"; "?" for a negative time.
std::string format_duration(double seconds);

void register_simulate(CLI::App& app);
void register_evaluate(CLI::App& app);
void register_bound(CLI::App& app);
void register_gtfs(CLI::App& app);  // import-gtfs, import-avl, plot-line
void register_scenario(CLI::App& app);  // scenario random

// A script of figures/ (e.g. "plot.py"): `given` if not empty, else where an install puts
// it (EXE/../share/debunch/figures/), else beside the sources this was built from, else
// beside the executable, else under the current directory; {} if none.
std::filesystem::path find_figure_script(const std::string& given, const char* file);
// A file of the sources by its relative path (figures/..., scenarios/examples/...), looked
// for as find_figure_script does; {} if none.
std::filesystem::path find_source_file(const std::filesystem::path& relative);

// Refuses a negative seed ("-1" would wrap to 2^64 - 1 in a uint64_t).
inline CLI::Validator non_negative_seed() {
  return CLI::Validator(
      [](const std::string& text) {
        return !text.empty() && text[0] == '-' ? "a seed is a non-negative integer, got " + text
                                               : std::string();
      },
      "");
}
void register_sweep(CLI::App& app);
void register_benchmark(CLI::App& app);  // cmd_benchmark.cpp

// `debunch serve` and `debunch replay` (cmd_serve.cpp; built when cpp-httplib and SQLite
// are found, DEBUNCH_HAVE_SERVE).
void register_serve(CLI::App& app);
void register_replay(CLI::App& app);

// `debunch sumo` and `evaluate --backend sumo` (cmd_sumo.cpp; docs/sumo.md).
struct SumoFlags {
  std::string net;   // network directory; empty: OUT/sumo
  double step = 1.0;
  int rounds = sumo::kCalibrationRounds;  // calibration rounds (at most; it stops within kCalibrationTolerance)
  int seeds = sumo::kCalibrationSeeds;    // uncontrolled runs per round
  double time_to_teleport = -1.0;         // SUMO's --time-to-teleport, s; < 0: never
};
void add_sumo_options(CLI::App* cmd, SumoFlags& f);
void register_sumo(CLI::App& app);
void evaluate_sumo(const Common& c, const std::vector<std::string>& names, const std::vector<uint64_t>& seeds,
                   int threads, const SumoFlags& flags);
// What evaluate_sumo computes, without printing (it also writes the same files under c.out).
struct SumoEvaluation {
  std::string scenario;
  Evaluation evaluation;
  std::vector<double> cross_street_delay;  // per controller: mean over seeds, s per cross-street car
  double calibration_max_error = 0.0;      // worst segment's |T_j - r_j| / r_j
  double calibration_mean_error = 0.0;     // over the loop
  size_t runs = 0;
  int workers = 0;
  std::string markdown;                    // evaluation_markdown of the SUMO world
};
SumoEvaluation run_sumo_evaluation(const Common& c, const std::vector<std::string>& names,
                                   const std::vector<uint64_t>& seeds, int threads, const SumoFlags& flags);
// `reproduce --sumo` (reproduce_sumo.cpp): every controller in both worlds on `seeds`, for
// each scenario; files under out/sumo/NAME/, figures under out/figures/ (when
// `compare_script` is given). Returns the report section (Markdown).
struct ReproduceSumoOptions {
  std::filesystem::path out;            // reproduce's --out
  std::filesystem::path model;          // drl: the run's M5
  std::vector<std::string> scenarios;   // built-in names or files
  std::vector<uint64_t> seeds;
  int workers = 0;                      // threads and SUMO processes at a time (0: hardware threads)
  std::string python;                   // interpreter for the figure
  std::filesystem::path compare_script; // figures/sumo_compare.py; empty: no figure
  std::function<void(const std::string&)> log;  // progress lines
};
std::string reproduce_sumo(const ReproduceSumoOptions& options);

// Whether this build has the SUMO backend; require_sumo() throws the install hint if not.
bool have_sumo();
void require_sumo();

// Adds --max-visits N: the scenario's visit limit (ScenarioLimits), stored in `max_visits`.
void add_max_visits_option(CLI::App& cmd, long long& max_visits);

}  // namespace debunch::cli

// Defined in their own files by the learning and experiment modules.
void register_train(CLI::App& app);
void register_reproduce(CLI::App& app);
