// Scenario files (model.md §5): TOML text -> Scenario, with errors that name the file, the key
// and the reason. Cross-field rules live in validate() (scenario.cpp).
#include "debunch/scenario/scenario_io.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <initializer_list>
#include <tuple>
#include <utility>

#include <toml++/toml.h>

#include "scenario/builtin_scenarios.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "scenario/scenario_edit.hpp"

namespace debunch {

namespace fs = std::filesystem;

namespace {

const char* type_name(toml::node_type t) {
  switch (t) {
    case toml::node_type::table: return "table";
    case toml::node_type::array: return "array";
    case toml::node_type::string: return "string";
    case toml::node_type::integer: return "integer";
    case toml::node_type::floating_point: return "float";
    case toml::node_type::boolean: return "boolean";
    case toml::node_type::date: return "date";
    case toml::node_type::time: return "time";
    case toml::node_type::date_time: return "date-time";
    default: return "nothing";
  }
}

std::string join(std::initializer_list<std::string_view> names) {
  std::string out;
  for (std::string_view n : names) out += (out.empty() ? "" : ", ") + std::string(n);
  return out;
}

// Reads typed values; every failure names the key (with its table) and the line.
class Reader {
 public:
  explicit Reader(const std::string& source) : source_(source) {}

  [[noreturn]] void fail(const std::string& key, const std::string& reason,
                         const toml::source_region* at = nullptr) const {
    std::string where;
    if (at && at->begin.line > 0) where = " (line " + std::to_string(at->begin.line) + ")";
    throw Error(source_ + ": " + key + ": " + reason + where);
  }
  [[noreturn]] void wrong_type(const std::string& key, const char* expected, const toml::node& n) const {
    fail(key, std::string("expected ") + expected + ", got " + type_name(n.type()), &n.source());
  }

  // Unknown keys and tables are errors (model.md §5). `label` is "" for the root, else "[t]".
  void check_keys(const toml::table& t, const std::string& label, const std::string& prefix,
                  std::initializer_list<std::string_view> keys,
                  std::initializer_list<std::string_view> tables = {}) const {
    for (auto&& [k, v] : t) {
      const std::string_view name = k.str();
      const bool is_key = std::find(keys.begin(), keys.end(), name) != keys.end();
      const bool is_table = std::find(tables.begin(), tables.end(), name) != tables.end();
      if (is_key || is_table) continue;
      if (v.is_table()) {
        std::string expect = tables.size() ? "; tables here: " + join(tables) : "; no tables here";
        fail("[" + prefix + std::string(name) + "]", "unknown table" + expect, &k.source());
      }
      const std::string key = label.empty() ? std::string(name) : label + "." + std::string(name);
      fail(key, keys.size() ? "unknown key; keys here: " + join(keys) : "unknown key; only tables here: " + join(tables),
           &k.source());
    }
  }

  // An optional subtable; present but not a table is a type error.
  const toml::table* table(const toml::table& parent, std::string_view name, const std::string& label) const {
    const toml::node* n = parent.get(name);
    if (!n) return nullptr;
    if (!n->is_table()) wrong_type(label, "a table", *n);
    return n->as_table();
  }

  // Real numbers: integers and floats alike (model.md §5). Range checks happen in validate().
  double real(const toml::node& n, const std::string& key) const {
    if (auto i = n.as_integer()) return static_cast<double>(i->get());
    if (auto f = n.as_floating_point()) return f->get();
    wrong_type(key, "a number", n);
  }
  // Counts: whole numbers, written as `2` or `2.0` but never `2.5` (model.md §5).
  int count(const toml::node& n, const std::string& key) const {
    double v = 0;
    if (auto i = n.as_integer()) {
      const int64_t x = i->get();
      if (x < INT_MIN || x > INT_MAX) fail(key, "out of range, got " + std::to_string(x), &n.source());
      return static_cast<int>(x);
    }
    if (auto f = n.as_floating_point()) v = f->get();
    else wrong_type(key, "a whole number", n);
    if (!std::isfinite(v) || v != std::trunc(v))
      fail(key, "must be a whole number, got " + format_double(v), &n.source());
    if (v < INT_MIN || v > INT_MAX) fail(key, "out of range, got " + format_double(v), &n.source());
    return static_cast<int>(v);
  }
  std::string string(const toml::node& n, const std::string& key) const {
    if (auto s = n.as_string()) return s->get();
    wrong_type(key, "a string", n);
  }

  void opt_real(const toml::table& t, std::string_view name, const std::string& label, double& out) const {
    if (const toml::node* n = t.get(name)) out = real(*n, label + "." + std::string(name));
  }
  void opt_count(const toml::table& t, std::string_view name, const std::string& label, int& out) const {
    if (const toml::node* n = t.get(name)) out = count(*n, label + "." + std::string(name));
  }
  const toml::node& required(const toml::table& t, std::string_view name, const std::string& label) const {
    const toml::node* n = t.get(name);
    if (!n) fail(label + "." + std::string(name), "missing (required)");
    return *n;
  }

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

// [stations]: each field is an array of N values or one scalar for every station (model.md §5).
class StationFields {
 public:
  StationFields(const Reader& rd, const toml::table& t) : rd_(rd), t_(t) {}

  // The number of stations, from the arrays, which must agree.
  size_t count(std::initializer_list<std::string_view> fields) const {
    const toml::array* ref = nullptr;
    std::string_view ref_name;
    for (std::string_view f : fields) {
      const toml::node* n = t_.get(f);
      if (!n || !n->is_array()) continue;
      const toml::array* a = n->as_array();
      if (!ref) {
        ref = a;
        ref_name = f;
      } else if (a->size() != ref->size()) {
        rd_.fail(key(f), "has " + std::to_string(a->size()) + " entries but " + std::string(ref_name) +
                             " has " + std::to_string(ref->size()) + " (one per station)",
                 &n->source());
      }
    }
    if (!ref)
      rd_.fail("[stations]", "give at least one field (e.g. run_time) as an array; its length is the "
                             "number of stations");
    return ref->size();
  }

  // Element j of a field (or the scalar), or nullptr when the field is absent.
  const toml::node* at(std::string_view f, size_t j, std::string& k) const {
    const toml::node* n = t_.get(f);
    if (!n) return nullptr;
    if (const toml::array* a = n->as_array()) {
      k = key(f) + "[" + std::to_string(j) + "]";
      return a->get(j);
    }
    k = key(f);
    return n;
  }
  void real(std::string_view f, size_t j, double& out) const {
    std::string k;
    if (const toml::node* n = at(f, j, k)) {
      if (!n->is_number()) rd_.wrong_type(k, t_.get(f)->is_array() ? "a number" : "a number or an array of numbers", *n);
      out = rd_.real(*n, k);
    }
  }
  void whole(std::string_view f, size_t j, int& out) const {
    std::string k;
    if (const toml::node* n = at(f, j, k)) out = rd_.count(*n, k);
  }
  // timepoint (model.md §2.4, §5): an array of N booleans, or the scalar false; never at
  // the terminal, whose rule is [service].terminal.
  void timepoint(size_t j, bool& out) const {
    std::string k;
    const toml::node* n = at("timepoint", j, k);
    if (!n) return;
    const bool array = t_.get("timepoint")->is_array();
    if (!n->is_boolean()) rd_.wrong_type(k, array ? "a boolean" : "false or an array of booleans", *n);
    out = n->as_boolean()->get();
    if (out && !array)
      rd_.fail(k, "a scalar true would make the terminal a timepoint; give an array of booleans (one per "
                  "station, the first false)", &n->source());
    if (out && j == 0)
      rd_.fail(k, "station 0 is the terminal, whose rule is [service].terminal; it cannot be a timepoint",
               &n->source());
  }
  static std::string key(std::string_view f) { return "[stations]." + std::string(f); }

 private:
  const Reader& rd_;
  const toml::table& t_;
};

// Eq. 15-16: q_j = sum_k c_{j,k}, c_{j,k} = sum_n (V/C)_n / (V/C)_major (the first phase).
double volume_from_vc(const Reader& rd, const toml::node& station, const std::string& key) {
  const toml::array* list = station.as_array();
  if (!list) rd.wrong_type(key, "an array of intersections (arrays of V/C ratios)", station);
  // A flat list of numbers is one intersection.
  const bool single = !list->empty() && list->get(0)->is_number();
  double q = 0.0;
  for (size_t k = 0; k < (single ? 1 : list->size()); ++k) {
    const std::string ik = single ? key : key + "[" + std::to_string(k) + "]";
    const toml::array* phases = single ? list : list->get(k)->as_array();
    if (!phases) rd.wrong_type(ik, "an array of V/C ratios", *list->get(k));
    if (phases->empty()) rd.fail(ik, "an intersection needs at least its major-street V/C ratio");
    double sum = 0.0, major = 0.0;
    for (size_t p = 0; p < phases->size(); ++p) {
      const std::string pk = ik + "[" + std::to_string(p) + "]";
      const double vc = rd.real(*phases->get(p), pk);
      if (!std::isfinite(vc) || vc < 0)
        rd.fail(pk, "a V/C ratio must be finite and >= 0, got " + format_double(vc));
      if (p == 0) major = vc;
      sum += vc;
    }
    if (!(major > 0)) rd.fail(ik + "[0]", "the major-street V/C ratio must be > 0, got " + format_double(major));
    q += sum / major;
  }
  return q;
}

void read_service(const Reader& rd, const toml::table& root, Scenario& s) {
  const toml::table* t = rd.table(root, "service", "[service]");
  if (!t) rd.fail("[service]", "missing table (required: buses, headway)");
  const std::string L = "[service]";
  rd.check_keys(*t, L, "service.", {"buses", "headway", "loops", "terminal"});
  s.buses = rd.count(rd.required(*t, "buses", L), L + ".buses");
  s.headway = rd.real(rd.required(*t, "headway", L), L + ".headway");
  s.loops = 2;  // model.md §5 default
  rd.opt_count(*t, "loops", L, s.loops);
  if (const toml::node* n = t->get("terminal")) {
    const std::string v = rd.string(*n, L + ".terminal");
    if (v == "schedule") s.terminal = TerminalRule::Schedule;
    else if (v == "layover") s.terminal = TerminalRule::Layover;
    else rd.fail(L + ".terminal", "must be \"schedule\" or \"layover\", got \"" + v + "\"", &n->source());
  }
}

// The optional stop labels of [stations] (model.md §10): arrays only, one entry per station (the
// lengths were checked with the other fields); names and ids are strings, coordinates
// finite degrees in range.
void read_labels(const Reader& rd, const toml::table& t, StationLabels& out) {
  auto array = [&](std::string_view f) -> const toml::array* {
    const toml::node* n = t.get(f);
    if (!n) return nullptr;
    if (!n->is_array()) rd.wrong_type(StationFields::key(f), "an array (one entry per station)", *n);
    return n->as_array();
  };
  for (const auto& [f, dst] : {std::pair{std::string_view("id"), &out.id}, {std::string_view("name"), &out.name}})
    if (const toml::array* a = array(f))
      for (size_t j = 0; j < a->size(); ++j)
        dst->push_back(rd.string(*a->get(j), StationFields::key(f) + "[" + std::to_string(j) + "]"));
  for (const auto& [f, dst, limit] : {std::tuple{std::string_view("lat"), &out.lat, 90.0},
                                      {std::string_view("lon"), &out.lon, 180.0}}) {
    const toml::array* a = array(f);
    if (!a) continue;
    for (size_t j = 0; j < a->size(); ++j) {
      const std::string k = StationFields::key(f) + "[" + std::to_string(j) + "]";
      const double v = rd.real(*a->get(j), k);
      if (!std::isfinite(v) || std::fabs(v) > limit)
        rd.fail(k, "must be a finite number of degrees in [-" + format_double(limit) + ", " + format_double(limit) +
                       "], got " + format_double(v), &a->get(j)->source());
      dst->push_back(v);
    }
  }
  if (out.lat.empty() != out.lon.empty())
    rd.fail(out.lat.empty() ? "[stations].lat" : "[stations].lon", "give lat and lon together, or neither");
}

void read_stations(const Reader& rd, const toml::table& root, Scenario& s) {
  const toml::table* t = rd.table(root, "stations", "[stations]");
  if (!t) rd.fail("[stations]", "missing table (required: run_time, demand_rate)");
  rd.check_keys(*t, "[stations]", "stations.",
                {"run_time", "demand_rate", "slack", "volume_cost", "volume_vc", "length", "speed_min",
                 "speed_max", "signals", "timepoint", "id", "name", "lat", "lon"});
  rd.required(*t, "run_time", "[stations]");
  // model.md §9: in passenger mode beta_j = lambda_j b; demand_rate is then refused.
  const toml::node* riders = root.get("passengers");
  if (!riders) rd.required(*t, "demand_rate", "[stations]");
  if (const toml::node* dr = t->get("demand_rate"); dr && riders)
    rd.fail("[stations].demand_rate",
            "not used in passenger mode: the planned demand rate is [passengers].arrival_rate x "
            "board_time (model.md §9); remove it",
            &dr->source());
  const toml::node* vc = t->get("volume_vc");
  if (vc && t->get("volume_cost"))
    rd.fail("[stations].volume_vc", "give either volume_cost or volume_vc, not both", &vc->source());
  if (vc && !vc->is_array()) rd.wrong_type("[stations].volume_vc", "an array (one entry per station)", *vc);

  const StationFields f(rd, *t);
  const size_t n = f.count({"run_time", "demand_rate", "slack", "volume_cost", "volume_vc", "length",
                            "speed_min", "speed_max", "signals", "timepoint", "id", "name", "lat", "lon"});
  s.stations.assign(n, Station{});
  for (size_t j = 0; j < n; ++j) {
    Station& st = s.stations[j];
    f.real("run_time", j, st.run_time);
    f.real("demand_rate", j, st.demand_rate);
    f.real("slack", j, st.slack);
    f.real("volume_cost", j, st.volume_cost);
    if (vc) st.volume_cost = volume_from_vc(rd, *vc->as_array()->get(j), "[stations].volume_vc[" + std::to_string(j) + "]");
    st.length = 4.0 * st.run_time;  // model.md §2.5 default
    f.real("length", j, st.length);
    f.real("speed_min", j, st.speed_min);
    f.real("speed_max", j, st.speed_max);
    f.whole("signals", j, st.signals);
    f.timepoint(j, st.timepoint);
  }
  read_labels(rd, *t, s.labels);
}

// [source] (model.md §10): provenance of an imported line, string values only.
void read_source(const Reader& rd, const toml::table& root, Scenario& s) {
  const toml::table* t = rd.table(root, "source", "[source]");
  if (!t) return;
  for (auto&& [k, v] : *t) {
    const std::string key = "[source]." + std::string(k.str());
    if (v.is_table()) rd.fail(key, "unknown table; [source] holds string values only", &k.source());
    s.provenance.push_back({std::string(k.str()), rd.string(v, key)});
  }
}

void read_disturbance(const Reader& rd, const toml::table& root, Scenario& s, const fs::path& base_dir) {
  const toml::table* t = rd.table(root, "disturbance", "[disturbance]");
  if (!t) return;
  rd.check_keys(*t, "[disturbance]", "disturbance.", {}, {"delay", "demand"});

  if (const toml::table* d = rd.table(*t, "delay", "[disturbance.delay]")) {
    const std::string L = "[disturbance.delay]";
    rd.check_keys(*d, L, "disturbance.delay.", {"distribution", "mean", "std", "min", "max", "volume_shift", "correlation", "file"});
    DelayModel& m = s.delay;
    if (const toml::node* n = d->get("distribution")) {
      const std::string v = rd.string(*n, L + ".distribution");
      if (v == "truncated_normal") m.distribution = DelayDistribution::TruncatedNormal;
      else if (v == "uniform") m.distribution = DelayDistribution::Uniform;
      else if (v == "none") m.distribution = DelayDistribution::None;
      else if (v == "empirical") m.distribution = DelayDistribution::Empirical;
      else
        rd.fail(L + ".distribution",
                "must be \"truncated_normal\", \"uniform\", \"none\" or \"empirical\", got \"" + v + "\"", &n->source());
    }
    rd.opt_real(*d, "mean", L, m.mean);
    rd.opt_real(*d, "std", L, m.std);
    rd.opt_real(*d, "min", L, m.min);
    rd.opt_real(*d, "max", L, m.max);
    rd.opt_real(*d, "volume_shift", L, m.volume_shift);
    rd.opt_real(*d, "correlation", L, m.correlation);
    const toml::node* file = d->get("file");
    if (file) m.file = rd.string(*file, L + ".file");
    if (m.distribution == DelayDistribution::Empirical) {
      if (!file) rd.fail(L + ".file", "required when distribution = \"empirical\"");
      const fs::path path = fs::path(m.file).is_absolute() ? fs::path(m.file) : base_dir / m.file;
      try {
        m.samples = load_empirical_delays(path, s.station_count());
      } catch (const Error& e) {
        rd.fail(L + ".file", e.what());
      }
    } else if (file) {
      rd.fail(L + ".file", "only used with distribution = \"empirical\"", &file->source());
    }
  }

  if (const toml::table* d = rd.table(*t, "demand", "[disturbance.demand]")) {
    const std::string L = "[disturbance.demand]";
    rd.check_keys(*d, L, "disturbance.demand.", {"distribution", "min", "max"});
    if (const toml::node* n = d->get("distribution")) {
      const std::string v = rd.string(*n, L + ".distribution");
      if (v == "uniform") s.demand.distribution = DemandDistribution::Uniform;
      else if (v == "none") s.demand.distribution = DemandDistribution::None;
      else rd.fail(L + ".distribution", "must be \"uniform\" or \"none\", got \"" + v + "\"", &n->source());
    }
    rd.opt_real(*d, "min", L, s.demand.min);
    rd.opt_real(*d, "max", L, s.demand.max);
  }
}

// [passengers] (model.md §9): per-station arrays (or one scalar for every station) and the
// door times. Cross-field rules live in validate().
void read_passengers(const Reader& rd, const toml::table& root, Scenario& s) {
  const toml::table* t = rd.table(root, "passengers", "[passengers]");
  if (!t) return;
  const std::string L = "[passengers]";
  rd.check_keys(*t, L, "passengers.",
                {"arrival_rate", "alight_share", "board_time", "alight_time", "dead_time", "doors", "capacity"});
  if (const toml::table* d = rd.table(root, "disturbance", "[disturbance]"); d && d->get("demand"))
    rd.fail("[disturbance.demand]", "not used in passenger mode: the demand noise is not drawn (model.md §9); remove it",
            &d->get("demand")->source());
  Passengers px;
  const size_t n = s.stations.size();
  const auto per_station = [&](std::string_view name, std::vector<double>& out) {
    const std::string key = L + "." + std::string(name);
    const toml::node& node = rd.required(*t, name, L);
    out.assign(n, 0.0);
    if (const toml::array* a = node.as_array()) {
      if (a->size() != n)
        rd.fail(key, "has " + std::to_string(a->size()) + " entries, the line has " + std::to_string(n) +
                         " stations (one per station)",
                &node.source());
      for (size_t j = 0; j < n; ++j) out[j] = rd.real(*a->get(j), key + "[" + std::to_string(j) + "]");
    } else {
      if (!node.is_number()) rd.wrong_type(key, "a number or an array of numbers", node);
      std::fill(out.begin(), out.end(), rd.real(node, key));
    }
  };
  per_station("arrival_rate", px.arrival_rate);
  per_station("alight_share", px.alight_share);
  rd.opt_real(*t, "board_time", L, px.board_time);
  rd.opt_real(*t, "alight_time", L, px.alight_time);
  rd.opt_real(*t, "dead_time", L, px.dead_time);
  rd.opt_count(*t, "capacity", L, px.capacity);
  if (const toml::node* node = t->get("doors")) {
    const std::string v = rd.string(*node, L + ".doors");
    if (v == "parallel") px.doors = DoorRule::Parallel;
    else if (v == "serial") px.doors = DoorRule::Serial;
    else rd.fail(L + ".doors", "must be \"parallel\" or \"serial\", got \"" + v + "\"", &node->source());
  }
  // model.md §9: beta_j = lambda_j b, and no demand noise.
  for (size_t j = 0; j < n; ++j) s.stations[j].demand_rate = px.arrival_rate[j] * px.board_time;
  s.demand.distribution = DemandDistribution::None;
  s.passengers = std::move(px);
}

void read_control_and_reward(const Reader& rd, const toml::table& root, Scenario& s) {
  if (const toml::table* c = rd.table(root, "control", "[control]")) {
    const std::string L = "[control]";
    rd.check_keys(*c, L, "control.", {"hold_max", "signal_max", "volume_saturation"});
    rd.opt_real(*c, "hold_max", L, s.control.hold_max);
    rd.opt_real(*c, "signal_max", L, s.control.signal_max);
    rd.opt_real(*c, "volume_saturation", L, s.control.volume_saturation);
  }
  if (const toml::table* r = rd.table(root, "reward", "[reward]")) {
    const std::string L = "[reward]";
    rd.check_keys(*r, L, "reward.", {"schedule", "headway", "hold", "signal", "cruise"});
    rd.opt_real(*r, "schedule", L, s.reward.schedule);
    rd.opt_real(*r, "headway", L, s.reward.headway);
    rd.opt_real(*r, "hold", L, s.reward.hold);
    rd.opt_real(*r, "signal", L, s.reward.signal);
    rd.opt_real(*r, "cruise", L, s.reward.cruise);
  }
}

// [signals] (docs/sumo.md): the fixed-time plan used when the scenario runs in SUMO.
// green and offset are one number for every segment or an array of one per station.
void read_signals(const Reader& rd, const toml::table& root, Scenario& s) {
  const toml::table* t = rd.table(root, "signals", "[signals]");
  if (!t) return;
  const std::string L = "[signals]";
  rd.check_keys(*t, L, "signals.",
                {"cycle", "yellow", "min_green", "green", "offset", "corridor_saturation",
                 "cross_saturation_min", "cross_saturation_max", "saturation_flow"});
  SignalPlan plan;
  rd.opt_real(*t, "cycle", L, plan.cycle);
  rd.opt_real(*t, "yellow", L, plan.yellow);
  rd.opt_real(*t, "min_green", L, plan.min_green);
  rd.opt_real(*t, "corridor_saturation", L, plan.corridor_saturation);
  rd.opt_real(*t, "cross_saturation_min", L, plan.cross_saturation_min);
  rd.opt_real(*t, "cross_saturation_max", L, plan.cross_saturation_max);
  rd.opt_real(*t, "saturation_flow", L, plan.saturation_flow);
  const size_t n = s.stations.size();
  const auto per_segment = [&](std::string_view name, double fallback, std::vector<double>& out) {
    const std::string key = L + "." + std::string(name);
    out.assign(n, fallback);
    const toml::node* node = t->get(name);
    if (!node) return;
    if (const toml::array* a = node->as_array()) {
      if (a->size() != n)
        rd.fail(key, "has " + std::to_string(a->size()) + " entries, the line has " + std::to_string(n) +
                         " stations (one per segment)", &node->source());
      for (size_t j = 0; j < n; ++j) out[j] = rd.real(*a->get(j), key + "[" + std::to_string(j) + "]");
    } else {
      if (!node->is_number()) rd.wrong_type(key, "a number or an array of numbers", *node);
      std::fill(out.begin(), out.end(), rd.real(*node, key));
    }
  };
  per_segment("green", 50.0, plan.green);
  per_segment("offset", 0.0, plan.offset);
  const auto check = [&](const char* name, double v, double lo, double hi, const std::string& what) {
    if (!std::isfinite(v) || v < lo || v > hi) rd.fail(L + "." + name, what + ", got " + format_double(v), t->get(name) ? &t->get(name)->source() : nullptr);
  };
  check("cycle", plan.cycle, 1e-9, 3600.0, "must be in (0, 3600] s");
  check("yellow", plan.yellow, 0.0, 60.0, "must be in [0, 60] s");
  check("min_green", plan.min_green, 0.0, 3600.0, "must be in [0, 3600] s");
  check("corridor_saturation", plan.corridor_saturation, 0.0, 1.0, "a V/C ratio in [0, 1]");
  check("cross_saturation_min", plan.cross_saturation_min, 0.0, 1.0, "a V/C ratio in [0, 1]");
  check("cross_saturation_max", plan.cross_saturation_max, plan.cross_saturation_min, 1.0,
        "a V/C ratio in [cross_saturation_min, 1]");
  check("saturation_flow", plan.saturation_flow, 1.0, 10000.0, "must be in [1, 10000] veh/h per lane");
  for (size_t j = 0; j < n; ++j) {
    const double g = plan.green[j], cross = plan.cycle - g - 2 * plan.yellow;
    if (!std::isfinite(g) || g < plan.min_green || cross < plan.min_green)
      rd.fail(L + ".green[" + std::to_string(j) + "]",
              "the corridor green and the cross street's (cycle - green - 2 yellow = " + format_double(cross) +
                  ") must each be at least min_green = " + format_double(plan.min_green) + " s, got green " +
                  format_double(g));
    if (!std::isfinite(plan.offset[j]))
      rd.fail(L + ".offset[" + std::to_string(j) + "]", "must be finite, got " + format_double(plan.offset[j]));
  }
  s.signal_plan = std::move(plan);
}

}  // namespace

Scenario parse_scenario(std::string_view toml_text, const std::string& source, const fs::path& base_dir,
                        const ScenarioLimits& limits, const std::vector<KeyEdit>& edits) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    const auto& at = e.source().begin;
    throw Error(source + ":" + std::to_string(at.line) + ":" + std::to_string(at.column) + ": " +
                std::string(e.description()));
  }
  detail::apply_edits(root, edits, source);
  const Reader rd(source);
  rd.check_keys(root, "", "", {"name", "description"}, {"service", "stations", "disturbance", "control", "reward", "passengers", "source", "signals"});

  Scenario s;
  s.source = source;
  // Decision: without `name`, the scenario is named after its file (or built-in) stem.
  const std::string builtin = "builtin:";
  s.name = source.rfind(builtin, 0) == 0 ? source.substr(builtin.size()) : fs::path(source).stem().string();
  if (const toml::node* n = root.get("name")) s.name = rd.string(*n, "name");
  if (const toml::node* n = root.get("description")) s.description = rd.string(*n, "description");

  read_service(rd, root, s);
  read_stations(rd, root, s);
  read_disturbance(rd, root, s, base_dir);
  read_control_and_reward(rd, root, s);
  read_passengers(rd, root, s);
  read_source(rd, root, s);
  read_signals(rd, root, s);
  validate(s, source, limits);
  return s;
}

std::vector<std::string> builtin_scenario_names() {
  std::vector<std::string> names;
  for (const BuiltinScenario& b : builtin_scenarios()) names.emplace_back(b.name);
  std::sort(names.begin(), names.end());
  return names;
}

Scenario load_scenario(const std::string& name_or_path, const ScenarioLimits& limits,
                       const std::vector<KeyEdit>& edits) {
  for (const BuiltinScenario& b : builtin_scenarios())
    if (name_or_path == b.name) return parse_scenario(b.toml, "builtin:" + name_or_path, {}, limits, edits);
  const fs::path path(name_or_path);
  std::error_code ec;
  if (!name_or_path.empty() && fs::exists(path, ec)) {
    const std::string text = read_file(path);
    return parse_scenario(text, name_or_path, path.parent_path(), limits, edits);
  }
  std::string names;
  for (const std::string& n : builtin_scenario_names()) names += (names.empty() ? "" : ", ") + n;
  throw Error("no built-in scenario and no file named \"" + name_or_path + "\"; built-in scenarios: " + names);
}

}  // namespace debunch
