// The step interface (corridor.hpp; docs/architecture.md): a run driven only through
// Corridor& -- reset(trace), next(), act(), landed(), records() -- as the trainer's
// rollouts and the Python Env drive it, is the run of simulate() (the Simulation& path),
// and a reset through the interface starts the next run from scratch.
#include "debunch/sim/corridor.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "debunch/control/controller.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sim/simulation.hpp"

namespace debunch {
namespace {

void expect_same_run(const std::vector<VisitRecord>& got, const std::vector<VisitRecord>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t k = 0; k < got.size(); ++k) {
    const VisitRecord& a = got[k];
    const VisitRecord& b = want[k];
    ASSERT_EQ(a.arrival, b.arrival) << k;
    ASSERT_EQ(a.departure, b.departure) << k;
    ASSERT_EQ(a.headway, b.headway) << k;
    ASSERT_EQ(a.u.hold, b.u.hold) << k;
    ASSERT_EQ(a.delay, b.delay) << k;
    ASSERT_EQ(a.reward, b.reward) << k;
    ASSERT_EQ(a.has_move, b.has_move) << k;
  }
}

TEST(Corridor, DrivenThroughTheInterfaceGivesTheRunOfSimulate) {
  const Schedule schedule(load_scenario("beijing-line-16"));
  const DisturbanceModel model(schedule);
  const Trace first = model.sample(7), second = model.sample(8);
  HeadwayHolding reference, driven;
  const std::vector<VisitRecord> want_first = simulate(schedule, first, reference);
  const std::vector<VisitRecord> want_second = simulate(schedule, second, reference);

  const std::unique_ptr<Corridor> corridor = std::make_unique<Simulation>(schedule, options_for(driven));
  for (const auto& [trace, want] : {std::pair{&first, &want_first}, std::pair{&second, &want_second}}) {
    corridor->reset(*trace);
    EXPECT_FALSE(corridor->finished());
    // Every move's reward lands exactly once, over next() calls, as the trainer collects them.
    size_t decisions = 0, landed = 0;
    while (const DecisionContext* c = corridor->next()) {
      landed += corridor->landed().size();
      ++decisions;
      corridor->act(driven.decide(*c));
    }
    landed += corridor->landed().size();
    const Scenario& s = schedule.scenario();
    const auto moves = static_cast<size_t>(s.buses) * static_cast<size_t>(schedule.visits_per_bus() - 1);
    EXPECT_EQ(decisions, moves);
    EXPECT_EQ(landed, moves);
    EXPECT_TRUE(corridor->finished());
    expect_same_run(corridor->records(), *want);
  }
  // The two draws differ, so the second comparison is not the first one again.
  EXPECT_NE(want_first[1].arrival, want_second[1].arrival);
}

}  // namespace
}  // namespace debunch
