#include "debunch/control/controller.hpp"

namespace debunch {

Forces ScheduleHolding::decide(const DecisionContext& c) {
  return {c.scheduled_departure - c.ready, 0.0, 0.0};  // model.md §3; clipped by the simulator
}

Forces HeadwayHolding::decide(const DecisionContext& c) {
  // Daganzo (2009): u_b = s_j + g (H - h), with s_j the slack of the station served.
  const Scenario& s = c.schedule->scenario();
  const double slack = s.stations[static_cast<size_t>(c.station)].slack;
  return {slack + gain_ * (s.headway - c.headway), 0.0, 0.0};
}

void run(Simulation& simulation, const Trace& trace, Controller& controller) {
  controller.reset();
  simulation.reset(trace);
  while (const DecisionContext* c = simulation.next()) simulation.act(controller.decide(*c));
}

void drive(Corridor& corridor, Controller& controller) {
  controller.reset();
  while (const DecisionContext* c = corridor.next()) corridor.act(controller.decide(*c));
}

}  // namespace debunch

namespace debunch {

SimulationOptions options_for(const Controller& controller, SimulationOptions base) {
  if (controller.downstream() > 0) base.downstream = controller.downstream();
  const StrategyMask m = controller.strategies();
  base.mask = {base.mask.hold && m.hold, base.mask.signal && m.signal,
               base.mask.cruise && m.cruise};
  return base;
}

std::vector<VisitRecord> simulate(const Schedule& schedule, const Trace& trace,
                                  Controller& controller, SimulationOptions base) {
  Simulation sim(schedule, options_for(controller, base));
  run(sim, trace, controller);
  return sim.records();
}

}  // namespace debunch
