// The learned multi-strategy policy (model.md §3, §4; paper Section 3.2): a Gaussian on the
// normalized state, squashed into each force's feasible range, and its model file.
//
// State (Section 3.2.1): s = [e / scale_e, d-tilde / scale_d, D / scale_D]. Default scales
// 60 s, 60 s and 30 s: a minute of schedule or headway deviation and half a minute of dwell
// map to 1, which puts the states a controlled line meets in about [-3, 3] (the tanh
// layers' working range). The scales are stored in the model file.
//
// Action (Section 3.2.2): three dimensions (hold, signal, cruise). The actor network gives
// the mean mu(s); the log standard deviations are learned parameters independent of the
// state. A pre-squash sample x ~ N(mu(s), diag(sigma^2)) maps into the segment's range
// [lo, hi] of each force (SegmentRanges, model.md §2.5) by
//     u = lo + (hi - lo) (tanh(x) + 1) / 2,
// so every sample is feasible and the simulator's clipping never binds. By the change of
// variables,
//     log pi(u | s) = log N(x; mu, sigma) - sum_d log((hi_d - lo_d) / 2 (1 - tanh(x_d)^2)).
// The Jacobian term depends on x only, not on the network, so it cancels in PPO's ratio
// pi_new(u) / pi_old(u) = N_new(x) / N_old(x): the learner works in x-space and stores x.
// A force is *active* at a decision when its strategy is on and its range has lo < hi;
// an inactive force is fixed (0 when switched off, lo when lo == hi, e.g. a segment without
// signals) and contributes no log-probability and no entropy.
// Deterministic evaluation uses the mean: u = squash(mu(s)).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "debunch/learn/nn.hpp"
#include "debunch/learn/observation.hpp"
#include "debunch/common/random.hpp"
#include "debunch/model/schedule.hpp"
#include "debunch/sim/simulation.hpp"

namespace debunch {

inline constexpr int kStateSize = 3;   // [e, d-tilde, D]
inline constexpr int kActionSize = 3;  // [hold, signal, cruise]

using State = Eigen::Vector3d;
using Action = Eigen::Vector3d;  // pre-squash x
using ActiveForces = std::array<bool, kActionSize>;

// Divisors of the state (s, stored in the model).
struct StateScaling {
  double schedule_deviation = 60.0;
  double weighted_headway_deviation = 60.0;
  double dwell = 30.0;
};

// "hold,signal,cruise" (any subset, any order, at least one) <-> mask. Throws
// debunch::Error naming `source` on an unknown or repeated name or an empty list.
StrategyMask parse_strategies(std::string_view text, const std::string& source = "--strategies");
std::string format_strategies(const StrategyMask& mask);  // "hold,signal,cruise" order

// The feasible ranges in action order (hold, signal, cruise).
inline std::array<Range, kActionSize> action_ranges(const SegmentRanges& r) {
  return {r.hold, r.signal, r.cruise};
}

// u = lo + (hi - lo) (tanh(x) + 1) / 2.
inline double squash(double x, const Range& r);
// log |du/dx| = log((hi - lo) / 2 (1 - tanh(x)^2)), computed stably for large |x|.
double squash_log_jacobian(double x, const Range& r);

class GaussianPolicy {
 public:
  GaussianPolicy() : GaussianPolicy(std::vector<int>{64, 64}) {}
  // `inputs`: the observation's size (3 for the paper's state; observation.hpp).
  explicit GaussianPolicy(const std::vector<int>& hidden, StateScaling scaling = {},
                          StrategyMask mask = {}, double initial_log_std = 0.0, int inputs = kStateSize);

  // Orthogonal initialization: gain sqrt(2) on hidden layers, 0.01 on the output, so the
  // initial mean is close to 0 (the middle of every range); log-std = initial value.
  void initialize(Rng& rng);

  State normalize(double schedule_deviation, double weighted_headway_deviation,
                  double dwell) const;
  State normalize(const DecisionContext& c) const {
    return normalize(c.schedule_deviation, c.weighted_headway_deviation, c.dwell);
  }
  ActiveForces active(const SegmentRanges& ranges) const;

  // x -> forces: squash on active forces, fixed value on inactive ones.
  Forces to_forces(const Action& x, const SegmentRanges& ranges) const;

  // Gaussian log-density of x over the active forces (the quantity PPO's ratio uses).
  double log_prob_x(const Action& x, const Action& mean, const ActiveForces& active) const;
  // log pi(u | s) of the forces that x maps to (change of variables above).
  double log_prob_forces(const Action& x, const Action& mean, const SegmentRanges& ranges) const;
  // Entropy of the pre-squash Gaussian over the active forces:
  // sum_d (log sigma_d + (1 + log 2 pi) / 2).
  double entropy_x(const ActiveForces& active) const;

  // Mean of the pre-squash Gaussian for one state (no heap allocation with a workspace).
  Action mean(const State& s, Mlp::Workspace& ws) const;
  // The same for an observation of actor().inputs() values (observation.hpp).
  Action mean(const double* observation, Mlp::Workspace& ws) const;
  // Deterministic action: squash(mu(s)).
  Forces mean_forces(const State& s, const SegmentRanges& ranges, Mlp::Workspace& ws) const;

  struct Sample {
    Action x;          // pre-squash sample
    Forces forces;     // squashed into the ranges
    ActiveForces active;
  };
  // x = mu + sigma * z, z from three rng.normal() draws (always three, in action order).
  Sample sample(const State& s, const SegmentRanges& ranges, Rng& rng, Mlp::Workspace& ws) const;
  // The same draws for an observation of actor().inputs() values; `forces` is the plain
  // squash (a residual policy maps x itself, observation.hpp).
  Sample sample(const double* observation, const SegmentRanges& ranges, Rng& rng, Mlp::Workspace& ws) const;

  Mlp& actor() { return actor_; }
  const Mlp& actor() const { return actor_; }
  Eigen::Vector3d& log_std() { return log_std_; }
  const Eigen::Vector3d& log_std() const { return log_std_; }
  const StateScaling& scaling() const { return scaling_; }
  const StrategyMask& strategies() const { return mask_; }

 private:
  Mlp actor_;
  Eigen::Vector3d log_std_;
  StateScaling scaling_;
  StrategyMask mask_;
};

// The actor's input for context `c` under `learning` (observation.hpp): the paper's state
// (policy.normalize) or the extended observation, then mpc's forces for a residual policy
// (`mpc` must then be non-null). Writes observation_size(learning) values.
void observe(const GaussianPolicy& policy, const LearnSettings& learning, const DecisionContext& c,
             const Forces* mpc, double* out);
// Pre-squash x -> forces: the plain squash, or mpc's forces + the residual correction,
// gated by residual_gate(learning, rho) (rho = the segment's min(1, q_j / q_sat)).
Forces policy_forces(const GaussianPolicy& policy, const LearnSettings& learning, const Action& x,
                     const Forces& mpc, const SegmentRanges& ranges, double rho);

inline double squash(double x, const Range& r) {
  return r.lo + (r.hi - r.lo) * 0.5 * (std::tanh(x) + 1.0);
}

// The model file (model.md §4): JSON with
//   "format": "debunch-model", "version": 1,
//   "downstream": k, "strategies": ["hold", ...],
//   "state_scaling": {"schedule_deviation", "weighted_headway_deviation", "dwell"},
//   "squash": "tanh",
//   "actor":  {"sizes": [3, 64, 64, 3], "activation": "tanh",
//              "layers": [{"weight": [[row], ...], "bias": [...]}, ...]},
//   "log_std": [3 values],
//   "critic": {"sizes": [3, 64, 64, 1], ...},
//   "scenario": {"name", "hash"}, "seed", "episodes", "hyperparameters": {...},
//   "checksum": 16 hex digits over the bits of every parameter.
// Beyond the paper, added, only when not the paper's (so older files and paper models are unchanged):
//   "observation": "extended" (absent: the paper's [e, d-tilde, D]; the networks' input
//   sizes follow, observation.hpp), "residual": {"base": "mpc", "scale": s, "horizon": n}.
// Weight rows are a layer's outputs. Numbers are written so that they read back exactly.
inline constexpr int kModelFormatVersion = 1;

struct PolicyModel {
  GaussianPolicy policy;  // actor, log-std, state scaling, strategies
  Mlp critic;             // V(s), kept for analysis and for continued training
  int downstream = 5;     // k of Eq. 7-10
  std::string scenario_name;
  std::string scenario_hash;
  uint64_t seed = 0;
  int64_t episodes = 0;
  std::string hyperparameters = "{}";  // a JSON object, as written by the trainer
  LearnSettings learning;  // observation and residual; the paper's by default
};

std::string format_model(const PolicyModel& model);
// Refuses truncated or invalid JSON, a wrong format or version, missing keys, layer sizes
// that disagree with "sizes", non-finite numbers and a checksum mismatch, with a
// debunch::Error that names `source` and what is wrong.
PolicyModel parse_model(std::string_view text, const std::string& source);
PolicyModel load_model(const std::filesystem::path& path);
void save_model(const std::filesystem::path& path, const PolicyModel& model);  // atomic

}  // namespace debunch
