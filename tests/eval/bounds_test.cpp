// The limits of the noise floor against a million draws, and the clairvoyant
// bound against hand-solved cases and every causal controller on the same trace.
#include "debunch/eval/bounds.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "debunch/control/baselines.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/common/random.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

double total_cost(const std::vector<VisitRecord>& rec) {
  double c = 0.0;
  for (const auto& r : rec) c += r.has_move ? r.cost : 0.0;
  return c;
}

// Sample variance per segment of `draws` delays drawn as DisturbanceModel::sample does
// (counter RNG, stream Delay), spread evenly over the segments.
std::vector<double> sample_variances(const Schedule& schedule, int draws) {
  const DisturbanceModel model(schedule);
  const int n = schedule.stations();
  std::vector<double> sum(static_cast<size_t>(n)), sum2(sum);
  for (int x = 0; x < draws; ++x) {
    const int j = x % n;
    const uint64_t bits = counter_bits(2024, Stream::Delay, static_cast<uint32_t>(x / 1000),
                                       static_cast<uint32_t>(x % 1000));
    const double w = model.delay(j, to_unit_open(bits));
    sum[static_cast<size_t>(j)] += w;
    sum2[static_cast<size_t>(j)] += w * w;
  }
  std::vector<double> var;
  const double m = static_cast<double>(draws / n);
  for (int j = 0; j < n; ++j)
    var.push_back((sum2[static_cast<size_t>(j)] - sum[static_cast<size_t>(j)] * sum[static_cast<size_t>(j)] / m) / (m - 1));
  return var;
}

TEST(NoiseFloor, MatchesTheSampleStdOfAMillionDraws) {
  // The floor is sqrt(mean_j Var(w_j)) (every segment is run equally often). Sample
  // std error with 10^6 draws is about 0.1%; allow 0.5%.
  Scenario high = testing::beijing(19, 2);  // per-segment shifts mu_j = kappa rho_j differ
  for (int j = 0; j < 20; ++j) high.stations[static_cast<size_t>(j)].volume_cost = 5.0 * j;
  Scenario uniform = testing::beijing(19, 2);
  uniform.delay.distribution = DelayDistribution::Uniform;
  Scenario empirical = testing::beijing(19, 2);
  empirical.delay.distribution = DelayDistribution::Empirical;
  for (int j = 0; j < 20; ++j) empirical.delay.samples.push_back({-3.0, 0.0, 1.0, 4.0 + j, 12.0});
  for (const Scenario& sc : {testing::beijing(19, 2), high, uniform, empirical}) {
    Schedule schedule(sc);
    const std::vector<double> var = sample_variances(schedule, 1000000);
    double mean_var = 0.0;
    for (double v : var) mean_var += v / static_cast<double>(var.size());
    EXPECT_NEAR(noise_floor(schedule), std::sqrt(mean_var), 5e-3 * noise_floor(schedule));
    const DisturbanceModel model(schedule);
    for (int j : {0, 7, 19})
      EXPECT_NEAR(model.delay_std(j), std::sqrt(var[static_cast<size_t>(j)]), 0.02 * model.delay_std(j));
  }
  // Closed forms: uniform on [-5, 30] has std 35 / sqrt(12); beijing-line-16 (rho = 0.01,
  // mu = 0.1, sigma = 10, truncated to [-5, 30]) 6.89 s.
  Scenario u = testing::beijing(19, 2);
  u.delay.distribution = DelayDistribution::Uniform;
  EXPECT_NEAR(noise_floor(Schedule(u)), 35.0 / std::sqrt(12.0), 1e-12);
  EXPECT_NEAR(noise_floor(Schedule(testing::beijing(19, 2))), 6.89, 5e-3);
}

TEST(NoiseFloor, NoCausalControllerBeatsIt) {
  // The RMS schedule deviation of the best causal controller stays above the floor.
  Schedule schedule(testing::beijing(19, 2));
  const std::vector<NamedController> mpc = {{"mpc", [] { return std::make_unique<ModelPredictive>(); }}};
  const Evaluation ev = evaluate(schedule, mpc, {0, 1, 2, 3, 4, 5, 6, 7}, {}, 2);
  for (const Measures& m : ev.measures[0]) EXPECT_GT(m[2], ev.noise_floor);
}

TEST(Clairvoyant, HandSolvedSingleMove) {
  // One bus, one station, one loop: H = 100, r = 200, no dwell, no slack, so t_1 = 200,
  // C = 200 > M H and R = 0. Delay w = 12 is known in advance. Dispatch at 0 (scheduled
  // departure 0), a_1 = u_b + 200 + u_k + u_c + 12; the return meets the dummy, d~ = e:
  // 100 c = 2 (12 + s)^2 + u_b^2 + u_k^2 + u_c^2. u_b = 0 (it only adds); u_k = u_c = x,
  // 4 (12 + 2 x) + 2 x = 0, x = -4.8 (within c_save = 0.99 (200 - 800 / 4.14) = 6.69):
  // e = 2.4, 100 c = 2 * 5.76 + 2 * 23.04 = 57.6.
  Scenario sc;
  sc.buses = 1;
  sc.headway = 100.0;
  Station st;
  st.run_time = 200.0;
  st.demand_rate = 0.0;
  st.slack = 0.0;
  st.length = 800.0;
  sc.stations = {st};
  Schedule schedule(sc);
  Trace trace(1, 1);
  trace.delay[0] = 12.0;
  const ClairvoyantResult r = clairvoyant(schedule, trace);
  EXPECT_NEAR(r.cost, 0.576, 1e-9);
  EXPECT_NEAR(r.plan[0].hold, 0.0, 1e-9);
  EXPECT_NEAR(r.plan[0].signal, -4.8, 1e-6);
  EXPECT_NEAR(r.plan[0].cruise, -4.8, 1e-6);
  EXPECT_TRUE(r.order_kept);
  // Without noise and slack, no control keeps the schedule exactly: the bound is 0.
  Scenario flat = testing::beijing(6, 1);
  for (auto& s : flat.stations) s.slack = 0.0;
  EXPECT_NEAR(clairvoyant_cost(Schedule(flat), Trace(6, 20)), 0.0, 1e-9);
}

TEST(Clairvoyant, NeverAboveACausalController) {
  Scenario layover = testing::beijing(19, 2);
  layover.terminal = TerminalRule::Layover;
  const Scenario scenarios[] = {testing::tiny_line(), testing::beijing(6, 1), testing::beijing(8, 1),
                                testing::beijing(19, 2), layover};
  for (const Scenario& sc : scenarios) {
    Schedule schedule(sc);
    const DisturbanceModel model(schedule);
    for (int k : {1, 5}) {
      SimulationOptions o;
      o.downstream = k;
      for (uint64_t seed = 0; seed < 2; ++seed) {
        const Trace trace = model.sample(seed);
        const ClairvoyantResult bound = clairvoyant(schedule, trace, o);
        EXPECT_LE(bound.cost, bound.initial_cost + 1e-9);
        NoControl none;
        ScheduleHolding holding;
        HeadwayHolding headway;
        BackwardHolding backward;
        TwoWayCruise two_way;
        ModelPredictive mpc;
        for (Controller* c : std::initializer_list<Controller*>{&none, &holding, &headway, &backward, &two_way, &mpc}) {
          EXPECT_LE(bound.cost, total_cost(simulate(schedule, trace, *c, o)))
              << sc.name << " k " << k << " seed " << seed << " " << c->name();
        }
      }
    }
  }
}

TEST(Clairvoyant, FewerForcesOrFreeControl) {
  // Holding only: still below every holding rule, and above the bound with all forces.
  Schedule schedule(testing::beijing(19, 2));
  const Trace trace = DisturbanceModel(schedule).sample(5);
  SimulationOptions hold_only;
  hold_only.mask = {true, false, false};
  const ClairvoyantResult held = clairvoyant(schedule, trace, hold_only);
  EXPECT_GE(held.cost, clairvoyant_cost(schedule, trace) - 1e-6);
  ScheduleHolding holding;
  HeadwayHolding headway;
  BackwardHolding backward;
  for (Controller* c : std::initializer_list<Controller*>{&holding, &headway, &backward})
    EXPECT_LE(held.cost, total_cost(simulate(schedule, trace, *c, hold_only))) << c->name();
  for (const Forces& u : held.plan) EXPECT_TRUE(u.signal == 0.0 && u.cruise == 0.0);
  // Control costs 0: the forces are free, only the deviations cost.
  Scenario free = testing::beijing(8, 1);
  free.reward.hold = free.reward.signal = free.reward.cruise = 0.0;
  Schedule fs(free);
  const Trace ft = DisturbanceModel(fs).sample(2);
  ModelPredictive mpc;
  EXPECT_LE(clairvoyant_cost(fs, ft), total_cost(simulate(fs, ft, mpc)));
}

TEST(Clairvoyant, PlanIsFeasibleReplayedAndLocallyOptimal) {
  Schedule schedule(testing::beijing(8, 1));
  const Trace trace = DisturbanceModel(schedule).sample(11);
  const ClairvoyantResult r = clairvoyant(schedule, trace);
  EXPECT_TRUE(r.order_kept);
  EXPECT_NEAR(r.cost, r.model_cost, 1e-6 * r.cost);  // the model is the simulator
  EXPECT_LT(r.projected_gradient, 1e-4);
  const int moves = 20;
  for (size_t v = 0; v < r.plan.size(); ++v) {
    const SegmentRanges& g = schedule.ranges(static_cast<int>(v) % moves);
    EXPECT_EQ(clip_forces(r.plan[v], g, {}).hold, r.plan[v].hold);
    EXPECT_EQ(clip_forces(r.plan[v], g, {}).signal, r.plan[v].signal);
    EXPECT_EQ(clip_forces(r.plan[v], g, {}).cruise, r.plan[v].cruise);
  }
  // No feasible nudge of a single force lowers the replayed cost.
  for (size_t v = 0; v < r.plan.size(); v += 7) {
    for (int force = 0; force < 3; ++force) {
      for (double delta : {-0.5, 0.5}) {
        std::vector<Forces> plan = r.plan;
        const SegmentRanges& g = schedule.ranges(static_cast<int>(v) % moves);
        Forces& u = plan[v];
        if (force == 0) u.hold = g.hold.clip(u.hold + delta);
        if (force == 1) u.signal = g.signal.clip(u.signal + delta);
        if (force == 2) u.cruise = g.cruise.clip(u.cruise + delta);
        PlannedForces nudged(plan, moves);
        EXPECT_GE(total_cost(simulate(schedule, trace, nudged)), r.cost - 1e-9);
      }
    }
  }
}

}  // namespace
}  // namespace debunch
