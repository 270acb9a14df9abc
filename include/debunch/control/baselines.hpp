// Classic cooperative baselines beyond the paper's (model.md §3): Bartholdi &
// Eisenstein (2012) backward-headway holding and Daganzo & Pilachowski (2011) two-way
// cruise-speed control; and the causal predictions of other buses that they (and `mpc`)
// share. Everything here uses only the history a DecisionContext exposes: each bus's
// last arrival (CorridorHistory::last_visit / arrival) plus the timetable.
#pragma once

#include <string>

#include "debunch/control/controller.hpp"

namespace debunch {

// Bus `bus`'s arrival at `visit` predicted causally from its last known arrival q
// (model.md §2.4 history) with the scheduled stop and running times: it keeps its current
// schedule deviation, a_q + (t_visit - t_q). Before its first arrival it is on schedule.
// Requires visit > last_visit(bus).
double predicted_arrival(const CorridorHistory& history, int bus, int visit);

// The next visit of `bus` to `station` after its last known one that is followed by a
// move (a bus that serves the station), or -1 if it has none left.
int next_service_visit(const CorridorHistory& history, int bus, int station);

// The follower at the decision `c`: the bus whose next service of c.station is expected
// earliest (this bus's own next loop included). With overtaking this is not bus i + 1.
struct Follower {
  int bus = -1;          // -1: nobody is expected (end of service)
  int visit = -1;
  double arrival = 0.0;  // expected arrival at c.station
};
Follower expected_follower(const DecisionContext& c);

// Backward headway b = (expected follower arrival) - a, at least 0. Without a follower,
// a dummy on schedule one headway behind (the mirror of model.md §2.4's dummy): b = H - e.
double backward_headway(const DecisionContext& c);

// Bartholdi & Eisenstein (2012), "A self-coordinating bus route to resist bus bunching":
// a bus holds in proportion to its backward headway, so a follower that falls behind
// is waited for. Their rule holds alpha * b with no timetable; here the mean hold
// alpha * H is replaced by the scheduled slack s_j (it must fit b_max = 20 s, where
// alpha H = 150 s at alpha = 0.5 does not), and the gain acts on the backward deviation:
//   u_b = s_j + g (b - H), clipped to [0, b_max] (model.md §2.5).
class BackwardHolding final : public Controller {
 public:
  explicit BackwardHolding(double gain = 0.5) : gain_(gain) {}
  Forces decide(const DecisionContext& c) override;
  std::string name() const override { return "backward"; }
  StrategyMask strategies() const override { return {true, false, false}; }

 private:
  double gain_;
};

// Daganzo & Pilachowski (2011), "Reducing bunching with bus-to-bus cooperation": the
// cruise speed responds to the forward and backward spacings, speeding up when the gap
// ahead exceeds the gap behind. In time units (u_c > 0 is slower, model.md §2.4):
//   u_c = g (b - h) / 2,  h = forward headway, b = backward headway,
// so g = 1 recentres the bus between its neighbours in one move; computed within the
// cruise range [-c_save, c_relax] of model.md §2.5. Speed only: no holding, no signal.
class TwoWayCruise final : public Controller {
 public:
  explicit TwoWayCruise(double gain = 1.0) : gain_(gain) {}
  Forces decide(const DecisionContext& c) override;
  std::string name() const override { return "two-way"; }
  StrategyMask strategies() const override { return {false, false, true}; }

 private:
  double gain_;
};

}  // namespace debunch
