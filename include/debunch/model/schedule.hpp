// The timetable derived once from a scenario (model.md §2.2, Eq. 1) and the feasible range of
// each control force on each segment (model.md §2.5). Immutable; shared by every simulation.
#pragma once

#include <vector>

#include "debunch/model/passengers.hpp"
#include "debunch/scenario/scenario.hpp"

namespace debunch {

// Bounds of one force on one segment; lo <= hi, both may be 0 (force unavailable).
struct Range {
  double lo = 0.0;
  double hi = 0.0;
  double clip(double x) const { return x < lo ? lo : (x > hi ? hi : x); }
};

// The three control forces u = (u_b, u_k, u_c) (Eq. 4).
struct Forces {
  double hold = 0.0;    // u_b, s at the stop
  double signal = 0.0;  // u_k, s at the segment's signals (negative: priority saves time)
  double cruise = 0.0;  // u_c, s by cruise speed (negative: faster)
};

// Which forces a controller may use; a switched-off force is forced to 0 (model.md §2.5).
struct StrategyMask {
  bool hold = true;
  bool signal = true;
  bool cruise = true;
};

struct SegmentRanges {  // model.md §2.5, Eq. 17-21 as decided there
  Range hold;
  Range signal;
  Range cruise;
};

class Schedule {
 public:
  explicit Schedule(Scenario scenario);  // the scenario must have validated; kept by value

  const Scenario& scenario() const { return scenario_; }
  double cycle_time() const { return cycle_; }     // C
  double recovery() const { return recovery_; }    // R
  int stations() const { return n_; }
  int visits_per_bus() const { return visits_; }   // L*N + 1

  // t_p^i (Eq. 1 with the terminal recovery of model.md §2.2).
  double arrival(int bus, int visit) const { return t_[static_cast<size_t>(visit)] + bus * h_; }
  // Scheduled departure at visit p: t_p + beta_j H + s_j + R [j = 0].
  double departure(int bus, int visit) const { return dep_[static_cast<size_t>(visit)] + bus * h_; }
  bool is_terminal_visit(int visit) const { return visit % n_ == 0 && visit < visits_ - 1; }

  const SegmentRanges& ranges(int station) const { return ranges_[static_cast<size_t>(station)]; }
  double rho(int station) const { return rho_[static_cast<size_t>(station)]; }  // min(1, q/q_sat)
  // Passenger mode (model.md §9): the rider streams' constants; riders().enabled() is false in
  // the paper's mode.
  const RiderModel& riders() const { return riders_; }

 private:
  Scenario scenario_;
  int n_, visits_;
  double h_, cycle_, recovery_;
  std::vector<double> t_, dep_;  // bus 0's scheduled arrival / departure by visit
  std::vector<SegmentRanges> ranges_;
  std::vector<double> rho_;
  RiderModel riders_;
};

// Clips u to the segment's ranges and zeroes the switched-off forces (model.md §2.5).
Forces clip_forces(const Forces& u, const SegmentRanges& ranges, const StrategyMask& mask);

}  // namespace debunch
