// Sensitivity sweeps (`debunch sweep`): a scenario edited at dotted keys over a Cartesian
// grid of values, every point evaluated over seeds like `evaluate` (every controller on
// the same draws, model.md §6-7), with finished points kept on disk so that an interrupted
// sweep continues where it stopped. Under MPI the (point, seed) pairs are spread over the
// ranks (parallel.hpp); the results do not depend on the number of ranks or threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "debunch/eval/evaluation.hpp"
#include "debunch/scenario/scenario.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch {

// One swept key and its values, in the order given. Values are kept as text (as typed,
// or as a range expands them) and become TOML values by KeyEdit's rules.
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};

// Limits that keep a mistyped range from exhausting the machine.
inline constexpr size_t kMaxSweepValues = 10000;   // per axis
inline constexpr size_t kMaxSweepPoints = 100000;  // in the grid

// Parses one --set argument, `KEY=ITEM,ITEM,...`. KEY is dotted (`stations.volume_cost`),
// each part letters, digits, `_` or `-`. An ITEM is a value, or a range `start:stop:step`
// of numbers: start, start + step, ... up to stop inclusive (a value within 1e-9 steps of
// stop counts as stop, and each value is rounded to 12 significant digits, so 0:1:0.1 gives
// 0, 0.1, ..., 0.9, 1); integers when start and step are integers; step may be negative
// when stop < start, never 0. Throws debunch::Error naming the argument.
SweepAxis parse_sweep_axis(std::string_view arg);

// The grid: every combination of the axes' values, the first axis varying slowest; each
// point's scenario loaded with the edits and validated before anything runs.
struct SweepPlan {
  std::vector<SweepAxis> axes;
  std::vector<std::vector<std::string>> points;  // [point][axis] value
  std::vector<Scenario> scenarios;               // [point]
};
// Throws debunch::Error for a repeated key, too many points, or a point whose scenario
// does not validate ("sweep point stations.signals=-1: <the scenario error>").
SweepPlan plan_sweep(const std::string& scenario, const std::vector<SweepAxis>& axes,
                     const ScenarioLimits& limits = {});
// "key=value, key=value" of point `p`.
std::string point_label(const SweepPlan& plan, size_t p);

struct SweepProgress {
  size_t done = 0;     // points finished, resumed ones included
  size_t total = 0;
  size_t resumed = 0;  // points read back from a previous run
  double elapsed_seconds = 0.0;
  double eta_seconds = -1.0;  // -1 before the first point of this run has finished
};

struct SweepOptions {
  std::vector<uint64_t> seeds;
  SimulationOptions base;
  int threads = 0;  // per rank; <= 0: the machine's hardware threads shared among its ranks
  // Finished points go to `out`/points/NNNNNN.csv (evaluation_seeds.csv of the point, after
  // one line naming the sweep), each written atomically as soon as it is done (by rank 0;
  // empty: no point files, and nothing to resume).
  std::filesystem::path out;
  // false: start afresh (earlier point files are removed); true: keep finished points of
  // the same sweep (a point file of another sweep is an error).
  bool resume = false;
  // Extra settings that change results but are not in the plan (controller gains, model
  // files); a resume with other settings is refused.
  std::string settings;
  std::function<void(const SweepProgress&)> progress;  // called on rank 0 after each round
};

struct SweepResult {
  std::vector<std::string> keys;
  std::vector<std::vector<std::string>> points;  // [point][axis] value
  std::vector<Evaluation> evaluations;           // [point]
  size_t resumed = 0;
};

SweepResult run_sweep(const SweepPlan& plan, const std::vector<NamedController>& controllers,
                      const SweepOptions& options);

// sweep.csv: the swept keys, then controller,measure,mean,ci_low,ci_high (one row per
// point, controller and measure, as evaluation.csv).
std::string sweep_csv(const SweepResult& r);
// sweep_seeds.csv: the swept keys, then controller,seed,measure,value.
std::string sweep_seeds_csv(const SweepResult& r);

}  // namespace debunch
