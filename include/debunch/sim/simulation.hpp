// The discrete-event corridor simulator (SPEC 2.4): arrivals in time order (ties by bus
// index), headways against the previous arrivals at the station, dwell, control, move.
// Driven one decision at a time (the step API); run() is built on the same API, so
// evaluation and training can never disagree.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "debunch/sim/corridor.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/model/schedule.hpp"

namespace debunch {

// What is recorded at visit p of a bus. Row p of visits.csv (SPEC 6): the arrival at p,
// the decision taken at p and the reward of the move p -> p+1.
struct VisitRecord {
  double scheduled_arrival = 0.0;           // t_p^i
  double arrival = 0.0;                     // a_p^i
  double departure = 0.0;                   // dep_p (terminal rule included)
  double headway = 0.0;                     // h_p^i
  double schedule_deviation = 0.0;          // e_p^i (Eq. 5)
  double headway_deviation = 0.0;           // d_p^i (Eq. 6)
  double weighted_headway_deviation = 0.0;  // d-tilde_p^i (Eq. 9-10)
  double dwell = 0.0;                       // D_p^i
  Forces u;                                 // clipped forces decided at p
  double delay = 0.0;                       // w_p^i
  double demand_noise = 0.0;                // delta-beta_p^i
  double cost = 0.0;                        // c of the move p -> p+1 (Eq. 13)
  double reward = 0.0;                      // exp(-c) (Eq. 11)
  bool has_move = false;                    // false at the last visit L*N
  // Passenger mode (SPEC 9); all 0 in the paper's mode.
  int boardings = 0;    // B
  int alightings = 0;   // A
  int load = 0;         // riders aboard when the bus leaves (0 at the last visit)
  int left_behind = 0;  // queue - B
  int first_denied = 0; // riders left behind here for the first time
  int unserved = 0;     // set at the end of the run on the last departure from a station:
                        // riders who arrived there before it and never boarded
  double wait = 0.0;    // sum over the B boarders of (a - tau)
};

// Everything a controller may see at a decision (SPEC 3): this bus's arrival, the
// deviations, the feasible ranges, and what is known of the other buses so far.
struct DecisionContext {
  int bus = 0;
  int visit = 0;
  int station = 0;
  int trip = 0;
  bool terminal = false;              // a terminal visit followed by a move
  double time = 0.0;                  // a_p^i
  double ready = 0.0;                 // y_p: a + D (+ R at a layover terminal)
  double scheduled_arrival = 0.0;     // t_p^i
  double scheduled_departure = 0.0;   // t_p + beta_j H + s_j + R [j = 0]
  double schedule_deviation = 0.0;    // e
  double headway = 0.0;               // h
  double headway_deviation = 0.0;     // d
  double weighted_headway_deviation = 0.0;  // d-tilde for the run's k
  double dwell = 0.0;                 // D
  // Passenger mode (SPEC 9); 0 in the paper's mode.
  int queue = 0;       // riders waiting when the bus arrived (tau <= a), before boarding
  int boardings = 0;   // B: of them, the riders who boarded
  int alightings = 0;  // A
  int load = 0;        // riders aboard as the bus leaves (after alighting and boarding)
  const SegmentRanges* ranges = nullptr;
  const Schedule* schedule = nullptr;
  const CorridorHistory* history = nullptr;  // arrivals so far only (causal, corridor.hpp)
};

// A move whose reward became known (the bus arrived at visit + 1).
struct LandedMove {
  int bus = 0;
  int visit = 0;       // the move visit -> visit + 1
  double reward = 0.0;
  double cost = 0.0;
  bool last = false;   // visit + 1 is the bus's final visit: its trajectory ends
};

struct SimulationOptions {
  int downstream = 5;   // k of Eq. 7-10
  StrategyMask mask;    // forces switched off are forced to 0
};

// The rules of one arrival, shared by every corridor (Simulation, serve's LiveCorridor) so
// that they cannot disagree.

// Arrival lists: station j > 0 is list j; at the terminal, first-trip arrivals (visit 0)
// are list 0 and returns (visits N, 2N, ...) are list N (SPEC 2.4).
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
// arrivals at its station, oldest first (SPEC 2.4, Eq. 5-10); the headway deviation d is
// headway - H (Eq. 6).
Headways measure_headways(std::span<const double> previous, double arrival, double scheduled,
                          double headway, int downstream);

// The context of bus `bus` deciding at `visit` after arriving at `time` with headways `m`
// and dwell `dwell` (SPEC 2.4: ready = a + D, + R at a layover terminal).
DecisionContext decision_context(const Schedule& schedule, const CorridorHistory& history,
                                 int bus, int visit, double time, const Headways& m,
                                 double dwell);

// The departure of a decision with clipped forces `u`: y + u_b, and at a terminal with
// terminal = "schedule" not before the scheduled departure (SPEC 2.4).
double departure_time(const DecisionContext& c, const Forces& u);

class Simulation final : public Corridor {
 public:
  Simulation(const Schedule& schedule, SimulationOptions options = {});

  // Starts a run on these draws (kept by reference: the trace must outlive the run).
  void reset(const Trace& trace) override;

  // Processes arrivals until a bus must decide and returns its context, or nullptr when
  // every bus has made its last arrival. Must be followed by act() before calling again.
  // The delay w of the move is read from the trace only here, once the bus moves.
  const DecisionContext* next() override;
  // Applies the decision for the context last returned by next() (forces are clipped).
  // Throws debunch::Error when the run diverges (the next arrival would pass kMaxClock,
  // scenario.hpp); reset() before using the simulation again.
  void act(const Forces& u) override;
  // Moves whose rewards landed during the last next().
  const std::vector<LandedMove>& landed() const override { return landed_; }

  bool finished() const override { return finished_; }
  const Schedule& schedule() const override { return *schedule_; }
  const SimulationOptions& options() const override { return options_; }
  // The records, for whoever runs the simulation (not for controllers: they get the
  // causal CorridorHistory). A move's delay is recorded when it happens (act()).
  const VisitRecord& record(int bus, int visit) const {
    return records_[static_cast<size_t>(bus) * static_cast<size_t>(visits_) + static_cast<size_t>(visit)];
  }
  const std::vector<VisitRecord>& records() const override { return records_; }

  // History, causal: only arrivals processed so far (CorridorHistory).
  int last_visit(int bus) const { return last_visit_[static_cast<size_t>(bus)]; }
  std::span<const int> last_visits() const override { return last_visit_; }
  std::span<const double> last_arrivals() const override { return last_arrival_; }
  double arrival(int bus, int visit) const override;
  const std::vector<double>& arrivals_at(int visit) const override;

 private:
  struct Event {
    double time;
    int bus;
  };
  void push(Event e);
  Event pop();
  const Schedule* schedule_;
  SimulationOptions options_;
  const Trace* trace_ = nullptr;
  int n_ = 0, visits_ = 0;
  std::vector<VisitRecord> records_;
  std::vector<int> next_visit_, last_visit_;
  std::vector<double> last_arrival_;
  std::vector<std::vector<double>> arrivals_;  // by group: N + 1 lists
  std::vector<Event> heap_;
  std::vector<LandedMove> landed_;
  RiderQueues riders_;  // passenger mode (SPEC 9); disabled in the paper's mode
  DecisionContext ctx_;
  bool pending_ = false;
  bool finished_ = false;
};

}  // namespace debunch
