// PPO (paper Section 3.3, Eq. 23-26), see ppo.hpp.
#include "debunch/learn/ppo.hpp"

#include <nlohmann/json.hpp>

#include "common/strict_json.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <thread>

#include "debunch/common/error.hpp"

namespace debunch {

// ---------------------------------------------------------------------------------------
// Presets

PpoConfig ppo_preset(std::string_view name) {
  PpoConfig c;
  if (name == "default") {
    // Tuned on beijing-line-16-train, evaluated on beijing-line-16 (k = 5): GAE and
    // normalized advantages give a low-variance signal; lr 3e-4, 10 epochs of 256-sample
    // minibatches on 32-episode batches (63 updates in 2000 episodes). A smaller initial
    // sigma (exp(-0.5) instead of 1) wastes less of the early episodes on noise that the
    // exp(-c) reward punishes hard. Variations (16 or 64 episodes per update, 5 epochs,
    // lr 1e-3, gamma 0.95, annealing) land within the spread of training seeds.
    c.preset = "default";
    c.episodes_per_update = 32;
    c.gamma = 0.99;
    c.use_gae = true;
    c.gae_lambda = 0.95;
    c.normalize_advantages = true;
    c.reward_scale = 1.0;
    c.epochs = 10;
    c.minibatch_size = 256;
    c.clip_epsilon = 0.2;
    c.entropy_coef = 0.0;
    c.actor_lr = 3e-4;
    c.critic_lr = 3e-4;
    c.anneal_lr = false;
    c.max_grad_norm = 0.5;
    c.target_kl = 0.0;
    c.initial_log_std = -0.5;
    return c;
  }
  if (name == "paper") {
    c.preset = "paper";
    c.episodes_per_update = 2;  // 240 transitions per update, about T = 256
    c.gamma = 0.99;
    c.horizon = 256;            // Eq. 25
    c.use_gae = false;          // Eq. 24
    c.normalize_advantages = false;
    c.reward_scale = 1.0;
    c.epochs = 10;
    c.minibatch_size = 0;       // the whole batch
    c.clip_epsilon = 0.2;       // Eq. 23
    c.entropy_coef = 0.0;
    c.actor_lr = 1e-5;
    c.critic_lr = 1e-5;
    c.anneal_lr = false;
    c.max_grad_norm = 0.0;
    c.target_kl = 0.0;
    c.initial_log_std = 0.0;
    return c;
  }
  throw Error("unknown preset '" + std::string(name) + "' (expected default or paper)");
}

namespace {
using Json = nlohmann::ordered_json;
}

std::string ppo_config_json(const PpoConfig& c) {
  Json j;
  j["preset"] = c.preset;
  j["episodes_per_update"] = c.episodes_per_update;
  j["gamma"] = c.gamma;
  j["horizon"] = c.horizon;
  j["use_gae"] = c.use_gae;
  j["gae_lambda"] = c.gae_lambda;
  j["normalize_advantages"] = c.normalize_advantages;
  j["reward_scale"] = c.reward_scale;
  j["epochs"] = c.epochs;
  j["minibatch_size"] = c.minibatch_size;
  j["clip_epsilon"] = c.clip_epsilon;
  j["entropy_coef"] = c.entropy_coef;
  j["actor_lr"] = c.actor_lr;
  j["critic_lr"] = c.critic_lr;
  j["anneal_lr"] = c.anneal_lr;
  j["adam_epsilon"] = c.adam_epsilon;
  j["max_grad_norm"] = c.max_grad_norm;
  j["target_kl"] = c.target_kl;
  j["initial_log_std"] = c.initial_log_std;
  return j.dump();
}

PpoConfig parse_ppo_config(std::string_view text, const std::string& source) {
  Json j = parse_json_strict(text, source, "PPO settings");
  if (!j.is_object()) throw Error(source + ": PPO settings must be a JSON object");
  PpoConfig c;
  auto get = [&](const char* key, auto& field) {
    auto it = j.find(key);
    if (it == j.end()) throw Error(source + ": PPO settings lack '" + std::string(key) + "'");
    using T = std::decay_t<decltype(field)>;
    const bool ok = std::is_same_v<T, bool>          ? it->is_boolean()
                    : std::is_same_v<T, int>         ? it->is_number_integer()
                    : std::is_same_v<T, std::string> ? it->is_string()
                                                     : it->is_number();
    if (!ok) throw Error(source + ": PPO setting '" + std::string(key) + "' has the wrong type");
    field = it->template get<T>();
  };
  get("preset", c.preset);
  get("episodes_per_update", c.episodes_per_update);
  get("gamma", c.gamma);
  get("horizon", c.horizon);
  get("use_gae", c.use_gae);
  get("gae_lambda", c.gae_lambda);
  get("normalize_advantages", c.normalize_advantages);
  get("reward_scale", c.reward_scale);
  get("epochs", c.epochs);
  get("minibatch_size", c.minibatch_size);
  get("clip_epsilon", c.clip_epsilon);
  get("entropy_coef", c.entropy_coef);
  get("actor_lr", c.actor_lr);
  get("critic_lr", c.critic_lr);
  get("anneal_lr", c.anneal_lr);
  get("adam_epsilon", c.adam_epsilon);
  get("max_grad_norm", c.max_grad_norm);
  get("target_kl", c.target_kl);
  get("initial_log_std", c.initial_log_std);
  return c;
}

// ---------------------------------------------------------------------------------------
// Batches, returns, advantages

void append(Rollout& batch, const Rollout& more) {
  const Eigen::Index n = batch.size(), m = more.size();
  auto grow = [&](Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
    a.conservativeResize(kStateSize, n + m);
    a.rightCols(m) = b;
  };
  grow(batch.states, more.states);
  grow(batch.actions, more.actions);
  grow(batch.active, more.active);
  batch.rewards.conservativeResize(n + m);
  batch.rewards.tail(m) = more.rewards;
  for (size_t t = 1; t < more.starts.size(); ++t) batch.starts.push_back(n + more.starts[t]);
}

void compute_returns(const Rollout& batch, const Eigen::VectorXd& values, const PpoConfig& c,
                     Eigen::VectorXd& returns, Eigen::VectorXd& advantages) {
  const Eigen::Index n = batch.size();
  returns.resize(n);
  advantages.resize(n);
  for (int tr = 0; tr < batch.trajectories(); ++tr) {
    const Eigen::Index begin = batch.starts[static_cast<size_t>(tr)];
    const Eigen::Index end = batch.starts[static_cast<size_t>(tr) + 1];
    if (c.use_gae) {
      // GAE(lambda): backwards over the trajectory; V = 0 after its terminal end.
      double gae = 0.0;
      for (Eigen::Index t = end - 1; t >= begin; --t) {
        const double next_value = t + 1 < end ? values(t + 1) : 0.0;
        const double delta = c.reward_scale * batch.rewards(t) + c.gamma * next_value - values(t);
        gae = delta + c.gamma * c.gae_lambda * gae;
        advantages(t) = gae;
        returns(t) = gae + values(t);
      }
    } else {
      // Eq. 25: T-step return, bootstrapped with gamma^T V(s_{t+T}) when t + T is still
      // inside the trajectory, else the plain discounted sum to its (terminal) end.
      for (Eigen::Index t = begin; t < end; ++t) {
        double ret = 0.0, discount = 1.0;
        const Eigen::Index stop = std::min<Eigen::Index>(end, t + c.horizon);
        for (Eigen::Index u = t; u < stop; ++u) {
          ret += discount * c.reward_scale * batch.rewards(u);
          discount *= c.gamma;
        }
        if (t + c.horizon < end) ret += discount * values(t + c.horizon);
        returns(t) = ret;
        advantages(t) = ret - values(t);  // Eq. 24
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// Losses and their gradients

namespace {
constexpr double kHalfLog2Pi = 0.91893853320467274178;

// log pi(x | s) per column from the actor's output `mu` (3 x n); also returns z.
Eigen::VectorXd gaussian_log_prob(const Eigen::Vector3d& log_std, const Eigen::MatrixXd& mu,
                                  const Eigen::MatrixXd& actions, const Eigen::MatrixXd& active,
                                  Eigen::MatrixXd& z) {
  const Eigen::Array3d inv_sigma = (-log_std.array()).exp();
  z = ((actions - mu).array().colwise() * inv_sigma).matrix();
  const Eigen::Array3d constant = -log_std.array() - kHalfLog2Pi;
  const Eigen::ArrayXXd per_force = (-0.5 * z.array().square()).colwise() + constant;
  return (per_force * active.array()).colwise().sum().transpose().matrix();
}
}  // namespace

Eigen::VectorXd log_probs(const GaussianPolicy& policy, const Eigen::MatrixXd& states,
                          const Eigen::MatrixXd& actions, const Eigen::MatrixXd& active) {
  Eigen::MatrixXd z;
  return gaussian_log_prob(policy.log_std(), policy.actor().forward(states), actions, active, z);
}

namespace {
// actor_loss with the network's activations in `cache`, which the update reuses over its
// minibatches (no allocation after the first).
ActorLoss actor_loss_in(const GaussianPolicy& policy, const Eigen::MatrixXd& states,
                        const Eigen::MatrixXd& actions, const Eigen::MatrixXd& active,
                        const Eigen::VectorXd& old_log_prob, const Eigen::VectorXd& advantages,
                        double clip_epsilon, double entropy_coef, Eigen::VectorXd* grad_actor,
                        Eigen::Vector3d* grad_log_std, Mlp::Cache& cache) {
  const Eigen::Index n = states.cols();
  const double inv_n = 1.0 / static_cast<double>(n);
  const Eigen::MatrixXd& mu = policy.actor().forward(states, cache);
  Eigen::MatrixXd z;
  const Eigen::VectorXd logp = gaussian_log_prob(policy.log_std(), mu, actions, active, z);

  ActorLoss out;
  Eigen::VectorXd dlogp(n);  // dloss / dlog pi_i
  for (Eigen::Index i = 0; i < n; ++i) {
    const double log_ratio = logp(i) - old_log_prob(i);
    const double ratio = std::exp(log_ratio);
    const double a = advantages(i);
    const double clipped = std::clamp(ratio, 1.0 - clip_epsilon, 1.0 + clip_epsilon);
    const double surr1 = ratio * a, surr2 = clipped * a;
    out.surrogate += std::min(surr1, surr2) * inv_n;  // Eq. 23
    // The gradient flows through the unclipped term when it is the minimum (inside the
    // clip range both terms are equal); the clipped term is constant in theta.
    dlogp(i) = surr1 <= surr2 ? -a * ratio * inv_n : 0.0;
    out.approx_kl += ((ratio - 1.0) - log_ratio) * inv_n;
    if (std::fabs(ratio - 1.0) > clip_epsilon) out.clip_fraction += inv_n;
  }
  const Eigen::VectorXd active_share = active.rowwise().sum() * inv_n;  // per force
  out.entropy = active_share.dot((policy.log_std().array() + 0.5 + kHalfLog2Pi).matrix());
  out.loss = -out.surrogate - entropy_coef * out.entropy;

  if (grad_actor != nullptr || grad_log_std != nullptr) {
    const Eigen::Array3d inv_sigma = (-policy.log_std().array()).exp();
    // dlogp/dmu_d = z_d / sigma_d on active forces.
    const Eigen::ArrayXXd az = z.array() * active.array();
    if (grad_actor != nullptr) {
      const Eigen::MatrixXd dmu =
          ((az.colwise() * inv_sigma).rowwise() * dlogp.transpose().array()).matrix();
      policy.actor().backward(cache, dmu, *grad_actor);
    }
    if (grad_log_std != nullptr) {
      // dlogp/dlog sigma_d = z_d^2 - 1 on active forces; entropy adds 1 per active force.
      const Eigen::ArrayXXd dls = (z.array().square() - 1.0) * active.array();
      *grad_log_std = (dls.matrix() * dlogp) - entropy_coef * active_share;
    }
  }
  return out;
}

double critic_loss_in(const Mlp& critic, const Eigen::MatrixXd& states, const Eigen::VectorXd& returns,
                      Eigen::VectorXd* grad_critic, Mlp::Cache& cache) {
  const Eigen::Index n = states.cols();
  const Eigen::MatrixXd& v = critic.forward(states, cache);  // 1 x n
  const Eigen::RowVectorXd err = v.row(0) - returns.transpose();
  const double loss = err.squaredNorm() / static_cast<double>(n);  // Eq. 26
  if (grad_critic != nullptr) {
    const Eigen::MatrixXd dv = err * (2.0 / static_cast<double>(n));
    critic.backward(cache, dv, *grad_critic);
  }
  return loss;
}
}  // namespace

ActorLoss actor_loss(const GaussianPolicy& policy, const Eigen::MatrixXd& states,
                     const Eigen::MatrixXd& actions, const Eigen::MatrixXd& active,
                     const Eigen::VectorXd& old_log_prob, const Eigen::VectorXd& advantages,
                     double clip_epsilon, double entropy_coef, Eigen::VectorXd* grad_actor,
                     Eigen::Vector3d* grad_log_std) {
  Mlp::Cache cache;
  return actor_loss_in(policy, states, actions, active, old_log_prob, advantages, clip_epsilon, entropy_coef,
                       grad_actor, grad_log_std, cache);
}

double critic_loss(const Mlp& critic, const Eigen::MatrixXd& states, const Eigen::VectorXd& returns,
                   Eigen::VectorXd* grad_critic) {
  Mlp::Cache cache;
  return critic_loss_in(critic, states, returns, grad_critic, cache);
}

// ---------------------------------------------------------------------------------------
// The update

PpoLearner::PpoLearner(GaussianPolicy& policy, Mlp& critic, const PpoConfig& config)
    : policy_(&policy), critic_(&critic), config_(config) {
  if (config.epochs < 1) throw Error("PPO epochs must be at least 1");
  if (config.episodes_per_update < 1) throw Error("episodes per update must be at least 1");
  if (!(config.gamma >= 0.0 && config.gamma <= 1.0)) throw Error("gamma must be in [0, 1]");
  if (config.horizon < 1) throw Error("the return horizon T must be at least 1");
  if (!(config.clip_epsilon > 0.0)) throw Error("the clip epsilon must be positive");
  if (!(config.actor_lr > 0.0) || !(config.critic_lr > 0.0)) throw Error("learning rates must be positive");
  AdamConfig a{config.actor_lr, 0.9, 0.999, config.adam_epsilon, config.max_grad_norm};
  actor_adam_ = Adam(policy.actor().parameter_count() + kActionSize, a);
  a.learning_rate = config.critic_lr;
  critic_adam_ = Adam(critic.parameter_count(), a);
}

UpdateStats PpoLearner::update(const Rollout& batch, Rng& rng, double progress, bool parallel) {
  const PpoConfig& c = config_;
  const Eigen::Index n = batch.size();
  UpdateStats stats;
  if (n == 0) return stats;

  // 1. Values and log-probabilities under the policy that collected the batch.
  const Eigen::VectorXd values = critic_->forward(batch.states).row(0).transpose();
  const Eigen::VectorXd old_log_prob = log_probs(*policy_, batch.states, batch.actions, batch.active);

  // 2. Returns and advantages (Eq. 24-25, or GAE), optionally normalized.
  Eigen::VectorXd returns, advantages;
  compute_returns(batch, values, c, returns, advantages);
  if (c.normalize_advantages && n > 1) {
    const double mean = advantages.mean();
    const double std = std::sqrt((advantages.array() - mean).square().mean());
    advantages = ((advantages.array() - mean) / (std + 1e-8)).matrix();
  }

  // 3. Minibatch order for every epoch (Fisher-Yates on the update's own stream).
  const Eigen::Index mb = c.minibatch_size <= 0 || c.minibatch_size >= n ? n : c.minibatch_size;
  std::vector<std::vector<int>> order(static_cast<size_t>(c.epochs));
  for (auto& perm : order) {
    perm.resize(static_cast<size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) perm[static_cast<size_t>(i)] = static_cast<int>(i);
    if (mb < n) {
      for (Eigen::Index i = n - 1; i > 0; --i) {
        const auto j = static_cast<Eigen::Index>(rng.next() % static_cast<uint64_t>(i + 1));
        std::swap(perm[static_cast<size_t>(i)], perm[static_cast<size_t>(j)]);
      }
    }
  }
  const double lr_scale = c.anneal_lr ? std::max(0.0, 1.0 - progress) : 1.0;
  actor_adam_.set_learning_rate(c.actor_lr * lr_scale);
  critic_adam_.set_learning_rate(c.critic_lr * lr_scale);

  // 4a. Actor: maximize Eq. 23 (minimize its negative), parameters [theta; log_std].
  auto actor_job = [&] {
    Mlp& net = policy_->actor();
    const Eigen::Index np = net.parameter_count();
    Eigen::VectorXd theta(np + kActionSize), grad(np + kActionSize), g_net;
    Eigen::Vector3d g_log_std;
    Mlp::Cache cache;
    for (int epoch = 0; epoch < c.epochs; ++epoch) {
      double epoch_kl = 0.0;
      int epoch_steps = 0;
      const auto& perm = order[static_cast<size_t>(epoch)];
      for (Eigen::Index start = 0; start < n; start += mb) {
        const Eigen::Index len = std::min(mb, n - start);
        const std::vector<int> idx(perm.begin() + start, perm.begin() + start + len);
        const ActorLoss l = actor_loss_in(*policy_, batch.states(Eigen::all, idx),
                                          batch.actions(Eigen::all, idx), batch.active(Eigen::all, idx),
                                          old_log_prob(idx), advantages(idx), c.clip_epsilon,
                                          c.entropy_coef, &g_net, &g_log_std, cache);
        theta << net.parameters(), policy_->log_std();
        grad << g_net, g_log_std;
        actor_adam_.step(theta, grad);
        net.parameters() = theta.head(np);
        policy_->log_std() = theta.tail<kActionSize>();
        stats.actor_loss += l.loss;
        stats.entropy += l.entropy;
        stats.approx_kl += l.approx_kl;
        stats.clip_fraction += l.clip_fraction;
        ++stats.actor_steps;
        epoch_kl += l.approx_kl;
        ++epoch_steps;
      }
      if (c.target_kl > 0.0 && epoch_kl / epoch_steps > c.target_kl) break;  // early stop
    }
  };
  // 4b. Critic: minimize Eq. 26.
  auto critic_job = [&] {
    Eigen::VectorXd grad;
    Mlp::Cache cache;
    for (int epoch = 0; epoch < c.epochs; ++epoch) {
      const auto& perm = order[static_cast<size_t>(epoch)];
      for (Eigen::Index start = 0; start < n; start += mb) {
        const Eigen::Index len = std::min(mb, n - start);
        const std::vector<int> idx(perm.begin() + start, perm.begin() + start + len);
        stats.critic_loss += critic_loss_in(*critic_, batch.states(Eigen::all, idx), returns(idx), &grad, cache);
        critic_adam_.step(critic_->parameters(), grad);
        ++stats.critic_steps;
      }
    }
  };
  if (parallel) {
    std::exception_ptr critic_error;
    std::thread critic_thread([&] {
      try {
        critic_job();
      } catch (...) {
        critic_error = std::current_exception();
      }
    });
    try {
      actor_job();
    } catch (...) {
      critic_thread.join();
      throw;
    }
    critic_thread.join();
    if (critic_error) std::rethrow_exception(critic_error);
  } else {
    actor_job();
    critic_job();
  }
  if (stats.actor_steps > 0) {
    const double k = 1.0 / stats.actor_steps;
    stats.actor_loss *= k;
    stats.entropy *= k;
    stats.approx_kl *= k;
    stats.clip_fraction *= k;
  }
  if (stats.critic_steps > 0) stats.critic_loss /= stats.critic_steps;
  return stats;
}

}  // namespace debunch
