// The benchmark of controllers: every controller on many lines
// (built-in, files, generated), each over the same seeds with common random numbers as in
// evaluate(), and the clairvoyant bound (bounds.hpp) on the first few of those seeds; one
// table of total cost and RMS deviations over the noise floor per line and controller.
//
// Seeds run in parallel through evaluate() (threads, and seed blocks per MPI rank); the
// bound's (line, seed) solves are shared out over threads and ranks the same way. The
// result does not depend on the thread or rank count.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "debunch/eval/evaluation.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/scenario/scenario.hpp"

namespace debunch {

// The held-out generated lines: generator seeds 1000001 ... 1000020 of
// random_scenario (scenario_random.hpp), never used for training (training draws its
// lines from small seeds; docs/benchmark.md lists these).
inline constexpr uint64_t kHeldOutFirstSeed = 1000001;
inline constexpr int kHeldOutLines = 20;
std::vector<uint64_t> held_out_seeds();

// Generator seeds from text: "A:B" (inclusive), "A,B,..." or a mix; "none" or "" for none.
// Throws debunch::Error naming `what` (e.g. "--generated") on bad text.
std::vector<uint64_t> parse_seed_list(const std::string& text, const std::string& what);

// The generated line of `seed`, named random-SEED, origin "generated seed SEED".
struct BenchmarkLine;
BenchmarkLine generated_line(uint64_t seed);

struct BenchmarkLine {
  std::string name;    // shown in the table (the scenario's name)
  std::string origin;  // "built-in", "generated seed S" or the file given
  bool generated = false;  // a held-out generated line (summarized apart)
  Scenario scenario;
};

struct BenchmarkOptions {
  std::vector<uint64_t> seeds;  // evaluation seeds of every line
  int bound_seeds = 5;          // the clairvoyant bound on the first this many (0: none)
  SimulationOptions base;       // downstream k
  int threads = 0;              // per rank; <= 0: the machine's threads shared among ranks
  // Called on rank 0 after each line (index, lines, seconds since the start).
  std::function<void(size_t line, size_t lines, double seconds)> progress;
};

// One cell of the table: a controller (or "clairvoyant") on a line.
struct BenchmarkCell {
  std::string line;
  std::string origin;
  bool generated = false;
  std::string controller;
  size_t seeds = 0;             // seeds averaged (the bound: bound_seeds)
  Interval total_cost;          // mean and 95% CI over seeds (model.md §7 total_cost)
  double rms_schedule_deviation = 0.0;  // mean over seeds of the run's RMS e (s)
  double rms_headway_deviation = 0.0;   // mean over seeds of the run's RMS d (s)
  double noise_floor = 0.0;     // of the line (evaluation.hpp)
  // Mean total cost over mean `mpc` cost on the same seeds; NaN without mpc in the list.
  double cost_over_mpc = 0.0;
  std::string note;             // why a cell is empty (the bound in passenger mode)
};

struct BenchmarkResult {
  std::vector<std::string> controllers;  // as given, then "clairvoyant" when bounded
  std::vector<BenchmarkCell> cells;      // line-major, controllers in order
  size_t seeds = 0;
  int bound_seeds = 0;
  double seconds = 0.0;                  // wall time of the run
};

// Throws debunch::Error for no lines, no controllers, no seeds, or more bound seeds than
// seeds. The bound is skipped (a note in its cell) on passenger-mode lines, where it is not
// defined (bounds.hpp).
BenchmarkResult run_benchmark(const std::vector<BenchmarkLine>& lines,
                              const std::vector<NamedController>& controllers,
                              const BenchmarkOptions& options);

// benchmark.csv: line,origin,controller,seeds,total_cost,total_cost_ci_low,
// total_cost_ci_high,rms_schedule_deviation,rms_headway_deviation,noise_floor,
// rms_schedule_over_floor,rms_headway_over_floor,cost_over_mpc,note (exact doubles).
std::string benchmark_csv(const BenchmarkResult& r);
// benchmark.md: one row per line, one column per controller, "cost · e/floor · d/floor";
// then, over the generated lines, the median and worst cost / mpc of each controller.
std::string benchmark_markdown(const BenchmarkResult& r);

}  // namespace debunch
