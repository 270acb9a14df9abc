// Model-predictive control and the clairvoyant bound. Target: <= 1 ms per mpc
// decision. BM_MpcRun times whole runs of beijing-line-16 and reports the time per
// decision (problem construction, solve, simulator step); BM_MpcDecision one typical
// mid-run decision over and over; BM_Clairvoyant the bound of one trace.
#include <benchmark/benchmark.h>

#include "debunch/eval/bounds.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace {

using namespace debunch;

void BM_MpcRun(benchmark::State& state) {
  const Schedule schedule(load_scenario(state.range(1) ? "beijing-line-16-high-volume" : "beijing-line-16"));
  const DisturbanceModel model(schedule);
  MpcOptions o;
  o.horizon = static_cast<int>(state.range(0));
  ModelPredictive mpc(o);
  Simulation sim(schedule);
  uint64_t seed = 0;
  int64_t decisions = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const Trace trace = model.sample(seed++ % 16);
    state.ResumeTiming();
    mpc.reset();
    sim.reset(trace);
    while (const DecisionContext* c = sim.next()) {
      sim.act(mpc.decide(*c));
      ++decisions;
    }
  }
  state.counters["per_decision"] = benchmark::Counter(
      static_cast<double>(decisions), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
// Args: horizon n, scenario (0: beijing-line-16, 1: beijing-line-16-high-volume).
BENCHMARK(BM_MpcRun)
    ->ArgsProduct({{1, 5, 10}, {0, 1}})
    ->Unit(benchmark::kMillisecond);

void BM_MpcDecision(benchmark::State& state) {
  const Schedule schedule(load_scenario("beijing-line-16"));
  const Trace trace = DisturbanceModel(schedule).sample(1);
  ModelPredictive mpc;
  Simulation sim(schedule);
  sim.reset(trace);
  const DecisionContext* c = sim.next();
  for (int i = 0; i < 300; ++i) {  // well into the first loop: leaders known and predicted
    sim.act(mpc.decide(*c));
    c = sim.next();
  }
  for (auto _ : state) {
    Forces u = mpc.decide(*c);
    benchmark::DoNotOptimize(u);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_MpcDecision)->Unit(benchmark::kMicrosecond);

void BM_Clairvoyant(benchmark::State& state) {
  const Schedule schedule(load_scenario(state.range(0) ? "beijing-line-16-high-volume" : "beijing-line-16"));
  const Trace trace = DisturbanceModel(schedule).sample(0);
  double cost = 0.0;
  for (auto _ : state) {
    cost = clairvoyant_cost(schedule, trace);
    benchmark::DoNotOptimize(cost);
  }
  state.counters["cost"] = cost;
}
BENCHMARK(BM_Clairvoyant)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

// main() is BENCHMARK_MAIN() in sim_bench.cpp (one benchmark executable).
