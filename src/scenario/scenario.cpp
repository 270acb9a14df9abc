// Scenario fingerprint and the cross-field validation rules of model.md §2 and 5.
#include "debunch/scenario/scenario.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <string>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"

namespace debunch {

namespace {

// --- scenario_hash ---------------------------------------------------------------------

// A canonical "key=value" line per model field; numbers with %.17g so that every double
// is represented exactly (model.md §5: `1` and `1.0` are the same scenario).
class Canon {
 public:
  void num(const char* key, double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    line(key, buf);
  }
  void str(const char* key, const std::string& v) { line(key, v); }
  void line(const char* key, const std::string& v) {
    text_ += key;
    text_ += '=';
    text_ += v;
    text_ += '\n';
  }
  const std::string& text() const { return text_; }

 private:
  std::string text_;
};

const char* terminal_name(TerminalRule t) {
  return t == TerminalRule::Schedule ? "schedule" : "layover";
}
const char* delay_name(DelayDistribution d) {
  switch (d) {
    case DelayDistribution::TruncatedNormal: return "truncated_normal";
    case DelayDistribution::Uniform: return "uniform";
    case DelayDistribution::None: return "none";
    case DelayDistribution::Empirical: return "empirical";
  }
  return "?";
}

uint64_t fnv1a64(const std::string& text) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : text) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

// --- validate --------------------------------------------------------------------------

// Numbers in messages: exact for the offending value, rounded for derived ones.
std::string num(double x) { return format_double(x); }
std::string approx(double x, int digits = 10) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
}

class Checker {
 public:
  explicit Checker(const std::string& source) : source_(source) {}

  [[noreturn]] void fail(const std::string& key, const std::string& reason) const {
    throw Error(source_ + ": " + key + ": " + reason);
  }
  void finite(const std::string& key, double v) const {
    if (!std::isfinite(v)) fail(key, "must be a finite number, got " + num(v));
  }
  void positive(const std::string& key, double v) const {
    finite(key, v);
    if (!(v > 0)) fail(key, "must be > 0, got " + num(v));
  }
  void non_negative(const std::string& key, double v) const {
    finite(key, v);
    if (!(v >= 0)) fail(key, "must be >= 0, got " + num(v));
  }
  // |v| <= limit (the limits of scenario.hpp).
  void bounded(const std::string& key, double v, double limit, const char* unit = "s") const {
    finite(key, v);
    if (std::fabs(v) > limit) {
      std::string reason = "must be at most " + num(limit);
      if (*unit != '\0') reason.append(" ").append(unit);
      fail(key, reason + " in magnitude, got " + num(v));
    }
  }

 private:
  std::string source_;
};

std::string station_key(const char* field, size_t j) {
  return std::string("[stations].") + field + "[" + std::to_string(j) + "]";
}

// [passengers] (model.md §9): rates >= 0, shares in [0, 1], times >= 0, capacity >= 0, and
// beta_j = lambda_j b < 1 like demand_rate.
void validate_passengers(const Checker& chk, const Scenario& s) {
  const Passengers& px = *s.passengers;
  const std::string L = "[passengers].";
  const size_t n = s.stations.size();
  if (px.arrival_rate.size() != n || px.alight_share.size() != n)
    chk.fail("[passengers]", "arrival_rate and alight_share need one entry per station (" + std::to_string(n) + ")");
  for (const auto& [key, v] : {std::pair{"board_time", px.board_time}, {"alight_time", px.alight_time},
                               {"dead_time", px.dead_time}}) {
    chk.non_negative(L + key, v);
    chk.bounded(L + key, v, kMaxSeconds);
  }
  if (px.capacity < 0) chk.fail(L + "capacity", "must be >= 0 (0: unlimited), got " + std::to_string(px.capacity));
  double rate = 0.0;
  for (size_t j = 0; j < n; ++j) {
    const std::string rk = L + "arrival_rate[" + std::to_string(j) + "]";
    const std::string ak = L + "alight_share[" + std::to_string(j) + "]";
    chk.non_negative(rk, px.arrival_rate[j]);
    chk.finite(ak, px.alight_share[j]);
    if (!(px.alight_share[j] >= 0 && px.alight_share[j] <= 1))
      chk.fail(ak, "must be in [0, 1], got " + num(px.alight_share[j]));
    const double beta = px.arrival_rate[j] * px.board_time;
    if (!(beta < 1))
      chk.fail(rk, "arrival_rate x board_time = " + approx(beta) +
                       " is the planned demand rate and must be < 1 (dwell would exceed the headway), got " +
                       num(px.arrival_rate[j]));
    rate += px.arrival_rate[j];
  }
  // Expected riders over the scheduled run (loops x cycle + fleet spread), against kMaxRiders.
  double cycle = 0.0;
  for (const Station& st : s.stations) cycle += st.demand_rate * s.headway + st.slack + st.run_time;
  const double span = std::max(cycle, s.buses * s.headway) * s.loops + s.buses * s.headway;
  if (rate * span > kMaxRiders)
    chk.fail(L + "arrival_rate", "about " + approx(rate * span, 3) + " riders per run; the limit is " +
                                     approx(kMaxRiders, 3));
}

}  // namespace

std::string scenario_hash(const Scenario& s) {
  Canon c;
  c.line("format", "debunch-scenario-1");
  c.num("service.buses", s.buses);
  c.num("service.headway", s.headway);
  c.num("service.loops", s.loops);
  c.str("service.terminal", terminal_name(s.terminal));
  c.num("stations.count", static_cast<double>(s.stations.size()));
  for (const Station& st : s.stations) {
    c.num("run_time", st.run_time);
    c.num("demand_rate", st.demand_rate);
    c.num("slack", st.slack);
    c.num("volume_cost", st.volume_cost);
    c.num("length", st.length);
    c.num("speed_min", st.speed_min);
    c.num("speed_max", st.speed_max);
    c.num("signals", st.signals);
  }
  // Timepoints (model.md §2.4) enter the hash only when there is one: a scenario without
  // any keeps the hash it had before they existed.
  if (std::any_of(s.stations.begin(), s.stations.end(), [](const Station& st) { return st.timepoint; })) {
    for (const Station& st : s.stations) c.num("timepoint", st.timepoint ? 1 : 0);
  }
  const DelayModel& d = s.delay;
  c.str("delay.distribution", delay_name(d.distribution));
  c.num("delay.mean", d.mean);
  c.num("delay.std", d.std);
  c.num("delay.min", d.min);
  c.num("delay.max", d.max);
  c.num("delay.volume_shift", d.volume_shift);
  // model.md §2.3: phi = 0 is the independent case, the hash of a file without the key.
  if (d.correlation != 0) c.num("delay.correlation", d.correlation);
  // The empirical data enter by value, not by file name: moving the file keeps the hash.
  c.num("delay.segments", static_cast<double>(d.samples.size()));
  for (const auto& seg : d.samples) {
    c.num("delay.samples", static_cast<double>(seg.size()));
    for (double w : seg) c.num("w", w);
  }
  c.str("demand.distribution", s.demand.distribution == DemandDistribution::Uniform ? "uniform" : "none");
  c.num("demand.min", s.demand.min);
  c.num("demand.max", s.demand.max);
  c.num("control.hold_max", s.control.hold_max);
  c.num("control.signal_max", s.control.signal_max);
  c.num("control.volume_saturation", s.control.volume_saturation);
  c.num("reward.schedule", s.reward.schedule);
  c.num("reward.headway", s.reward.headway);
  c.num("reward.hold", s.reward.hold);
  c.num("reward.signal", s.reward.signal);
  c.num("reward.cruise", s.reward.cruise);
  if (const SignalPlan* sp = s.signal_plan ? &*s.signal_plan : nullptr) {  // [signals]; absent: hash unchanged
    c.num("signals.cycle", sp->cycle);
    c.num("signals.yellow", sp->yellow);
    c.num("signals.min_green", sp->min_green);
    for (size_t j = 0; j < sp->green.size(); ++j) {
      c.num("signals.green", sp->green[j]);
      c.num("signals.offset", sp->offset[j]);
    }
    c.num("signals.corridor_saturation", sp->corridor_saturation);
    c.num("signals.cross_saturation_min", sp->cross_saturation_min);
    c.num("signals.cross_saturation_max", sp->cross_saturation_max);
    c.num("signals.saturation_flow", sp->saturation_flow);
  }
  if (const Passengers* px = s.passengers ? &*s.passengers : nullptr) {  // model.md §9; absent: hash unchanged
    for (size_t j = 0; j < px->arrival_rate.size(); ++j) {
      c.num("passengers.arrival_rate", px->arrival_rate[j]);
      c.num("passengers.alight_share", px->alight_share[j]);
    }
    c.num("passengers.board_time", px->board_time);
    c.num("passengers.alight_time", px->alight_time);
    c.num("passengers.dead_time", px->dead_time);
    c.str("passengers.doors", px->doors == DoorRule::Parallel ? "parallel" : "serial");
    c.num("passengers.capacity", px->capacity);
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fnv1a64(c.text())));
  return hex;
}

double shortest_move_before_delay(const Scenario& s, int station) {
  const Station& st = s.stations[static_cast<size_t>(station)];
  const double rho = std::min(1.0, st.volume_cost / s.control.volume_saturation);
  const double c_save = (st.run_time - st.length / st.speed_max) * (1 - rho);  // model.md §2.5
  return st.run_time - st.signals * s.control.signal_max - c_save;
}

void validate(const Scenario& s, const std::string& source, const ScenarioLimits& limits) {
  const Checker chk(source);
  if (limits.max_visits < 1 || limits.max_visits > kMaxVisitsAllowed)
    throw Error("the visit limit must be in [1, " + std::to_string(kMaxVisitsAllowed) + "], got " +
                std::to_string(limits.max_visits));

  // [service] (model.md §2.1, §5)
  if (s.buses < 1) chk.fail("[service].buses", "must be >= 1, got " + std::to_string(s.buses));
  chk.positive("[service].headway", s.headway);
  if (s.loops < 1) chk.fail("[service].loops", "must be >= 1, got " + std::to_string(s.loops));

  // [stations] (model.md §2.1)
  const size_t n = s.stations.size();
  if (n < 2) chk.fail("[stations]", "a loop needs at least 2 stations, got " + std::to_string(n));
  if (n > static_cast<size_t>(kMaxStations))
    chk.fail("[stations]", "at most " + std::to_string(kMaxStations) + " stations, got " + std::to_string(n));
  chk.bounded("[service].headway", s.headway, kMaxSeconds);
  const long long visits = static_cast<long long>(s.buses) * (static_cast<long long>(s.loops) * static_cast<long long>(n) + 1);
  if (visits > limits.max_visits)
    chk.fail("[service]", "buses x (loops x stations + 1) = " + std::to_string(visits) +
                              " visits per run; the limit is " + std::to_string(limits.max_visits) +
                              (limits.max_visits < kMaxVisitsAllowed ? " (--max-visits raises it)" : ""));
  if (s.passengers) validate_passengers(chk, s);
  for (size_t j = 0; j < n; ++j) {
    const Station& st = s.stations[j];
    chk.positive(station_key("run_time", j), st.run_time);
    chk.bounded(station_key("run_time", j), st.run_time, kMaxSeconds);
    chk.bounded(station_key("slack", j), st.slack, kMaxSeconds);
    chk.bounded(station_key("length", j), st.length, kMaxLength, "m");
    chk.non_negative(station_key("demand_rate", j), st.demand_rate);
    if (st.demand_rate >= 1)
      chk.fail(station_key("demand_rate", j), "must be < 1 (dwell would exceed the headway), got " + num(st.demand_rate));
    chk.non_negative(station_key("slack", j), st.slack);
    chk.non_negative(station_key("volume_cost", j), st.volume_cost);
    chk.bounded(station_key("volume_cost", j), st.volume_cost, kMaxWeight, "");
    chk.positive(station_key("length", j), st.length);
    chk.positive(station_key("speed_min", j), st.speed_min);
    chk.positive(station_key("speed_max", j), st.speed_max);
    if (st.signals < 0) chk.fail(station_key("signals", j), "must be >= 0, got " + std::to_string(st.signals));
    if (st.speed_min > st.speed_max)
      chk.fail(station_key("speed_min", j),
               "must be <= speed_max (" + num(st.speed_max) + "), got " + num(st.speed_min));
    // model.md §2.1: v_min <= l / r <= v_max.
    const double mean_speed = st.length / st.run_time;
    if (mean_speed < st.speed_min)
      chk.fail(station_key("speed_min", j), "must be <= the mean speed length/run_time = " +
                                                approx(mean_speed) + " m/s, got " + num(st.speed_min));
    if (mean_speed > st.speed_max)
      chk.fail(station_key("speed_max", j), "must be >= the mean speed length/run_time = " +
                                                approx(mean_speed) + " m/s, got " + num(st.speed_max));
  }

  if (n > 0 && s.stations[0].timepoint)  // model.md §2.4: the terminal keeps [service].terminal
    chk.fail("[stations].timepoint[0]", "station 0 is the terminal, whose rule is [service].terminal; it cannot be a timepoint");

  // Stop labels (model.md §10): absent, or one per station.
  const StationLabels& lb = s.labels;
  for (const auto& [key, size] : {std::pair{"[stations].id", lb.id.size()}, {"[stations].name", lb.name.size()},
                                  {"[stations].lat", lb.lat.size()}, {"[stations].lon", lb.lon.size()}})
    if (size != 0 && size != n)
      chk.fail(key, "has " + std::to_string(size) + " entries, the line has " + std::to_string(n) + " stations");

  // [control] (model.md §2.5)
  chk.non_negative("[control].hold_max", s.control.hold_max);
  chk.non_negative("[control].signal_max", s.control.signal_max);
  chk.bounded("[control].hold_max", s.control.hold_max, kMaxSeconds);
  chk.bounded("[control].signal_max", s.control.signal_max, kMaxSeconds);
  chk.positive("[control].volume_saturation", s.control.volume_saturation);

  // [reward] (model.md §2.6)
  for (const auto& [key, v] : {std::pair{"[reward].schedule", s.reward.schedule}, {"[reward].headway", s.reward.headway},
                               {"[reward].hold", s.reward.hold}, {"[reward].signal", s.reward.signal},
                               {"[reward].cruise", s.reward.cruise}}) {
    chk.non_negative(key, v);
    chk.bounded(key, v, kMaxWeight, "");
  }

  // [disturbance.delay] (model.md §2.3); w_min is the lowest delay the source can produce.
  const DelayModel& d = s.delay;
  const std::string dk = "[disturbance.delay].";
  chk.finite(dk + "mean", d.mean);
  chk.finite(dk + "std", d.std);
  chk.finite(dk + "min", d.min);
  chk.finite(dk + "max", d.max);
  chk.finite(dk + "volume_shift", d.volume_shift);
  for (const auto& [key, v] : {std::pair{"mean", d.mean}, {"std", d.std}, {"min", d.min}, {"max", d.max},
                               {"volume_shift", d.volume_shift}})
    chk.bounded(dk + key, v, kMaxSeconds);
  // model.md §2.3: 0 <= phi < 1 (phi = 1 would freeze every chain at its first draw).
  if (!(d.correlation >= 0 && d.correlation < 1))
    chk.fail(dk + "correlation", "must be in [0, 1), got " + num(d.correlation));
  std::vector<double> w_min(n, 0.0);
  switch (d.distribution) {
    case DelayDistribution::TruncatedNormal:
      chk.positive(dk + "std", d.std);
      if (!(d.min < d.max)) chk.fail(dk + "min", "must be < max (" + num(d.max) + "), got " + num(d.min));
      for (size_t j = 0; j < n; ++j) {
        // Keep the truncation window within reach of the normal, or inversion underflows.
        const double rho = std::min(1.0, s.stations[j].volume_cost / s.control.volume_saturation);
        const double mu = d.mean + d.volume_shift * rho;
        const double z = std::max((d.min - mu) / d.std, (mu - d.max) / d.std);
        if (z > 30)
          chk.fail(dk + "mean", "the window [min, max] lies " + approx(z) + " std from the mean " +
                                    approx(mu) + " s on segment " + std::to_string(j) + " (at most 30)");
      }
      std::fill(w_min.begin(), w_min.end(), d.min);
      break;
    case DelayDistribution::Uniform:
      if (!(d.min <= d.max)) chk.fail(dk + "min", "must be <= max (" + num(d.max) + "), got " + num(d.min));
      std::fill(w_min.begin(), w_min.end(), d.min);
      break;
    case DelayDistribution::None:
      break;
    case DelayDistribution::Empirical:
      if (d.samples.size() != n)
        chk.fail(dk + "file", "has delays for " + std::to_string(d.samples.size()) + " segments, the line has " +
                                  std::to_string(n));
      for (size_t j = 0; j < n; ++j) {
        if (d.samples[j].empty()) chk.fail(dk + "file", "no delays for segment " + std::to_string(j));
        for (double w : d.samples[j]) chk.bounded(dk + "file", w, kMaxSeconds);
        w_min[j] = *std::min_element(d.samples[j].begin(), d.samples[j].end());
      }
      break;
  }

  // [disturbance.demand] (model.md §2.3)
  const std::string mk = "[disturbance.demand].";
  chk.finite(mk + "min", s.demand.min);
  chk.finite(mk + "max", s.demand.max);
  if (s.demand.distribution == DemandDistribution::Uniform) {
    if (!(s.demand.min <= s.demand.max))
      chk.fail(mk + "min", "must be <= max (" + num(s.demand.max) + "), got " + num(s.demand.min));
    if (!(s.demand.min > -1)) chk.fail(mk + "min", "must be > -1, got " + num(s.demand.min));
    if (!(s.demand.max < 1)) chk.fail(mk + "max", "must be < 1, got " + num(s.demand.max));
  }

  // model.md §2.2: with two loops or more the cycle must fit in M*H.
  double cycle = 0.0;
  for (const Station& st : s.stations) cycle += st.demand_rate * s.headway + st.slack + st.run_time;
  const double fleet_time = s.buses * s.headway;
  if (s.loops >= 2 && fleet_time < cycle * (1 - 1e-12)) {
    const double needed = std::ceil(cycle / s.headway * (1 - 1e-12));
    chk.fail("[service].buses", "the loop needs at least " + approx(needed) + " buses at headway " +
                                    approx(s.headway) + " s (cycle " + approx(cycle) + " s), got " +
                                    std::to_string(s.buses));
  }

  // model.md §2.4: the shortest move r_j - n_j g_max - c_save_j + w_min must be > 0.
  for (size_t j = 0; j < n; ++j) {
    const Station& st = s.stations[j];
    const double rho = std::min(1.0, st.volume_cost / s.control.volume_saturation);
    const double c_save = (st.run_time - st.length / st.speed_max) * (1 - rho);
    const double shortest = shortest_move_before_delay(s, static_cast<int>(j)) + w_min[j];
    if (!(shortest > 0))
      chk.fail("segment " + std::to_string(j),
               "the bounds allow a move of " + approx(shortest, 6) + " s (run_time " + approx(st.run_time, 6) +
                   " - signals " + std::to_string(st.signals) + " x [control].signal_max " +
                   approx(s.control.signal_max, 6) + " - cruise saving " + approx(c_save, 6) +
                   " + lowest delay " + approx(w_min[j], 6) +
                   (d.distribution == DelayDistribution::Empirical ? " in " + d.file : std::string()) +
                   "); a move must take > 0 s");
  }
}

}  // namespace debunch
