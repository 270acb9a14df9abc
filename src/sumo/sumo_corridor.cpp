// The corridor in SUMO through libsumo (sumo_corridor.hpp, docs/sumo.md).
#include "debunch/sumo/sumo_corridor.hpp"

#include <fmt/format.h>
#include <libsumo/libsumo.h>

#include <sys/prctl.h>
#include <sys/wait.h>

#include <csignal>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"

namespace debunch::sumo {

namespace {

std::atomic<bool> g_running{false};  // libsumo: one simulation per process

// "bus12" -> 12; -1 for any other vehicle.
int bus_index(const std::string& id, int buses) {
  if (id.size() < 4 || id.compare(0, 3, "bus") != 0) return -1;
  int i = 0;
  for (size_t c = 3; c < id.size(); ++c) {
    if (id[c] < '0' || id[c] > '9') return -1;
    i = i * 10 + (id[c] - '0');
    if (i >= buses) return -1;
  }
  return i;
}

// The value of attribute `key` in one XML line, or "" when absent.
std::string attribute(const std::string& line, const std::string& key) {
  const std::string pat = " " + key + "=\"";
  const size_t at = line.find(pat);
  if (at == std::string::npos) return {};
  const size_t from = at + pat.size();
  const size_t to = line.find('"', from);
  return to == std::string::npos ? std::string() : line.substr(from, to - from);
}

}  // namespace

void end_with_parent(int parent) {
  // SIGKILL when the thread that forked us ends (the parent killed, interrupted, crashed);
  // the parent may have ended before the call: then it is our turn now.
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (getppid() != parent) std::_Exit(130);
}

SumoCorridor::SumoCorridor(const Schedule& schedule, const Network& network, NetworkFiles files,
                           SimulationOptions options, SumoRunOptions run)
    : schedule_(&schedule), net_(&network), files_(std::move(files)), state_(schedule, options), run_(std::move(run)) {
  const Scenario& s = schedule.scenario();
  n_ = schedule.stations();
  visits_ = schedule.visits_per_bus();
  next_visit_.resize(static_cast<size_t>(s.buses));
  moves_.resize(static_cast<size_t>(s.buses));
  for (int i = 0; i < s.buses; ++i) bus_ids_.push_back("bus" + std::to_string(i));
  bus_lane_.assign(static_cast<size_t>(s.buses), {});
  bus_waiting_.assign(static_cast<size_t>(s.buses), 0.0);
  teleport_.assign(static_cast<size_t>(s.buses), {});
  pending_.resize(network.signals.size());
  last_phase_.assign(network.signals.size(), -1);
  busy_until_.assign(network.signals.size(), -1.0);
  speed_ = run_.speed;
  if (speed_.size() != static_cast<size_t>(n_)) {
    speed_.clear();
    for (const Station& st : s.stations) speed_.push_back(st.length / st.run_time);
  }
  limit_ = traffic_end(schedule);
}

MissedStop::MissedStop(int bus_, int visit_, std::string stop_, std::string cause_, double time_)
    : RunFailed(fmt::format("SUMO: bus {} missed {} on visit {} (SUMO's time {} s): {}", bus_, stop_, visit_,
                            format_double(time_), cause_)),
      bus(bus_), visit(visit_), stop(std::move(stop_)), cause(std::move(cause_)), time(time_) {}

SumoCorridor::~SumoCorridor() { close(); }

std::string SumoCorridor::expected_stop(int visit) const {
  return visit == 0 ? net_->depot_stop : net_->stops[static_cast<size_t>(visit % n_)];
}

// Bus `bus` will not make the stop of its next visit: it stopped at `stopped_at` first
// (empty: SUMO has no stop of it left there).
void SumoCorridor::missed(int bus, const std::string& stopped_at) {
  const int p = next_visit_[static_cast<size_t>(bus)];
  const std::string want = expected_stop(p);
  const int j = p % n_;
  std::string what = p == 0 ? "the depot's stop" : j == 0 ? "its terminal stop" : "station " + std::to_string(j);
  if (p > 0 && j != 0 && schedule_->scenario().stations[static_cast<size_t>(j)].timepoint) what += ", a timepoint";
  std::string cause;
  const std::string& tp = teleport_[static_cast<size_t>(bus)];
  if (tp.find("teleported") != std::string::npos) cause = tp + "; SUMO dropped the stop it was teleported past";
  else if (!tp.empty()) cause = tp;
  else cause = "SUMO did not stop it there (no teleport)";
  if (!stopped_at.empty()) cause += "; it stopped at " + stopped_at + " instead";
  else cause += "; it has no stop at " + want + " left";
  if (p > 0) {
    try {
      cause += fmt::format("; {} held {} of its {} buses' room", want, libsumo::BusStop::getVehicleCount(want),
                           net_->stop_room[static_cast<size_t>(j)]);
    } catch (const std::exception&) {  // no count to tell
    }
  }
  throw MissedStop(bus, p, want + " (" + what + ", loop " + std::to_string(p / n_ + 1) + ")", cause, time());
}

// After a teleport: SUMO drops the stops a vehicle is teleported past.
void SumoCorridor::check_next_stop(int bus, const char* when) {
  (void)when;
  const std::string& id = bus_ids_[static_cast<size_t>(bus)];
  const auto stops = libsumo::Vehicle::getStops(id, 1);
  const std::string want = expected_stop(next_visit_[static_cast<size_t>(bus)]);
  if (stops.empty() || stops[0].stoppingPlaceID != want) missed(bus, "");
}

void SumoCorridor::close() {
  if (!started_) return;
  started_ = false;
  try {
    libsumo::Simulation::close();
  } catch (const std::exception&) {  // closing twice or after an error: nothing left to do
  }
  g_running = false;
}

double SumoCorridor::time() const { return libsumo::Simulation::getTime(); }
double SumoCorridor::clock() const { return libsumo::Simulation::getTime() - run_.step; }

void SumoCorridor::reset(const Trace& trace) {
  const Scenario& s = schedule_->scenario();
  if (trace.buses != s.buses || trace.moves != visits_ - 1)
    throw Error("trace has " + std::to_string(trace.buses) + " buses x " + std::to_string(trace.moves) +
                " moves, the scenario needs " + std::to_string(s.buses) + " x " + std::to_string(visits_ - 1));
  close();
  if (g_running.exchange(true))
    throw Error("libsumo runs one simulation per process: another SUMO corridor is running here");
  trace_ = &trace;
  state_.reset(trace.rider_seed);  // the riders of the seed, as in Simulation::reset
  std::fill(next_visit_.begin(), next_visit_.end(), 0);
  for (auto& t : teleport_) t.clear();
  for (Move& m : moves_) m = Move{};
  for (auto& p : pending_) p.clear();
  std::fill(last_phase_.begin(), last_phase_.end(), -1);
  std::fill(busy_until_.begin(), busy_until_.end(), -1.0);
  queue_.clear();
  actions_.clear();
  done_ = 0;
  teleports_ = 0;
  decision_ = false;
  finished_ = false;
  if (!std::getenv("SUMO_HOME")) setenv("SUMO_HOME", "/usr/share/sumo", 0);
  std::vector<std::string> cmd = {"sumo",
                                  "--net-file", files_.net.string(),
                                  "--route-files", files_.routes.string(),
                                  "--additional-files", files_.stops.string(),
                                  "--step-length", format_double(run_.step),
                                  "--seed", std::to_string(run_.seed % 2147483647ULL),
                                  "--begin", "0",
                                  "--no-step-log", "true",
                                  "--no-warnings", "true",
                                  "--duration-log.disable", "true",
                                  "--xml-validation", "never",
                                  "--xml-validation.net", "never",
                                  "--time-to-teleport", format_double(run_.time_to_teleport)};
  if (run_.tripinfo) {
    std::filesystem::create_directories(run_.work);
    cmd.insert(cmd.end(), {"--tripinfo-output", (run_.work / "tripinfo.xml").string()});
  }
  try {
    libsumo::Simulation::start(cmd);
  } catch (const std::exception& e) {
    g_running = false;
    throw Error(std::string("SUMO did not start on ") + files_.net.string() + ": " + e.what());
  }
  started_ = true;
  // The first move starts at the depot's stop: this much further from station 1 than a
  // move from the terminal's stop (act() scales its free speed to keep its drive time).
  const std::string& first = net_->edges[0][0];
  const double front = net_->stop_end[0];
  depot_extra_ = libsumo::Simulation::getDistanceRoad(net_->depot_edge, kDepotStopEnd, first, front, true);
  if (!(depot_extra_ > 0 && depot_extra_ < 1000 + front)) depot_extra_ = kDepotLength - kDepotStopEnd + front;
}

void SumoCorridor::step() {
  libsumo::Simulation::step();
  const double now = time();
  teleports_ += libsumo::Simulation::getStartingTeleportNumber();
  const int buses = schedule_->scenario().buses;
  // Buses keep to the stops' lane (0): a bus that changed to the left lane to pass a queue
  // could reach its stop beside it, and SUMO passed the stop without a word (the bus then
  // drove on to its route's end).
  for (const std::string& id : libsumo::Simulation::getDepartedIDList())
    if (bus_index(id, buses) >= 0) libsumo::Vehicle::setLaneChangeMode(id, 0);
  // A bus that left the network before its last visit passed a stop.
  for (const std::string& id : libsumo::Simulation::getArrivedIDList()) {
    const int i = bus_index(id, buses);
    if (i >= 0 && next_visit_[static_cast<size_t>(i)] < visits_) {
      teleport_[static_cast<size_t>(i)] += "it reached its route's end without stopping there: SUMO passed the stop";
      missed(i, "");
    }
  }
  // Teleports of buses (--time-to-teleport): where from, and whether the next stop is left.
  for (const std::string& id : libsumo::Simulation::getStartingTeleportIDList()) {
    const int i = bus_index(id, buses);
    if (i < 0) continue;
    teleport_[static_cast<size_t>(i)] =
        fmt::format("SUMO teleported it at {} s from lane {}, where it had stood for {} s (--time-to-teleport {} s: "
                    "jammed, e.g. queued behind a full stop)",
                    format_double(now), bus_lane_[static_cast<size_t>(i)].empty() ? "?" : bus_lane_[static_cast<size_t>(i)],
                    format_double(bus_waiting_[static_cast<size_t>(i)]), format_double(run_.time_to_teleport));
  }
  for (const std::string& id : libsumo::Simulation::getEndingTeleportIDList()) {
    const int i = bus_index(id, buses);
    if (i >= 0 && moves_[static_cast<size_t>(i)].moving) check_next_stop(i, "after a teleport");
  }
  // Departures: the stop of the last visit ended; the bus is on its move.
  for (const std::string& id : libsumo::Simulation::getStopEndingVehiclesIDList()) {
    const int i = bus_index(id, buses);
    if (i < 0) continue;
    const int p = state_.last_visit(i);
    if (p < 0 || p + 1 >= visits_) continue;
    VisitRecord& r = state_.record(i, p);
    double dep = now;
    const auto past = libsumo::Vehicle::getStops(id, -1);
    if (!past.empty() && past.back().depart != libsumo::INVALID_DOUBLE_VALUE && past.back().depart >= 0)
      dep = past.back().depart;
    r.departure = dep - run_.step;  // the corridor's clock
    state_.departed(i, p, r.departure);  // passenger mode: the last departure, as SUMO reports it
    moves_[static_cast<size_t>(i)].moving = true;
    teleport_[static_cast<size_t>(i)].clear();
  }
  // Arrivals: a bus's stop started (the stop's own arrival time).
  for (const std::string& id : libsumo::Simulation::getStopStartingVehiclesIDList()) {
    const int i = bus_index(id, buses);
    if (i < 0) continue;
    const auto stops = libsumo::Vehicle::getStops(id, 1);
    if (stops.empty()) continue;
    const int p = next_visit_[static_cast<size_t>(i)];
    if (stops[0].stoppingPlaceID != expected_stop(p)) missed(i, stops[0].stoppingPlaceID);
    const double a = (stops[0].arrival >= 0 ? stops[0].arrival : now) - run_.step;  // the corridor's clock
    queue_.push_back({a, i});
    moves_[static_cast<size_t>(i)].moving = false;
  }
  std::sort(queue_.begin(), queue_.end(),
            [](const Arrival& x, const Arrival& y) { return x.time < y.time || (x.time == y.time && x.bus < y.bus); });
  for (int i = 0; i < buses; ++i) {
    Move& m = moves_[static_cast<size_t>(i)];
    if (m.moving && m.share != 0) request_priority(i, m);
  }
  keep_plans();
  if (run_.time_to_teleport > 0)  // for the message of a teleport
    for (const std::string& id : libsumo::Vehicle::getIDList()) {
      const int i = bus_index(id, buses);
      if (i < 0) continue;
      bus_lane_[static_cast<size_t>(i)] = libsumo::Vehicle::getLaneID(id);
      bus_waiting_[static_cast<size_t>(i)] = libsumo::Vehicle::getWaitingTime(id);
    }
  if (run_.on_step) run_.on_step(now);
}

// Within `lookahead` s of each of the segment's signals, until the signal is settled
// for this move (granted, or not needed).
void SumoCorridor::request_priority(int bus, Move& m) {
  const std::string& id = bus_ids_[static_cast<size_t>(bus)];
  const auto& mine = net_->signals_of[static_cast<size_t>(m.segment)];
  if (std::all_of(m.served.begin(), m.served.end(), [](char c) { return c != 0; })) return;
  const double v = libsumo::Vehicle::getMaxSpeed(id);
  for (const libsumo::TraCINextTLSData& tls : libsumo::Vehicle::getNextTLS(id)) {
    size_t k = 0;
    while (k < mine.size() && net_->signals[static_cast<size_t>(mine[k])].id != tls.id) ++k;
    if (k == mine.size()) return;  // past this segment's signals
    if (m.served[k]) continue;
    if (tls.dist > run_.lookahead * v) return;
    const double eta = tls.dist / std::max(v, 0.1);
    if (m.share < 0 ? apply_priority(mine[k], -m.share, eta) : apply_red_extension(mine[k], m.share, eta))
      m.served[k] = 1;
    return;
  }
}

// Signal `si` as a request finds it, or nullopt while it is busy: one request per signal
// and cycle, so the plan is back on its offset before the next.
std::optional<SumoCorridor::SignalNow> SumoCorridor::free_signal(int si) const {
  const double now = time();
  if (!pending_[static_cast<size_t>(si)].empty() || now < busy_until_[static_cast<size_t>(si)]) return std::nullopt;
  const Signal& sg = net_->signals[static_cast<size_t>(si)];
  const SignalPlan& plan = net_->plan;
  SignalNow v;
  v.sg = &sg;
  v.now = now;
  const bool yellow = plan.yellow > 0;
  v.cross = yellow ? 2 : 1;
  v.phases = yellow ? 4 : 2;
  v.nominal = {sg.green, yellow ? plan.yellow : sg.cross_green, sg.cross_green, plan.yellow};
  v.phase = libsumo::TrafficLight::getPhase(sg.id);
  v.rem = libsumo::TrafficLight::getNextSwitch(sg.id) - now;
  v.to_green = v.rem;  // the corridor's next green starts in this many s
  for (int q = v.phase + 1; q < v.phases; ++q) v.to_green += v.nominal[static_cast<size_t>(q)];
  return v;
}

void SumoCorridor::granted(int si, const SignalNow& v, double seconds, SignalAction kind) {
  actions_.push_back({si, v.now, v.phase, seconds, kind});
  last_phase_[static_cast<size_t>(si)] = v.phase;
  busy_until_[static_cast<size_t>(si)] = v.now + net_->plan.cycle + std::fabs(seconds);
}

// Green extension or early green at signal `si`, by at most `saving` s, for a bus `eta`
// s away; the other street's next phase gives the time back, so the offset is kept.
// Returns true when settled: granted, or the bus gets green anyway; false to ask again
// at the next step (the signal is busy, or cannot help yet).
bool SumoCorridor::apply_priority(int si, double saving, double eta) {
  const std::optional<SignalNow> v = free_signal(si);
  if (!v) return false;
  const Signal& sg = *v->sg;
  const SignalPlan& plan = net_->plan;
  auto& pend = pending_[static_cast<size_t>(si)];
  const int ph = v->phase;
  const double rem = v->rem;
  if (ph == 0) {  // corridor green: extend it if the bus would just miss it
    if (eta <= rem) return true;
    const double e = eta - rem + run_.step;
    if (e > std::min(saving, sg.cross_green - plan.min_green)) return false;  // early green later, perhaps
    libsumo::TrafficLight::setPhaseDuration(sg.id, rem + e);
    pend.push_back({v->cross, sg.cross_green - e});
    granted(si, *v, e, SignalAction::GreenExtension);
    return true;
  }
  // Red for the bus: bring the green forward if it would wait.
  if (eta >= v->to_green) return true;
  double cut = std::min(saving, v->to_green - eta);
  if (ph == v->cross) {
    const double elapsed = libsumo::TrafficLight::getPhaseDuration(sg.id) - rem;
    cut = std::min(cut, rem - std::max(0.0, plan.min_green - elapsed));
    if (cut <= 0) return false;
    libsumo::TrafficLight::setPhaseDuration(sg.id, rem - cut);
  } else if (ph < v->cross) {  // the corridor's yellow: shorten the coming cross green
    cut = std::min(cut, sg.cross_green - plan.min_green);
    if (cut <= 0) return false;
    pend.push_back({v->cross, sg.cross_green - cut});
  } else {
    return false;  // the cross street's yellow: ask again once it is over
  }
  pend.push_back({0, sg.green + cut});
  granted(si, *v, -cut, SignalAction::EarlyGreen);
  return true;
}

// The bus held at signal `si` (u_k > 0, model.md §2.5) by at most `hold` s, for a bus `eta` s
// away: red extension when it would meet red, the next corridor green giving the time back
// (never below min_green), so the offset is kept. A bus that would meet green is not held
// (green truncation would hold it a whole cross phase, far past its share): settled, not
// granted. Returns true when settled, false to ask again at the next step.
bool SumoCorridor::apply_red_extension(int si, double hold, double eta) {
  const std::optional<SignalNow> v = free_signal(si);
  if (!v) return false;
  const Signal& sg = *v->sg;
  auto& pend = pending_[static_cast<size_t>(si)];
  if (v->phase == 0 && eta <= v->rem) return true;  // it passes on this green
  if (eta >= v->to_green) return true;              // it reaches the signal on the next green
  const double x = std::min(hold, sg.green - net_->plan.min_green);
  if (x <= 0) return true;
  if (v->phase == v->cross) {
    libsumo::TrafficLight::setPhaseDuration(sg.id, v->rem + x);
  } else if (v->phase < v->cross) {  // corridor green or yellow: lengthen the coming cross green
    pend.push_back({v->cross, sg.cross_green + x});
  } else {
    return false;  // the cross street's yellow: too late for this red, ask again
  }
  pend.push_back({0, sg.green - x});
  granted(si, *v, x, SignalAction::RedExtension);
  return true;
}

// Sets the adjusted durations as their phases start (offset restoration).
void SumoCorridor::keep_plans() {
  const double now = time();
  for (size_t si = 0; si < pending_.size(); ++si) {
    auto& pend = pending_[si];
    if (pend.empty()) continue;
    const std::string& id = net_->signals[si].id;
    const int ph = libsumo::TrafficLight::getPhase(id);
    if (ph != last_phase_[si] && ph == pend.front().phase) {
      const double start = libsumo::TrafficLight::getNextSwitch(id) - libsumo::TrafficLight::getPhaseDuration(id);
      libsumo::TrafficLight::setPhaseDuration(id, std::max(0.0, start + pend.front().duration - now));
      pend.erase(pend.begin());
    }
    last_phase_[si] = ph;
  }
}

const DecisionContext* SumoCorridor::next() {
  if (decision_) throw std::logic_error("SumoCorridor::next() called before act()");
  if (!started_) throw std::logic_error("SumoCorridor::next() before reset()");
  state_.clear_landed();
  const Scenario& s = schedule_->scenario();
  while (true) {
    if (!queue_.empty()) {
      const Arrival ev = queue_.front();
      queue_.erase(queue_.begin());
      const int i = ev.bus;
      const int p = next_visit_[static_cast<size_t>(i)];
      next_visit_[static_cast<size_t>(i)] = p + 1;
      const bool moves = state_.arrive(i, p, ev.time);  // the arrival rules (arrival_rules.hpp)
      if (p > 0) {  // the move p-1 -> p: the observed residual delay
        VisitRecord& from = state_.record(i, p - 1);
        from.delay = ev.time - from.departure - s.stations[static_cast<size_t>((p - 1) % n_)].run_time -
                     from.u.signal - from.u.cruise;
      }
      if (!moves) {
        ++done_;
        continue;
      }
      const DecisionContext& c = state_.decide(trace_->demand_noise[trace_->index(i, p)]);
      decision_ = true;
      return &c;
    }
    if (done_ == s.buses) {
      // Every stop but the last ended, so every departure is SUMO's (riders never served).
      if (!finished_) state_.finish();
      finished_ = true;
      return nullptr;
    }
    if (clock() > limit_) {
      std::string stuck;
      for (int i = 0; i < s.buses && stuck.size() < 1200; ++i)
        if (next_visit_[static_cast<size_t>(i)] < visits_) {
          const std::string& id = bus_ids_[static_cast<size_t>(i)];
          std::string where = "not in the network";
          try {
            const std::string lane = libsumo::Vehicle::getLaneID(id);
            if (!lane.empty())
              where = fmt::format("on lane {} at {:.0f} m, {:.1f} m/s, standing {:.0f} s{}", lane,
                                  libsumo::Vehicle::getLanePosition(id), libsumo::Vehicle::getSpeed(id),
                                  libsumo::Vehicle::getWaitingTime(id),
                                  (libsumo::Vehicle::getStopState(id) & 1) != 0 ? ", stopped" : "");
          } catch (const std::exception&) {  // not in the network
          }
          stuck += fmt::format("{}bus {} before visit {} ({}): {}", stuck.empty() ? "" : "; ", i,
                               next_visit_[static_cast<size_t>(i)], expected_stop(next_visit_[static_cast<size_t>(i)]),
                               where);
        }
      throw RunFailed(fmt::format("SUMO: the run did not finish by {} s ({} of {} buses made their last arrival, {} "
                                  "teleports); the network is jammed: {}",
                                  format_double(limit_), done_, s.buses, teleports_, stuck));
    }
    step();
  }
}

void SumoCorridor::act(const Forces& u) {
  if (!decision_) throw std::logic_error("SumoCorridor::act() without a pending decision");
  decision_ = false;
  const Scenario& s = schedule_->scenario();
  const DecisionContext& ctx = state_.context();
  const int i = ctx.bus, p = ctx.visit, j = ctx.station;
  const double dep = state_.depart(u);  // the planned departure, replaced by SUMO's when the stop ends
  const Forces& c = state_.record(i, p).u;
  const std::string& id = bus_ids_[static_cast<size_t>(i)];
  libsumo::Vehicle::setStop(id, p == 0 ? net_->depot_stop : net_->stops[static_cast<size_t>(j)], 1.0, 0,
                            std::max(0.0, dep - clock()), libsumo::STOP_BUS_STOP);
  const Station& st = s.stations[static_cast<size_t>(j)];
  const double v = speed_[static_cast<size_t>(j)];
  // Cruise advice: the free drive time l_j / v_j + u_c (from the depot, over the longer way).
  const double way = st.length + (p == 0 ? depot_extra_ : 0.0);
  libsumo::Vehicle::setMaxSpeed(id, way / (st.length / v + c.cruise));
  Move& m = moves_[static_cast<size_t>(i)];
  const int signals = static_cast<int>(net_->signals_of[static_cast<size_t>(j)].size());
  m.moving = false;
  m.segment = j;
  m.share = signals > 0 ? c.signal / signals : 0.0;
  m.served.assign(static_cast<size_t>(signals), 0);
}

SumoMeasures SumoCorridor::finish() {
  SumoMeasures out;
  out.teleports = teleports_;
  out.simulated_seconds = started_ ? time() : 0.0;
  close();
  if (!run_.tripinfo) return out;
  std::ifstream in(run_.work / "tripinfo.xml");
  std::string line;
  double cross = 0.0, along = 0.0;
  int nc = 0, na = 0;
  while (std::getline(in, line)) {
    if (line.find("<tripinfo ") == std::string::npos) continue;
    const std::string id = attribute(line, "id");
    const std::string loss = attribute(line, "timeLoss");
    if (loss.empty()) continue;
    const double x = std::atof(loss.c_str());
    if (id.rfind("cross_", 0) == 0) cross += x, ++nc;
    else if (id.rfind("along", 0) == 0) along += x, ++na;
  }
  out.cross_vehicles = nc;
  out.mean_cross_street_delay = nc > 0 ? cross / nc : 0.0;
  out.mean_along_delay = na > 0 ? along / na : 0.0;
  std::error_code ec;
  std::filesystem::remove(run_.work / "tripinfo.xml", ec);
  return out;
}

// --- calibration --------------------------------------------------------------------

double next_drive_time(const std::vector<CalibrationPoint>& history, double target, double lo, double hi) {
  if (history.empty()) throw std::logic_error("next_drive_time: no calibration round yet");
  const CalibrationPoint& last = history.back();
  double slope = 1.0;  // T = drive + loss, the loss held fixed
  if (history.size() >= 2) {
    const CalibrationPoint& prev = history[history.size() - 2];
    const double dx = last.drive - prev.drive;
    if (std::fabs(dx) > 1e-9) {
      const double secant = (last.run_time - prev.run_time) / dx;
      if (secant >= 0.25 && secant <= 4.0) slope = secant;  // else noise or a jump (a signal caught or missed)
    }
  }
  double x = last.drive - (last.run_time - target) / slope;
  // The bracket: the largest drive seen with T < target, the smallest with T > target, over
  // the last kBracketRounds rounds only: the other segments' speeds change every round and
  // move this segment's T(x) with them (bunching, queues at the stops), so an old point may
  // no longer lie on the curve (it held one segment of beijing-line-16 at its start speed
  // for ten rounds).
  bool have_below = false, have_above = false;
  double below = 0.0, above = 0.0;
  const size_t first = history.size() > kBracketRounds ? history.size() - kBracketRounds : 0;
  for (size_t k = first; k < history.size(); ++k) {
    const CalibrationPoint& h = history[k];
    if (h.run_time < target && (!have_below || h.drive > below)) below = h.drive, have_below = true;
    if (h.run_time > target && (!have_above || h.drive < above)) above = h.drive, have_above = true;
  }
  if (have_below && have_above && below < above && !(x > below && x < above)) x = 0.5 * (below + above);
  return std::clamp(x, lo, hi);
}

namespace {

// Sum and count of the run times per segment of one uncontrolled run.
struct SeedRun {
  std::vector<double> sum;
  std::vector<int> count;
};

SeedRun run_uncontrolled(const Schedule& schedule, const Network& network, const NetworkFiles& files,
                         const std::vector<double>& speed, int seed, double step, const std::filesystem::path& work) {
  const Scenario& s = schedule.scenario();
  const int n = s.station_count();
  const Trace trace = DisturbanceModel(schedule).sample(static_cast<uint64_t>(seed));
  SumoRunOptions run;
  run.seed = static_cast<uint64_t>(seed);
  run.step = step;
  run.speed = speed;
  run.tripinfo = false;
  run.work = work;
  SumoCorridor corridor(schedule, network, files, {}, run);
  corridor.reset(trace);
  while (corridor.next()) corridor.act({});
  corridor.finish();
  SeedRun out{std::vector<double>(static_cast<size_t>(n), 0.0), std::vector<int>(static_cast<size_t>(n), 0)};
  const int visits = schedule.visits_per_bus();
  for (int i = 0; i < s.buses; ++i)
    for (int p = 0; p + 1 < visits; ++p) {
      const auto j = static_cast<size_t>(p % n);
      out.sum[j] += corridor.record(i, p + 1).arrival - corridor.record(i, p).departure;
      ++out.count[j];
    }
  return out;
}

std::string seed_run_text(const SeedRun& r) {
  std::string out;
  for (size_t j = 0; j < r.sum.size(); ++j) out += fmt::format("{:.17g} {}\n", r.sum[j], r.count[j]);
  return out;
}

SeedRun parse_seed_run(const std::string& text, int n, const std::filesystem::path& file) {
  SeedRun r{std::vector<double>(static_cast<size_t>(n), 0.0), std::vector<int>(static_cast<size_t>(n), 0)};
  std::istringstream in(text);
  for (int j = 0; j < n; ++j)
    if (!(in >> r.sum[static_cast<size_t>(j)] >> r.count[static_cast<size_t>(j)]))
      throw Error(file.string() + ": a calibration run's result is incomplete");
  return r;
}

// The uncontrolled runs of seeds 0 ... seeds-1 at `speed`: in this process when jobs <= 1,
// else as forked children, `jobs` at a time, each writing its sums to WORK/seed-N.txt (the
// same numbers either way: each run is its own SUMO start with its own seed).
std::vector<SeedRun> run_round(const Schedule& schedule, const Network& network, const NetworkFiles& files,
                               const std::vector<double>& speed, int seeds, double step,
                               const std::filesystem::path& work, int jobs) {
  std::vector<SeedRun> out;
  if (jobs <= 1 || seeds <= 1) {
    for (int seed = 0; seed < seeds; ++seed)
      out.push_back(run_uncontrolled(schedule, network, files, speed, seed, step, work / ("seed-" + std::to_string(seed))));
    return out;
  }
  std::filesystem::create_directories(work);
  const int n = schedule.stations();
  auto result_file = [&](int seed) { return work / ("seed-" + std::to_string(seed) + ".txt"); };
  std::vector<std::pair<pid_t, int>> running;  // (child, seed), oldest first
  const pid_t parent = getpid();
  std::string failure;
  bool failed_run = false;  // a child's run broke the model's rules (RunFailed): exit 3
  auto reap = [&] {
    const auto [pid, seed] = running.front();
    running.erase(running.begin());
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0) && failure.empty()) {
      std::error_code ec;
      failed_run = WIFEXITED(status) && WEXITSTATUS(status) == 4;
      failure = std::filesystem::exists(result_file(seed), ec) ? read_file(result_file(seed))
                                                               : "the calibration run of seed " + std::to_string(seed) +
                                                                     " ended abnormally (status " +
                                                                     std::to_string(status) + ")";
    }
  };
  for (int seed = 0; seed < seeds; ++seed) {
    std::error_code ec;
    std::filesystem::remove(result_file(seed), ec);
    if (static_cast<int>(running.size()) >= jobs) reap();
    std::fflush(nullptr);  // nothing buffered is written twice
    const pid_t pid = fork();
    if (pid < 0) throw Error("calibration: fork failed: " + std::string(std::strerror(errno)));
    if (pid == 0) {  // the child: one SUMO run, its sums to a file, then out without cleanup
      end_with_parent(parent);
      int rc = 0;
      try {
        const SeedRun r =
            run_uncontrolled(schedule, network, files, speed, seed, step, work / ("seed-" + std::to_string(seed)));
        write_file_atomic(result_file(seed), seed_run_text(r));
      } catch (const std::exception& e) {
        try {
          write_file_atomic(result_file(seed), "calibration run of seed " + std::to_string(seed) + ": " + e.what());
        } catch (const std::exception&) {  // nothing more to tell
        }
        rc = dynamic_cast<const RunFailed*>(&e) != nullptr ? 4 : 3;
      }
      std::_Exit(rc);
    }
    running.emplace_back(pid, seed);
  }
  while (!running.empty()) reap();
  if (!failure.empty()) {
    if (failed_run) throw RunFailed(failure);
    throw Error(failure);
  }
  for (int seed = 0; seed < seeds; ++seed) out.push_back(parse_seed_run(read_file(result_file(seed)), n, result_file(seed)));
  return out;
}

}  // namespace

Calibration calibrate(const Schedule& schedule, const Network& network, const NetworkFiles& files, int rounds,
                      int seeds, const std::filesystem::path& work, double step, int jobs, double tolerance,
                      const std::vector<double>& start, const CalibrationProgress& progress) {
  const Scenario& s = schedule.scenario();
  const int n = s.station_count();
  if (rounds < 1 || seeds < 1) throw Error("calibration needs at least one round of one seed");
  // The target: the abstract corridor's mean uncontrolled run time r_j + E[w_j] (Eq. 3).
  const DisturbanceModel delays(schedule);
  std::vector<double> target(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j)
    target[static_cast<size_t>(j)] = s.stations[static_cast<size_t>(j)].run_time + delays.delay_mean(j);
  std::vector<double> speed = start;
  if (speed.size() != static_cast<size_t>(n)) {
    speed.assign(static_cast<size_t>(n), 0.0);
    for (size_t j = 0; j < speed.size(); ++j) speed[j] = std::min(kLaneSpeed, 1.15 * s.stations[j].length / target[j]);
  }
  for (double& v : speed) v = std::clamp(v, 0.5, kBusMaxSpeed);
  std::vector<std::vector<CalibrationPoint>> history(static_cast<size_t>(n));
  Calibration best;
  best.max_relative_error = std::numeric_limits<double>::infinity();
  std::vector<double> round_errors;
  for (int round = 0; round < rounds; ++round) {
    const std::vector<SeedRun> runs = run_round(schedule, network, files, speed, seeds, step, work, jobs);
    Calibration cal;
    cal.speed = speed;
    cal.target = target;
    cal.seeds = seeds;
    cal.run_time.assign(static_cast<size_t>(n), 0.0);
    double worst = 0.0, total = 0.0, total_goal = 0.0, noise = 0.0;
    for (int j = 0; j < n; ++j) {
      const auto sj = static_cast<size_t>(j);
      const Station& st = s.stations[sj];
      double sum = 0.0;
      int count = 0;
      std::vector<double> means;  // per seed
      for (const SeedRun& r : runs) {
        sum += r.sum[sj];
        count += r.count[sj];
        if (r.count[sj] > 0) means.push_back(r.sum[sj] / r.count[sj]);
      }
      const double T = sum / std::max(1, count), goal = target[sj];
      cal.run_time[sj] = T;
      worst = std::max(worst, std::fabs(T - goal) / goal);
      total += T;
      total_goal += goal;
      if (means.size() >= 2) {  // standard error of the mean over seeds
        double m = 0.0, v = 0.0;
        for (double x : means) m += x;
        m /= static_cast<double>(means.size());
        for (double x : means) v += (x - m) * (x - m);
        v /= static_cast<double>(means.size() - 1);
        noise = std::max(noise, std::sqrt(v / static_cast<double>(means.size())) / goal);
      }
      history[sj].push_back({st.length / speed[sj], T});
    }
    cal.max_relative_error = worst;
    cal.mean_relative_error = std::fabs(total - total_goal) / total_goal;
    cal.sampling_error = noise;
    round_errors.push_back(worst);
    if (progress) progress(round + 1, rounds, worst);
    if (worst < best.max_relative_error) best = cal;
    if (worst <= tolerance) break;
    if (round + 1 == rounds) break;
    for (int j = 0; j < n; ++j) {
      const auto sj = static_cast<size_t>(j);
      const Station& st = s.stations[sj];
      const double drive = next_drive_time(history[sj], target[sj], st.length / kBusMaxSpeed, st.length / 0.5);
      speed[sj] = st.length / drive;
    }
  }
  best.round_max_error = round_errors;
  best.rounds = static_cast<int>(round_errors.size());
  return best;
}

std::string calibration_json(const Calibration& c, const std::string& scenario_hash) {
  nlohmann::ordered_json j;
  j["scenario_hash"] = scenario_hash;
  j["rounds"] = c.rounds;
  j["max_relative_error"] = c.max_relative_error;
  j["mean_relative_error"] = c.mean_relative_error;
  j["sampling_error"] = c.sampling_error;
  j["seeds"] = c.seeds;
  j["round_max_error"] = c.round_max_error;
  j["speed"] = c.speed;
  j["target_run_time"] = c.target;
  j["run_time"] = c.run_time;
  return j.dump(2) + "\n";
}

bool load_calibration(const std::filesystem::path& file, const std::string& scenario_hash, int stations,
                      Calibration& out) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return false;
  try {
    const auto j = nlohmann::json::parse(read_file(file));
    if (j.at("scenario_hash").get<std::string>() != scenario_hash) return false;
    Calibration c;
    c.rounds = j.at("rounds").get<int>();
    c.max_relative_error = j.at("max_relative_error").get<double>();
    c.mean_relative_error = j.at("mean_relative_error").get<double>();
    c.sampling_error = j.at("sampling_error").get<double>();
    c.seeds = j.at("seeds").get<int>();
    c.round_max_error = j.at("round_max_error").get<std::vector<double>>();
    c.speed = j.at("speed").get<std::vector<double>>();
    c.target = j.at("target_run_time").get<std::vector<double>>();
    c.run_time = j.at("run_time").get<std::vector<double>>();
    if (c.speed.size() != static_cast<size_t>(stations)) return false;
    for (double v : c.speed)
      if (!(v > 0 && v <= 100)) return false;
    out = std::move(c);
    return true;
  } catch (const std::exception& e) {
    throw Error(file.string() + ": not a calibration file (" + e.what() + "); delete it to recalibrate");
  }
}

}  // namespace debunch::sumo

namespace debunch::sumo {

Prepared prepare(const Schedule& schedule, const std::filesystem::path& dir, double step, int rounds, int seeds,
                 int jobs, const CalibrationProgress& progress) {
  const Scenario& s = schedule.scenario();
  Prepared out;
  out.network = plan_network(s);
  out.files = network_files(dir);
  // The network's identity: the scenario's hash (the [signals] table included) and the
  // generator's version (2: the depot; 3: stops that hold the fleet where it lays over); the calibration's adds its own version (3: secant
  // rounds to within 1.5% of r_j + E[w_j], the bracket over the last rounds) and the step length.
  const std::string stamp = "debunch-sumo-network-3 " + scenario_hash(s);
  const std::filesystem::path stamp_file = dir / "network.stamp";
  std::error_code ec;
  const bool have = std::filesystem::exists(out.files.net, ec) && std::filesystem::exists(stamp_file, ec) &&
                    read_file(stamp_file) == stamp + "\n";
  if (!have) {
    write_network(schedule, out.network, dir);
    write_file_atomic(stamp_file, stamp + "\n");
    out.generated = true;
  }
  const std::string key = "debunch-sumo-calibration-3 " + scenario_hash(s) + " step " + format_double(step);
  const std::filesystem::path cal_file = dir / "calibration.json";
  if (out.generated || !load_calibration(cal_file, key, s.station_count(), out.calibration)) {
    // A stale calibration.json (another version, step or network) gives the starting speeds.
    std::vector<double> start;
    try {
      if (std::filesystem::exists(cal_file, ec)) {
        const auto old = nlohmann::json::parse(read_file(cal_file));
        start = old.at("speed").get<std::vector<double>>();
      }
    } catch (const std::exception&) {  // unreadable: start from l_j / r_j
      start.clear();
    }
    out.calibration =
        calibrate(schedule, out.network, out.files, rounds, seeds, dir / "calibration-work", step, jobs,
                  kCalibrationTolerance, start, progress);
    write_file_atomic(cal_file, calibration_json(out.calibration, key));
    out.calibrated = true;
  }
  return out;
}

}  // namespace debunch::sumo
