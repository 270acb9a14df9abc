// The corridor seen from the controllers (model.md §2.4, §3; docs/architecture.md).
//
// CorridorHistory is the read-only, causal view a controller gets through
// DecisionContext::history: the arrivals processed so far and nothing else. No delay,
// demand draw or record of a move that has not happened can be reached through it
// (model.md §2.4: "controllers are causal").
//
// Corridor is the step interface behind run(), evaluation, the trainer's rollouts and
// the Python Env: reset(trace), next() -> DecisionContext, act(forces), landed(), the
// history, and the run's records for its owner.
// Simulation (the abstract corridor of model.md §2) is its first implementation; a SUMO
// corridor or a live line implement the same. Simulation is `final`, so code that holds
// a Simulation& calls it without virtual dispatch.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

namespace debunch {

class Schedule;
struct SimulationOptions;
struct DecisionContext;
struct LandedMove;
struct Forces;
struct Trace;
struct VisitRecord;

class CorridorHistory {
 public:
  virtual ~CorridorHistory() = default;
  virtual const Schedule& schedule() const = 0;
  virtual const SimulationOptions& options() const = 0;
  // By bus: the last visit each bus has arrived at (-1 before its first arrival), and
  // the time of that arrival (meaningful once the visit is >= 0). One call gives every
  // bus, so a controller scanning the line makes two virtual calls, not two per bus.
  virtual std::span<const int> last_visits() const = 0;
  virtual std::span<const double> last_arrivals() const = 0;
  // The arrival a_visit of `bus`; throws debunch::Error unless it happened already
  // (0 <= visit <= last_visit(bus)).
  virtual double arrival(int bus, int visit) const = 0;
  // Arrival times at the station of `visit` so far, oldest first (kept apart at the
  // terminal for visit 0 and returns, model.md §2.4).
  virtual const std::vector<double>& arrivals_at(int visit) const = 0;

  // The last visit bus `bus` has arrived at (-1 before its first arrival).
  int last_visit(int bus) const { return last_visits()[static_cast<std::size_t>(bus)]; }

 protected:
  CorridorHistory() = default;
  CorridorHistory(const CorridorHistory&) = default;
  CorridorHistory& operator=(const CorridorHistory&) = default;
  CorridorHistory(CorridorHistory&&) = default;
  CorridorHistory& operator=(CorridorHistory&&) = default;
};

class Corridor : public CorridorHistory {
 public:
  // Starts a run on these draws (kept by reference: the trace must outlive the run). What a
  // world reads of them is its own: the abstract corridor every draw, SUMO the demand noise.
  virtual void reset(const Trace& trace) = 0;
  // Processes arrivals until a bus must decide and returns its context, or nullptr when
  // every bus has made its last arrival. Must be followed by act() before calling again.
  virtual const DecisionContext* next() = 0;
  // Applies the decision for the context last returned by next().
  virtual void act(const Forces& u) = 0;
  // Moves whose rewards landed during the last next().
  virtual const std::vector<LandedMove>& landed() const = 0;
  virtual bool finished() const = 0;
  // The records of the run so far (bus-major, L*N + 1 per bus; model.md §6), for whoever runs
  // the corridor (measures, visits.csv) and not for controllers: they get the history.
  virtual const std::vector<VisitRecord>& records() const = 0;
};

}  // namespace debunch
