// Decision latency of issue 13's learned controllers, on the same mid-run context of
// beijing-line-16 as BM_MpcDecision (300 mpc decisions in). Targets: a pure policy
// <= 3 us; the residual drl-robust <= mpc's time + 1 us (BM_RobustMpcSameContext).
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "debunch/controllers.hpp"
#include "debunch/mpc.hpp"
#include "debunch/policy_controller.hpp"
#include "debunch/scenario_io.hpp"

namespace {

using namespace debunch;

struct MidRun {
  Schedule schedule{load_scenario("beijing-line-16")};
  Trace trace = DisturbanceModel(schedule).sample(1);
  Simulation sim{schedule};
  const DecisionContext* c = nullptr;
  MidRun() {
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
void decide_loop(benchmark::State& state, Make make) {
  const MidRun run;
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

// A pure policy (no mpc) on the extended observation, 32x32 like drl-robust.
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
