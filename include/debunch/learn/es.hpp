// Antithetic evolution strategies with common random numbers for the residual policy on
// `mpc` (`debunch train --algorithm es`, docs/learning.md "Evolution strategies").
//
// The parameters theta are the actor's (the residual policy of observation.hpp, whose
// output layer starts at zero, so theta_0 decides exactly as mpc). An update draws P
// directions eps_p ~ N(0, I) over theta (output rows of forces outside `forces` kept at
// 0) and S disturbance draws of every training line, then runs the mean policy at
// theta + sigma eps_p and theta - sigma eps_p, and mpc, on those same draws (common random
// numbers). The score of a policy is
//     J = (1/K) sum_k  (sum_s cost_k,s) / (sum_s mpc_cost_k,s),
// its total cost over mpc's on the same draws, averaged over the K lines (J = 1 is mpc).
// The gradient estimate (Salimans et al. 2017, antithetic pairs)
//     g = sum_p (J+_p - J-_p) eps_p / (2 sigma P)
// drives Adam (descent on J). With shared draws J+ - J- carries no disturbance noise, only
// the policies' difference (what swamped PPO's gradient for a small correction). Optional
// centered ranks replace J by its rank among the 2P scores of the update, in [-1/2, 1/2].
//
// Validation (validate_every) runs the policy at theta on the validation draws (their own
// stream) beside mpc, scores it as the PPO trainer does (the largest over lines of total
// cost over mpc's) and keeps the best; theta_0 is the first candidate (score 1 exactly),
// so the kept model never validates worse than mpc.
//
// Reproducibility: directions and draws are keyed by (run seed, update) only and every
// sum runs in a fixed order, so the model is the same bits for any --workers; a
// checkpoint (theta, Adam state, update counter, validation state) resumes exactly.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "debunch/learn/nn.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/scenario/scenario.hpp"
#include "debunch/learn/trainer.hpp"

namespace debunch {

enum class TrainAlgorithm { Ppo, Es };
TrainAlgorithm parse_algorithm(std::string_view text, const std::string& source = "--algorithm");

// How the lines' ratios r_k = (sum_s cost_k,s) / (sum_s mpc_cost_k,s) combine into one score
// (docs/learning.md "Evolution strategies"): their mean, the largest, or the mean plus a hinge
// on every line above mpc,
//     hinge:  (1/K) sum_k [ r_k + w max(0, r_k - (1 - m)) ],
// with weight w (--es-hinge-weight) and margin m (--es-hinge-margin): a line may not pay for
// another's gain unless the gain is w times larger. mpc (every r_k = 1) scores 1 + w m.
enum class EsScore { Mean, Max, Hinge };
EsScore parse_es_score(std::string_view text, const std::string& source);
std::string_view es_score_name(EsScore score);
double es_combine(EsScore score, const std::vector<double>& ratios, double hinge_weight, double hinge_margin);

struct EsSettings {
  int64_t updates = 60;        // --es-updates: the run's length
  int directions = 8;          // P: antithetic pairs per update
  double sigma = 0.05;         // perturbation std on theta
  int seeds = 2;               // S: draws of every line per update, shared by all 2P + 1 runs
  double learning_rate = 0.01; // Adam step (descent on J)
  bool rank = false;           // centered ranks instead of J
  StrategyMask forces;         // the forces the correction may change (others stay mpc's)
  EsScore validate = EsScore::Max;   // --es-validate: the validation score over lines
  EsScore objective = EsScore::Mean; // --es-objective: the score J trained on
  double hinge_weight = 10.0;        // w of the hinge score (--es-hinge-weight)
  double hinge_margin = 0.0;         // m of the hinge score (--es-hinge-margin)
};

// --preset robust (the recipe of the shipped drl-robust; docs/learning.md "--preset robust"):
// ES on a linear residual (no hidden layer) gated by the volume cost (rho_0 = 0.05), trained
// and validated on the hinge score (w = 10, m = 0.002), sigma 0.01, Adam step 0.001, 16
// direction pairs, 2 draws per line, 129 updates; the other settings are apply_robust_preset's.
void apply_robust_es_preset(TrainOptions& options);
EsSettings robust_es_settings();

// The directions of one update: theta's size x P, standard normal entries keyed by
// (seed, update, p), with the entries at `frozen` (true: keep at 0) zeroed.
Eigen::MatrixXd es_directions(uint64_t seed, int64_t update, int directions, const std::vector<bool>& frozen);
// The gradient estimate above from the scores of theta + sigma eps_p (`plus`) and
// theta - sigma eps_p (`minus`), with or without centered ranks.
Eigen::VectorXd es_gradient(const Eigen::MatrixXd& directions, const Eigen::VectorXd& plus,
                            const Eigen::VectorXd& minus, double sigma, bool rank);
// Centered ranks of the 2P scores [plus, minus]: rank r (0 = smallest, ties by position)
// maps to r / (2P - 1) - 1/2.
Eigen::VectorXd centered_ranks(const Eigen::VectorXd& scores);

struct EsProgress {
  int64_t update = 0, updates = 0;  // done, of the run
  int64_t episodes = 0;             // simulated so far (validation included)
  double mean_score = 0.0;          // mean of the update's 2P scores (cost / mpc, its draws)
  double best_validation = 0.0;     // best validated score so far (0 without validation)
  double elapsed_seconds = 0.0, eta_seconds = 0.0;  // this session
};
using EsProgressCallback = std::function<void(const EsProgress&)>;

class EsTrainer {
 public:
  // A fresh run. Uses from `options`: scenario_source, downstream, workers, strategies,
  // hidden, scaling, seed, checkpoint_every (episodes), learning (must be a residual),
  // validate_every (updates), validate_seeds; not the PPO settings nor `episodes`.
  EsTrainer(std::vector<Scenario> scenarios, TrainOptions options, EsSettings es);
  // Continues from a checkpoint (checkpoint.json of an ES run); `workers` (> 0) replaces
  // the stored count, `updates` (> 0) the run's length.
  EsTrainer(std::vector<Scenario> scenarios, std::string_view checkpoint_json, const std::string& source,
            int workers = 0, int64_t updates = 0);
  ~EsTrainer();
  EsTrainer(const EsTrainer&) = delete;
  EsTrainer& operator=(const EsTrainer&) = delete;

  // Updates until `until` are done (default: the run's length); after each, `progress`
  // and a checkpoint when one is due.
  void train(const EsProgressCallback& progress = {}, int64_t until = -1);

  // The score J of actor parameters `theta` on update `update`'s draws (common random
  // numbers: the same draws for every theta of that update).
  double score(const Eigen::VectorXd& theta, int64_t update) const;
  // The validation score of `theta`: its lines' costs over mpc's on the validation draws,
  // combined as `validate` says (the largest by default).
  double validation_score(const Eigen::VectorXd& theta) const;

  int64_t update() const { return update_; }
  int64_t episodes() const { return episodes_; }
  const TrainOptions& options() const { return options_; }
  const EsSettings& settings() const { return es_; }
  const Eigen::VectorXd& theta() const { return theta_; }
  const std::vector<ValidationRow>& validations() const { return validations_; }  // episode = update
  void set_checkpoint_file(const std::filesystem::path& path) { options_.checkpoint_file = path; }
  void set_checkpoint_every(int64_t episodes) { options_.checkpoint_every = episodes < 0 ? 0 : episodes; }

  PolicyModel model() const;  // the best validated policy with validation on, else theta
  std::string model_json() const { return format_model(model()); }
  std::string log_csv() const;         // update,episodes,mean_score,gradient_norm
  std::string validation_csv() const;  // update,score
  std::string checkpoint_json() const;
  // model.json, es.csv, checkpoint.json (and validation.csv with validation), atomically.
  void write_outputs(const std::filesystem::path& dir) const;

 private:
  struct Worker;
  struct LogRow {
    int64_t update = 0, episodes = 0;
    double mean_score = 0.0, gradient_norm = 0.0;
  };
  void setup(std::vector<Scenario> scenarios);
  PolicyModel model_at(const Eigen::VectorXd& theta) const;
  // Total costs of every (line, draw, policy) task, in parallel, into fixed slots.
  // `with_mpc`: mpc is one more policy, after the thetas.
  std::vector<double> run_tasks(const std::vector<Eigen::VectorXd>& thetas, bool validation, int64_t update,
                                int seeds, bool with_mpc) const;
  void validate_and_keep();

  std::vector<Scenario> scenarios_;
  std::string scenario_name_, scenario_hash_;
  TrainOptions options_;
  EsSettings es_;
  std::vector<std::unique_ptr<Schedule>> schedules_;
  std::vector<std::unique_ptr<DisturbanceModel>> disturbances_;
  std::vector<bool> frozen_;
  PolicyModel base_;  // architecture, critic (unused, as initialized) and settings
  Eigen::VectorXd theta_;
  Adam adam_;
  int64_t update_ = 0, episodes_ = 0;
  std::vector<LogRow> log_;
  mutable std::vector<double> mpc_validation_cost_;
  std::vector<ValidationRow> validations_;
  std::unique_ptr<Eigen::VectorXd> best_;
  double best_score_ = 0.0;
  int64_t best_update_ = 0;
  mutable std::vector<std::unique_ptr<Worker>> workers_;
};

// Whether a checkpoint's text is an ES run's (format "debunch-es-checkpoint").
bool is_es_checkpoint(std::string_view checkpoint_json);
// An ES checkpoint's run settings (the CLI reads the scenario source from them).
std::pair<TrainOptions, EsSettings> es_checkpoint_options(std::string_view checkpoint_json, const std::string& source);

}  // namespace debunch
