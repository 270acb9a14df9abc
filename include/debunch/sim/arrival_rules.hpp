// The arrival rules (model.md §2.4-2.6, 9): how a headway is measured, what a move costs,
// how long a bus dwells, what a controller is told and when a bus may leave. Written once
// here and run by every world: the abstract Simulation, the SumoCorridor and serve's
// LiveCorridor hold a CorridorState and differ only in where an arrival comes from; the
// MPC's and the clairvoyant bound's models of the corridor call the same departure rule.
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "debunch/model/passengers.hpp"
#include "debunch/sim/corridor.hpp"
#include "debunch/sim/records.hpp"

namespace debunch {

// --- The rules, as named functions ----------------------------------------------------

// Arrival lists: station j > 0 is list j; at the terminal, first-trip arrivals (visit 0)
// are list 0 and returns (visits N, 2N, ...) are list N (model.md §2.4).
inline int arrival_group(int visit, int stations) {
  const int j = visit % stations;
  if (j != 0) return j;
  return visit == 0 ? 0 : stations;
}

struct Headways {
  double headway = 0.0;                     // h
  double schedule_deviation = 0.0;          // e (Eq. 5)
  double weighted_headway_deviation = 0.0;  // d-tilde (Eq. 9-10)
};

// Headways of an arrival at `arrival` (scheduled `scheduled`) against the previous
// arrivals at its station, oldest first (model.md §2.4, Eq. 5-10); the headway deviation
// d is headway - H (Eq. 6).
Headways measure_headways(std::span<const double> previous, double arrival, double scheduled,
                          double headway, int downstream);

// The weights of Eq. 13 on the move from station j: alpha_k(q_j) = alpha_k q_j.
struct MoveCostWeights {
  double schedule = 0.0, headway = 0.0, hold = 0.0, signal = 0.0, cruise = 0.0;
};
inline MoveCostWeights move_cost_weights(const RewardWeights& alpha, double volume_cost) {
  return {alpha.schedule, alpha.headway, alpha.hold, alpha.signal * volume_cost, alpha.cruise};
}
// The cost of a move (model.md §2.6, Eq. 13): e and d-tilde at its arrival, the clipped
// forces decided before it. The reward is exp(-c) (Eq. 11).
inline double move_cost(const MoveCostWeights& w, double e, double d_tilde, const Forces& u) {
  return w.schedule * e * e + w.headway * d_tilde * d_tilde + w.hold * u.hold * u.hold +
         w.signal * u.signal * u.signal + w.cruise * u.cruise * u.cruise;
}

// The dwell of the demand rule, D = max(0, (beta_j + delta-beta) h) (model.md §2.4).
inline double demand_dwell(double demand_rate, double demand_noise, double headway) {
  return std::max(0.0, (demand_rate + demand_noise) * headway);
}

// The rest R a bus takes at a visit to `station` before it is ready: the terminal recovery
// at station 0 under terminal = "layover", else 0 (model.md §2.2, §2.4).
double layover(const Schedule& schedule, int station);

// Whether a departure from `station` waits for its scheduled time whatever the controller:
// the terminal under terminal = "schedule", and a timepoint (model.md §2.4).
bool holds_to_schedule(const Scenario& scenario, int station);

// The departure rule (model.md §2.4): dep = y + u_b, and not before the scheduled
// departure where the station holds to schedule.
inline double departure(double ready, double hold, bool holds, double scheduled_departure) {
  const double dep = ready + hold;
  return holds ? std::max(dep, scheduled_departure) : dep;
}

// The next arrival (Eq. 3-4): a_{p+1} = dep + r_j + u_k + u_c + w.
inline double next_arrival(const Station& st, double dep, const Forces& u, double delay) {
  return dep + st.run_time + u.signal + u.cruise + delay;
}

// The context of bus `bus` deciding at `visit` after arriving at `time` with headways `m`
// and dwell `dwell` (model.md §2.4: ready = a + D, + R at a layover terminal).
DecisionContext decision_context(const Schedule& schedule, const CorridorHistory& history,
                                 int bus, int visit, double time, const Headways& m,
                                 double dwell);

// The departure of a decision with clipped forces `u` (the departure rule above).
double departure_time(const DecisionContext& c, const Forces& u);

// --- The state they run on ------------------------------------------------------------

// The mutable state of one run of a corridor: the visit records, the arrivals so far by
// station (the causal history a controller sees), the riders, and the decision pending.
// Every world calls the same steps on it, in this order, for each arrival:
//
//   arrive(bus, visit, time)    measure the headways (Eq. 5-10), land the move before it
//                               and its cost (Eq. 11-13), serve the riders (model.md §9);
//                               false at the bus's last visit (the end of its service)
//   decide(noise | dwell)       the dwell (door rule), then the decision context
//   depart(forces)              clip the forces (model.md §2.5), the departure rule
//   finish()                    at the end of service: riders never served
class CorridorState final : public CorridorHistory {
 public:
  // `riders`: run the rider queues of model.md §9 when the scenario has them (a world that
  // observes its dwell, such as a live line, passes false).
  CorridorState(const Schedule& schedule, SimulationOptions options, bool riders = true);

  // A new run: no arrival yet; the riders of `rider_seed`.
  void reset(uint64_t rider_seed);

  // The arrival of `bus` at `visit` at `time`; the visit must be the bus's next one. Returns
  // true when a move follows (call decide() next), false at its last visit.
  bool arrive(int bus, int visit, double time);
  // The dwell and the context of the arrival just made: the riders' dwell in passenger
  // mode, else `observed` when given, else the demand rule with `demand_noise`.
  const DecisionContext& decide(double demand_noise, std::optional<double> observed = std::nullopt);
  // Applies the controller's forces to the pending decision: clipped, recorded with the
  // departure, which is returned.
  double depart(const Forces& u);
  // Passenger mode: bus `bus` left `visit` at `departure`, the planned one (Simulation) or
  // the one a world observed later (SUMO). The last departure from a station bounds the
  // riders never served there.
  void departed(int bus, int visit, double departure);
  // At the end of service (every bus made its last arrival).
  void finish();

  const DecisionContext& context() const { return ctx_; }
  // Moves whose rewards landed since the last clear_landed().
  const std::vector<LandedMove>& landed() const { return landed_; }
  void clear_landed() { landed_.clear(); }
  VisitRecord& record(int bus, int visit) {
    return records_[static_cast<size_t>(bus) * static_cast<size_t>(visits_) + static_cast<size_t>(visit)];
  }
  const VisitRecord& record(int bus, int visit) const {
    return records_[static_cast<size_t>(bus) * static_cast<size_t>(visits_) + static_cast<size_t>(visit)];
  }
  std::vector<VisitRecord>& records() { return records_; }
  const std::vector<VisitRecord>& records() const { return records_; }
  bool riders() const { return riders_.enabled(); }
  int visits_per_bus() const { return visits_; }

  // CorridorHistory: only the arrivals made so far.
  const Schedule& schedule() const override { return *schedule_; }
  const SimulationOptions& options() const override { return options_; }
  std::span<const int> last_visits() const override { return last_visit_; }
  std::span<const double> last_arrivals() const override { return last_arrival_; }
  double arrival(int bus, int visit) const override;
  const std::vector<double>& arrivals_at(int visit) const override;

 private:
  const Schedule* schedule_;
  SimulationOptions options_;
  int n_ = 0, visits_ = 0;
  std::vector<VisitRecord> records_;
  std::vector<int> last_visit_;
  std::vector<double> last_arrival_;
  std::vector<std::vector<double>> arrivals_;  // by group: N + 1 lists (arrival_group)
  std::vector<LandedMove> landed_;
  RiderQueues riders_;  // model.md §9; disabled in the paper's mode
  int bus_ = 0, visit_ = 0;  // the arrival just made
  Headways measured_;       // its headways
  int queue_ = 0;       // riders it found waiting
  DecisionContext ctx_;
};

}  // namespace debunch
