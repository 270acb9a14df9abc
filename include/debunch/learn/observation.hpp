// What the learner sees and earns beyond the paper, each a switch recorded in the
// model file (model.md §4, additive keys): the extended observation, the cost reward and the
// residual policy on top of `mpc`. The paper's choices (state [e, d-tilde, D] / 60, 60, 30 s,
// reward exp(-c), forces from the policy alone) stay the defaults.
//
// Extended observation (kExtendedSize values; times over the line's headway H, so one
// policy fits lines of any headway):
//   0 e / (0.2 H)          1 d-tilde / (0.2 H)      2 D / (0.1 H)        (the paper's three,
//                                                                          = /60, /60, /30 at H = 300 s)
//   3 rho_j = min(1, q_j / q_sat): the segment's volume cost, what signal priority costs
//   4 hold range hi / (0.1 H)   5 signal range hi / (0.1 H)   6, 7 cruise range lo, hi / (0.1 H)
//   8 slack s_j / (0.1 H)       9 demand rate beta_j x 10
//   10 the follower's schedule deviation e_f / (0.2 H): bus i+1 (bus 0 behind the last bus
//      on a later loop) at its last arrival so far (causal), 0 before it has arrived
//   11 the age of that information (a - a_f) / H, clipped to [0, 5]
//   12 share of the run done: visit / (L N)        13 terminal visit (1) or not (0)
// With the residual policy, three more: mpc's forces (hold, signal, cruise) / (0.1 H).
//
// Residual policy: forces u_d = clip(m_d + scale (hi_d - lo_d) tanh(x_d), lo_d, hi_d) for
// each active force d, m = `mpc`'s decision; the actor's output layer starts at zero, so
// the untrained policy's mean (x = 0) decides exactly as `mpc`.
// With the volume gate the correction is scaled by g(rho_j) = clamp((rho_j - rho0) /
// (1 - rho0), 0, 1), rho_j = min(1, q_j / q_sat) (model.md §2.3): where the volume cost is small
// (g = 0) the correction is skipped and the forces are mpc's exactly.
//
// Cost reward: r = -c / c_H with c_H = (alpha_1 + alpha_2) (0.1 H)^2, the cost of a move
// a tenth of a headway off both schedule and headway; unlike exp(-c) it keeps its slope
// where c is large (the line in trouble).
#pragma once

#include <string>
#include <string_view>

#include "debunch/model/schedule.hpp"
#include "debunch/sim/simulation.hpp"

namespace debunch {

enum class Observation { Paper, Extended };
enum class RewardKind { Exp, Cost };
enum class ResidualGate { None, Volume };  // the residual correction's gate (above)

inline constexpr int kExtendedSize = 14;
inline constexpr int kResidualInputs = 3;

struct LearnSettings {  // stored in the model file when not the paper's
  Observation observation = Observation::Paper;
  bool residual = false;        // forces = mpc's + a learned correction
  double residual_scale = 0.25; // largest correction, share of each force's range width
  int mpc_horizon = 5;          // n of the underlying mpc
  ResidualGate residual_gate = ResidualGate::None;
  double residual_gate_threshold = 0.05;  // rho0 of the volume gate, in [0, 1)
  bool is_paper() const { return observation == Observation::Paper && !residual; }
};

// "paper" | "extended", "exp" | "cost"; throw debunch::Error naming `source` otherwise.
Observation parse_observation(std::string_view text, const std::string& source = "--observation");
RewardKind parse_reward(std::string_view text, const std::string& source = "--reward");
const char* observation_name(Observation o);
const char* reward_name(RewardKind r);
// "none" | "volume"; throws debunch::Error naming `source` otherwise.
ResidualGate parse_residual_gate(std::string_view text, const std::string& source = "--residual-gate");
const char* residual_gate_name(ResidualGate g);
// Throws debunch::Error naming `source` unless rho0 is in [0, 1).
void check_residual_gate_threshold(double rho0, const std::string& source = "--residual-gate-threshold");
// The gate g(rho) in [0, 1] of the settings' residual correction for a segment of volume
// share rho = min(1, q_j / q_sat): 1 without a gate.
double residual_gate(const LearnSettings& s, double rho);

// Inputs of the actor: 3 (paper) or kExtendedSize, + kResidualInputs with a residual.
// (The paper's three are the policy's StateScaling, computed by GaussianPolicy::normalize.)
int observation_size(const LearnSettings& s);

// Writes the extended observation (kExtendedSize values) of context `c` into `out`, and
// mpc's forces after it when `mpc` is non-null.
void observe_extended(const DecisionContext& c, const Forces* mpc, double* out);
// mpc's forces as residual inputs (3 values) for a line of headway H.
void observe_mpc(const Forces& mpc, double headway, double* out);

// The residual mapping above for pre-squash x (3 values), with inactive forces fixed as
// the plain policy fixes them (0 when switched off, lo when lo == hi). The correction is
// multiplied by `gate` (in [0, 1]); at gate 0 it is skipped (x is not read): mpc's forces.
Forces residual_forces(const double* x, const Forces& mpc, const SegmentRanges& ranges, const StrategyMask& mask,
                       double scale, double gate = 1.0);

// The reward of a move of cost c on a line of headway H with weights `alpha`.
double move_reward(RewardKind kind, double cost, double exp_reward, double headway, const RewardWeights& alpha);
double cost_reward_scale(double headway, const RewardWeights& alpha);  // c_H

}  // namespace debunch
