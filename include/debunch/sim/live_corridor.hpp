// A running line seen by `debunch serve` (docs/architecture.md): the
// corridor behind the same step interface, fed by arrival events instead of a trace.
//
// Each arrival is measured with the simulator's rules (model.md §2.4: headway against the
// previous arrivals at the station, terminal lists kept apart, e, d, d-tilde), its dwell
// is the observed one or the planned beta_j h, and the line's controller decides with the
// same DecisionContext; the forces are clipped to the ranges (model.md §2.5). The history the
// controller sees is the arrivals received so far (CorridorHistory), so feeding the
// arrivals of a simulation in time order gives the simulation's decisions.
#pragma once

#include <optional>
#include <utility>
#include <span>
#include <string>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/sim/arrival_rules.hpp"

namespace debunch {

// One arrival as reported by a line: `visit` or `station` (or both, which must agree).
struct ArrivalEvent {
  int bus = 0;
  std::optional<int> visit;
  std::optional<int> station;
  double time = 0.0;            // s of the service day
  std::optional<double> dwell;  // observed D; the planned beta_j h when absent
};

// The advice for one arrival (the reply of POST .../arrivals).
struct LiveDecision {
  int bus = 0;
  int visit = 0;
  int station = 0;
  bool final = false;  // the bus's last visit: no move follows, the forces are 0
  double time = 0.0;
  double headway = 0.0;
  double schedule_deviation = 0.0;
  double headway_deviation = 0.0;
  double weighted_headway_deviation = 0.0;
  double dwell = 0.0;
  Forces u;               // clipped (model.md §2.5)
  double depart_at = 0.0;  // y + u_b, terminal rule included (model.md §2.4)
  double speed_advice = 0.0;  // m/s on the next segment: l_j / (r_j + u_c); 0 when final
};

// An arrival the line refuses. `conflict` is an arrival that contradicts the state (stale,
// already seen, out of order: HTTP 409); otherwise a bad field (HTTP 400). `field` names
// the field at fault.
class ArrivalRefused : public Error {
 public:
  ArrivalRefused(std::string field, const std::string& message, bool conflict)
      : Error(message), field_(std::move(field)), conflict_(conflict) {}
  const std::string& field() const { return field_; }
  bool conflict() const { return conflict_; }

 private:
  std::string field_;
  bool conflict_;
};

class LiveCorridor final : public CorridorHistory {
 public:
  // `controller` is kept by reference and reset here; the options are the run's for it
  // (options_for(controller, base)), as in simulate().
  LiveCorridor(const Schedule& schedule, Controller& controller, SimulationOptions base = {});

  // Checks the arrival against the line's state (throws ArrivalRefused, leaving the state
  // as it was), records it, and returns the controller's decision.
  LiveDecision arrive(const ArrivalEvent& event);

  // Arrivals accepted so far.
  long long arrivals() const { return arrivals_count_; }

  // CorridorHistory: only the arrivals received so far.
  const Schedule& schedule() const override { return state_.schedule(); }
  const SimulationOptions& options() const override { return state_.options(); }
  std::span<const int> last_visits() const override { return state_.last_visits(); }
  std::span<const double> last_arrivals() const override { return state_.last_arrivals(); }
  double arrival(int bus, int visit) const override { return state_.arrival(bus, visit); }
  const std::vector<double>& arrivals_at(int visit) const override { return state_.arrivals_at(visit); }

 private:
  int resolve_visit(const ArrivalEvent& event) const;

  Controller* controller_;
  CorridorState state_;  // the arrival rules' state (arrival_rules.hpp), without riders
  int n_ = 0, visits_ = 0;
  long long arrivals_count_ = 0;
};

}  // namespace debunch
