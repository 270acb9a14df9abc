// A scenario as a SUMO network (docs/sumo.md): the corridor as a one-way ring of
// two-lane edges with the segment lengths l_j, a bus stop per station, n_j fixed-time
// signals per segment with a one-way cross street each, background traffic along and
// across derived from the volume cost q_j, and the buses dispatched as the schedule says.
// Plain data and XML text only: this part needs no SUMO library (netconvert is run as a
// program by write_network).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "debunch/model/schedule.hpp"

namespace debunch::sumo {

// Geometry constants of the generated network (docs/sumo.md).
inline constexpr double kStopStart = 5.0;    // m from the station: the bus stop area ...
inline constexpr double kStopEnd = 45.0;     // ... room for three 12 m buses
// Where buses lay over (the terminal, timepoints: model.md §2.4) the stop is longer: room
// for every bus of the fleet, kBusSpace m a bus, as far as the segment's first edge allows
// (up to kStopMargin m before its end).
inline constexpr double kBusSpace = 14.5;    // m: a 12 m bus and its 2.5 m minimum gap
inline constexpr double kStopMargin = 10.0;  // m left free before the next junction
inline constexpr double kMinPiece = 60.0;    // m: the shortest edge between two junctions
inline constexpr double kCrossLength = 150.0;  // m of cross street on each side of a signal
inline constexpr double kLaneSpeed = 13.89;  // m/s (50 km/h) on the corridor and cross streets
// Buses may drive faster than the lane limit where the calibration needs it: their vType
// has maxSpeed kBusMaxSpeed and speedFactor kBusMaxSpeed / kLaneSpeed, so the speed set per
// segment (Vehicle::setMaxSpeed) is the one that binds, up to kBusMaxSpeed.
inline constexpr double kBusMaxSpeed = 20.0;  // m/s
// The calibration's defaults (docs/sumo.md), for `debunch sumo` and the Python Env alike:
// at most this many rounds of this many uncontrolled runs each.
inline constexpr int kCalibrationRounds = 10;
inline constexpr int kCalibrationSeeds = 4;
// The depot (docs/sumo.md): a one-lane bus-only edge ending at the terminal's node s0, with
// its own stop for visit 0, so a bus enters at its dispatch even when the terminal's stop
// is full of buses waiting for their scheduled departure.
inline constexpr double kDepotLength = 40.0;     // m
inline constexpr double kDepotStopStart = 8.0;   // m: room for two buses ...
inline constexpr double kDepotStopEnd = 38.0;    // ... a bus is inserted with its front here

struct Signal {
  std::string id;         // the junction and its traffic light: "t<j>_<k>"
  int segment = 0;        // j
  int index = 0;          // k = 0 ... n_j - 1 along the segment
  double position = 0.0;  // m from station j: l_j (k + 1) / (n_j + 1)
  double green = 0.0;     // s, corridor green (phase 0)
  double cross_green = 0.0;  // s, cross-street green (phase 2)
  double offset = 0.0;    // s, SUMO's tlLogic offset
  double cross_flow = 0.0;   // veh/h on the cross street
  double cross_saturation = 0.0;  // its V/C
};

struct Network {
  SignalPlan plan;                         // the scenario's [signals], or the defaults
  std::vector<std::vector<std::string>> edges;  // per segment j, in driving order
  std::vector<std::vector<double>> piece_length;  // m, per segment, per edge
  std::vector<std::string> stops;          // per station j: on edges[j][0]
  std::vector<double> stop_end;            // per station j: m, the stop spans kStopStart ... this
  std::vector<int> stop_room;              // per station j: the buses it holds at once
  std::string depot_edge = "depot";        // feeds s0, the start of edges[0][0]
  std::string depot_stop = "depot";        // visit 0 of every bus
  std::vector<std::vector<int>> signals_of;  // per segment: indices into `signals`
  std::vector<Signal> signals;
  std::vector<double> along_flow;          // veh/h entering each segment (both lanes)
};

// The plan of `s`'s network. Throws debunch::Error when a segment is too short for its
// signals (every edge needs kMinPiece m).
Network plan_network(const Scenario& s);

// The plain XML files netconvert reads, and the bus stops, routes and SUMO configuration.
std::string nodes_xml(const Scenario& s, const Network& net);
std::string edges_xml(const Network& net);
std::string connections_xml(const Network& net);
std::string tll_xml(const Network& net);
std::string stops_xml(const Network& net);
// Background flows (random arrivals, SUMO's seed) until `end` s, then the buses with one
// stop per visit (visit 0 at the depot's stop), each bus inserted at SUMO's time i H, its
// scheduled first arrival: it has reached the stop one step later, which is i H on the
// corridor's clock (SumoCorridor: SUMO's clock minus one step).
std::string routes_xml(const Schedule& schedule, const Network& net, double end);

// The files SUMO needs, in `dir` (e.g. OUT/sumo).
struct NetworkFiles {
  std::filesystem::path net, routes, stops, config;
};
NetworkFiles network_files(const std::filesystem::path& dir);

// Writes every file into `dir` and runs netconvert (SUMO_HOME set to /usr/share/sumo
// when unset). Throws debunch::Error when netconvert is missing or fails.
NetworkFiles write_network(const Schedule& schedule, const Network& net, const std::filesystem::path& dir);

// The last time background traffic is generated: the last scheduled arrival plus margin.
double traffic_end(const Schedule& schedule);

}  // namespace debunch::sumo
