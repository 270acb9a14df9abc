// The squashed Gaussian policy and the model file (see policy.hpp).
#include "debunch/learn/policy.hpp"

#include <nlohmann/json.hpp>

#include "common/strict_json.hpp"

#include <cmath>
#include <numbers>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"

namespace debunch {

namespace {
constexpr double kHalfLog2Pi = 0.91893853320467274178;  // log(2 pi) / 2
constexpr const char* kForceNames[kActionSize] = {"hold", "signal", "cruise"};

bool mask_on(const StrategyMask& m, int d) { return d == 0 ? m.hold : (d == 1 ? m.signal : m.cruise); }
}  // namespace

StrategyMask parse_strategies(std::string_view text, const std::string& source) {
  StrategyMask m{false, false, false};
  bool any = false;
  for (const std::string& item : split_list(text)) {
    bool* slot = item == "hold" ? &m.hold : item == "signal" ? &m.signal : item == "cruise" ? &m.cruise : nullptr;
    if (slot == nullptr) {
      throw Error(source + ": unknown strategy '" + std::string(item) +
                  "' (expected a list of hold, signal, cruise)");
    }
    if (*slot) throw Error(source + ": strategy '" + std::string(item) + "' is listed twice");
    *slot = true;
    any = true;
  }
  if (!any) throw Error(source + ": no strategy given");
  return m;
}

std::string format_strategies(const StrategyMask& mask) {
  std::string out;
  for (int d = 0; d < kActionSize; ++d) {
    if (!mask_on(mask, d)) continue;
    if (!out.empty()) out += ',';
    out += kForceNames[d];
  }
  return out;
}

double squash_log_jacobian(double x, const Range& r) {
  // 1 - tanh(x)^2 = sech(x)^2 = 4 / (e^x + e^-x)^2, so
  // log(1 - tanh^2) = 2 (log 2 - |x| - log1p(e^{-2|x|})), exact in floating point for any x.
  const double ax = std::fabs(x);
  const double log_sech2 = 2.0 * (std::numbers::ln2 - ax - std::log1p(std::exp(-2.0 * ax)));
  return std::log(0.5 * (r.hi - r.lo)) + log_sech2;
}

GaussianPolicy::GaussianPolicy(const std::vector<int>& hidden, StateScaling scaling,
                               StrategyMask mask, double initial_log_std, int inputs)
    : actor_(inputs, hidden, kActionSize),
      log_std_(Eigen::Vector3d::Constant(initial_log_std)),
      scaling_(scaling),
      mask_(mask) {
  if (!(scaling.schedule_deviation > 0.0) || !(scaling.weighted_headway_deviation > 0.0) ||
      !(scaling.dwell > 0.0)) {
    throw Error("state scaling must be positive");
  }
}

void GaussianPolicy::initialize(Rng& rng) {
  actor_.initialize_orthogonal(rng, std::numbers::sqrt2, 0.01);
}

State GaussianPolicy::normalize(double schedule_deviation, double weighted_headway_deviation,
                                double dwell) const {
  return {schedule_deviation / scaling_.schedule_deviation,
          weighted_headway_deviation / scaling_.weighted_headway_deviation, dwell / scaling_.dwell};
}

ActiveForces GaussianPolicy::active(const SegmentRanges& ranges) const {
  const auto r = action_ranges(ranges);
  ActiveForces a{};
  for (int d = 0; d < kActionSize; ++d) a[d] = mask_on(mask_, d) && r[d].lo < r[d].hi;
  return a;
}

Forces GaussianPolicy::to_forces(const Action& x, const SegmentRanges& ranges) const {
  const auto r = action_ranges(ranges);
  double u[kActionSize];
  for (int d = 0; d < kActionSize; ++d) {
    if (!mask_on(mask_, d)) {
      u[d] = 0.0;  // switched off (model.md §2.5)
    } else if (!(r[d].lo < r[d].hi)) {
      u[d] = r[d].lo;  // a single feasible value
    } else {
      u[d] = squash(x(d), r[d]);
    }
  }
  return {u[0], u[1], u[2]};
}

double GaussianPolicy::log_prob_x(const Action& x, const Action& mean, const ActiveForces& active) const {
  double lp = 0.0;
  for (int d = 0; d < kActionSize; ++d) {
    if (!active[d]) continue;
    const double z = (x(d) - mean(d)) * std::exp(-log_std_(d));
    lp += -0.5 * z * z - log_std_(d) - kHalfLog2Pi;
  }
  return lp;
}

double GaussianPolicy::log_prob_forces(const Action& x, const Action& mean,
                                       const SegmentRanges& ranges) const {
  const ActiveForces act = active(ranges);
  const auto r = action_ranges(ranges);
  double lp = log_prob_x(x, mean, act);
  for (int d = 0; d < kActionSize; ++d)
    if (act[d]) lp -= squash_log_jacobian(x(d), r[d]);
  return lp;
}

double GaussianPolicy::entropy_x(const ActiveForces& active) const {
  double h = 0.0;
  for (int d = 0; d < kActionSize; ++d)
    if (active[d]) h += log_std_(d) + 0.5 + kHalfLog2Pi;
  return h;
}

Action GaussianPolicy::mean(const State& s, Mlp::Workspace& ws) const {
  Action mu;
  actor_.forward_one(s.data(), mu.data(), ws);
  return mu;
}

Action GaussianPolicy::mean(const double* observation, Mlp::Workspace& ws) const {
  Action mu;
  actor_.forward_one(observation, mu.data(), ws);
  return mu;
}

Forces GaussianPolicy::mean_forces(const State& s, const SegmentRanges& ranges, Mlp::Workspace& ws) const {
  return to_forces(mean(s, ws), ranges);
}

GaussianPolicy::Sample GaussianPolicy::sample(const State& s, const SegmentRanges& ranges, Rng& rng,
                                              Mlp::Workspace& ws) const {
  Sample out;
  const Action mu = mean(s, ws);
  for (int d = 0; d < kActionSize; ++d) out.x(d) = mu(d) + std::exp(log_std_(d)) * rng.normal();
  out.forces = to_forces(out.x, ranges);
  out.active = active(ranges);
  return out;
}

GaussianPolicy::Sample GaussianPolicy::sample(const double* observation, const SegmentRanges& ranges, Rng& rng,
                                              Mlp::Workspace& ws) const {
  Sample out;
  const Action mu = mean(observation, ws);
  for (int d = 0; d < kActionSize; ++d) out.x(d) = mu(d) + std::exp(log_std_(d)) * rng.normal();
  out.forces = to_forces(out.x, ranges);
  out.active = active(ranges);
  return out;
}

void observe(const GaussianPolicy& policy, const LearnSettings& learning, const DecisionContext& c,
             const Forces* mpc, double* out) {
  if (learning.observation == Observation::Paper) {
    const State s = policy.normalize(c);
    out[0] = s(0);
    out[1] = s(1);
    out[2] = s(2);
    if (learning.residual) observe_mpc(*mpc, c.schedule->scenario().headway, out + kStateSize);
  } else {
    observe_extended(c, learning.residual ? mpc : nullptr, out);
  }
}

Forces policy_forces(const GaussianPolicy& policy, const LearnSettings& learning, const Action& x,
                     const Forces& mpc, const SegmentRanges& ranges, double rho) {
  if (!learning.residual) return policy.to_forces(x, ranges);
  return residual_forces(x.data(), mpc, ranges, policy.strategies(), learning.residual_scale,
                         residual_gate(learning, rho));
}

// ---------------------------------------------------------------------------------------
// Model file

namespace {

using Json = nlohmann::ordered_json;

Json network_json(const Mlp& net) {
  Json j;
  j["sizes"] = net.sizes();
  j["activation"] = "tanh";
  Json layers = Json::array();
  for (int l = 0; l < net.layers(); ++l) {
    const auto w = net.weight(l);
    Json rows = Json::array();
    for (Eigen::Index r = 0; r < w.rows(); ++r) {
      std::vector<double> row(static_cast<size_t>(w.cols()));
      for (Eigen::Index c = 0; c < w.cols(); ++c) row[static_cast<size_t>(c)] = w(r, c);
      rows.push_back(row);
    }
    const auto b = net.bias(l);
    layers.push_back({{"weight", rows}, {"bias", std::vector<double>(b.data(), b.data() + b.size())}});
  }
  j["layers"] = layers;
  return j;
}

Eigen::VectorXd all_parameters(const PolicyModel& m) {
  const Mlp& a = m.policy.actor();
  Eigen::VectorXd v(a.parameter_count() + kActionSize + m.critic.parameter_count());
  v << a.parameters(), m.policy.log_std(), m.critic.parameters();
  return v;
}

// Typed access with messages that name the file and the key.
struct Reader {
  const std::string& source;

  [[noreturn]] void fail(const std::string& what) const { throw Error(source + ": " + what); }

  const Json& at(const Json& j, const std::string& key, const std::string& path) const {
    if (!j.is_object()) fail(path + " is not an object");
    auto it = j.find(key);
    if (it == j.end()) fail("missing key '" + (path.empty() ? key : path + "." + key) + "'");
    return *it;
  }
  double number(const Json& v, const std::string& path) const {
    if (!v.is_number()) fail("'" + path + "' must be a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail("'" + path + "' is not finite");
    return x;
  }
  int64_t integer(const Json& v, const std::string& path) const {
    if (!v.is_number_integer()) fail("'" + path + "' must be a whole number");
    return v.get<int64_t>();
  }
  std::string string(const Json& v, const std::string& path) const {
    if (!v.is_string()) fail("'" + path + "' must be a string");
    return v.get<std::string>();
  }
  std::vector<double> numbers(const Json& v, const std::string& path, size_t expected) const {
    if (!v.is_array()) fail("'" + path + "' must be an array of numbers");
    if (v.size() != expected) {
      fail("'" + path + "' has " + std::to_string(v.size()) + " values, expected " +
           std::to_string(expected) + " (wrong network size)");
    }
    std::vector<double> out;
    out.reserve(expected);
    for (size_t i = 0; i < v.size(); ++i) out.push_back(number(v[i], path + "[" + std::to_string(i) + "]"));
    return out;
  }

  Mlp network(const Json& j, const std::string& name, int inputs, int outputs) const {
    const Json& sizes_json = at(j, "sizes", name);
    if (!sizes_json.is_array() || sizes_json.size() < 2) fail("'" + name + ".sizes' must list at least two layer sizes");
    std::vector<int> sizes;
    for (size_t i = 0; i < sizes_json.size(); ++i) {
      const int64_t s = integer(sizes_json[i], name + ".sizes[" + std::to_string(i) + "]");
      if (s < 1 || s > 4096) fail("'" + name + ".sizes' has an invalid layer size " + std::to_string(s));
      sizes.push_back(static_cast<int>(s));
    }
    // A network this tool could have written: refuse a file that would allocate gigabytes.
    if (sizes.size() > 17) fail("'" + name + ".sizes' has " + std::to_string(sizes.size()) + " layers (at most 17)");
    long long parameters = 0;
    for (size_t l = 1; l < sizes.size(); ++l) parameters += (sizes[l - 1] + 1LL) * sizes[l];
    if (parameters > 1000000)
      fail("'" + name + ".sizes' makes " + std::to_string(parameters) + " parameters (at most 1000000)");
    if (sizes.front() != inputs || sizes.back() != outputs) {
      fail("'" + name + ".sizes' must start with " + std::to_string(inputs) + " inputs and end with " +
           std::to_string(outputs) + " outputs (wrong network size)");
    }
    if (string(at(j, "activation", name), name + ".activation") != "tanh") {
      fail("'" + name + ".activation' must be \"tanh\"");
    }
    Mlp net(sizes);
    const Json& layers = at(j, "layers", name);
    if (!layers.is_array() || layers.size() != static_cast<size_t>(net.layers())) {
      fail("'" + name + ".layers' must hold " + std::to_string(net.layers()) +
           " layers to match its sizes (wrong network size)");
    }
    for (int l = 0; l < net.layers(); ++l) {
      const std::string p = name + ".layers[" + std::to_string(l) + "]";
      const Json& layer = layers[static_cast<size_t>(l)];
      const Json& w = at(layer, "weight", p);
      auto weight = net.weight(l);
      if (!w.is_array() || w.size() != static_cast<size_t>(weight.rows())) {
        fail("'" + p + ".weight' must have " + std::to_string(weight.rows()) + " rows (wrong network size)");
      }
      for (Eigen::Index r = 0; r < weight.rows(); ++r) {
        const auto row = numbers(w[static_cast<size_t>(r)], p + ".weight[" + std::to_string(r) + "]",
                                 static_cast<size_t>(weight.cols()));
        for (Eigen::Index c = 0; c < weight.cols(); ++c) weight(r, c) = row[static_cast<size_t>(c)];
      }
      const auto b = numbers(at(layer, "bias", p), p + ".bias", static_cast<size_t>(net.bias(l).size()));
      for (size_t i = 0; i < b.size(); ++i) net.bias(l)(static_cast<Eigen::Index>(i)) = b[i];
    }
    return net;
  }
};

}  // namespace

std::string format_model(const PolicyModel& m) {
  Json j;
  j["format"] = "debunch-model";
  j["version"] = kModelFormatVersion;
  j["downstream"] = m.downstream;
  Json strategies = Json::array();
  for (int d = 0; d < kActionSize; ++d)
    if (mask_on(m.policy.strategies(), d)) strategies.push_back(kForceNames[d]);
  j["strategies"] = strategies;
  const StateScaling& sc = m.policy.scaling();
  j["state_scaling"] = {{"schedule_deviation", sc.schedule_deviation},
                        {"weighted_headway_deviation", sc.weighted_headway_deviation},
                        {"dwell", sc.dwell}};
  j["squash"] = "tanh";
  if (m.learning.observation != Observation::Paper) j["observation"] = observation_name(m.learning.observation);
  if (m.learning.residual) {
    j["residual"] = {{"base", "mpc"}, {"scale", m.learning.residual_scale}, {"horizon", m.learning.mpc_horizon}};
    if (m.learning.residual_gate != ResidualGate::None) {  // absent: no gate (older models)
      j["residual"]["gate"] = residual_gate_name(m.learning.residual_gate);
      j["residual"]["gate_threshold"] = m.learning.residual_gate_threshold;
    }
  }
  j["actor"] = network_json(m.policy.actor());
  const auto& ls = m.policy.log_std();
  j["log_std"] = std::vector<double>(ls.data(), ls.data() + ls.size());
  j["critic"] = network_json(m.critic);
  j["scenario"] = {{"name", m.scenario_name}, {"hash", m.scenario_hash}};
  j["seed"] = m.seed;
  j["episodes"] = m.episodes;
  j["hyperparameters"] = Json::parse(m.hyperparameters.empty() ? std::string("{}") : m.hyperparameters);
  j["checksum"] = fingerprint(all_parameters(m));
  // One top-level key per line, each value compact: readable, and a network's weights do
  // not take one line per number.
  std::string out = "{\n";
  bool first = true;
  for (const auto& [key, value] : j.items()) {
    out += first ? " " : ",\n ";
    out += Json(key).dump() + ": " + value.dump();
    first = false;
  }
  return out + "\n}\n";
}

PolicyModel parse_model(std::string_view text, const std::string& source) {
  const Reader rd{source};
  if (text.find_first_not_of(" \t\r\n") == std::string_view::npos) rd.fail("empty model file");
  Json j = parse_json_strict(text, source, "model file");
  if (!j.is_object()) rd.fail("not a debunch model file (expected a JSON object)");
  if (!j.contains("format") || !j["format"].is_string() || j["format"].get<std::string>() != "debunch-model") {
    rd.fail("not a debunch model file (\"format\" is not \"debunch-model\")");
  }
  const int64_t version = rd.integer(rd.at(j, "version", ""), "version");
  if (version != kModelFormatVersion) {
    rd.fail("model format version " + std::to_string(version) + " is not supported (this build reads version " +
            std::to_string(kModelFormatVersion) + ")");
  }

  PolicyModel m;
  const int64_t k = rd.integer(rd.at(j, "downstream", ""), "downstream");
  if (k < 1 || k > 1000) rd.fail("'downstream' must be at least 1");
  m.downstream = static_cast<int>(k);

  const Json& st = rd.at(j, "strategies", "");
  if (!st.is_array()) rd.fail("'strategies' must be an array of names");
  std::string list;
  for (size_t i = 0; i < st.size(); ++i) {
    if (i) list += ',';
    list += rd.string(st[i], "strategies[" + std::to_string(i) + "]");
  }
  const StrategyMask mask = parse_strategies(list, source + ": 'strategies'");

  const Json& sc = rd.at(j, "state_scaling", "");
  StateScaling scaling;
  scaling.schedule_deviation = rd.number(rd.at(sc, "schedule_deviation", "state_scaling"), "state_scaling.schedule_deviation");
  scaling.weighted_headway_deviation = rd.number(rd.at(sc, "weighted_headway_deviation", "state_scaling"),
                                                 "state_scaling.weighted_headway_deviation");
  scaling.dwell = rd.number(rd.at(sc, "dwell", "state_scaling"), "state_scaling.dwell");
  if (!(scaling.schedule_deviation > 0) || !(scaling.weighted_headway_deviation > 0) || !(scaling.dwell > 0)) {
    rd.fail("'state_scaling' values must be positive");
  }
  if (rd.string(rd.at(j, "squash", ""), "squash") != "tanh") rd.fail("'squash' must be \"tanh\"");

  // The optional keys beyond the paper; absent in the paper's models.
  if (auto it = j.find("observation"); it != j.end())
    m.learning.observation = parse_observation(rd.string(*it, "observation"), source + ": 'observation'");
  if (auto it = j.find("residual"); it != j.end()) {
    const Json& r = *it;
    if (rd.string(rd.at(r, "base", "residual"), "residual.base") != "mpc") rd.fail("'residual.base' must be \"mpc\"");
    m.learning.residual = true;
    m.learning.residual_scale = rd.number(rd.at(r, "scale", "residual"), "residual.scale");
    if (!(m.learning.residual_scale > 0 && m.learning.residual_scale <= 1)) rd.fail("'residual.scale' must be in (0, 1]");
    const int64_t n = rd.integer(rd.at(r, "horizon", "residual"), "residual.horizon");
    if (n < 1 || n > 100) rd.fail("'residual.horizon' must be in 1 ... 100");
    m.learning.mpc_horizon = static_cast<int>(n);
    if (auto g = r.find("gate"); g != r.end()) {
      m.learning.residual_gate = parse_residual_gate(rd.string(*g, "residual.gate"), source + ": 'residual.gate'");
      if (m.learning.residual_gate != ResidualGate::None) {
        m.learning.residual_gate_threshold =
            rd.number(rd.at(r, "gate_threshold", "residual"), "residual.gate_threshold");
        check_residual_gate_threshold(m.learning.residual_gate_threshold, source + ": 'residual.gate_threshold'");
      }
    }
  }
  const int inputs = observation_size(m.learning);
  Mlp actor = rd.network(rd.at(j, "actor", ""), "actor", inputs, kActionSize);
  const auto ls = rd.numbers(rd.at(j, "log_std", ""), "log_std", kActionSize);
  std::vector<int> hidden(actor.sizes().begin() + 1, actor.sizes().end() - 1);
  m.policy = GaussianPolicy(hidden, scaling, mask);
  m.policy.actor() = std::move(actor);
  for (int d = 0; d < kActionSize; ++d) m.policy.log_std()(d) = ls[static_cast<size_t>(d)];
  m.critic = rd.network(rd.at(j, "critic", ""), "critic", inputs, 1);

  const Json& scen = rd.at(j, "scenario", "");
  m.scenario_name = rd.string(rd.at(scen, "name", "scenario"), "scenario.name");
  m.scenario_hash = rd.string(rd.at(scen, "hash", "scenario"), "scenario.hash");
  const Json& seed = rd.at(j, "seed", "");
  if (!seed.is_number_unsigned() && !(seed.is_number_integer() && seed.get<int64_t>() >= 0)) {
    rd.fail("'seed' must be a non-negative whole number");
  }
  m.seed = seed.get<uint64_t>();
  m.episodes = rd.integer(rd.at(j, "episodes", ""), "episodes");
  const Json& hp = rd.at(j, "hyperparameters", "");
  if (!hp.is_object()) rd.fail("'hyperparameters' must be an object");
  m.hyperparameters = hp.dump();

  const std::string checksum = rd.string(rd.at(j, "checksum", ""), "checksum");
  const std::string actual = fingerprint(all_parameters(m));
  if (checksum != actual) {
    rd.fail("checksum mismatch (file says " + checksum + ", parameters give " + actual +
            "): the file is corrupted or was edited");
  }
  return m;
}

PolicyModel load_model(const std::filesystem::path& path) {
  return parse_model(read_file(path), path.string());
}

void save_model(const std::filesystem::path& path, const PolicyModel& model) {
  write_file_atomic(path, format_model(model));
}

}  // namespace debunch
