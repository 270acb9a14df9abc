// Decision latency of the learned controllers, on the same mid-run context of
// beijing-line-16 as BM_MpcDecision (300 mpc decisions in). Targets: a pure policy
// <= 3 us; the residual drl-robust <= mpc's time + 1 us (BM_RobustMpcSameContext). On
// beijing-line-16 drl-robust's volume gate is closed (q_j = 1: mpc's forces, no correction),
// so the ...HighVolume pair times the same on beijing-line-16-high-volume, where it is open.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "debunch/control/controllers.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace {

using namespace debunch;

struct MidRun {
  explicit MidRun(const char* line = "beijing-line-16") : schedule(load_scenario(line)) { start(); }
  Schedule schedule;
  Trace trace = DisturbanceModel(schedule).sample(1);
  Simulation sim{schedule};
  const DecisionContext* c = nullptr;
  void start() {
    ModelPredictive mpc;
    sim.reset(trace);
    c = sim.next();
    for (int i = 0; i < 300; ++i) {
      sim.act(mpc.decide(*c));
      c = sim.next();
    }
  }
};

template <class Make>
void decide_loop(benchmark::State& state, Make make, const char* line = "beijing-line-16") {
  const MidRun run(line);
  auto controller = make();
  for (auto _ : state) {
    Forces u = controller->decide(*run.c);
    benchmark::DoNotOptimize(u);
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_RobustMpcSameContext(benchmark::State& state) {
  decide_loop(state, [] { return std::make_unique<ModelPredictive>(); });
}
BENCHMARK(BM_RobustMpcSameContext)->Unit(benchmark::kMicrosecond);

// drl-robust: mpc + the residual network on the extended observation.
void BM_DrlRobustDecide(benchmark::State& state) {
  const NamedController named = make_controller("drl-robust", {});
  decide_loop(state, [&] { return named.make(); });
}
BENCHMARK(BM_DrlRobustDecide)->Unit(benchmark::kMicrosecond);

void BM_RobustMpcHighVolume(benchmark::State& state) {
  decide_loop(state, [] { return std::make_unique<ModelPredictive>(); }, "beijing-line-16-high-volume");
}
BENCHMARK(BM_RobustMpcHighVolume)->Unit(benchmark::kMicrosecond);

void BM_DrlRobustDecideHighVolume(benchmark::State& state) {
  const NamedController named = make_controller("drl-robust", {});
  decide_loop(state, [&] { return named.make(); }, "beijing-line-16-high-volume");
}
BENCHMARK(BM_DrlRobustDecideHighVolume)->Unit(benchmark::kMicrosecond);

// A pure policy (no mpc) on the extended observation, 32x32 (a larger network than
// drl-robust's linear residual).
void BM_PurePolicyExtendedDecide(benchmark::State& state) {
  PolicyModel m;
  m.learning.observation = Observation::Extended;
  m.policy = GaussianPolicy({32, 32}, {}, {}, 0.0, kExtendedSize);
  Rng rng(1);
  m.policy.initialize(rng);
  m.critic = Mlp(kExtendedSize, {32, 32}, 1);
  decide_loop(state, [&] { return std::make_unique<PolicyController>(m); });
}
BENCHMARK(BM_PurePolicyExtendedDecide)->Unit(benchmark::kMicrosecond);

}  // namespace
