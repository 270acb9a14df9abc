// Evaluation over seeds (model.md §6-7): every controller on the same draws for each seed
// (common random numbers), measures per seed, and their mean with a 95% confidence
// interval. Seeds run in parallel threads; results do not depend on the thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "debunch/control/controller.hpp"
#include "debunch/eval/measures.hpp"

namespace debunch {

// Makes a fresh controller (one per thread: controllers may keep state).
using ControllerFactory = std::function<std::unique_ptr<Controller>()>;

struct NamedController {
  std::string name;
  ControllerFactory make;
};

struct Evaluation {
  std::vector<std::string> controllers;
  std::vector<uint64_t> seeds;
  std::vector<std::vector<Measures>> measures;  // [controller][seed index]
  // The noise floor of model.md §7: the RMS of the per-move delay std (s). With
  // independent delays, no causal controller brings its pooled RMS schedule deviation
  // below it in expectation, where pooled means over all arrivals of all seeds,
  // sqrt(mean over seeds of the run's mean e^2). One seed's RMS, or the mean of per-seed
  // RMS values (what evaluation_markdown's "/ noise floor" rows print now), can fall
  // below it (Jensen). RMS e and d together: the finite-chain frontier of docs/frontier.md.
  double noise_floor = 0.0;
  // Measures reported: model.md §7's, plus model.md §9's in passenger mode (measure_count()).
  size_t measure_count = kMeasureNames.size();
};

// The one loop over seeds behind evaluate() and the Python binding: every controller
// runs on the draws of each seed (or on `fixed` when given), seeds shared out over
// `threads` threads (<= 0: hardware threads), and `each(controller, seed index,
// simulation)` is called after each run, from the worker thread (each call writes its own
// slot). The first exception of any worker stops the others and is rethrown here.
using RunCallback = std::function<void(size_t controller, size_t seed, const Simulation& simulation)>;
void run_seeds(const Schedule& schedule, const std::vector<NamedController>& controllers,
               const std::vector<uint64_t>& seeds, SimulationOptions base, int threads,
               const Trace* fixed, const RunCallback& each);

// Runs every controller on seeds `seeds`; `threads` <= 0 means hardware threads (shared
// among the MPI ranks of a machine). Under MPI the seeds are split into one contiguous
// block per rank and the measures gathered, so every rank returns the same Evaluation
// as one process would (parallel.hpp).
Evaluation evaluate(const Schedule& schedule, const std::vector<NamedController>& controllers,
                    const std::vector<uint64_t>& seeds, SimulationOptions base = {},
                    int threads = 0);

// The measures of every controller on `seeds`, [controller][seed index], computed in this
// process only, on `threads` threads (>= 1).
std::vector<std::vector<Measures>> evaluate_here(const Schedule& schedule,
                                                 const std::vector<NamedController>& controllers,
                                                 const std::vector<uint64_t>& seeds,
                                                 const SimulationOptions& base, int threads);

// Measures flattened for sending between ranks: [controller][seed][measure].
std::vector<double> pack_measures(const std::vector<std::vector<Measures>>& m);
// The inverse, for `controllers` rows; appends each row's seeds to `out[c]`.
void unpack_measures(const std::vector<double>& flat, size_t controllers,
                     std::vector<std::vector<Measures>>& out);

// The noise floor: a causal controller cannot cancel the delay drawn after its decision,
// so E[e_{p+1}^2] >= Var w_p (independent delays), and the pooled RMS schedule deviation
// over arrivals and seeds is at least this RMS over moves (not each seed's RMS, nor their
// mean: docs/frontier.md).
double noise_floor(const Schedule& schedule);

// evaluation.csv: controller,measure,mean,ci_low,ci_high (model.md §7).
std::string evaluation_csv(const Evaluation& e);
// evaluation_seeds.csv: controller,seed,measure,value.
std::string evaluation_seeds_csv(const Evaluation& e);
// A Markdown table: one row per measure, one column per controller, "mean [low, high]".
std::string evaluation_markdown(const Evaluation& e, const std::string& scenario_name);

}  // namespace debunch
