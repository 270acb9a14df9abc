// What a corridor records and tells (model.md §2.4, §3, §6): the record of each visit, the
// context a controller decides in, a move whose reward landed, and a run's options. Shared
// by every world (Simulation, SumoCorridor, LiveCorridor) and everything that reads runs.
#pragma once

#include "debunch/model/schedule.hpp"

namespace debunch {

class CorridorHistory;

// What is recorded at visit p of a bus. Row p of visits.csv (model.md §6): the arrival at p,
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
  // Passenger mode (model.md §9); all 0 in the paper's mode.
  int boardings = 0;    // B
  int alightings = 0;   // A
  int load = 0;         // riders aboard when the bus leaves (0 at the last visit)
  int left_behind = 0;  // queue - B
  int first_denied = 0; // riders left behind here for the first time
  int unserved = 0;     // set at the end of the run on the last departure from a station:
                        // riders who arrived there before it and never boarded
  double wait = 0.0;    // sum over the B boarders of (a - tau)
};

// Everything a controller may see at a decision (model.md §3): this bus's arrival, the
// deviations, the feasible ranges, and what is known of the other buses so far.
struct DecisionContext {
  int bus = 0;
  int visit = 0;
  int station = 0;
  int trip = 0;
  bool terminal = false;              // a terminal visit followed by a move
  bool timepoint = false;             // a timepoint (j != 0): not before the scheduled departure
  double time = 0.0;                  // a_p^i
  double ready = 0.0;                 // y_p: a + D (+ R at a layover terminal)
  double scheduled_arrival = 0.0;     // t_p^i
  double scheduled_departure = 0.0;   // t_p + beta_j H + s_j + R [j = 0]
  double schedule_deviation = 0.0;    // e
  double headway = 0.0;               // h
  double headway_deviation = 0.0;     // d
  double weighted_headway_deviation = 0.0;  // d-tilde for the run's k
  double dwell = 0.0;                 // D
  // Passenger mode (model.md §9); 0 in the paper's mode.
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

}  // namespace debunch
