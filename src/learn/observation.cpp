// The extended observation, the residual mapping and the cost reward (observation.hpp).
#include "debunch/learn/observation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "debunch/sim/corridor.hpp"
#include "debunch/common/error.hpp"

namespace debunch {

Observation parse_observation(std::string_view text, const std::string& source) {
  if (text == "paper") return Observation::Paper;
  if (text == "extended") return Observation::Extended;
  throw Error(source + ": expected paper or extended, got '" + std::string(text) + "'");
}

RewardKind parse_reward(std::string_view text, const std::string& source) {
  if (text == "exp") return RewardKind::Exp;
  if (text == "cost") return RewardKind::Cost;
  throw Error(source + ": expected exp or cost, got '" + std::string(text) + "'");
}

ResidualGate parse_residual_gate(std::string_view text, const std::string& source) {
  if (text == "none") return ResidualGate::None;
  if (text == "volume") return ResidualGate::Volume;
  throw Error(source + ": expected none or volume, got '" + std::string(text) + "'");
}

const char* residual_gate_name(ResidualGate g) { return g == ResidualGate::None ? "none" : "volume"; }

void check_residual_gate_threshold(double rho0, const std::string& source) {
  if (!(rho0 >= 0.0 && rho0 < 1.0)) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", rho0);
    throw Error(source + ": the volume gate's threshold rho0 must be in [0, 1), got " + text);
  }
}

double residual_gate(const LearnSettings& s, double rho) {
  if (s.residual_gate == ResidualGate::None) return 1.0;
  const double rho0 = s.residual_gate_threshold;
  return std::clamp((rho - rho0) / (1.0 - rho0), 0.0, 1.0);
}

const char* observation_name(Observation o) { return o == Observation::Paper ? "paper" : "extended"; }
const char* reward_name(RewardKind r) { return r == RewardKind::Exp ? "exp" : "cost"; }

int observation_size(const LearnSettings& s) {
  return (s.observation == Observation::Paper ? 3 : kExtendedSize) + (s.residual ? kResidualInputs : 0);
}

void observe_mpc(const Forces& mpc, double headway, double* out) {
  const double t = 0.1 * headway;
  out[0] = mpc.hold / t;
  out[1] = mpc.signal / t;
  out[2] = mpc.cruise / t;
}

void observe_extended(const DecisionContext& c, const Forces* mpc, double* out) {
  const Schedule& sch = *c.schedule;
  const Scenario& s = sch.scenario();
  const double H = s.headway, e_unit = 0.2 * H, t_unit = 0.1 * H;
  const Station& st = s.stations[static_cast<size_t>(c.station)];
  const SegmentRanges& r = *c.ranges;
  out[0] = c.schedule_deviation / e_unit;
  out[1] = c.weighted_headway_deviation / e_unit;
  out[2] = c.dwell / t_unit;
  out[3] = sch.rho(c.station);
  out[4] = r.hold.hi / t_unit;
  out[5] = r.signal.hi / t_unit;
  out[6] = r.cruise.lo / t_unit;
  out[7] = r.cruise.hi / t_unit;
  out[8] = st.slack / t_unit;
  out[9] = st.demand_rate * 10.0;
  // The follower, causally: its last arrival so far.
  const int follower = (c.bus + 1) % s.buses;
  const int fv = c.history->last_visit(follower);
  double e_f = 0.0, age = 0.0;
  if (follower != c.bus && fv >= 0) {
    const double a_f = c.history->last_arrivals()[static_cast<size_t>(follower)];
    e_f = a_f - sch.arrival(follower, fv);
    age = std::clamp((c.time - a_f) / H, 0.0, 5.0);
  }
  out[10] = e_f / e_unit;
  out[11] = age;
  out[12] = static_cast<double>(c.visit) / static_cast<double>(sch.visits_per_bus() - 1);
  out[13] = c.terminal ? 1.0 : 0.0;
  if (mpc != nullptr) observe_mpc(*mpc, H, out + kExtendedSize);
}

Forces residual_forces(const double* x, const Forces& mpc, const SegmentRanges& ranges, const StrategyMask& mask,
                       double scale, double gate) {
  const Range* r[3] = {&ranges.hold, &ranges.signal, &ranges.cruise};
  const bool on[3] = {mask.hold, mask.signal, mask.cruise};
  const double base[3] = {mpc.hold, mpc.signal, mpc.cruise};
  const double s = gate * scale;  // gate 1: scale exactly
  double u[3];
  for (int d = 0; d < 3; ++d) {
    if (!on[d]) u[d] = 0.0;
    else if (!(r[d]->lo < r[d]->hi)) u[d] = r[d]->lo;
    else if (!(gate > 0.0)) u[d] = r[d]->clip(base[d]);  // gate closed: no correction
    else u[d] = r[d]->clip(base[d] + s * (r[d]->hi - r[d]->lo) * std::tanh(x[d]));
  }
  return {u[0], u[1], u[2]};
}

double cost_reward_scale(double headway, const RewardWeights& alpha) {
  const double t = 0.1 * headway;
  return std::max(1e-12, (alpha.schedule + alpha.headway) * t * t);
}

double move_reward(RewardKind kind, double cost, double exp_reward, double headway, const RewardWeights& alpha) {
  return kind == RewardKind::Exp ? exp_reward : -cost / cost_reward_scale(headway, alpha);
}

}  // namespace debunch
