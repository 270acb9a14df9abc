// Learner benchmarks: one-bus decision latency of the learned controller (target <= 5 us)
// and training throughput (environment steps per second, collection and updates
// included) with 1 and 2 workers on the paper's training scenario.
#include <benchmark/benchmark.h>

#include <cmath>

#include "debunch/learn/policy_controller.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/learn/trainer.hpp"

namespace {

using namespace debunch;

PolicyModel fresh_model() {
  PolicyModel m;
  m.policy = GaussianPolicy({64, 64});
  Rng rng(1);
  m.policy.initialize(rng);
  m.critic = Mlp(3, {64, 64}, 1);
  m.critic.initialize_orthogonal(rng, std::sqrt(2.0), 1.0);
  return m;
}

void BM_PolicyControllerDecide(benchmark::State& state) {
  const Schedule schedule(load_scenario("beijing-line-16"));
  Simulation sim(schedule);
  const Trace trace = DisturbanceModel(schedule).sample(1);
  sim.reset(trace);
  // A few decisions in, so that the context is a typical one.
  const DecisionContext* ctx = sim.next();
  for (int i = 0; i < 25; ++i) {
    sim.act({});
    ctx = sim.next();
  }
  PolicyController controller(fresh_model());
  for (auto _ : state) {
    Forces u = controller.decide(*ctx);
    benchmark::DoNotOptimize(u);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PolicyControllerDecide);

// 64 episodes (two updates of the default preset) per iteration.
void BM_TrainThroughput(benchmark::State& state) {
  const Scenario scenario = load_scenario("beijing-line-16-train");
  int64_t steps = 0;
  for (auto _ : state) {
    TrainOptions o;
    o.episodes = 64;
    o.workers = static_cast<int>(state.range(0));
    Trainer trainer(scenario, o);
    trainer.train();
    steps += trainer.env_steps();
  }
  state.counters["env_steps_per_s"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TrainThroughput)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// Training on the full line, paper mode (0) beside passenger mode (1, model.md §9): 16
// episodes of 19 buses x 40 moves on one worker per iteration.
void BM_TrainRiders(benchmark::State& state) {
  const Scenario scenario = load_scenario(state.range(0) ? "beijing-line-16-passengers" : "beijing-line-16");
  int64_t steps = 0;
  for (auto _ : state) {
    TrainOptions o;
    o.episodes = 16;
    o.workers = 1;
    Trainer trainer(scenario, o);
    trainer.train();
    steps += trainer.env_steps();
  }
  state.counters["env_steps_per_s"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TrainRiders)->Arg(0)->Arg(1)->ArgName("riders")->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

// One global PPO update of the default preset (10 epochs of 256-sample minibatches, actor
// and critic) on a fixed batch of 3840 transitions, the size of a batch on the training
// scenario: the part of training that is not simulation. Arg: 1 = critic on a second thread.
void BM_PpoUpdate(benchmark::State& state) {
  Rng data(7);
  const Eigen::Index n = 3840;
  Rollout batch;
  batch.states.resize(kStateSize, n);
  batch.actions.resize(kActionSize, n);
  batch.active = Eigen::MatrixXd::Ones(kActionSize, n);
  batch.rewards.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) batch.states(d, i) = data.normal(), batch.actions(d, i) = data.normal();
    batch.rewards(i) = data.uniform();
  }
  for (Eigen::Index t = 20; t <= n; t += 20) batch.starts.push_back(t);
  const PpoConfig config = ppo_preset("default");
  GaussianPolicy policy({64, 64}, {}, {}, config.initial_log_std);
  Mlp critic(3, {64, 64}, 1);
  Rng init(1);
  policy.initialize(init);
  critic.initialize_orthogonal(init, std::sqrt(2.0), 1.0);
  PpoLearner learner(policy, critic, config);
  Rng shuffle(3);
  for (auto _ : state) {
    const UpdateStats s = learner.update(batch, shuffle, 0.0, state.range(0) != 0);
    benchmark::DoNotOptimize(s);
  }
  state.SetItemsProcessed(state.iterations() * n * config.epochs);
}
BENCHMARK(BM_PpoUpdate)->Arg(0)->Arg(1)->ArgName("parallel")->Unit(benchmark::kMillisecond);

// main() is BENCHMARK_MAIN() in sim_bench.cpp (one benchmark executable).
