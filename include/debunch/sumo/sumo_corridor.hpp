// The corridor in SUMO through libsumo (docs/sumo.md): the step interface of
// corridor.hpp over a microscopic simulation, so every controller runs unchanged.
//
// - Arrivals: the buses' stop starts, one visit each, handled in time order (ties by bus).
// - Dwell: the scenario's demand rule D = max(0, (beta_j + delta-beta) h) with the demand
//   noise of the run's trace (the same draws as the abstract world for the seed). In
//   passenger mode (model.md §9) the riders of the trace's rider_seed, served at the bus's SUMO
//   arrival by the abstract world's own rules (RiderQueues), and D = RiderModel::dwell(B, A).
// - Holding: the stop's duration is set at the arrival (departure = a + D + u_b, and the
//   terminal rule of model.md §2.4).
// - Signal control: u_k spread evenly over the segment's signals; about 30 s before a
//   signal, for u_k < 0 (priority) green extension or early green by at most that share,
//   for u_k > 0 (the bus held at the signal, model.md §2.5) red extension when the bus would
//   meet red; clipped so neither street gets less than [signals].min_green; the next
//   phases of the other street absorb it so the signal's offset is back within a cycle.
// - Cruise: the bus's maximum speed on segment j is l_j / (l_j / v_j + u_c), v_j the
//   calibrated free speed.
// - The delay w of a move is the observed residual run time a_{p+1} - dep_p - r_j - u_k - u_c.
//
// libsumo runs one simulation per process: a second SumoCorridor may start only after the
// first was destroyed (else debunch::Error).
#pragma once

#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/sim/simulation.hpp"
#include "debunch/sumo/network.hpp"

namespace debunch::sumo {

struct SumoRunOptions {
  uint64_t seed = 0;          // SUMO's --seed (background traffic, drivers)
  double step = 1.0;          // s, SUMO's step length
  double lookahead = 30.0;    // s before a signal at which priority is requested
  std::vector<double> speed;  // m/s, free bus speed per segment (calibration); empty: l_j / r_j
  bool tripinfo = true;       // collect the cars' time loss (mean_cross_street_delay)
  std::filesystem::path work; // where SUMO writes its trip info (a run's own directory)
  // Called after every SUMO step with the clock (tests, time-space diagrams); may query
  // libsumo but must not change the simulation.
  std::function<void(double)> on_step;
  // SUMO's --time-to-teleport, s; < 0: never. A teleport moves a jammed vehicle past the
  // jam and so past a bus's stop; buses are never jammed for good on these networks (the
  // stops where they lay over hold the fleet), so none by default.
  double time_to_teleport = -1.0;
};

// Extra measures of a SUMO run.
struct SumoMeasures {
  double mean_cross_street_delay = 0.0;  // s per cross-street car: SUMO's time loss, mean
  double mean_along_delay = 0.0;         // s per car along the corridor
  int cross_vehicles = 0;
  int teleports = 0;                     // SUMO teleports of any vehicle (should be 0)
  double simulated_seconds = 0.0;
};

// SUMO let a bus miss the stop of one of its visits (it stopped elsewhere first, or SUMO
// dropped the stop, as when it teleports a jammed bus past it): the run cannot go on, as
// every later visit would be another stop's. The message names the bus, the visit, the
// stop and the cause; the records of the visits made so far are kept.
class MissedStop : public RunFailed {
 public:
  MissedStop(int bus, int visit, std::string stop, std::string cause, double time);
  int bus = 0, visit = 0;
  std::string stop, cause;
  double time = 0.0;  // SUMO's clock when it was found
};

// In a child just forked from `parent` (getpid() before the fork): the child is killed when
// the parent ends (PR_SET_PDEATHSIG), and ends at once if the parent ended already.
void end_with_parent(int parent);

class SumoCorridor final : public Corridor {
 public:
  SumoCorridor(const Schedule& schedule, const Network& network, NetworkFiles files, SimulationOptions options,
               SumoRunOptions run);
  ~SumoCorridor() override;
  SumoCorridor(const SumoCorridor&) = delete;
  SumoCorridor& operator=(const SumoCorridor&) = delete;
  SumoCorridor(SumoCorridor&&) = delete;
  SumoCorridor& operator=(SumoCorridor&&) = delete;

  // Starts SUMO for a run on these draws (the demand noise is read; delays come from SUMO).
  void reset(const Trace& trace) override;

  const DecisionContext* next() override;
  void act(const Forces& u) override;
  const std::vector<LandedMove>& landed() const override { return state_.landed(); }
  bool finished() const override { return finished_; }
  const Schedule& schedule() const override { return *schedule_; }
  const SimulationOptions& options() const override { return state_.options(); }
  std::span<const int> last_visits() const override { return state_.last_visits(); }
  std::span<const double> last_arrivals() const override { return state_.last_arrivals(); }
  double arrival(int bus, int visit) const override { return state_.arrival(bus, visit); }
  const std::vector<double>& arrivals_at(int visit) const override { return state_.arrivals_at(visit); }

  const std::vector<VisitRecord>& records() const override { return state_.records(); }
  // The visits made so far per bus (last_visits(): -1 before the dispatch): after a
  // RunFailed, the records worth writing are those.
  const VisitRecord& record(int bus, int visit) const { return state_.record(bus, visit); }
  // After the run (finished()): closes SUMO and reads the trip info.
  SumoMeasures finish();

  // For tests: the signal actions taken so far.
  enum class SignalAction { GreenExtension, EarlyGreen, RedExtension };
  struct PriorityAction {
    int signal = 0;       // index into Network::signals
    double time = 0.0;
    int phase = 0;        // the phase when it was applied
    double seconds = 0.0; // green extension (> 0), early green (< 0), red extension (> 0)
    SignalAction kind = SignalAction::GreenExtension;
  };
  const std::vector<PriorityAction>& priority_actions() const { return actions_; }
  double time() const;   // SUMO's clock (on_step, priority actions, signals)
  // The corridor's clock (arrivals, departures, the schedule): SUMO's minus one step, as a
  // bus inserted at SUMO's i H has reached the depot's stop one step later (docs/sumo.md).
  double clock() const;

 private:
  struct Arrival {
    double time;
    int bus;
  };
  struct Pending {           // a phase duration to set when the phase starts (offset kept)
    int phase = -1;
    double duration = 0.0;
  };
  struct Move {              // the forces of a bus's current move
    bool moving = false;
    int segment = 0;
    double share = 0.0;      // s per signal: u_k / n_j (< 0 priority, > 0 held at the signal)
    std::vector<char> served;
  };
  void step();
  [[noreturn]] void missed(int bus, const std::string& stopped_at);
  void check_next_stop(int bus, const char* when);
  void request_priority(int bus, Move& m);
  struct SignalNow {          // a signal as a request finds it
    const Signal* sg = nullptr;
    double now = 0.0;
    int phase = 0;
    double rem = 0.0;          // s left in this phase
    double to_green = 0.0;     // s to the corridor's next green (the rest of the cycle when green)
    int cross = 2, phases = 4; // the cross street's green phase; phases per cycle
    std::array<double, 4> nominal{};  // the plan's phase durations
  };
  std::optional<SignalNow> free_signal(int si) const;
  void granted(int si, const SignalNow& v, double seconds, SignalAction kind);
  bool apply_priority(int si, double saving, double eta);
  bool apply_red_extension(int si, double hold, double eta);
  void keep_plans();
  void close();

  const Schedule* schedule_;
  const Network* net_;
  NetworkFiles files_;
  CorridorState state_;  // the arrival rules' state (arrival_rules.hpp), as in Simulation
  SumoRunOptions run_;
  const Trace* trace_ = nullptr;
  int n_ = 0, visits_ = 0;
  std::vector<int> next_visit_;
  std::vector<Arrival> queue_;                 // arrivals of the last step not yet handled
  std::vector<Move> moves_;
  std::vector<std::string> bus_ids_;
  std::vector<std::string> bus_lane_;          // per bus: its lane at the last step
  std::vector<double> bus_waiting_;            // per bus: its waiting time at the last step
  std::vector<std::string> teleport_;          // per bus: its last teleport on this move, told
  std::string expected_stop(int visit) const;
  std::vector<std::vector<Pending>> pending_;  // per signal
  std::vector<int> last_phase_;                // per signal
  std::vector<double> busy_until_;             // per signal: no new request before this
  std::vector<double> speed_;                  // free speed per segment
  std::vector<PriorityAction> actions_;
  int done_ = 0;
  int teleports_ = 0;
  double limit_ = 0.0;
  double depot_extra_ = 0.0;  // m: the first move (from the depot's stop) is this much longer
  bool started_ = false;
  bool decision_ = false;
  bool finished_ = false;
};

// Free bus speeds per segment so that the mean uncontrolled run time matches the abstract
// corridor's, r_j + E[w_j] (Eq. 3 with u = 0; E[w_j] = DisturbanceModel::delay_mean)
// (calibration.json, docs/sumo.md). Each round runs the uncontrolled (`none`)
// runs of seeds 0 ... seeds-1 (the same seeds every round), `jobs` of them at a time as
// forked child processes (libsumo: one simulation per process); then every segment's drive
// time l_j / v_j takes one step of next_drive_time. It stops once the worst segment is
// within `tolerance` of its target, or after `rounds`; the best round's speeds are kept. It
// starts from `start` (m/s per segment) when given, else from min(1.15 l_j / T*_j, 13.89 m/s).
inline constexpr double kCalibrationTolerance = 0.015;  // where the rounds stop
inline constexpr double kCalibrationTarget = 0.03;      // within 3%
struct Calibration {
  std::vector<double> speed;      // m/s per segment
  std::vector<double> target;     // s, T*_j = r_j + E[w_j]: the abstract corridor's mean run time
  std::vector<double> run_time;   // s, mean uncontrolled run time per segment (the kept round)
  double max_relative_error = 0.0;  // max_j |run_time_j - T*_j| / T*_j (the kept round)
  double mean_relative_error = 0.0; // |sum_j run_time_j - sum_j T*_j| / sum_j T*_j
  // max_j of the standard error of run_time_j over the seeds, relative to r_j (the kept
  // round; 0 with one seed), relative to T*_j: the noise of the calibration's own measurement.
  double sampling_error = 0.0;
  std::vector<double> round_max_error;  // max_j relative error of every round run
  int rounds = 0;                       // rounds run
  int seeds = 0;
};

// One calibration round of a segment: its drive time l_j / v_j and the mean run time seen.
struct CalibrationPoint {
  double drive = 0.0;
  double run_time = 0.0;
};
// The next drive time for a segment whose rounds so far are `history` (oldest first) and
// whose target run time is `target`: a secant step through the last two points (T rises
// with the drive time; a slope outside [0.25, 4], or one point only, takes slope 1, i.e.
// the loss T - drive held fixed), kept strictly inside the bracket of the last
// kBracketRounds rounds (the largest drive with T < target, the smallest with T > target;
// bisection when the step leaves it), and within [lo, hi].
inline constexpr size_t kBracketRounds = 4;
double next_drive_time(const std::vector<CalibrationPoint>& history, double target, double lo, double hi);

// Called after each round with (round, rounds at most, that round's worst relative error).
using CalibrationProgress = std::function<void(int, int, double)>;
Calibration calibrate(const Schedule& schedule, const Network& network, const NetworkFiles& files,
                      int rounds, int seeds, const std::filesystem::path& work, double step = 1.0, int jobs = 1,
                      double tolerance = kCalibrationTolerance, const std::vector<double>& start = {},
                      const CalibrationProgress& progress = {});
std::string calibration_json(const Calibration& c, const std::string& scenario_hash);
// Reads calibration.json; returns false when absent or made for another scenario.
bool load_calibration(const std::filesystem::path& file, const std::string& scenario_hash, int stations,
                      Calibration& out);

}  // namespace debunch::sumo

namespace debunch::sumo {

// A scenario's network in `dir`, generated (and netconvert run) unless `dir` already holds
// the one of this scenario, and its calibration (calibration.json), computed with
// `rounds` rounds of `seeds` uncontrolled runs unless stored for this scenario and step.
struct Prepared {
  Network network;
  NetworkFiles files;
  Calibration calibration;
  bool generated = false;   // the network was (re)written now
  bool calibrated = false;  // the calibration was computed now
};
// `jobs`: calibration runs at a time (child processes).
Prepared prepare(const Schedule& schedule, const std::filesystem::path& dir, double step, int rounds, int seeds,
                 int jobs = 1, const CalibrationProgress& progress = {});

}  // namespace debunch::sumo
