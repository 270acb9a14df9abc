// Synchronous distributed PPO (DPPO, paper Section 3.3; model.md §4).
//
// One global policy, shared by every bus (parameter sharing); each bus's moves in an
// episode form its own trajectory, ending at its last visit. An iteration collects
// `episodes_per_update` episodes with the current policy, spread over W worker threads
// (each with its own Simulation on the one immutable Schedule), then makes one global PPO
// update on all of them; the workers then continue with the new policy.
//
// Reproducibility: episode e's disturbances and action noise are drawn from streams keyed
// by (run seed, e) only, and the batch is assembled in episode order (buses in index
// order within an episode) whatever thread ran which episode. So the same seed gives the
// same model bit for bit — for any W, not only the same W — and W only changes the speed.
// (The streams are deliberately not keyed by worker index: that would tie the result to
// W and to the assignment of episodes to threads.)
//
// Under MPI (parallel.hpp) the ranks collect disjoint blocks of each batch's episodes
// and exchange them, and every rank makes the same update on the whole batch, so every
// rank holds the same weights and the model is the one of a single process; rank 0
// writes the checkpoints.
//
// Checkpoints hold everything needed to continue (networks, Adam moments and step
// counts, log-std, the update stream's state, the episode counter and the reward log), so
// a resumed run ends with exactly the model of an uninterrupted one.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "debunch/model/disturbance.hpp"
#include "debunch/learn/observation.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/learn/ppo.hpp"
#include "debunch/scenario/scenario.hpp"
#include "debunch/model/schedule.hpp"

namespace debunch {

struct TrainOptions {
  std::string scenario_source;  // how the scenario was named (--scenario), for resuming
  int downstream = 5;           // k of Eq. 7-10 (models M1 ... M5)
  int64_t episodes = 2000;      // total episodes of the run
  int workers = 1;              // W threads; changes speed only
  StrategyMask strategies;      // forces the policy may use (Section 4.4)
  PpoConfig ppo = ppo_preset("default");
  std::vector<int> hidden{64, 64};  // hidden layer sizes of actor and critic
  StateScaling scaling;
  uint64_t seed = 1;
  int64_t checkpoint_every = 0;           // episodes between checkpoints; 0: none
  std::filesystem::path checkpoint_file;  // where they go (empty: none)
  // Beyond the paper (all off by default: the paper's learner). Recorded in the checkpoint and
  // in the model's hyperparameters only when set, so paper and default runs are unchanged.
  LearnSettings learning;               // --observation, --residual (observation.hpp)
  RewardKind reward = RewardKind::Exp;  // --reward
  int64_t clone_episodes = 0;  // behaviour cloning: episodes of mpc's decisions fitted before PPO
  int clone_epochs = 20;       // passes over them (minibatches of 256, actor learning rate)
  int validate_every = 0;      // updates between validations of the mean policy; 0: off
  int validate_seeds = 4;      // validation runs per training scenario
  bool is_paper_learner() const {
    return learning.is_paper() && reward == RewardKind::Exp && clone_episodes == 0 && validate_every == 0;
  }
};

// --preset robust (README "drl-robust"): the default PPO preset with these
// changes: actor lr 1e-4, initial log-std -1, 16 episodes per update; a residual on mpc
// (scale 0.25) on the extended observation, cost reward, hidden 32,32, validation every
// update on 8 seeds per line (the best validated policy is kept). The scenarios and the
// episode count are the caller's (the CLI's defaults for the preset: kRobustScenarios).
void apply_robust_preset(TrainOptions& options);
inline constexpr const char* kRobustScenarios =
    "beijing-line-16,beijing-line-16-volume,beijing-line-16-high-volume,random:6";
inline constexpr int64_t kRobustEpisodes = 600;

// The reward log (paper Fig. 3): per episode, over all moves of all buses in it.
// Episodes are numbered from 1.
struct EpisodeReward {
  int64_t episode = 0;
  double mean_reward = 0.0;
  double min_reward = 0.0;
  double max_reward = 0.0;
};

// One validation of the mean policy (options.validate_every): its total cost over mpc's on
// the same validation draws, the largest over the training scenarios.
struct ValidationRow {
  int64_t episode = 0;
  double score = 0.0;
};

struct TrainProgress {
  int64_t episode = 0;            // episodes done
  int64_t episodes = 0;           // of the run
  double mean_reward = 0.0;       // mean over the moves of the last iteration's episodes
  double steps_per_second = 0.0;  // environment steps (moves) per wall second, this session
  double elapsed_seconds = 0.0;   // this session
  double eta_seconds = 0.0;
  UpdateStats update;             // of the last global update
};
using ProgressCallback = std::function<void(const TrainProgress&)>;

class Trainer {
 public:
  // A fresh run: networks initialized from the seed.
  Trainer(const Scenario& scenario, TrainOptions options);
  // Training over several scenarios: episode e runs on scenarios[(e - 1) mod K].
  Trainer(std::vector<Scenario> scenarios, TrainOptions options);
  // Continues from a checkpoint (text of checkpoint.json; `source` names it in errors).
  // `scenario` must hash to the checkpoint's scenario. `workers` (> 0) replaces the
  // stored W; `episodes` (> 0) replaces the run's total.
  Trainer(const Scenario& scenario, std::string_view checkpoint_json, const std::string& source,
          int workers = 0, int64_t episodes = 0);
  Trainer(std::vector<Scenario> scenarios, std::string_view checkpoint_json, const std::string& source,
          int workers = 0, int64_t episodes = 0);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  // Trains until `until` episodes are done (default: the run's total), an update at a
  // time; after each, `progress` is called and a checkpoint written when one is due.
  // Updates cover fixed blocks of `episodes_per_update` episodes counted from the start of
  // the run (the last block may be shorter), so training stops at the first block
  // boundary at or after `until`, and a run stopped there and resumed makes exactly the
  // updates of an uninterrupted one. Periodic checkpoints are written at the first
  // boundary at or after each multiple of checkpoint_every.
  void train(const ProgressCallback& progress = {}, int64_t until = -1);

  int64_t episode() const { return episode_; }
  int64_t env_steps() const { return env_steps_; }
  const TrainOptions& options() const { return options_; }
  // Where periodic checkpoints go (the path is not stored in the checkpoint itself) and
  // how often; neither changes the model.
  void set_checkpoint_file(const std::filesystem::path& path) { options_.checkpoint_file = path; }
  void set_checkpoint_every(int64_t episodes) { options_.checkpoint_every = episodes < 0 ? 0 : episodes; }
  const std::vector<EpisodeReward>& rewards() const { return rewards_; }
  const GaussianPolicy& policy() const { return policy_; }
  const Mlp& critic() const { return critic_; }

  // The model: the last policy, or with validation on the best validated one.
  PolicyModel model() const;
  const std::vector<ValidationRow>& validations() const { return validations_; }
  std::string validation_csv() const;  // header episode,score
  std::string model_json() const { return format_model(model()); }
  std::string rewards_csv() const;  // header episode,mean_reward,min_reward,max_reward
  std::string checkpoint_json() const;
  // model.json, rewards.csv and checkpoint.json in `dir` (and validation.csv with
  // validation on), each written atomically (by rank 0 only under MPI).
  void write_outputs(const std::filesystem::path& dir) const;

  // The seeds of episode e (1-based), derived from the run seed only.
  static uint64_t disturbance_seed(uint64_t run_seed, int64_t episode);
  static uint64_t action_seed(uint64_t run_seed, int64_t episode);

 private:
  struct Worker;
  struct EpisodeResult;
  void setup(std::vector<Scenario> scenarios);
  void setup_workers();
  void clone_mpc();
  double validate() const;
  void validate_and_keep();
  PolicyModel current_model() const;
  void run_episode(Worker& w, int64_t episode, EpisodeResult& out) const;
  void share_episodes(std::vector<EpisodeResult>& results) const;

  std::vector<Scenario> scenarios_;
  std::string scenario_name_, scenario_hash_;  // the one scenario's, or the list's
  TrainOptions options_;
  int observation_size_ = kStateSize;
  std::vector<std::unique_ptr<Schedule>> schedules_;
  std::vector<std::unique_ptr<DisturbanceModel>> disturbances_;
  mutable std::vector<double> mpc_validation_cost_;  // per scenario, computed once
  std::vector<ValidationRow> validations_;
  std::unique_ptr<PolicyModel> best_;  // with validation: the best validated policy
  double best_score_ = 0.0;
  GaussianPolicy policy_;
  Mlp critic_;
  std::unique_ptr<PpoLearner> learner_;
  Rng update_rng_{0};
  int64_t episode_ = 0;
  int64_t env_steps_ = 0;
  int64_t updates_ = 0;
  std::vector<EpisodeReward> rewards_;
  std::vector<std::unique_ptr<Worker>> workers_;
};

// A checkpoint's run settings, read without building a trainer (the CLI uses it to find
// the scenario to load on --resume). Throws debunch::Error naming `source`.
TrainOptions checkpoint_options(std::string_view checkpoint_json, const std::string& source);

}  // namespace debunch
