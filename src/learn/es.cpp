// Antithetic evolution strategies with common random numbers, see es.hpp.
#include "debunch/learn/es.hpp"

#include <nlohmann/json.hpp>

#include "learn/checkpoint_reader.hpp"
#include "common/strict_json.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <tuple>
#include <type_traits>
#include <utility>

#include "debunch/model/disturbance.hpp"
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
constexpr int kEsCheckpointVersion = 1;
constexpr const char* kEsFormat = "debunch-es-checkpoint";

// Sub-streams of Stream::Training (trainer.cpp uses 0 ... 6; the initialization is the
// PPO trainer's stream 2, so an ES run starts from the very network a PPO residual run
// of the same seed starts from).
enum EsStream : uint32_t { kInitialization = 2, kDirections = 20, kDraws = 21, kValidationDraws = 22 };

std::vector<double> to_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

void check(const TrainOptions& o, const EsSettings& es) {
  if (!o.learning.residual)
    throw Error("--algorithm es trains a residual policy on mpc: add --residual (or use --preset robust)");
  if (o.workers < 1) throw Error("--workers must be at least 1");
  if (o.downstream < 1) throw Error("--downstream must be at least 1");
  if (o.checkpoint_every < 0) throw Error("--checkpoint-every must not be negative");
  for (int h : o.hidden)
    if (h < 1 || h > 4096) throw Error("hidden layer sizes must be in 1 ... 4096");
  if (o.validate_every < 0) throw Error("--validate-every must not be negative");
  if (o.validate_seeds < 1 || o.validate_seeds > 1000) throw Error("--validate-seeds must be in 1 ... 1000");
  if (!(o.learning.residual_scale > 0 && o.learning.residual_scale <= 1))
    throw Error("--residual-scale must be in (0, 1]");
  if (o.learning.residual_gate != ResidualGate::None && !o.learning.residual)
    throw Error("--residual-gate gates the residual correction: add --residual (or use --preset robust)");
  check_residual_gate_threshold(o.learning.residual_gate_threshold);
  if (es.updates < 1) throw Error("--es-updates must be at least 1");
  if (es.directions < 1 || es.directions > 10000) throw Error("--es-directions must be in 1 ... 10000");
  if (!(es.sigma > 0 && es.sigma <= 10)) throw Error("--es-sigma must be in (0, 10]");
  if (es.seeds < 1 || es.seeds > 1000) throw Error("--es-seeds must be in 1 ... 1000");
  if (!(es.learning_rate > 0 && es.learning_rate <= 10)) throw Error("--es-lr must be in (0, 10]");
  if (!es.forces.hold && !es.forces.signal && !es.forces.cruise)
    throw Error("--es-forces: at least one of hold, signal, cruise");
  if (!(es.hinge_weight >= 0 && es.hinge_weight <= 1e6)) throw Error("--es-hinge-weight must be in [0, 1e6]");
  if (!(es.hinge_margin >= 0 && es.hinge_margin < 1)) throw Error("--es-hinge-margin must be in [0, 1)");
}

bool uses_hinge(const EsSettings& es) { return es.objective == EsScore::Hinge || es.validate == EsScore::Hinge; }

Json es_json(const EsSettings& es) {
  Json j;
  j["updates"] = es.updates;
  j["directions"] = es.directions;
  j["sigma"] = es.sigma;
  j["seeds"] = es.seeds;
  j["learning_rate"] = es.learning_rate;
  j["rank"] = es.rank;
  j["forces"] = format_strategies(es.forces);
  if (es.validate != EsScore::Max) j["validate"] = es_score_name(es.validate);      // absent: "max"
  if (es.objective != EsScore::Mean) j["objective"] = es_score_name(es.objective);  // absent: "mean"
  if (uses_hinge(es)) {  // absent: no hinge score (older runs)
    j["hinge_weight"] = es.hinge_weight;
    j["hinge_margin"] = es.hinge_margin;
  }
  return j;
}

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
  j["validate_every"] = o.validate_every;
  j["validate_seeds"] = o.validate_seeds;
  return j;
}

Json options_json(const TrainOptions& o) {
  Json j;
  j["scenario_source"] = o.scenario_source;
  j["downstream"] = o.downstream;
  j["workers"] = o.workers;
  j["strategies"] = format_strategies(o.strategies);
  j["hidden"] = o.hidden;
  j["state_scaling"] = {{"schedule_deviation", o.scaling.schedule_deviation},
                        {"weighted_headway_deviation", o.scaling.weighted_headway_deviation},
                        {"dwell", o.scaling.dwell}};
  j["seed"] = o.seed;
  j["checkpoint_every"] = o.checkpoint_every;
  j["initial_log_std"] = o.ppo.initial_log_std;
  j["ppo_preset"] = o.ppo.preset;
  j["learning"] = learning_json(o);
  return j;
}

using detail::CheckpointReader;

Json parse_es_checkpoint(std::string_view text, const std::string& source) {
  Json j = parse_json_strict(text, source, "checkpoint");
  const CheckpointReader rd{source, "an ES checkpoint"};
  if (!j.is_object() || !j.contains("format") || j["format"] != kEsFormat)
    rd.fail(std::string("not an ES checkpoint (\"format\" is not \"") + kEsFormat + "\")");
  const auto version = rd.get<int64_t>(j, "version");
  if (version != kEsCheckpointVersion) {
    rd.fail("ES checkpoint format version " + std::to_string(version) + " is not supported (this build reads " +
            std::to_string(kEsCheckpointVersion) + ")");
  }
  return j;
}

std::pair<TrainOptions, EsSettings> read_options(const Json& j, const std::string& source) {
  const CheckpointReader rd{source, "an ES checkpoint"};
  const Json& o = rd.at(j, "options");
  TrainOptions t;
  t.scenario_source = rd.get<std::string>(o, "scenario_source");
  t.downstream = rd.get<int>(o, "downstream");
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
  t.ppo.initial_log_std = rd.get<double>(o, "initial_log_std");
  t.ppo.preset = rd.get<std::string>(o, "ppo_preset");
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
  t.validate_every = rd.get<int>(l, "validate_every");
  t.validate_seeds = rd.get<int>(l, "validate_seeds");
  const Json& e = rd.at(j, "es");
  EsSettings es;
  es.updates = rd.get<int64_t>(e, "updates");
  es.directions = rd.get<int>(e, "directions");
  es.sigma = rd.get<double>(e, "sigma");
  es.seeds = rd.get<int>(e, "seeds");
  es.learning_rate = rd.get<double>(e, "learning_rate");
  es.rank = rd.get<bool>(e, "rank");
  es.forces = parse_strategies(rd.get<std::string>(e, "forces"), source + ": es.forces");
  if (e.contains("validate")) es.validate = parse_es_score(rd.get<std::string>(e, "validate"), source + ": es.validate");
  if (e.contains("objective"))
    es.objective = parse_es_score(rd.get<std::string>(e, "objective"), source + ": es.objective");
  if (uses_hinge(es)) {
    es.hinge_weight = rd.get<double>(e, "hinge_weight");
    es.hinge_margin = rd.get<double>(e, "hinge_margin");
    if (!(es.hinge_weight >= 0 && es.hinge_weight <= 1e6) || !(es.hinge_margin >= 0 && es.hinge_margin < 1))
      rd.fail("checkpoint entries 'hinge_weight' must be in [0, 1e6] and 'hinge_margin' in [0, 1)");
  }
  return {t, es};
}

// The name and hash recorded for the training lines: the PPO trainer's (trainer.cpp).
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

uint32_t low(int64_t v) { return static_cast<uint32_t>(static_cast<uint64_t>(v)); }

}  // namespace

EsScore parse_es_score(std::string_view text, const std::string& source) {
  if (text == "mean") return EsScore::Mean;
  if (text == "max") return EsScore::Max;
  if (text == "hinge") return EsScore::Hinge;
  throw Error(source + ": must be mean, max or hinge, got \"" + std::string(text) + "\"");
}

std::string_view es_score_name(EsScore score) {
  switch (score) {
    case EsScore::Mean: return "mean";
    case EsScore::Max: return "max";
    case EsScore::Hinge: return "hinge";
  }
  return "mean";
}

// es.hpp: the mean, the largest, or the mean plus w times the mean excess over 1 - m.
double es_combine(EsScore score, const std::vector<double>& ratios, double hinge_weight, double hinge_margin) {
  double sum = 0.0, worst = 0.0, excess = 0.0;
  for (double r : ratios) {  // in line order: the same sum on any machine
    sum += r;
    worst = std::max(worst, r);
    excess += std::max(0.0, r - (1.0 - hinge_margin));
  }
  const auto k = static_cast<double>(std::max<size_t>(1, ratios.size()));
  switch (score) {
    case EsScore::Max: return worst;
    case EsScore::Hinge: return (sum + hinge_weight * excess) / k;
    case EsScore::Mean: break;
  }
  return sum / k;
}

void apply_robust_es_preset(TrainOptions& options) {
  apply_robust_preset(options);
  options.hidden = {};
  options.learning.residual_gate = ResidualGate::Volume;
  options.learning.residual_gate_threshold = 0.05;
}

EsSettings robust_es_settings() {
  EsSettings es;
  es.updates = 129;
  es.directions = 16;
  es.sigma = 0.01;
  es.seeds = 2;
  es.learning_rate = 0.001;
  es.objective = EsScore::Hinge;
  es.validate = EsScore::Hinge;
  es.hinge_weight = 10.0;
  es.hinge_margin = 0.002;
  return es;
}

TrainAlgorithm parse_algorithm(std::string_view text, const std::string& source) {
  if (text == "ppo") return TrainAlgorithm::Ppo;
  if (text == "es") return TrainAlgorithm::Es;
  throw Error(source + ": unknown algorithm '" + std::string(text) + "' (expected ppo or es)");
}

Eigen::MatrixXd es_directions(uint64_t seed, int64_t update, int directions, const std::vector<bool>& frozen) {
  const auto n = static_cast<Eigen::Index>(frozen.size());
  Eigen::MatrixXd e(n, directions);
  for (int p = 0; p < directions; ++p) {
    Rng rng(counter_bits(seed, Stream::Training, kDirections, low(update), static_cast<uint32_t>(p)));
    for (Eigen::Index i = 0; i < n; ++i) {
      const double z = rng.normal();  // drawn for frozen entries too: the others do not depend on the mask
      e(i, p) = frozen[static_cast<size_t>(i)] ? 0.0 : z;
    }
  }
  return e;
}

Eigen::VectorXd centered_ranks(const Eigen::VectorXd& scores) {
  const auto n = static_cast<size_t>(scores.size());
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return scores(static_cast<Eigen::Index>(a)) < scores(static_cast<Eigen::Index>(b));
  });
  Eigen::VectorXd u = Eigen::VectorXd::Zero(scores.size());
  if (n < 2) return u;
  for (size_t r = 0; r < n; ++r)
    u(static_cast<Eigen::Index>(order[r])) = static_cast<double>(r) / static_cast<double>(n - 1) - 0.5;
  return u;
}

Eigen::VectorXd es_gradient(const Eigen::MatrixXd& directions, const Eigen::VectorXd& plus,
                            const Eigen::VectorXd& minus, double sigma, bool rank) {
  const Eigen::Index p = directions.cols();
  if (plus.size() != p || minus.size() != p) throw Error("es_gradient: one score per direction and sign");
  Eigen::VectorXd diff = plus - minus;
  if (rank) {
    Eigen::VectorXd all(2 * p);
    all << plus, minus;
    const Eigen::VectorXd u = centered_ranks(all);
    diff = u.head(p) - u.tail(p);
  }
  return directions * diff / (2.0 * sigma * static_cast<double>(p));
}

// ---------------------------------------------------------------------------------------

struct EsTrainer::Worker {
  std::vector<std::unique_ptr<Simulation>> sims;  // one per training line
  Trace trace;
  uint64_t trace_seed = 0;
  size_t trace_line = static_cast<size_t>(-1);
  Worker(const std::vector<std::unique_ptr<Schedule>>& schedules, const SimulationOptions& options) {
    for (const auto& s : schedules) sims.push_back(std::make_unique<Simulation>(*s, options));
  }
};

void EsTrainer::setup(std::vector<Scenario> scenarios) {
  if (scenarios.empty()) throw Error("training needs at least one scenario");
  scenarios_ = std::move(scenarios);
  std::tie(scenario_name_, scenario_hash_) = scenarios_identity(scenarios_);
  for (const Scenario& s : scenarios_) {
    schedules_.push_back(std::make_unique<Schedule>(s));
    disturbances_.push_back(std::make_unique<DisturbanceModel>(*schedules_.back()));
  }
  SimulationOptions so;
  so.downstream = options_.downstream;
  so.mask = options_.strategies;
  for (int w = 0; w < options_.workers; ++w) workers_.push_back(std::make_unique<Worker>(schedules_, so));
  // Entries of theta ES never moves: the output rows (weight row and bias) of forces
  // outside es.forces, so their correction stays exactly 0 (u = mpc's force).
  const Mlp& actor = base_.policy.actor();
  frozen_.assign(static_cast<size_t>(actor.parameter_count()), false);
  const int last = actor.layers() - 1;
  const bool on[kActionSize] = {es_.forces.hold, es_.forces.signal, es_.forces.cruise};
  const Eigen::Index outputs = actor.outputs(), inputs = actor.sizes()[static_cast<size_t>(last)];
  for (int d = 0; d < kActionSize; ++d) {
    if (on[d]) continue;
    for (Eigen::Index c = 0; c < inputs; ++c) frozen_[static_cast<size_t>(actor.weight_offset(last) + d + c * outputs)] = true;
    frozen_[static_cast<size_t>(actor.bias_offset(last) + d)] = true;
  }
}

EsTrainer::EsTrainer(std::vector<Scenario> scenarios, TrainOptions options, EsSettings es)
    : options_(std::move(options)), es_(es) {
  check(options_, es_);
  const int inputs = observation_size(options_.learning);
  GaussianPolicy policy(options_.hidden, options_.scaling, options_.strategies, options_.ppo.initial_log_std, inputs);
  Mlp critic(inputs, options_.hidden, 1);
  Rng init(counter_bits(options_.seed, Stream::Training, kInitialization, 0));
  policy.initialize(init);
  critic.initialize_orthogonal(init, std::numbers::sqrt2, 1.0);
  const int last = policy.actor().layers() - 1;  // the correction starts at exactly 0: mpc
  policy.actor().weight(last).setZero();
  policy.actor().bias(last).setZero();
  base_.policy = policy;
  base_.critic = critic;
  base_.downstream = options_.downstream;
  base_.learning = options_.learning;
  base_.seed = options_.seed;
  theta_ = base_.policy.actor().parameters();
  adam_ = Adam(theta_.size(), AdamConfig{es_.learning_rate, 0.9, 0.999, 1e-8, 0.0});
  setup(std::move(scenarios));
  if (options_.validate_every > 0) validate_and_keep();  // theta_0 (= mpc) is the first candidate
}

EsTrainer::EsTrainer(std::vector<Scenario> scenarios, std::string_view checkpoint_json, const std::string& source,
                     int workers, int64_t updates) {
  const Json j = parse_es_checkpoint(checkpoint_json, source);
  const CheckpointReader rd{source, "an ES checkpoint"};
  std::tie(options_, es_) = read_options(j, source);
  if (workers > 0) options_.workers = workers;
  if (updates > 0) es_.updates = updates;
  check(options_, es_);
  base_ = parse_model(rd.at(j, "model").dump(), source + " (model)");
  const std::vector<int>& sizes = base_.policy.actor().sizes();
  if (std::vector<int>(sizes.begin() + 1, sizes.end() - 1) != options_.hidden || !base_.learning.residual)
    rd.fail("the checkpoint's model disagrees with its options (network sizes or residual)");
  theta_ = base_.policy.actor().parameters();
  setup(std::move(scenarios));
  const Json& scen = rd.at(j, "scenario");
  const auto hash = rd.get<std::string>(scen, "hash");
  if (hash != scenario_hash_) {
    rd.fail("the checkpoint was trained on '" + rd.get<std::string>(scen, "name") + "' (hash " + hash +
            "), but the lines given hash to " + scenario_hash_);
  }
  adam_ = Adam(theta_.size(), AdamConfig{es_.learning_rate, 0.9, 0.999, 1e-8, 0.0});
  const Json& a = rd.at(j, "adam");
  adam_.set_state(rd.vec(a, "m", theta_.size()), rd.vec(a, "v", theta_.size()), rd.get<int64_t>(a, "steps"));
  update_ = rd.get<int64_t>(j, "update");
  episodes_ = rd.get<int64_t>(j, "episodes");
  for (const auto& row : rd.at(j, "log")) {
    if (!row.is_array() || row.size() != 4 || !row[0].is_number_integer() || !row[1].is_number_integer() ||
        !row[2].is_number() || !row[3].is_number())
      rd.fail("checkpoint log rows must be [update, episodes, mean_score, gradient_norm]");
    log_.push_back({row[0].get<int64_t>(), row[1].get<int64_t>(), row[2].get<double>(), row[3].get<double>()});
  }
  if (update_ < 0 || static_cast<int64_t>(log_.size()) != update_) rd.fail("checkpoint log and update counter disagree");
  if (j.contains("validation")) {
    const Json& v = rd.at(j, "validation");
    for (const auto& row : rd.at(v, "log")) {
      if (!row.is_array() || row.size() != 2 || !row[0].is_number_integer() || !row[1].is_number())
        rd.fail("checkpoint validation rows must be [update, score]");
      validations_.push_back({row[0].get<int64_t>(), row[1].get<double>()});
    }
    best_score_ = rd.get<double>(v, "best_score");
    best_update_ = rd.get<int64_t>(v, "best_update");
    best_ = std::make_unique<Eigen::VectorXd>(rd.vec(v, "best_theta", theta_.size()));
    mpc_validation_cost_ = rd.get<std::vector<double>>(v, "mpc_cost");
    if (mpc_validation_cost_.size() != scenarios_.size()) rd.fail("checkpoint 'mpc_cost' has the wrong size");
  }
}

EsTrainer::~EsTrainer() = default;

PolicyModel EsTrainer::model_at(const Eigen::VectorXd& theta) const {
  PolicyModel m = base_;
  m.policy.actor().set_parameters(theta);
  return m;
}

// Task t = (line k, draw s, policy i) in that order; policy i < thetas.size() is the
// residual at thetas[i], the last (with `with_mpc`) is mpc itself. Every task writes its
// own slot, so the result does not depend on which thread ran what.
std::vector<double> EsTrainer::run_tasks(const std::vector<Eigen::VectorXd>& thetas, bool validation, int64_t update,
                                         int seeds, bool with_mpc) const {
  const size_t k_lines = scenarios_.size(), policies = thetas.size() + (with_mpc ? 1 : 0);
  const auto s_count = static_cast<size_t>(seeds);
  const size_t tasks = k_lines * s_count * policies;
  std::vector<double> cost(tasks, 0.0);
  std::vector<PolicyModel> models;
  models.reserve(thetas.size());
  for (const Eigen::VectorXd& t : thetas) models.push_back(model_at(t));
  MpcOptions mo;
  mo.horizon = options_.learning.mpc_horizon;
  parallel_for(tasks, options_.workers, [&](size_t t, int wi) {
    Worker& w = *workers_[static_cast<size_t>(wi)];
    const size_t i = t % policies, s = (t / policies) % s_count, k = t / (policies * s_count);
    const uint64_t seed =
        validation ? counter_bits(options_.seed, Stream::Training, kValidationDraws, static_cast<uint32_t>(k),
                                  static_cast<uint32_t>(s))
                   : counter_bits(options_.seed, Stream::Training, kDraws, low(update),
                                  static_cast<uint32_t>(k * s_count + s));
    if (w.trace_line != k || w.trace_seed != seed) {  // the same draws for every policy of (k, s)
      disturbances_[k]->sample(seed, w.trace);
      w.trace_line = k;
      w.trace_seed = seed;
    }
    Simulation& sim = *w.sims[k];
    if (i < models.size()) {
      PolicyController c(models[i], "drl");
      run(sim, w.trace, c);
    } else {
      ModelPredictive c(mo);
      run(sim, w.trace, c);
    }
    cost[t] = measure(*schedules_[k], sim.records())[measure_index("total_cost")];
  });
  return cost;
}

double EsTrainer::score(const Eigen::VectorXd& theta, int64_t update) const {
  const std::vector<double> cost = run_tasks({theta}, false, update, es_.seeds, true);
  const size_t k_lines = scenarios_.size(), s_count = static_cast<size_t>(es_.seeds);
  std::vector<double> ratios(k_lines);
  for (size_t k = 0; k < k_lines; ++k) {
    double mine = 0.0, mpc = 0.0;
    for (size_t s = 0; s < s_count; ++s) {
      mine += cost[(k * s_count + s) * 2];
      mpc += cost[(k * s_count + s) * 2 + 1];
    }
    ratios[k] = mine / std::max(1e-12, mpc);
  }
  return es_combine(es_.objective, ratios, es_.hinge_weight, es_.hinge_margin);
}

double EsTrainer::validation_score(const Eigen::VectorXd& theta) const {
  const size_t k_lines = scenarios_.size(), v_count = static_cast<size_t>(options_.validate_seeds);
  const bool with_mpc = mpc_validation_cost_.size() != k_lines;  // mpc's validation costs, once per run
  const size_t policies = with_mpc ? 2 : 1;
  const std::vector<double> cost = run_tasks({theta}, true, 0, options_.validate_seeds, with_mpc);
  if (with_mpc) {
    mpc_validation_cost_.assign(k_lines, 0.0);
    for (size_t k = 0; k < k_lines; ++k)
      for (size_t v = 0; v < v_count; ++v) mpc_validation_cost_[k] += cost[(k * v_count + v) * policies + 1];
  }
  std::vector<double> ratios(k_lines);
  for (size_t k = 0; k < k_lines; ++k) {
    double mine = 0.0;
    for (size_t v = 0; v < v_count; ++v) mine += cost[(k * v_count + v) * policies];
    ratios[k] = mine / std::max(1e-12, mpc_validation_cost_[k]);
  }
  return es_combine(es_.validate, ratios, es_.hinge_weight, es_.hinge_margin);
}

void EsTrainer::validate_and_keep() {
  const bool first = mpc_validation_cost_.empty();
  const double score = validation_score(theta_);
  episodes_ += static_cast<int64_t>(scenarios_.size()) * (first ? 2 : 1) * options_.validate_seeds;
  validations_.push_back({update_, score});
  if (!best_ || score < best_score_) {  // ties keep the earlier
    best_ = std::make_unique<Eigen::VectorXd>(theta_);
    best_score_ = score;
    best_update_ = update_;
  }
}

void EsTrainer::train(const EsProgressCallback& progress, int64_t until) {
  using Clock = std::chrono::steady_clock;
  if (until < 0 || until > es_.updates) until = es_.updates;
  const auto start = Clock::now();
  const int64_t first_update = update_;
  const size_t k_lines = scenarios_.size(), s_count = static_cast<size_t>(es_.seeds);
  const auto p_count = static_cast<size_t>(es_.directions);
  const size_t policies = 2 * p_count + 1;
  while (update_ < until) {
    const int64_t u = update_ + 1;  // this update's directions and draws
    const Eigen::MatrixXd eps = es_directions(options_.seed, u, es_.directions, frozen_);
    std::vector<Eigen::VectorXd> thetas;
    thetas.reserve(2 * p_count);
    for (size_t p = 0; p < p_count; ++p) thetas.emplace_back(theta_ + es_.sigma * eps.col(static_cast<Eigen::Index>(p)));
    for (size_t p = 0; p < p_count; ++p) thetas.emplace_back(theta_ - es_.sigma * eps.col(static_cast<Eigen::Index>(p)));
    const std::vector<double> cost = run_tasks(thetas, false, u, es_.seeds, true);
    std::vector<std::vector<double>> ratios(2 * p_count, std::vector<double>(k_lines));  // [policy][line]
    for (size_t k = 0; k < k_lines; ++k) {
      double mpc = 0.0;
      for (size_t s = 0; s < s_count; ++s) mpc += cost[(k * s_count + s) * policies + 2 * p_count];
      for (size_t i = 0; i < 2 * p_count; ++i) {
        double mine = 0.0;
        for (size_t s = 0; s < s_count; ++s) mine += cost[(k * s_count + s) * policies + i];
        ratios[i][k] = mine / std::max(1e-12, mpc);
      }
    }
    Eigen::VectorXd j(static_cast<Eigen::Index>(2 * p_count));
    for (size_t i = 0; i < 2 * p_count; ++i)
      j(static_cast<Eigen::Index>(i)) = es_combine(es_.objective, ratios[i], es_.hinge_weight, es_.hinge_margin);
    const auto pc = static_cast<Eigen::Index>(p_count);
    const Eigen::VectorXd g = es_gradient(eps, j.head(pc), j.tail(pc), es_.sigma, es_.rank);
    adam_.step(theta_, g);
    const int64_t before = episodes_;
    episodes_ += static_cast<int64_t>(k_lines * s_count * policies);
    update_ = u;
    log_.push_back({u, episodes_, j.mean(), g.norm()});
    if (options_.validate_every > 0 && update_ % options_.validate_every == 0) validate_and_keep();

    const int64_t every = options_.checkpoint_every;
    if (every > 0 && !options_.checkpoint_file.empty() && episodes_ / every > before / every && parallel::root())
      write_file_atomic(options_.checkpoint_file, checkpoint_json());
    if (progress && parallel::root()) {
      EsProgress p;
      p.update = update_;
      p.updates = es_.updates;
      p.episodes = episodes_;
      p.mean_score = j.mean();
      p.best_validation = best_ ? best_score_ : 0.0;
      p.elapsed_seconds = std::chrono::duration<double>(Clock::now() - start).count();
      p.eta_seconds = p.elapsed_seconds / static_cast<double>(update_ - first_update) *
                      static_cast<double>(es_.updates - update_);
      progress(p);
    }
  }
}

PolicyModel EsTrainer::model() const {
  PolicyModel m = model_at(best_ ? *best_ : theta_);
  m.scenario_name = scenario_name_;
  m.scenario_hash = scenario_hash_;
  m.episodes = episodes_;
  Json hp;
  hp["algorithm"] = "es";
  hp["es"] = es_json(es_);
  hp["hidden"] = options_.hidden;
  hp["initial_log_std"] = options_.ppo.initial_log_std;
  Json l = learning_json(options_);
  if (scenarios_.size() > 1) {
    Json list = Json::array();
    for (const Scenario& sc : scenarios_) list.push_back({{"name", sc.name}, {"hash", scenario_hash(sc)}});
    l["scenarios"] = list;
  }
  l["scenario_source"] = options_.scenario_source;
  l["updates_done"] = update_;
  if (best_) {
    l["kept_update"] = best_update_;
    l["validation_score"] = best_score_;
  }
  hp["learning"] = l;
  m.hyperparameters = hp.dump();
  return m;
}

std::string EsTrainer::log_csv() const {
  std::string out = "update,episodes,mean_score,gradient_norm\n";
  for (const LogRow& r : log_) {
    out += std::to_string(r.update) + ',' + std::to_string(r.episodes) + ',' + format_double(r.mean_score) + ',' +
           format_double(r.gradient_norm) + '\n';
  }
  return out;
}

std::string EsTrainer::validation_csv() const {
  std::string out = "update,score\n";
  for (const ValidationRow& v : validations_) out += std::to_string(v.episode) + ',' + format_double(v.score) + '\n';
  return out;
}

std::string EsTrainer::checkpoint_json() const {
  Json j;
  j["format"] = kEsFormat;
  j["version"] = kEsCheckpointVersion;
  j["scenario"] = {{"name", scenario_name_}, {"hash", scenario_hash_}};
  j["options"] = options_json(options_);
  j["es"] = es_json(es_);
  j["update"] = update_;
  j["episodes"] = episodes_;
  PolicyModel current = model_at(theta_);
  current.scenario_name = scenario_name_;
  current.scenario_hash = scenario_hash_;
  j["model"] = Json::parse(format_model(current));
  j["adam"] = {{"steps", adam_.steps()}, {"m", to_vector(adam_.first_moment())}, {"v", to_vector(adam_.second_moment())}};
  Json log = Json::array();
  for (const LogRow& r : log_) log.push_back({r.update, r.episodes, r.mean_score, r.gradient_norm});
  j["log"] = log;
  if (best_) {
    Json v = Json::array();
    for (const ValidationRow& row : validations_) v.push_back({row.episode, row.score});
    j["validation"] = {{"log", v}, {"best_score", best_score_}, {"best_update", best_update_},
                       {"best_theta", to_vector(*best_)}, {"mpc_cost", mpc_validation_cost_}};
  }
  return j.dump() + "\n";
}

void EsTrainer::write_outputs(const std::filesystem::path& dir) const {
  if (!parallel::root()) return;
  write_file_atomic(dir / "model.json", model_json());
  write_file_atomic(dir / "es.csv", log_csv());
  write_file_atomic(dir / "checkpoint.json", checkpoint_json());
  if (!validations_.empty()) write_file_atomic(dir / "validation.csv", validation_csv());
}

bool is_es_checkpoint(std::string_view checkpoint_json) {
  // The format key is the checkpoint's first ("format":"..." as the writer puts it).
  return checkpoint_json.substr(0, 64).find(std::string("\"format\":\"") + kEsFormat + "\"") != std::string_view::npos;
}

std::pair<TrainOptions, EsSettings> es_checkpoint_options(std::string_view checkpoint_json, const std::string& source) {
  return read_options(parse_es_checkpoint(checkpoint_json, source), source);
}

}  // namespace debunch
