// Proximal policy optimization (paper Section 3.3, Eq. 23-26; model.md §4), written to be read
// top to bottom: a batch of complete trajectories -> values and old log-probabilities ->
// returns and advantages -> epochs of minibatch Adam steps on the clipped actor objective
// and the critic's squared error. Actor and critic are separate networks with separate
// optimizers, updated separately (as in the paper).
//
// Every choice is a named field of PpoConfig. Two presets:
//  - "paper": what Section 3.3 states — epsilon 0.2, T = 256-step bootstrapped returns
//    (Eq. 25), advantage R_t - V(s_t) (Eq. 24), critic loss Eq. 26, gamma 0.99, Adam with
//    learning rate 1e-5 for both networks. What the paper leaves open is filled in the way
//    of the DPPO reference implementations it follows: an update every 2 episodes
//    (240 transitions, about T), 10 full-batch epochs, no clipping of gradients, no entropy
//    bonus, no advantage normalization.
//  - "default": tuned to learn the task well and fast in 2000 episodes: GAE(0.95),
//    advantages normalized per batch, Adam lr 3e-4 for both networks, 32 episodes per
//    update (3840 transitions on the training scenario), 10 epochs of 256-sample
//    minibatches, gradient norm clipped at 0.5, initial sigma exp(-0.5) (see ppo_preset()).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "debunch/learn/nn.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/common/random.hpp"

namespace debunch {

struct PpoConfig {
  std::string preset = "default";
  int episodes_per_update = 32;     // episodes collected (by all workers) per global update
  double gamma = 0.99;              // discount (Eq. 22, 25)
  int horizon = 256;                // T of Eq. 25 (used when use_gae is false)
  bool use_gae = true;              // GAE(lambda) instead of Eq. 24-25
  double gae_lambda = 0.95;
  bool normalize_advantages = true; // zero mean, unit std over the whole batch
  double reward_scale = 1.0;        // rewards are multiplied by this before returns
  int epochs = 10;                  // passes over the batch per update
  int minibatch_size = 256;         // 0: the whole batch
  double clip_epsilon = 0.2;        // epsilon of Eq. 23
  double entropy_coef = 0.0;        // bonus on the pre-squash Gaussian's entropy
  double actor_lr = 3e-4;           // Adam learning rates (paper: 1e-5 both)
  double critic_lr = 3e-4;
  bool anneal_lr = false;           // learning rates decay linearly to 0 over the run
  double adam_epsilon = 1e-8;
  double max_grad_norm = 0.5;       // global-norm clipping per network; 0: off
  double target_kl = 0.0;           // stop the actor's epochs when approx. KL exceeds it; 0: off
  double initial_log_std = -0.5;    // sigma = 0.61 on the pre-squash scale
};

// "default" or "paper"; throws debunch::Error on another name.
PpoConfig ppo_preset(std::string_view name);
// The config as a JSON object (every field, fixed order), for model and checkpoint files.
std::string ppo_config_json(const PpoConfig& config);
// Reads what ppo_config_json wrote; `source` names the file in errors.
PpoConfig parse_ppo_config(std::string_view text, const std::string& source);

// A batch of complete bus trajectories, each a run of consecutive columns in time order,
// ending at the bus's last visit (terminal: no bootstrap after it).
struct Rollout {
  Eigen::MatrixXd states;   // 3 x n, normalized states
  Eigen::MatrixXd actions;  // 3 x n, pre-squash samples x
  Eigen::MatrixXd active;   // 3 x n, 1 where the force was sampled, 0 where fixed
  Eigen::VectorXd rewards;  // n
  std::vector<Eigen::Index> starts{0};  // trajectory t is [starts[t], starts[t + 1])

  Eigen::Index size() const { return rewards.size(); }
  int trajectories() const { return static_cast<int>(starts.size()) - 1; }
};

// Appends rollouts in order (trajectories stay whole).
void append(Rollout& batch, const Rollout& more);

// Returns and advantages for every column of `batch` given V(s) (already reward-scaled
// rewards are not assumed: `reward_scale` is applied here).
//  use_gae = false (Eq. 24-25): R_t = sum_{m < T} gamma^m r_{t+m} + gamma^T V(s_{t+T}),
//    the sum stopping at the trajectory's end (no bootstrap there); A_t = R_t - V(s_t).
//  use_gae = true: A_t = sum_l (gamma lambda)^l delta_{t+l},
//    delta_t = r_t + gamma V(s_{t+1}) - V(s_t) (V = 0 after the end); R_t = A_t + V(s_t).
void compute_returns(const Rollout& batch, const Eigen::VectorXd& values, const PpoConfig& config,
                     Eigen::VectorXd& returns, Eigen::VectorXd& advantages);

// Gaussian log-density of each column's x over its active forces under `policy`.
Eigen::VectorXd log_probs(const GaussianPolicy& policy, const Eigen::MatrixXd& states,
                          const Eigen::MatrixXd& actions, const Eigen::MatrixXd& active);

struct ActorLoss {
  double loss = 0.0;           // -(mean clipped surrogate) - entropy_coef * mean entropy
  double surrogate = 0.0;      // mean of min(p A, clip(p, 1-eps, 1+eps) A)  (Eq. 23)
  double entropy = 0.0;        // mean entropy of the pre-squash Gaussian (active forces)
  double approx_kl = 0.0;      // mean of (p - 1) - log p
  double clip_fraction = 0.0;  // share of samples with |p - 1| > eps
};

// The actor's loss on a (mini)batch, with p = exp(log pi(x|s) - old_log_prob).
// When the gradient pointers are non-null they receive dloss/dtheta (flat, the actor
// network's layout) and dloss/dlog_std. Derivation:
//   dL_i/dlogp_i = -p_i A_i when the unclipped term is the minimum or p is inside the
//   clip range, else 0;  dlogp/dmu_d = (x_d - mu_d) / sigma_d^2,
//   dlogp/dlog sigma_d = z_d^2 - 1;  dH/dlog sigma_d = 1 (each active force).
ActorLoss actor_loss(const GaussianPolicy& policy, const Eigen::MatrixXd& states,
                     const Eigen::MatrixXd& actions, const Eigen::MatrixXd& active,
                     const Eigen::VectorXd& old_log_prob, const Eigen::VectorXd& advantages,
                     double clip_epsilon, double entropy_coef, Eigen::VectorXd* grad_actor,
                     Eigen::Vector3d* grad_log_std);

// Eq. 26: mean over the batch of (R_t - V(s_t))^2; dloss/dV_t = 2 (V_t - R_t) / n.
double critic_loss(const Mlp& critic, const Eigen::MatrixXd& states, const Eigen::VectorXd& returns,
                   Eigen::VectorXd* grad_critic);

struct UpdateStats {
  double actor_loss = 0.0;   // means over the minibatch steps taken
  double critic_loss = 0.0;
  double entropy = 0.0;
  double approx_kl = 0.0;
  double clip_fraction = 0.0;
  int actor_steps = 0;
  int critic_steps = 0;
};

// Owns the two Adam optimizers; updates the policy and critic it was given in place.
class PpoLearner {
 public:
  PpoLearner(GaussianPolicy& policy, Mlp& critic, const PpoConfig& config);

  // One global update on `batch`. `rng` shuffles the minibatches (the only randomness);
  // `progress` in [0, 1] (share of the run done) scales the learning rates when anneal_lr.
  // With `parallel`, the critic's epochs run on a second thread beside the actor's: the two
  // are independent, so the result is bit for bit the same as without.
  UpdateStats update(const Rollout& batch, Rng& rng, double progress = 0.0, bool parallel = false);

  Adam& actor_optimizer() { return actor_adam_; }
  Adam& critic_optimizer() { return critic_adam_; }
  const Adam& actor_optimizer() const { return actor_adam_; }
  const Adam& critic_optimizer() const { return critic_adam_; }
  const PpoConfig& config() const { return config_; }

 private:
  GaussianPolicy* policy_;
  Mlp* critic_;
  PpoConfig config_;
  Adam actor_adam_;   // over [actor parameters; log_std]
  Adam critic_adam_;
};

}  // namespace debunch
