// Visits simulated per second on one core (issue target: >= 5 million/s for `none`).
#include <benchmark/benchmark.h>

#include "debunch/control/baselines.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace {

using namespace debunch;

template <class C>
void simulate_scenario(benchmark::State& state, const char* scenario) {
  const Schedule schedule(load_scenario(scenario));
  const DisturbanceModel model(schedule);
  Simulation sim(schedule);
  C controller;
  Trace trace = model.sample(1);
  const bool sample = state.range(0) != 0;
  uint64_t seed = 0;
  for (auto _ : state) {
    if (sample) model.sample(seed++, trace);  // include drawing the disturbances
    run(sim, trace, controller);
    benchmark::DoNotOptimize(sim.records().back().arrival);
  }
  const auto visits = static_cast<double>(sim.records().size());
  state.counters["visits/s"] =
      benchmark::Counter(visits * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

template <class C>
void BM_Simulate(benchmark::State& state) {
  simulate_scenario<C>(state, "beijing-line-16");
}

// Passenger mode (model.md §9) on the same line: riders drawn, queued, boarded and alighted.
template <class C>
void BM_SimulateRiders(benchmark::State& state) {
  simulate_scenario<C>(state, "beijing-line-16-passengers");
}

BENCHMARK_TEMPLATE(BM_Simulate, NoControl)->Arg(0)->Arg(1)->ArgName("sample");
BENCHMARK_TEMPLATE(BM_Simulate, HeadwayHolding)->Arg(0)->Arg(1)->ArgName("sample");
// Reads the causal history (every bus's last arrival) at each decision.
BENCHMARK_TEMPLATE(BM_Simulate, BackwardHolding)->Arg(0)->ArgName("sample");
BENCHMARK_TEMPLATE(BM_SimulateRiders, NoControl)->Arg(0)->Arg(1)->ArgName("sample");
BENCHMARK_TEMPLATE(BM_SimulateRiders, HeadwayHolding)->Arg(0)->Arg(1)->ArgName("sample");

}  // namespace

BENCHMARK_MAIN();
