// Synchronous DPPO (paper Section 3.3; model.md §4), see trainer.hpp.
#include "debunch/learn/trainer.hpp"

#include <type_traits>

#include <nlohmann/json.hpp>

#include "learn/checkpoint_reader.hpp"
#include "common/strict_json.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/common/parallel_for.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/common/random.hpp"
#include "debunch/sim/simulation.hpp"

namespace debunch {

namespace {

using Json = nlohmann::ordered_json;
constexpr int kCheckpointVersion = 1;

// Sub-streams of Stream::Training (the `bus` slot of counter_bits names the purpose).
enum TrainingStream : uint32_t {
  kDisturbance = 0, kActionNoise = 1, kInitialization = 2, kUpdate = 3,
  kClone = 4, kCloneShuffle = 5, kValidation = 6  // beyond the paper
};

std::vector<double> to_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

void check_options(const TrainOptions& o) {
  if (o.episodes < 1) throw Error("--episodes must be at least 1");
  if (o.workers < 1) throw Error("--workers must be at least 1");
  if (o.downstream < 1) throw Error("--downstream must be at least 1");
  if (!o.strategies.hold && !o.strategies.signal && !o.strategies.cruise) {
    throw Error("--strategies: at least one of hold, signal, cruise must be on");
  }
  if (o.checkpoint_every < 0) throw Error("--checkpoint-every must not be negative");
  for (int h : o.hidden)
    if (h < 1 || h > 4096) throw Error("hidden layer sizes must be in 1 ... 4096");
  if (o.clone_episodes < 0) throw Error("--clone must not be negative");
  if (o.clone_episodes > 0 && o.learning.residual)
    throw Error("--clone: a residual policy starts from mpc's decisions already (its correction is 0)");
  if (o.clone_epochs < 1) throw Error("--clone-epochs must be at least 1");
  if (o.validate_every < 0) throw Error("--validate-every must not be negative");
  if (o.validate_seeds < 1 || o.validate_seeds > 1000) throw Error("--validate-seeds must be in 1 ... 1000");
  if (!(o.learning.residual_scale > 0 && o.learning.residual_scale <= 1))
    throw Error("--residual-scale must be in (0, 1]");
  if (o.learning.residual_gate != ResidualGate::None && !o.learning.residual)
    throw Error("--residual-gate gates the residual correction: add --residual (or use --preset robust)");
  check_residual_gate_threshold(o.learning.residual_gate_threshold);
}

// The settings beyond the paper, written only when not the paper's (checkpoint and model files of
// paper and default runs stay byte for byte as before).
Json learning_json(const TrainOptions& o) {
  Json j;
  j["observation"] = observation_name(o.learning.observation);
  j["residual"] = o.learning.residual;
  j["residual_scale"] = o.learning.residual_scale;
  j["mpc_horizon"] = o.learning.mpc_horizon;
  if (o.learning.residual_gate != ResidualGate::None) {  // absent: no gate (older runs)
    j["residual_gate"] = residual_gate_name(o.learning.residual_gate);
    j["residual_gate_threshold"] = o.learning.residual_gate_threshold;
  }
  j["reward"] = reward_name(o.reward);
  j["clone_episodes"] = o.clone_episodes;
  j["clone_epochs"] = o.clone_epochs;
  j["validate_every"] = o.validate_every;
  j["validate_seeds"] = o.validate_seeds;
  return j;
}

Json options_json(const TrainOptions& o) {
  Json j;
  j["scenario_source"] = o.scenario_source;
  j["downstream"] = o.downstream;
  j["episodes"] = o.episodes;
  j["workers"] = o.workers;
  j["strategies"] = format_strategies(o.strategies);
  j["hidden"] = o.hidden;
  j["state_scaling"] = {{"schedule_deviation", o.scaling.schedule_deviation},
                        {"weighted_headway_deviation", o.scaling.weighted_headway_deviation},
                        {"dwell", o.scaling.dwell}};
  j["seed"] = o.seed;
  j["checkpoint_every"] = o.checkpoint_every;
  if (!o.is_paper_learner()) j["learning"] = learning_json(o);
  return j;
}

using detail::CheckpointReader;

Json parse_checkpoint(std::string_view text, const std::string& source) {
  Json j = parse_json_strict(text, source, "checkpoint");
  const CheckpointReader rd{source};
  if (!j.is_object() || !j.contains("format") || j["format"] != "debunch-checkpoint") {
    rd.fail("not a debunch checkpoint (\"format\" is not \"debunch-checkpoint\")");
  }
  const auto version = rd.get<int64_t>(j, "version");
  if (version != kCheckpointVersion) {
    rd.fail("checkpoint format version " + std::to_string(version) +
            " is not supported (this build reads version " + std::to_string(kCheckpointVersion) + ")");
  }
  return j;
}

TrainOptions read_options(const Json& j, const std::string& source) {
  const CheckpointReader rd{source};
  const Json& o = rd.at(j, "options");
  TrainOptions t;
  t.scenario_source = rd.get<std::string>(o, "scenario_source");
  t.downstream = rd.get<int>(o, "downstream");
  t.episodes = rd.get<int64_t>(o, "episodes");
  t.workers = rd.get<int>(o, "workers");
  if (t.workers < 1 || t.workers > 1024)
    rd.fail("checkpoint entry 'workers' must be in 1 ... 1024, got " + std::to_string(t.workers));
  t.strategies = parse_strategies(rd.get<std::string>(o, "strategies"), source + ": strategies");
  t.hidden = rd.get<std::vector<int>>(o, "hidden");
  const Json& sc = rd.at(o, "state_scaling");
  t.scaling.schedule_deviation = rd.get<double>(sc, "schedule_deviation");
  t.scaling.weighted_headway_deviation = rd.get<double>(sc, "weighted_headway_deviation");
  t.scaling.dwell = rd.get<double>(sc, "dwell");
  t.seed = rd.get<uint64_t>(o, "seed");
  t.checkpoint_every = rd.get<int64_t>(o, "checkpoint_every");
  if (o.contains("learning")) {
    const Json& l = rd.at(o, "learning");
    t.learning.observation = parse_observation(rd.get<std::string>(l, "observation"), source + ": observation");
    t.learning.residual = rd.get<bool>(l, "residual");
    t.learning.residual_scale = rd.get<double>(l, "residual_scale");
    t.learning.mpc_horizon = rd.get<int>(l, "mpc_horizon");
    if (l.contains("residual_gate")) {
      t.learning.residual_gate = parse_residual_gate(rd.get<std::string>(l, "residual_gate"), source + ": residual_gate");
      t.learning.residual_gate_threshold = rd.get<double>(l, "residual_gate_threshold");
      check_residual_gate_threshold(t.learning.residual_gate_threshold, source + ": residual_gate_threshold");
    }
    t.reward = parse_reward(rd.get<std::string>(l, "reward"), source + ": reward");
    t.clone_episodes = rd.get<int64_t>(l, "clone_episodes");
    t.clone_epochs = rd.get<int>(l, "clone_epochs");
    t.validate_every = rd.get<int>(l, "validate_every");
    t.validate_seeds = rd.get<int>(l, "validate_seeds");
  }
  t.ppo = parse_ppo_config(rd.at(j, "ppo").dump(), source);
  return t;
}

// The name and hash a model records for its training scenarios: the scenario's own for
// one, else the names joined by '+' and a hash of the hashes in order.
std::pair<std::string, std::string> scenarios_identity(const std::vector<Scenario>& list) {
  if (list.size() == 1) return {list.front().name, scenario_hash(list.front())};
  std::string name, hashes;
  for (const Scenario& s : list) {
    name += (name.empty() ? "" : "+") + s.name;
    hashes += scenario_hash(s) + "\n";
  }
  uint64_t h = 0xcbf29ce484222325ULL;  // FNV-1a, as scenario_hash
  for (unsigned char c : hashes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return {name, hex};
}

}  // namespace

// ---------------------------------------------------------------------------------------

struct Trainer::Worker {
  std::vector<std::unique_ptr<Corridor>> sims;  // one per training scenario: the abstract corridor
  Trace trace;
  Mlp::Workspace ws;
  ModelPredictive mpc;  // the residual policy's base
  // Per (bus, visit) of the episode: what was seen (observation_size values each),
  // sampled and earned.
  std::vector<double> states;
  std::vector<Action> actions;
  std::vector<ActiveForces> active;
  std::vector<double> rewards;
  std::vector<char> landed;
  Worker(const std::vector<std::unique_ptr<Schedule>>& schedules, const SimulationOptions& options,
         const MpcOptions& mpc_options)
      : mpc(mpc_options) {
    for (const auto& s : schedules) sims.push_back(std::make_unique<Simulation>(*s, options));
  }
};

struct Trainer::EpisodeResult {
  Rollout rollout;
  EpisodeReward reward;
};

uint64_t Trainer::disturbance_seed(uint64_t run_seed, int64_t episode) {
  return counter_bits(run_seed, Stream::Training, kDisturbance, static_cast<uint32_t>(episode),
                      static_cast<uint32_t>(static_cast<uint64_t>(episode) >> 32));
}

uint64_t Trainer::action_seed(uint64_t run_seed, int64_t episode) {
  return counter_bits(run_seed, Stream::Training, kActionNoise, static_cast<uint32_t>(episode),
                      static_cast<uint32_t>(static_cast<uint64_t>(episode) >> 32));
}

void apply_robust_preset(TrainOptions& o) {
  o.ppo = ppo_preset("default");
  o.ppo.preset = "robust";
  o.ppo.actor_lr = 1e-4;
  o.ppo.initial_log_std = -1.0;
  o.ppo.episodes_per_update = 16;
  o.learning.observation = Observation::Extended;
  o.learning.residual = true;
  o.learning.residual_scale = 0.25;
  o.reward = RewardKind::Cost;
  o.hidden = {32, 32};
  o.validate_every = 1;
  o.validate_seeds = 8;
}

void Trainer::setup(std::vector<Scenario> scenarios) {
  if (scenarios.empty()) throw Error("training needs at least one scenario");
  scenarios_ = std::move(scenarios);
  std::tie(scenario_name_, scenario_hash_) = scenarios_identity(scenarios_);
  observation_size_ = observation_size(options_.learning);
  for (const Scenario& s : scenarios_) {
    schedules_.push_back(std::make_unique<Schedule>(s));
    disturbances_.push_back(std::make_unique<DisturbanceModel>(*schedules_.back()));
  }
}

Trainer::Trainer(const Scenario& scenario, TrainOptions options)
    : Trainer(std::vector<Scenario>{scenario}, std::move(options)) {}

Trainer::Trainer(std::vector<Scenario> scenarios, TrainOptions options) : options_(std::move(options)) {
  check_options(options_);
  setup(std::move(scenarios));
  policy_ = GaussianPolicy(options_.hidden, options_.scaling, options_.strategies, options_.ppo.initial_log_std,
                           observation_size_);
  critic_ = Mlp(observation_size_, options_.hidden, 1);
  // Orthogonal initialization (nn.hpp): actor output gain 0.01, critic output gain 1.
  Rng init(counter_bits(options_.seed, Stream::Training, kInitialization, 0));
  policy_.initialize(init);
  critic_.initialize_orthogonal(init, std::numbers::sqrt2, 1.0);
  if (options_.learning.residual) {
    // The correction starts at exactly 0: the untrained residual policy is mpc.
    const int last = policy_.actor().layers() - 1;
    policy_.actor().weight(last).setZero();
    policy_.actor().bias(last).setZero();
  }
  learner_ = std::make_unique<PpoLearner>(policy_, critic_, options_.ppo);
  update_rng_ = Rng(counter_bits(options_.seed, Stream::Training, kUpdate, 0));
  setup_workers();
  if (options_.clone_episodes > 0) clone_mpc();
  if (options_.validate_every > 0) validate_and_keep();  // the starting policy is a candidate
}

Trainer::Trainer(const Scenario& scenario, std::string_view checkpoint_json, const std::string& source,
                 int workers, int64_t episodes)
    : Trainer(std::vector<Scenario>{scenario}, checkpoint_json, source, workers, episodes) {}

Trainer::Trainer(std::vector<Scenario> scenarios, std::string_view checkpoint_json, const std::string& source,
                 int workers, int64_t episodes) {
  const Json j = parse_checkpoint(checkpoint_json, source);
  const CheckpointReader rd{source};
  options_ = read_options(j, source);
  if (workers > 0) options_.workers = workers;
  if (episodes > 0) options_.episodes = episodes;
  check_options(options_);
  setup(std::move(scenarios));

  const Json& scen = rd.at(j, "scenario");
  const auto hash = rd.get<std::string>(scen, "hash");
  if (hash != scenario_hash_) {
    rd.fail("the checkpoint was trained on scenario '" + rd.get<std::string>(scen, "name") + "' (hash " + hash +
            "), but the scenario given hashes to " + scenario_hash_);
  }

  PolicyModel model = parse_model(rd.at(j, "model").dump(), source + " (model)");
  const std::vector<int>& sizes = model.policy.actor().sizes();
  if (std::vector<int>(sizes.begin() + 1, sizes.end() - 1) != options_.hidden ||
      model.critic.sizes() != Mlp(observation_size_, options_.hidden, 1).sizes()) {
    rd.fail("network sizes in the checkpoint disagree with its options (wrong sizes)");
  }
  policy_ = model.policy;
  critic_ = model.critic;
  learner_ = std::make_unique<PpoLearner>(policy_, critic_, options_.ppo);
  const Json& adam = rd.at(j, "adam");
  for (const char* which : {"actor", "critic"}) {
    Adam& opt = which[0] == 'a' ? learner_->actor_optimizer() : learner_->critic_optimizer();
    const Json& a = rd.at(adam, which);
    const Eigen::Index n = opt.first_moment().size();
    opt.set_state(rd.vec(a, "m", n), rd.vec(a, "v", n), rd.get<int64_t>(a, "steps"));
  }
  update_rng_.set_state(rd.get<uint64_t>(j, "update_rng"));
  episode_ = rd.get<int64_t>(j, "episode");
  env_steps_ = rd.get<int64_t>(j, "env_steps");
  updates_ = rd.get<int64_t>(j, "updates");
  for (const auto& row : rd.at(j, "rewards")) {
    if (!row.is_array() || row.size() != 4 || !row[0].is_number_integer() || !row[1].is_number() ||
        !row[2].is_number() || !row[3].is_number()) {
      rd.fail("checkpoint reward log rows must be [episode, mean, min, max]");
    }
    rewards_.push_back({row[0].get<int64_t>(), row[1].get<double>(), row[2].get<double>(), row[3].get<double>()});
  }
  if (episode_ < 0 || static_cast<int64_t>(rewards_.size()) != episode_) {
    rd.fail("checkpoint reward log has " + std::to_string(rewards_.size()) + " episodes, its counter says " +
            std::to_string(episode_));
  }
  if (j.contains("validation")) {  // the validation log and the best policy so far
    const Json& v = rd.at(j, "validation");
    for (const auto& row : rd.at(v, "log")) {
      if (!row.is_array() || row.size() != 2 || !row[0].is_number_integer() || !row[1].is_number())
        rd.fail("checkpoint validation rows must be [episode, score]");
      validations_.push_back({row[0].get<int64_t>(), row[1].get<double>()});
    }
    best_score_ = rd.get<double>(v, "best_score");
    best_ = std::make_unique<PolicyModel>(parse_model(rd.at(v, "best").dump(), source + " (best model)"));
    mpc_validation_cost_ = rd.get<std::vector<double>>(v, "mpc_cost");
  }
  setup_workers();
}

Trainer::~Trainer() = default;

void Trainer::setup_workers() {
  SimulationOptions so;
  so.downstream = options_.downstream;
  so.mask = options_.strategies;
  MpcOptions mo;
  mo.horizon = options_.learning.mpc_horizon;
  workers_.clear();
  for (int w = 0; w < options_.workers; ++w) workers_.push_back(std::make_unique<Worker>(schedules_, so, mo));
}

// One episode with the current policy: every bus's moves become one trajectory.
void Trainer::run_episode(Worker& w, int64_t episode, EpisodeResult& out) const {
  const size_t which = static_cast<size_t>((episode - 1) % static_cast<int64_t>(scenarios_.size()));
  const Schedule& schedule = *schedules_[which];
  const Scenario& scenario = schedule.scenario();
  const LearnSettings& learning = options_.learning;
  const int buses = scenario.buses;
  const int moves = schedule.visits_per_bus() - 1;
  const size_t n = static_cast<size_t>(buses) * static_cast<size_t>(moves);
  const auto obs = static_cast<size_t>(observation_size_);
  disturbances_[which]->sample(disturbance_seed(options_.seed, episode), w.trace);
  Rng noise(action_seed(options_.seed, episode));
  w.states.resize(n * obs);
  w.actions.resize(n);
  w.active.resize(n);
  w.rewards.assign(n, 0.0);
  w.landed.assign(n, 0);

  Corridor& sim = *w.sims[which];
  sim.reset(w.trace);
  w.mpc.reset();
  for (;;) {
    const DecisionContext* ctx = sim.next();
    for (const LandedMove& m : sim.landed()) {  // rewards of moves that just ended (Eq. 11)
      const size_t i = static_cast<size_t>(m.bus) * static_cast<size_t>(moves) + static_cast<size_t>(m.visit);
      w.rewards[i] = move_reward(options_.reward, m.cost, m.reward, scenario.headway, scenario.reward);
      w.landed[i] = 1;
    }
    if (ctx == nullptr) break;
    const size_t i = static_cast<size_t>(ctx->bus) * static_cast<size_t>(moves) + static_cast<size_t>(ctx->visit);
    const Forces base = learning.residual ? w.mpc.decide(*ctx) : Forces{};
    double* s = &w.states[i * obs];
    observe(policy_, learning, *ctx, &base, s);  // [e, d-tilde, D] scaled (Section 3.2.1), or extended
    const GaussianPolicy::Sample a = policy_.sample(s, *ctx->ranges, noise, w.ws);
    w.actions[i] = a.x;
    w.active[i] = a.active;
    sim.act(learning.residual ? policy_forces(policy_, learning, a.x, base, *ctx->ranges, ctx->schedule->rho(ctx->station)) : a.forces);
  }
  if (std::find(w.landed.begin(), w.landed.end(), 0) != w.landed.end()) {
    throw std::logic_error("trainer: a move's reward never landed");
  }

  // Trajectories by bus, each in visit order, ending at the bus's last visit (terminal).
  Rollout& r = out.rollout;
  const auto cols = static_cast<Eigen::Index>(n);
  r.states = Eigen::Map<const Eigen::MatrixXd>(w.states.data(), static_cast<Eigen::Index>(obs), cols);
  r.actions.resize(kActionSize, cols);
  r.active.resize(kActionSize, cols);
  r.rewards.resize(cols);
  r.starts.assign(1, 0);
  for (size_t i = 0; i < n; ++i) {
    const auto c = static_cast<Eigen::Index>(i);
    r.actions.col(c) = w.actions[i];
    for (int d = 0; d < kActionSize; ++d) r.active(d, c) = w.active[i][static_cast<size_t>(d)] ? 1.0 : 0.0;
    r.rewards(c) = w.rewards[i];
  }
  for (int b = 1; b <= buses; ++b) r.starts.push_back(static_cast<Eigen::Index>(b) * moves);
  out.reward = {episode, r.rewards.mean(), r.rewards.minCoeff(), r.rewards.maxCoeff()};
}

// Behaviour cloning: `clone_episodes` runs of mpc on the training scenarios
// (draws from their own stream), then `clone_epochs` passes of minibatch Adam on the
// actor's mean against the pre-squash x that maps to mpc's forces,
// x* = atanh(clamp(2 (u - lo) / (hi - lo) - 1, -0.97, 0.97)), squared error over the
// active forces. The log-std and the critic are left as initialized.
void Trainer::clone_mpc() {
  Worker& w = *workers_.front();
  std::vector<double> obs_all, target, active;
  const auto obs = static_cast<size_t>(observation_size_);
  std::vector<double> o(obs);
  for (int64_t e = 1; e <= options_.clone_episodes; ++e) {
    const size_t which = static_cast<size_t>((e - 1) % static_cast<int64_t>(scenarios_.size()));
    disturbances_[which]->sample(counter_bits(options_.seed, Stream::Training, kClone, static_cast<uint32_t>(e)),
                                 w.trace);
    Corridor& sim = *w.sims[which];
    sim.reset(w.trace);
    w.mpc.reset();
    while (const DecisionContext* ctx = sim.next()) {
      const Forces u = w.mpc.decide(*ctx);
      observe(policy_, options_.learning, *ctx, &u, o.data());
      obs_all.insert(obs_all.end(), o.begin(), o.end());
      const ActiveForces act = policy_.active(*ctx->ranges);
      const auto r = action_ranges(*ctx->ranges);
      const double uv[3] = {u.hold, u.signal, u.cruise};
      for (int d = 0; d < kActionSize; ++d) {
        const auto dd = static_cast<size_t>(d);
        double x = 0.0;
        if (act[dd]) x = std::atanh(std::clamp(2.0 * (uv[d] - r[dd].lo) / (r[dd].hi - r[dd].lo) - 1.0, -0.97, 0.97));
        target.push_back(x);
        active.push_back(act[dd] ? 1.0 : 0.0);
      }
      sim.act(u);
    }
  }
  const auto n = static_cast<Eigen::Index>(target.size() / kActionSize);
  if (n == 0) return;
  const Eigen::Map<const Eigen::MatrixXd> X(obs_all.data(), static_cast<Eigen::Index>(obs), n);
  const Eigen::Map<const Eigen::MatrixXd> Y(target.data(), kActionSize, n);
  const Eigen::Map<const Eigen::MatrixXd> A(active.data(), kActionSize, n);
  Mlp& net = policy_.actor();
  Adam adam(net.parameter_count(), AdamConfig{options_.ppo.actor_lr, 0.9, 0.999, options_.ppo.adam_epsilon,
                                              options_.ppo.max_grad_norm});
  Rng shuffle(counter_bits(options_.seed, Stream::Training, kCloneShuffle, 0));
  std::vector<int> perm(static_cast<size_t>(n));
  const Eigen::Index mb = std::min<Eigen::Index>(256, n);
  Eigen::VectorXd grad;
  Mlp::Cache cache;
  for (int epoch = 0; epoch < options_.clone_epochs; ++epoch) {
    for (Eigen::Index i = 0; i < n; ++i) perm[static_cast<size_t>(i)] = static_cast<int>(i);
    for (Eigen::Index i = n - 1; i > 0; --i)
      std::swap(perm[static_cast<size_t>(i)], perm[static_cast<size_t>(shuffle.next() % static_cast<uint64_t>(i + 1))]);
    for (Eigen::Index start = 0; start < n; start += mb) {
      const Eigen::Index len = std::min(mb, n - start);
      const std::vector<int> idx(perm.begin() + start, perm.begin() + start + len);
      const Eigen::MatrixXd x = X(Eigen::all, idx);
      const Eigen::MatrixXd& mu = net.forward(x, cache);
      const Eigen::MatrixXd a = A(Eigen::all, idx);
      const double count = std::max(1.0, a.sum());
      const Eigen::MatrixXd dmu = (2.0 / count) * ((mu - Y(Eigen::all, idx)).array() * a.array()).matrix();
      net.backward(cache, dmu, grad);
      adam.step(net.parameters(), grad);
    }
  }
}

// The deterministic (mean) policy's total cost over mpc's on `validate_seeds` validation
// draws of each training scenario (their own stream), the worst (largest) over scenarios:
// a policy is kept only if it beats the best so far on every line at once.
double Trainer::validate() const {
  const size_t k = scenarios_.size();
  const auto seeds = static_cast<size_t>(options_.validate_seeds);
  Worker& w = *workers_.front();
  const auto draws = [&](size_t which, size_t v) {
    return counter_bits(options_.seed, Stream::Training, kValidation, static_cast<uint32_t>(which),
                        static_cast<uint32_t>(v));
  };
  const auto total = [&](size_t which, Controller& c) {
    double sum = 0.0;
    for (size_t v = 0; v < seeds; ++v) {
      disturbances_[which]->sample(draws(which, v), w.trace);
      Corridor& sim = *w.sims[which];
      sim.reset(w.trace);
      drive(sim, c);
      sum += measure(*schedules_[which], sim.records())[measure_index("total_cost")];
    }
    return sum;
  };
  if (mpc_validation_cost_.size() != k) {
    mpc_validation_cost_.clear();
    MpcOptions mo;
    mo.horizon = options_.learning.mpc_horizon;
    for (size_t which = 0; which < k; ++which) {
      ModelPredictive mpc(mo);
      mpc_validation_cost_.push_back(total(which, mpc));
    }
  }
  PolicyController controller(current_model(), "drl");
  double score = 0.0;
  for (size_t which = 0; which < k; ++which)
    score = std::max(score, total(which, controller) / std::max(1e-12, mpc_validation_cost_[which]));
  return score;
}

void Trainer::validate_and_keep() {
  const double score = validate();
  validations_.push_back({episode_, score});
  if (!best_ || score < best_score_) {
    best_ = std::make_unique<PolicyModel>(current_model());
    best_score_ = score;
  }
}

// Every rank sends its block of episodes to every other (MPI all-gather), so that every
// rank holds the whole batch and makes the same update. Per episode, as doubles: its
// move count n, states, actions and active flags (3 n each), rewards (n), the trajectory
// starts, and its reward-log row.
void Trainer::share_episodes(std::vector<EpisodeResult>& results) const {
  const auto [begin, end] = parallel::share(results.size());
  std::vector<double> mine;
  for (size_t i = begin; i < end; ++i) {
    const Rollout& r = results[i].rollout;
    const EpisodeReward& w = results[i].reward;
    mine.push_back(static_cast<double>(r.size()));
    for (const Eigen::MatrixXd* m : {&r.states, &r.actions, &r.active}) mine.insert(mine.end(), m->data(), m->data() + m->size());
    mine.insert(mine.end(), r.rewards.data(), r.rewards.data() + r.rewards.size());
    mine.push_back(static_cast<double>(r.starts.size()));
    for (Eigen::Index t : r.starts) mine.push_back(static_cast<double>(t));
    mine.insert(mine.end(), {static_cast<double>(w.episode), w.mean_reward, w.min_reward, w.max_reward});
  }
  const auto all = parallel::all_gather(mine);
  for (int q = 0; q < parallel::size(); ++q) {
    const auto [b, e] = parallel::share(results.size(), q, parallel::size());
    const double* at = all[static_cast<size_t>(q)].data();
    for (size_t i = b; i < e; ++i) {
      Rollout& r = results[i].rollout;
      const auto n = static_cast<Eigen::Index>(*at++);
      for (Eigen::MatrixXd* m : {&r.states, &r.actions, &r.active}) {
        m->resize(m == &r.states ? observation_size_ : kActionSize, n);
        std::copy_n(at, m->size(), m->data());
        at += m->size();
      }
      r.rewards.resize(n);
      std::copy_n(at, n, r.rewards.data());
      at += n;
      r.starts.resize(static_cast<size_t>(*at++));
      for (Eigen::Index& t : r.starts) t = static_cast<Eigen::Index>(*at++);
      results[i].reward = {static_cast<int64_t>(at[0]), at[1], at[2], at[3]};
      at += 4;
    }
  }
}

void Trainer::train(const ProgressCallback& progress, int64_t until) {
  using Clock = std::chrono::steady_clock;
  const int64_t total = options_.episodes;
  if (until < 0 || until > total) until = total;
  const auto start = Clock::now();
  const int64_t first_episode = episode_;
  int64_t session_steps = 0;
  const int per_update = options_.ppo.episodes_per_update;

  while (episode_ < until) {
    // Iterations cover fixed blocks [episode, episode + per_update) of the run, so a run
    // stopped at a block boundary and resumed makes exactly the same updates.
    const int batch_episodes = static_cast<int>(std::min<int64_t>(per_update, total - episode_));
    std::vector<EpisodeResult> results(static_cast<size_t>(batch_episodes));

    // Collect in parallel: under MPI each rank takes one contiguous block of the batch's
    // episodes (parallel.hpp); within a rank any thread may run any of its episodes.
    // Results go to fixed slots, so the batch does not depend on who ran what.
    const auto [mine_begin, mine_end] = parallel::share(static_cast<size_t>(batch_episodes));
    const int first = static_cast<int>(mine_begin), mine = static_cast<int>(mine_end - mine_begin);
    parallel_for(static_cast<size_t>(mine), options_.workers, [&](size_t i, int w) {
      run_episode(*workers_[static_cast<size_t>(w)], episode_ + 1 + first + static_cast<int64_t>(i),
                  results[static_cast<size_t>(first) + i]);
    });
    if (parallel::size() > 1) share_episodes(results);

    // The global batch, in episode order.
    Eigen::Index n = 0;
    for (const auto& r : results) n += r.rollout.size();
    Rollout batch;
    batch.states.resize(observation_size_, n);
    batch.actions.resize(kActionSize, n);
    batch.active.resize(kActionSize, n);
    batch.rewards.resize(n);
    Eigen::Index at = 0;
    for (const auto& res : results) {
      const Rollout& r = res.rollout;
      batch.states.middleCols(at, r.size()) = r.states;
      batch.actions.middleCols(at, r.size()) = r.actions;
      batch.active.middleCols(at, r.size()) = r.active;
      batch.rewards.segment(at, r.size()) = r.rewards;
      for (size_t t = 1; t < r.starts.size(); ++t) batch.starts.push_back(at + r.starts[t]);
      at += r.size();
    }

    // One global update (Eq. 23-26).
    const double run_progress = static_cast<double>(episode_) / static_cast<double>(total);
    const UpdateStats stats = learner_->update(batch, update_rng_, run_progress, options_.workers >= 2);

    const int64_t before = episode_;
    for (const auto& res : results) rewards_.push_back(res.reward);
    episode_ += batch_episodes;
    env_steps_ += n;
    session_steps += n;
    ++updates_;

    if (options_.validate_every > 0 && updates_ % options_.validate_every == 0) validate_and_keep();

    const int64_t every = options_.checkpoint_every;
    if (every > 0 && !options_.checkpoint_file.empty() && episode_ / every > before / every && parallel::root()) {
      write_file_atomic(options_.checkpoint_file, checkpoint_json());
    }
    if (progress && parallel::root()) {
      TrainProgress p;
      p.episode = episode_;
      p.episodes = total;
      p.mean_reward = batch.rewards.mean();
      p.elapsed_seconds = std::chrono::duration<double>(Clock::now() - start).count();
      p.steps_per_second = p.elapsed_seconds > 0.0 ? static_cast<double>(session_steps) / p.elapsed_seconds : 0.0;
      const double per_episode = p.elapsed_seconds / static_cast<double>(episode_ - first_episode);
      p.eta_seconds = per_episode * static_cast<double>(total - episode_);
      p.update = stats;
      progress(p);
    }
  }
}

PolicyModel Trainer::current_model() const {
  PolicyModel m;
  m.policy = policy_;
  m.critic = critic_;
  m.downstream = options_.downstream;
  m.scenario_name = scenario_name_;
  m.scenario_hash = scenario_hash_;
  m.seed = options_.seed;
  m.episodes = episode_;
  m.learning = options_.learning;
  Json hp;
  hp["ppo"] = Json::parse(ppo_config_json(options_.ppo));
  hp["hidden"] = options_.hidden;
  hp["run_episodes"] = options_.episodes;
  if (!options_.is_paper_learner()) {
    Json l = learning_json(options_);
    if (scenarios_.size() > 1) {
      Json list = Json::array();
      for (const Scenario& sc : scenarios_) list.push_back({{"name", sc.name}, {"hash", scenario_hash(sc)}});
      l["scenarios"] = list;
    }
    l["scenario_source"] = options_.scenario_source;
    hp["learning"] = l;
  }
  m.hyperparameters = hp.dump();
  return m;
}

PolicyModel Trainer::model() const {
  PolicyModel m = current_model();
  if (!best_) return m;
  // With validation: the best validated policy's weights, and when it was taken.
  m.policy = best_->policy;
  m.critic = best_->critic;
  Json hp = Json::parse(m.hyperparameters);
  hp["learning"]["kept_episode"] = best_->episodes;
  hp["learning"]["validation_score"] = best_score_;
  m.hyperparameters = hp.dump();
  return m;
}

std::string Trainer::validation_csv() const {
  std::string out = "episode,score\n";
  for (const ValidationRow& v : validations_) out += std::to_string(v.episode) + ',' + format_double(v.score) + '\n';
  return out;
}

std::string Trainer::rewards_csv() const {
  std::string out = "episode,mean_reward,min_reward,max_reward\n";
  for (const EpisodeReward& r : rewards_) {
    out += std::to_string(r.episode) + ',' + format_double(r.mean_reward) + ',' + format_double(r.min_reward) + ',' +
           format_double(r.max_reward) + '\n';
  }
  return out;
}

std::string Trainer::checkpoint_json() const {
  Json j;
  j["format"] = "debunch-checkpoint";
  j["version"] = kCheckpointVersion;
  j["scenario"] = {{"name", scenario_name_}, {"hash", scenario_hash_}};
  j["options"] = options_json(options_);
  j["ppo"] = Json::parse(ppo_config_json(options_.ppo));
  j["episode"] = episode_;
  j["env_steps"] = env_steps_;
  j["updates"] = updates_;
  j["update_rng"] = update_rng_.state();
  j["model"] = Json::parse(format_model(current_model()));
  Json adam;
  for (const char* which : {"actor", "critic"}) {
    const Adam& opt = which[0] == 'a' ? learner_->actor_optimizer() : learner_->critic_optimizer();
    adam[which] = {{"steps", opt.steps()}, {"m", to_vector(opt.first_moment())}, {"v", to_vector(opt.second_moment())}};
  }
  j["adam"] = adam;
  Json rewards = Json::array();
  for (const EpisodeReward& r : rewards_) rewards.push_back({r.episode, r.mean_reward, r.min_reward, r.max_reward});
  j["rewards"] = rewards;
  if (best_) {  // only with validation on
    Json log = Json::array();
    for (const ValidationRow& v : validations_) log.push_back({v.episode, v.score});
    j["validation"] = {{"log", log}, {"best_score", best_score_}, {"best", Json::parse(format_model(*best_))},
                       {"mpc_cost", mpc_validation_cost_}};
  }
  return j.dump() + "\n";
}

void Trainer::write_outputs(const std::filesystem::path& dir) const {
  if (!parallel::root()) return;  // under MPI, rank 0 writes
  write_file_atomic(dir / "model.json", model_json());
  write_file_atomic(dir / "rewards.csv", rewards_csv());
  write_file_atomic(dir / "checkpoint.json", checkpoint_json());
  if (!validations_.empty()) write_file_atomic(dir / "validation.csv", validation_csv());
}

TrainOptions checkpoint_options(std::string_view checkpoint_json, const std::string& source) {
  return read_options(parse_checkpoint(checkpoint_json, source), source);
}

}  // namespace debunch
