// `debunch train` (model.md §4, §6): DPPO training of the multi-strategy controller, writing
// DIR/model.json, DIR/rewards.csv and DIR/checkpoint.json; --resume DIR continues a run.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/learn/es.hpp"
#include "debunch/common/io.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/learn/ppo.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/scenario/scenario_random.hpp"
#include "debunch/learn/trainer.hpp"

namespace fs = std::filesystem;

namespace {

struct TrainArgs {
  std::string scenario = "beijing-line-16-train";
  long long max_visits = debunch::kMaxVisits;
  int downstream = 5;
  int64_t episodes = 2000;
  int workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::string strategies = "hold,signal,cruise";
  std::string preset = "default";
  uint64_t seed = 1;
  std::string out = "out/train";
  int64_t checkpoint_every = 100;
  std::string resume;
  std::string hidden = "64,64";
  bool quiet = false;
  // PPO overrides on top of the preset (model.md §4: each a flag).
  double gamma = 0, gae_lambda = 0, clip = 0, actor_lr = 0, critic_lr = 0, lr = 0, entropy = 0,
         max_grad_norm = 0, reward_scale = 0, initial_log_std = 0;
  int horizon = 0, epochs = 0, minibatch = 0, episodes_per_update = 0;
  bool gae = true, normalize = true, anneal = false;
  // Beyond the paper: observation, reward, scenarios, cloning, residual, validation.
  std::string observation = "paper", reward = "exp", scenarios;
  int64_t clone = 0;
  int clone_epochs = 20, validate_every = 0, validate_seeds = 4, mpc_horizon = 5;
  bool residual = false;
  double residual_scale = 0.25, residual_gate_threshold = 0.05;
  std::string residual_gate = "none";
  // Evolution strategies (--algorithm es, src/learn/es.cpp).
  std::string algorithm = "ppo", es_forces = "hold,signal,cruise", es_validate = "max", es_objective = "mean";
  double es_hinge_weight = 10.0, es_hinge_margin = 0.0;
  int64_t es_updates = 60;
  int es_directions = 8, es_seeds = 2;
  double es_sigma = 0.05, es_lr = 0.01;
  bool es_rank = false;
};

// A --scenarios list is stored in the checkpoint's scenario_source with this prefix.
constexpr const char* kListPrefix = "scenarios:";

// --scenarios: comma-separated built-in names, files, and random:K (generator seeds
// 1 ... K) or random:K@S (seeds S ... S+K-1), in that order.
std::vector<debunch::Scenario> load_training_scenarios(const std::string& spec, const debunch::ScenarioLimits& limits) {
  std::vector<debunch::Scenario> out;
  for (const std::string& item : debunch::split_list(spec)) {
    if (item.rfind("random:", 0) == 0) {
      const std::string rest = item.substr(7);
      const size_t at = rest.find('@');
      long long k = 0, first = 1;
      try {
        size_t used = 0;
        k = std::stoll(rest.substr(0, at), &used);
        if (used != rest.substr(0, at).size()) throw std::invalid_argument(item);
        if (at != std::string::npos) {
          first = std::stoll(rest.substr(at + 1), &used);
          if (used != rest.size() - at - 1) throw std::invalid_argument(item);
        }
      } catch (const std::exception&) {
        k = 0;
      }
      if (k < 1 || k > 1000 || first < 0)
        throw debunch::Error("--scenarios: '" + item + "' must be random:K or random:K@S with K in 1 ... 1000");
      for (long long i = 0; i < k; ++i) out.push_back(debunch::random_scenario(static_cast<uint64_t>(first + i)));
    } else if (!item.empty()) {
      out.push_back(debunch::load_scenario(item, limits));
    }
  }
  if (out.empty()) throw debunch::Error("--scenarios: no scenario given");
  return out;
}

std::vector<debunch::Scenario> scenarios_of(const std::string& source, const debunch::ScenarioLimits& limits) {
  if (source.rfind(kListPrefix, 0) == 0) return load_training_scenarios(source.substr(std::string(kListPrefix).size()), limits);
  return {debunch::load_scenario(source, limits)};
}

std::vector<int> parse_sizes(const std::string& text) {
  std::vector<int> sizes;
  if (text == "none") return sizes;  // no hidden layer: a linear actor (and critic)
  for (const std::string& item : debunch::split_list(text)) {
    try {
      size_t used = 0;
      const int v = std::stoi(item, &used);
      if (used != item.size() || v < 1 || v > 4096) throw std::invalid_argument(item);
      sizes.push_back(v);
    } catch (const std::exception&) {
      throw debunch::Error("--hidden: '" + item + "' is not a layer size (expected e.g. 64,64)");
    }
  }
  return sizes;
}

std::string clock_text(double seconds) {
  if (!(seconds >= 0.0) || seconds > 1e7) return "--:--";
  const auto s = static_cast<long>(seconds + 0.5);
  return s >= 3600 ? fmt::format("{}:{:02d}:{:02d}", s / 3600, (s / 60) % 60, s % 60)
                   : fmt::format("{}:{:02d}", s / 60, s % 60);
}

// A progress bar redrawn in place on a terminal (at most ~10 times a second), plain lines
// every 10% of the run otherwise.
class ProgressReporter {
 public:
  explicit ProgressReporter(bool quiet) : quiet_(quiet), tty_(::isatty(::fileno(stderr)) != 0) {}

  void operator()(const debunch::TrainProgress& p) {
    if (quiet_) return;
    const double share = static_cast<double>(p.episode) / static_cast<double>(p.episodes);
    const std::string stats = fmt::format("episode {}/{}  reward {:.4f}  {:.0f} steps/s  ETA {}", p.episode,
                                          p.episodes, p.mean_reward, p.steps_per_second, clock_text(p.eta_seconds));
    if (tty_) {
      const auto now = std::chrono::steady_clock::now();
      if (p.episode < p.episodes && now - last_ < std::chrono::milliseconds(100)) return;
      last_ = now;
      const int width = 24, filled = static_cast<int>(share * width);
      std::fprintf(stderr, "\rtrain [%s%s] %3.0f%%  %s\x1b[K", std::string(static_cast<size_t>(filled), '#').c_str(),
                   std::string(static_cast<size_t>(width - filled), '.').c_str(), 100.0 * share, stats.c_str());
      if (p.episode >= p.episodes) std::fputc('\n', stderr);
      std::fflush(stderr);
    } else {
      const int decile = static_cast<int>(share * 10.0 + 1e-9);
      if (decile <= last_decile_ && p.episode < p.episodes) return;
      last_decile_ = decile;
      std::fprintf(stderr, "train: %s\n", stats.c_str());
    }
  }

 private:
  bool quiet_, tty_;
  std::chrono::steady_clock::time_point last_{};
  int last_decile_ = 0;
};

// --algorithm es: a line per update on a terminal (redrawn in place), every 10% otherwise.
class EsReporter {
 public:
  explicit EsReporter(bool quiet) : quiet_(quiet), tty_(::isatty(::fileno(stderr)) != 0) {}
  void operator()(const debunch::EsProgress& p) {
    if (quiet_) return;
    const std::string stats =
        fmt::format("es update {}/{}  score {:.5f} (this update's draws)  best validated {:.5f}  {} episodes  ETA {}",
                    p.update, p.updates, p.mean_score, p.best_validation, p.episodes, clock_text(p.eta_seconds));
    if (tty_) {
      std::fprintf(stderr, "\rtrain: %s\x1b[K", stats.c_str());
      if (p.update >= p.updates) std::fputc('\n', stderr);
      std::fflush(stderr);
      return;
    }
    const int decile = static_cast<int>(10.0 * static_cast<double>(p.update) / static_cast<double>(p.updates) + 1e-9);
    if (decile <= last_decile_ && p.update < p.updates) return;
    last_decile_ = decile;
    std::fprintf(stderr, "train: %s\n", stats.c_str());
  }

 private:
  bool quiet_, tty_;
  int last_decile_ = 0;
};

// The options a checkpoint fixes: refused with --resume.
constexpr const char* kRunSettings = "Run settings (stored in the checkpoint; not with --resume)";
constexpr const char* kPpoSettings = "PPO (override the preset; not with --resume)";

// Trains an ES run to its end and writes its outputs (src/learn/es.cpp).
void run_es(debunch::EsTrainer& es, const TrainArgs& a, bool set_every, const fs::path& out) {
  if (set_every) es.set_checkpoint_every(a.checkpoint_every);
  es.set_checkpoint_file(out / "checkpoint.json");
  EsReporter report(a.quiet);
  const auto start = std::chrono::steady_clock::now();
  es.train([&](const debunch::EsProgress& p) { report(p); });
  es.write_outputs(out);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!a.quiet) {
    std::fprintf(stderr, "train: es, %lld updates, %lld episodes in %.1f s (%d workers); wrote %s\n",
                 static_cast<long long>(es.update()), static_cast<long long>(es.episodes()), secs, es.options().workers,
                 (out / "model.json").string().c_str());
  }
}

void run_train(const TrainArgs& a, const CLI::App& cmd) {
  auto given = [&](const char* flag) { return cmd.get_option(flag)->count() > 0; };
  if (given("--horizon")) {
    if (given("--ppo-horizon")) throw debunch::Error("give --ppo-horizon or --horizon (its old name), not both");
    std::fprintf(stderr, "debunch train: --horizon is deprecated; it is now --ppo-horizon (the PPO horizon T)\n");
  }
  ProgressReporter report(a.quiet);
  std::unique_ptr<debunch::Trainer> trainer;
  std::unique_ptr<debunch::EsTrainer> es;  // --algorithm es
  fs::path out = a.out;
  const bool es_flags = given("--es-directions") || given("--es-sigma") || given("--es-seeds") || given("--es-lr") ||
                        given("--es-rank") || given("--es-forces") || given("--es-validate") ||
                        given("--es-objective") || given("--es-hinge-weight") || given("--es-hinge-margin");

  if (!a.resume.empty()) {
    // The run's settings come from its checkpoint; only length, speed and place may change.
    // Every option registered in the two settings groups (register_train), and only those.
    for (const CLI::Option* opt : cmd.get_options()) {
      if ((opt->get_group() == kRunSettings || opt->get_group() == kPpoSettings) && opt->count() > 0) {
        throw debunch::Error(opt->get_name() + " cannot be combined with --resume: the run's settings come from " +
                             "its checkpoint");
      }
    }
    const fs::path file = fs::path(a.resume) / "checkpoint.json";
    const std::string text = debunch::read_file(file);
    if (debunch::is_es_checkpoint(text)) {
      if (given("--episodes")) throw debunch::Error("--episodes: an ES run's length is --es-updates");
      const auto stored = debunch::es_checkpoint_options(text, file.string());
      std::vector<debunch::Scenario> scenarios = scenarios_of(given("--scenario") ? a.scenario : stored.first.scenario_source,
                                                              debunch::ScenarioLimits{a.max_visits});
      if (!given("--out")) out = a.resume;
      es = std::make_unique<debunch::EsTrainer>(std::move(scenarios), text, file.string(), a.workers,
                                                given("--es-updates") ? a.es_updates : 0);
      run_es(*es, a, given("--checkpoint-every"), out);
      return;
    }
    if (given("--es-updates")) throw debunch::Error("--es-updates: the checkpoint is a PPO run's (use --episodes)");
    const debunch::TrainOptions stored = debunch::checkpoint_options(text, file.string());
    std::vector<debunch::Scenario> scenarios =
        scenarios_of(given("--scenario") ? a.scenario : stored.scenario_source, debunch::ScenarioLimits{a.max_visits});
    if (!given("--out")) out = a.resume;
    trainer = std::make_unique<debunch::Trainer>(std::move(scenarios), text, file.string(), a.workers,
                                                 given("--episodes") ? a.episodes : 0);
    if (trainer->episode() >= trainer->options().episodes && !a.quiet) {
      std::fprintf(stderr, "train: the checkpoint has all %lld episodes already; writing the outputs\n",
                   static_cast<long long>(trainer->episode()));
    }
  } else {
    debunch::TrainOptions o;
    const bool robust = a.preset == "robust";
    // --preset robust trains with ES unless --algorithm says otherwise (docs/learning.md).
    const bool use_es = given("--algorithm") ? debunch::parse_algorithm(a.algorithm) == debunch::TrainAlgorithm::Es
                                             : robust;
    if (!use_es && (es_flags || given("--es-updates")))
      throw debunch::Error("the --es-... options need --algorithm es");
    if (use_es && given("--episodes")) throw debunch::Error("--episodes: with --algorithm es the run's length is --es-updates");
    if (use_es) {  // what only PPO uses is refused rather than ignored
      for (const CLI::Option* opt : cmd.get_options()) {
        const std::string& name = opt->get_name();
        if (opt->count() > 0 && (opt->get_group() == kPpoSettings || name == "--reward" || name == "--clone" ||
                                 name == "--clone-epochs"))
          throw debunch::Error(name + " does not apply to --algorithm es (it scores total cost directly)");
      }
    }
    if (given("--scenario") && given("--scenarios")) throw debunch::Error("give --scenario or --scenarios, not both");
    std::string list = a.scenarios;
    if (robust && !given("--scenario") && !given("--scenarios")) list = debunch::kRobustScenarios;
    o.scenario_source = list.empty() ? a.scenario : kListPrefix + list;
    o.downstream = a.downstream;
    o.episodes = robust && !given("--episodes") ? debunch::kRobustEpisodes : a.episodes;
    o.workers = a.workers;
    o.strategies = debunch::parse_strategies(a.strategies);
    if (robust && use_es) debunch::apply_robust_es_preset(o);
    else if (robust) debunch::apply_robust_preset(o);
    else o.ppo = debunch::ppo_preset(a.preset);
    if (given("--observation")) o.learning.observation = debunch::parse_observation(a.observation);
    if (given("--residual")) o.learning.residual = a.residual;
    if (given("--residual-scale")) o.learning.residual_scale = a.residual_scale;
    if (given("--mpc-horizon")) o.learning.mpc_horizon = a.mpc_horizon;
    if (given("--residual-gate")) o.learning.residual_gate = debunch::parse_residual_gate(a.residual_gate);
    if (given("--residual-gate-threshold")) {
      if (o.learning.residual_gate == debunch::ResidualGate::None)
        throw debunch::Error("--residual-gate-threshold needs --residual-gate volume");
      o.learning.residual_gate_threshold = a.residual_gate_threshold;
    }
    if (given("--reward")) o.reward = debunch::parse_reward(a.reward);
    if (given("--clone")) o.clone_episodes = a.clone;
    if (given("--clone-epochs")) o.clone_epochs = a.clone_epochs;
    if (given("--validate-every")) o.validate_every = a.validate_every;
    if (given("--validate-seeds")) o.validate_seeds = a.validate_seeds;
    debunch::PpoConfig& p = o.ppo;
    if (given("--gamma")) p.gamma = a.gamma;
    if (given("--ppo-horizon") || given("--horizon")) p.horizon = a.horizon;
    if (given("--gae")) p.use_gae = a.gae;
    if (given("--gae-lambda")) p.gae_lambda = a.gae_lambda;
    if (given("--normalize-advantages")) p.normalize_advantages = a.normalize;
    if (given("--clip")) p.clip_epsilon = a.clip;
    if (given("--lr")) p.actor_lr = p.critic_lr = a.lr;
    if (given("--actor-lr")) p.actor_lr = a.actor_lr;
    if (given("--critic-lr")) p.critic_lr = a.critic_lr;
    if (given("--anneal-lr")) p.anneal_lr = a.anneal;
    if (given("--epochs")) p.epochs = a.epochs;
    if (given("--minibatch")) p.minibatch_size = a.minibatch;
    if (given("--episodes-per-update")) p.episodes_per_update = a.episodes_per_update;
    if (given("--entropy")) p.entropy_coef = a.entropy;
    if (given("--max-grad-norm")) p.max_grad_norm = a.max_grad_norm;
    if (given("--reward-scale")) p.reward_scale = a.reward_scale;
    if (given("--initial-log-std")) p.initial_log_std = a.initial_log_std;
    if (!robust || given("--hidden")) o.hidden = parse_sizes(a.hidden);
    o.seed = a.seed;
    if (use_es) {
      // The preset's ES settings, or the flags' defaults; a flag given always wins.
      debunch::EsSettings s = robust ? debunch::robust_es_settings() : debunch::EsSettings{};
      auto pick = [&](const char* flag, auto& field, const auto& value) {
        if (!robust || given(flag)) field = value;
      };
      pick("--es-updates", s.updates, a.es_updates);
      pick("--es-directions", s.directions, a.es_directions);
      pick("--es-sigma", s.sigma, a.es_sigma);
      pick("--es-seeds", s.seeds, a.es_seeds);
      pick("--es-lr", s.learning_rate, a.es_lr);
      pick("--es-rank", s.rank, a.es_rank);
      if (!robust || given("--es-forces")) s.forces = debunch::parse_strategies(a.es_forces, "--es-forces");
      if (!robust || given("--es-validate")) s.validate = debunch::parse_es_score(a.es_validate, "--es-validate");
      if (!robust || given("--es-objective")) s.objective = debunch::parse_es_score(a.es_objective, "--es-objective");
      pick("--es-hinge-weight", s.hinge_weight, a.es_hinge_weight);
      pick("--es-hinge-margin", s.hinge_margin, a.es_hinge_margin);
      if ((given("--es-hinge-weight") || given("--es-hinge-margin")) && s.objective != debunch::EsScore::Hinge &&
          s.validate != debunch::EsScore::Hinge)
        throw debunch::Error("--es-hinge-weight/--es-hinge-margin: use --es-objective hinge or --es-validate hinge");
      es = std::make_unique<debunch::EsTrainer>(scenarios_of(o.scenario_source, debunch::ScenarioLimits{a.max_visits}),
                                                o, s);
      run_es(*es, a, true, out);
      return;
    }
    trainer = std::make_unique<debunch::Trainer>(scenarios_of(o.scenario_source, debunch::ScenarioLimits{a.max_visits}), o);
  }
  // Periodic checkpoints go beside the outputs; a resumed run keeps its interval unless
  // the flag is given.
  if (a.resume.empty() || given("--checkpoint-every")) trainer->set_checkpoint_every(a.checkpoint_every);
  trainer->set_checkpoint_file(out / "checkpoint.json");

  const auto start = std::chrono::steady_clock::now();
  const int64_t steps_before = trainer->env_steps();
  trainer->train([&](const debunch::TrainProgress& p) { report(p); });
  trainer->write_outputs(out);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!a.quiet) {
    const auto steps = trainer->env_steps() - steps_before;
    std::fprintf(stderr, "train: %lld episodes, %lld steps in %.1f s (%.0f steps/s, %d workers); wrote %s\n",
                 static_cast<long long>(trainer->episode()), static_cast<long long>(trainer->env_steps()), secs,
                 secs > 0 ? static_cast<double>(steps) / secs : 0.0, trainer->options().workers,
                 (out / "model.json").string().c_str());
  }
}

}  // namespace

void register_train(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train",
      "Train the multi-strategy controller with synchronous DPPO (model.md §4) and write DIR/model.json, "
      "DIR/rewards.csv (episode,mean_reward,min_reward,max_reward) and DIR/checkpoint.json");
  TrainArgs& a = *args;
  cmd->add_option("--scenario", a.scenario, "Training scenario: built-in name or TOML file")->capture_default_str();
  debunch::cli::add_max_visits_option(*cmd, a.max_visits);
  cmd->add_option("--downstream,-k", a.downstream, "Downstream buses k of Eq. 7-10 (model M_k)")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--episodes", a.episodes, "Episodes to train (paper: 2000)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--workers", a.workers,
                  "Worker threads collecting episodes (changes speed only: the model depends on the seed alone)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  cmd->add_option("--strategies", a.strategies, "Control forces the policy may use: any of hold,signal,cruise")
      ->group(kRunSettings)
      ->capture_default_str();
  cmd->add_option("--preset", a.preset,
                  "Training recipe: default (PPO tuned: GAE 0.95, normalized advantages, lr 3e-4), paper "
                  "(Section 3.3: T = 256 returns, lr 1e-5) or robust (the recipe of drl-robust: ES on a "
                  "volume-gated linear residual on mpc, extended observation, hinge score, many lines; it "
                  "replaces the --es-... defaults shown with 129 updates, 16 pairs, sigma 0.01, lr 0.001, objective "
                  "and validation hinge, margin 0.002; with --algorithm ppo the PPO residual recipe; "
                  "docs/learning.md)")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::IsMember({"default", "paper", "robust"}));
  cmd->add_option("--scenarios", a.scenarios,
                  "Train on several lines, episode e on line (e - 1) mod K: comma-separated built-in names, files, "
                  "random:K (generated lines, seeds 1 ... K) or random:K@S (seeds S ... S+K-1)")
      ->group(kRunSettings);
  cmd->add_option("--observation", a.observation,
                  "What the policy sees: paper ([e, d~, D]) or extended (+ volume cost, feasible ranges, slack, "
                  "demand, the follower, progress; times over the headway; README)")
      ->group(kRunSettings)
      ->check(CLI::IsMember({"paper", "extended"}));
  cmd->add_option("--reward", a.reward, "Reward of a move: exp (the paper's exp(-c)) or cost (-c / c_H)")
      ->group(kRunSettings)
      ->check(CLI::IsMember({"exp", "cost"}));
  cmd->add_flag("--residual,!--no-residual", a.residual,
                "Learn a correction on top of mpc's decisions (starts at exactly mpc)")
      ->group(kRunSettings);
  cmd->add_option("--residual-scale", a.residual_scale, "Largest residual correction, share of each force's range")
      ->group(kRunSettings)
      ->check(CLI::Range(1e-6, 1.0));
  cmd->add_option("--residual-gate", a.residual_gate,
                  "Gate of the residual correction: none, or volume (scaled by clamp((rho - rho0) / (1 - rho0), 0, 1), "
                  "rho = min(1, q/q_sat): exactly mpc where the volume cost is small)")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::IsMember({"none", "volume"}));
  cmd->add_option("--residual-gate-threshold", a.residual_gate_threshold,
                  "rho0 of --residual-gate volume, in [0, 1): no correction where rho <= rho0")
      ->group(kRunSettings)
      ->capture_default_str();
  cmd->add_option("--mpc-horizon", a.mpc_horizon, "Horizon n of the residual's mpc")
      ->group(kRunSettings)
      ->check(CLI::Range(1, 100));
  cmd->add_option("--clone", a.clone, "Behaviour cloning: fit the actor to mpc's decisions on N episodes before PPO")
      ->group(kRunSettings)
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--clone-epochs", a.clone_epochs, "Passes over the cloning data")
      ->group(kRunSettings)
      ->check(CLI::PositiveNumber);
  cmd->add_option("--validate-every", a.validate_every,
                  "Validate the mean policy every N updates and keep the best (0: off, keep the last)")
      ->group(kRunSettings)
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--validate-seeds", a.validate_seeds, "Validation runs per training line")
      ->group(kRunSettings)
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--algorithm", a.algorithm,
                  "ppo (DPPO, model.md §4) or es (antithetic evolution strategies with common random numbers on a "
                  "residual policy; docs/learning.md); default ppo, es with --preset robust")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::IsMember({"ppo", "es"}));
  cmd->add_option("--es-updates", a.es_updates, "ES: updates of the run (its length; may change with --resume)")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  cmd->add_option("--es-directions", a.es_directions, "ES: antithetic direction pairs P per update")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  cmd->add_option("--es-sigma", a.es_sigma, "ES: perturbation std sigma on the actor's parameters")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::Range(1e-9, 10.0));
  cmd->add_option("--es-seeds", a.es_seeds, "ES: disturbance draws of every line per update (shared by all policies)")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--es-lr", a.es_lr, "ES: Adam learning rate")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::Range(1e-12, 10.0));
  cmd->add_flag("--es-rank,!--no-es-rank", a.es_rank, "ES: centered ranks of the scores instead of the scores")
      ->group(kRunSettings);
  cmd->add_option("--es-forces", a.es_forces, "ES: forces the correction may change (others stay mpc's)")
      ->group(kRunSettings)
      ->capture_default_str();
  cmd->add_option("--es-objective", a.es_objective,
                  "ES: the score J trained on, mean (over lines of cost / mpc's), max (the worst line's) or "
                  "hinge (the mean plus a penalty on every line above mpc)")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::IsMember({"mean", "max", "hinge"}));
  cmd->add_option("--es-validate", a.es_validate,
                  "ES: validation score over the lines, max (the worst line's cost / mpc's, as PPO), mean or hinge")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::IsMember({"max", "mean", "hinge"}));
  cmd->add_option("--es-hinge-weight", a.es_hinge_weight,
                  "ES hinge score: weight w of each line's excess max(0, r - (1 - m)) over mpc")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--es-hinge-margin", a.es_hinge_margin,
                  "ES hinge score: margin m in [0, 1), so a line is penalized from r = 1 - m on")
      ->group(kRunSettings)
      ->capture_default_str();  // the range is the library's (EsSettings), checked before anything runs
  cmd->add_option("--seed", a.seed, "Run seed: initialization, episodes' draws and action noise")
      ->group(kRunSettings)
      ->capture_default_str()
      ->check(debunch::cli::non_negative_seed());
  cmd->add_option("--out", a.out, "Output directory")->capture_default_str();
  cmd->add_option("--checkpoint-every", a.checkpoint_every,
                  "Write DIR/checkpoint.json every N episodes (at the end in any case; 0: only at the end)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--resume", a.resume, "Continue the run whose checkpoint.json is in this directory");
  cmd->add_option("--hidden", a.hidden, "Hidden layer sizes of actor and critic (none: linear)")
      ->group(kRunSettings)
      ->capture_default_str();
  cmd->add_flag("--quiet,-q", a.quiet, "No progress output");

  const auto* ppo = kPpoSettings;
  cmd->add_option("--gamma", a.gamma, "Discount gamma (Eq. 25)")->group(ppo)->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--ppo-horizon", a.horizon, "T of the bootstrapped returns (Eq. 25), without GAE")
      ->group(ppo)
      ->check(CLI::PositiveNumber);
  cmd->add_option("--horizon", a.horizon, "Deprecated name of --ppo-horizon (prints a note)")
      ->group(ppo)
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--gae,!--no-gae", a.gae, "GAE(lambda) advantages instead of Eq. 24-25")->group(ppo);
  cmd->add_option("--gae-lambda", a.gae_lambda, "lambda of GAE")->group(ppo)->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--normalize-advantages,!--no-normalize-advantages", a.normalize,
                "Normalize advantages over each batch")
      ->group(ppo);
  cmd->add_option("--clip", a.clip, "Clip epsilon (Eq. 23)")->group(ppo)->check(CLI::PositiveNumber);
  cmd->add_option("--lr", a.lr, "Adam learning rate of both networks")->group(ppo)->check(CLI::PositiveNumber);
  cmd->add_option("--actor-lr", a.actor_lr, "Adam learning rate of the actor")->group(ppo)->check(CLI::PositiveNumber);
  cmd->add_option("--critic-lr", a.critic_lr, "Adam learning rate of the critic")->group(ppo)->check(CLI::PositiveNumber);
  cmd->add_flag("--anneal-lr,!--no-anneal-lr", a.anneal, "Decay the learning rates linearly to 0")->group(ppo);
  cmd->add_option("--epochs", a.epochs, "Passes over each batch")->group(ppo)->check(CLI::PositiveNumber);
  cmd->add_option("--minibatch", a.minibatch, "Minibatch size (0: the whole batch)")
      ->group(ppo)
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--episodes-per-update", a.episodes_per_update, "Episodes collected per global update")
      ->group(ppo)
      ->check(CLI::PositiveNumber);
  cmd->add_option("--entropy", a.entropy, "Entropy bonus coefficient")->group(ppo)->check(CLI::NonNegativeNumber);
  cmd->add_option("--max-grad-norm", a.max_grad_norm, "Global gradient-norm clip (0: off)")
      ->group(ppo)
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--reward-scale", a.reward_scale, "Factor on rewards before returns")
      ->group(ppo)
      ->check(CLI::PositiveNumber);
  cmd->add_option("--initial-log-std", a.initial_log_std, "Initial log standard deviation of the pre-squash Gaussian")
      ->group(ppo);
  cmd->callback([args, cmd] { run_train(*args, *cmd); });
}
