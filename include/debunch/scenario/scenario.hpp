// The corridor scenario: everything a run needs to know about the line, as read from a
// scenario file (model.md §5) and validated once. Immutable after validation.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace debunch {

// One station j and the segment j -> (j+1) mod N that leaves it (model.md §2.1).
struct Station {
  double run_time = 0.0;     // r_j, s: mean running time of segment j
  double demand_rate = 0.0;  // beta_j: seconds of dwell per second of headway
  double slack = 10.0;       // s_j, s
  double volume_cost = 1.0;  // q_j >= 0 (Eq. 15-16)
  double length = 0.0;       // l_j, m (default 4.0 * run_time)
  double speed_min = 3.88;   // v_min,j, m/s
  double speed_max = 4.14;   // v_max,j, m/s
  int signals = 1;           // n_j, signalized intersections on segment j
  bool timepoint = false;    // model.md §2.4: the bus does not leave before its time (j != 0)
};

enum class TerminalRule { Schedule, Layover };  // model.md §2.4

enum class DelayDistribution { TruncatedNormal, Uniform, None, Empirical };
enum class DemandDistribution { Uniform, None };

// Delay w on a move (model.md §2.3).
struct DelayModel {
  DelayDistribution distribution = DelayDistribution::TruncatedNormal;
  double mean = 0.0;           // mu_0: mean of the normal before truncation
  double std = 10.0;           // sigma
  double min = -5.0;           // w_min (also the uniform's lower bound)
  double max = 30.0;           // w_max
  double volume_shift = 10.0;  // kappa
  // phi in [0, 1): correlation of consecutive buses' delays on a segment (model.md §2.3,
  // "Correlated delays"); 0 = independent draws, the paper.
  double correlation = 0.0;
  std::string file;            // empirical: CSV with columns segment,delay
  // empirical: observed delays per segment (index = segment j), filled by the loader.
  std::vector<std::vector<double>> samples;
};

// Demand noise delta-beta per visit (model.md §2.3).
struct DemandModel {
  DemandDistribution distribution = DemandDistribution::Uniform;
  double min = -0.02;
  double max = 0.02;
};

struct ControlLimits {  // model.md §2.5
  double hold_max = 20.0;            // b_max, s
  double signal_max = 20.0;          // g_max, s per signal
  double volume_saturation = 100.0;  // q_sat
};

struct RewardWeights {  // model.md §2.6, alpha_1, alpha_2, alpha_b, alpha_k, alpha_c
  double schedule = 0.01;
  double headway = 0.01;
  double hold = 0.01;
  double signal = 0.01;
  double cruise = 0.01;
};

// Passenger mode (model.md §9): riders one by one instead of the paper's dwell beta~ h.
enum class DoorRule { Parallel, Serial };

struct Passengers {
  std::vector<double> arrival_rate;  // lambda_j, passengers per second at station j
  std::vector<double> alight_share;  // a_j in [0, 1] (a_0 unused: nobody rides through the terminal)
  double board_time = 2.0;           // b, s per boarding passenger
  double alight_time = 1.0;          // b_a, s per alighting passenger
  double dead_time = 0.0;            // s, when anyone boards or alights
  DoorRule doors = DoorRule::Parallel;
  int capacity = 0;                  // C, riders aboard at most; 0: unlimited
};

// Where the stations are, for a line imported from a real feed (model.md §10): optional
// `[stations]` arrays `id`, `name`, `lat`, `lon` (each empty when absent, else one entry
// per station). Not part of the model: they label outputs and figures, never change a run.
struct StationLabels {
  std::vector<std::string> id;    // stop ids exactly as in the feed
  std::vector<std::string> name;  // stop names
  std::vector<double> lat;        // degrees, WGS 84
  std::vector<double> lon;
};

// The `[source]` table of an imported scenario (model.md §10): string keys and values in file
// order (feed, sha256, route, date, window, importer flags, ...). Provenance only.
struct SourceEntry {
  std::string key;
  std::string value;
};

// The optional `[signals]` table (docs/sumo.md): the fixed-time plan of every signalized
// intersection and the background traffic when a scenario runs in SUMO. The abstract
// corridor of model.md §2 never reads it. Two phases per intersection, each followed by
// `yellow`: the corridor's green, then the cross street's (cycle - green - 2 yellow).
// Per-segment fields hold one entry per station (segment j) once read.
struct SignalPlan {
  double cycle = 90.0;                 // s
  double yellow = 3.0;                 // s, after each green
  double min_green = 10.0;             // s: the least green priority may leave either street
  std::vector<double> green;           // s, corridor green of segment j's signals (default 50)
  std::vector<double> offset;          // s, offset of segment j's signals (default 0)
  double corridor_saturation = 0.5;    // V/C of the corridor approach (x_c)
  double cross_saturation_min = 0.1;   // bounds of the cross street's V/C, see docs/sumo.md
  double cross_saturation_max = 0.9;
  double saturation_flow = 1800.0;     // veh/h per lane of green
};

struct Scenario {
  std::string name;
  std::string description;
  std::string source;     // where it was read from (file path or built-in name), for messages
  int buses = 0;          // M
  double headway = 0.0;   // H, s
  int loops = 1;          // L
  TerminalRule terminal = TerminalRule::Schedule;
  std::vector<Station> stations;  // N, in route order; station 0 is the terminal
  DelayModel delay;
  DemandModel demand;
  ControlLimits control;
  RewardWeights reward;
  // Set in passenger mode (model.md §9). Then stations[j].demand_rate holds the planned
  // beta_j = lambda_j b and the demand noise is not drawn (demand.distribution = None).
  std::optional<Passengers> passengers;
  StationLabels labels;               // optional (model.md §10)
  std::optional<SignalPlan> signal_plan;  // optional [signals] (SUMO backend only)
  std::vector<SourceEntry> provenance;  // the [source] table, optional (model.md §10)

  int station_count() const { return static_cast<int>(stations.size()); }
  // Visits per bus: p = 0 ... L*N (model.md §2.1).
  int visits_per_bus() const { return loops * station_count() + 1; }
};

// Limits that keep a bad file from exhausting the machine or the clock's precision
// (refused with an error naming the key or line; scenarios/README.md lists them).
inline constexpr double kMaxSeconds = 1e5;      // any time, bound or delay magnitude (s)
inline constexpr double kMaxLength = 1e7;       // segment length (m)
inline constexpr int kMaxStations = 10000;      // stations on the loop
inline constexpr long long kMaxVisits = 1000000;  // visits per run: M (L N + 1), by default
inline constexpr long long kMaxVisitsAllowed = 100000000;  // what --max-visits may raise it to
inline constexpr double kMaxWeight = 1e6;       // reward weights alpha and volume costs q_j
// A run whose clock passes this has diverged: everything but the dwell adds at most a few
// kMaxSeconds per visit (< 10^12 s over kMaxVisits), so only dwell feeding on headway
// (beta~ h, model.md §2.4) gets there in a run of the default size; 10^12 s is 31,700 years of
// service, and a double still resolves 0.1 ms there. Simulation reports it as an error
// instead of writing infinities.
inline constexpr double kMaxClock = 1e12;       // s
// Passenger mode: at most this many riders expected per run (sum_j lambda_j x the run's
// scheduled length), so the rider counters (32-bit per station) cannot wrap and the
// queues stay within memory (8 bytes per waiting rider).
inline constexpr double kMaxRiders = 1e7;

// r_j - n_j g_max - c_save_j: the least time the move from station j can take before its
// delay is added (model.md §2.4, §2.5); a move with delay w takes at least this + w.
double shortest_move_before_delay(const Scenario& s, int station);

// A stable 64-bit fingerprint of every field that changes the model (not name or
// description), written as 16 hex digits. Two files that parse to the same scenario
// have the same hash.
std::string scenario_hash(const Scenario& s);

// The limits a caller may raise on purpose (the CLI's --max-visits).
struct ScenarioLimits {
  long long max_visits = kMaxVisits;  // in [1, kMaxVisitsAllowed]
};

// Checks the cross-field rules of model.md §2 and 5 that a parsed scenario must satisfy
// (positive times, ordered bounds, moves of positive length, enough buses for the loop).
// Throws debunch::Error naming `source` and the offending key.
void validate(const Scenario& s, const std::string& source, const ScenarioLimits& limits = {});

}  // namespace debunch
