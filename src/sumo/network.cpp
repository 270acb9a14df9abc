// The SUMO network of a scenario (the choices are written down in docs/sumo.md).
#include "debunch/sumo/network.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"

namespace debunch::sumo {

namespace {

std::string num(double x) { return format_double(x); }

std::string edge_id(int j, int k) { return fmt::format("c{}_{}", j, k); }
std::string station_node(int j) { return fmt::format("s{}", j); }

// The default plan: every segment's green 50 s, offset 0 (SignalPlan's defaults).
SignalPlan resolved_plan(const Scenario& s) {
  SignalPlan p = s.signal_plan.value_or(SignalPlan{});
  const size_t n = s.stations.size();
  if (p.green.size() != n) p.green.assign(n, 50.0);
  if (p.offset.size() != n) p.offset.assign(n, 0.0);
  return p;
}

}  // namespace

Network plan_network(const Scenario& s) {
  Network net;
  net.plan = resolved_plan(s);
  const SignalPlan& p = net.plan;
  const int n = s.station_count();
  net.edges.resize(static_cast<size_t>(n));
  net.piece_length.resize(static_cast<size_t>(n));
  net.signals_of.resize(static_cast<size_t>(n));
  net.along_flow.resize(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    const Station& st = s.stations[static_cast<size_t>(j)];
    const int signals = st.signals;
    const double piece = st.length / (signals + 1);
    if (piece < kMinPiece)
      throw Error(fmt::format("{}: segment {} is {} m long with {} signals: SUMO needs at least {} m between "
                              "junctions (the bus stop takes {} m); lengthen it or lower [stations].signals",
                              s.source.empty() ? s.name : s.source, j, num(st.length), signals, num(kMinPiece),
                              num(kStopEnd)));
    for (int k = 0; k <= signals; ++k) {
      net.edges[static_cast<size_t>(j)].push_back(edge_id(j, k));
      net.piece_length[static_cast<size_t>(j)].push_back(piece);
    }
    const double g = p.green[static_cast<size_t>(j)];
    const double gx = p.cycle - g - 2 * p.yellow;
    // Corridor: V/C x_c on both lanes, capacity = saturation flow x green / cycle per lane
    // (the whole saturation flow on a segment without signals).
    const double share = signals > 0 ? g / p.cycle : 1.0;
    net.along_flow[static_cast<size_t>(j)] = 2.0 * p.corridor_saturation * p.saturation_flow * share;
    for (int k = 0; k < signals; ++k) {
      Signal sg;
      sg.id = fmt::format("t{}_{}", j, k);
      sg.segment = j;
      sg.index = k;
      sg.position = piece * (k + 1);
      sg.green = g;
      sg.cross_green = gx;
      sg.offset = p.offset[static_cast<size_t>(j)];
      // Eq. 15-16 with two phases, the corridor the major one: c_{j,k} = 1 + x_x / x_c, and
      // q_j = sum_k c_{j,k} spread evenly, so x_x = x_c (q_j / n_j - 1), within the bounds.
      const double x = p.corridor_saturation * (st.volume_cost / signals - 1.0);
      sg.cross_saturation = std::clamp(x, p.cross_saturation_min, p.cross_saturation_max);
      sg.cross_flow = sg.cross_saturation * p.saturation_flow * gx / p.cycle;
      net.signals_of[static_cast<size_t>(j)].push_back(static_cast<int>(net.signals.size()));
      net.signals.push_back(sg);
    }
    net.stops.push_back(fmt::format("stop{}", j));
    // A stop where buses lay over (the terminal; a timepoint) holds the whole fleet if the
    // first edge allows: a bus that finds a stop full queues behind it, on the road.
    const bool lays_over = j == 0 || st.timepoint;
    // SUMO stops a bus with its front in the stop, kBusSpace behind the one ahead: the
    // room is 1 + (end - start) / kBusSpace; the last of M buses stops wholly on the edge.
    const double wanted = lays_over ? kStopStart + kBusSpace * (s.buses - 1) + 13.0 : kStopEnd;
    const double end = std::max(kStopEnd, std::min(wanted, piece - kStopMargin));
    net.stop_end.push_back(end);
    net.stop_room.push_back(1 + static_cast<int>((end - kStopStart) / kBusSpace));
  }
  return net;
}

// Nodes on a circle whose circumference is the loop's length (edge lengths are given
// explicitly, so the drawing only sets the directions); cross streets run radially.
std::string nodes_xml(const Scenario& s, const Network& net) {
  double total = 0.0;
  for (const Station& st : s.stations) total += st.length;
  const double radius = total / (2 * std::numbers::pi);
  const double inner = std::max(radius - kCrossLength, 0.5 * radius);
  const double outer = radius + kCrossLength;
  std::string out = "<nodes>\n";
  auto at = [&](double along, double r) {
    const double a = 2 * std::numbers::pi * along / total;
    return std::pair{r * std::cos(a), r * std::sin(a)};
  };
  double along = 0.0;
  for (int j = 0; j < s.station_count(); ++j) {
    const auto [x, y] = at(along, radius);
    out += fmt::format("  <node id=\"{}\" x=\"{:.3f}\" y=\"{:.3f}\" type=\"priority\"/>\n", station_node(j), x, y);
    for (int si : net.signals_of[static_cast<size_t>(j)]) {
      const Signal& sg = net.signals[static_cast<size_t>(si)];
      const auto [tx, ty] = at(along + sg.position, radius);
      const auto [ox, oy] = at(along + sg.position, outer);
      const auto [ix, iy] = at(along + sg.position, inner);
      out += fmt::format("  <node id=\"{}\" x=\"{:.3f}\" y=\"{:.3f}\" type=\"traffic_light\" tl=\"{}\"/>\n", sg.id, tx,
                         ty, sg.id);
      out += fmt::format("  <node id=\"{}_out\" x=\"{:.3f}\" y=\"{:.3f}\" type=\"dead_end\"/>\n", sg.id, ox, oy);
      out += fmt::format("  <node id=\"{}_in\" x=\"{:.3f}\" y=\"{:.3f}\" type=\"dead_end\"/>\n", sg.id, ix, iy);
    }
    along += s.stations[static_cast<size_t>(j)].length;
  }
  // The depot's end: kDepotLength m before s0 along the ring's direction (counterclockwise
  // from angle 0), a few metres outside it, so the bus joins the ring almost straight.
  out += fmt::format("  <node id=\"depot\" x=\"{:.3f}\" y=\"{:.3f}\" type=\"dead_end\"/>\n", radius + 8.0,
                     -kDepotLength);
  return out + "</nodes>\n";
}

std::string edges_xml(const Network& net) {
  std::string out = "<edges>\n";
  const int n = static_cast<int>(net.edges.size());
  for (int j = 0; j < n; ++j) {
    const auto& sig = net.signals_of[static_cast<size_t>(j)];
    const size_t pieces = net.edges[static_cast<size_t>(j)].size();
    for (size_t k = 0; k < pieces; ++k) {
      const std::string from =
          k == 0 ? station_node(j) : net.signals[static_cast<size_t>(sig[k - 1])].id;
      const std::string to = k + 1 == pieces ? station_node((j + 1) % n) : net.signals[static_cast<size_t>(sig[k])].id;
      out += fmt::format("  <edge id=\"{}\" from=\"{}\" to=\"{}\" numLanes=\"2\" speed=\"{}\" length=\"{}\" "
                         "priority=\"2\"/>\n",
                         net.edges[static_cast<size_t>(j)][k], from, to, num(kLaneSpeed),
                         num(net.piece_length[static_cast<size_t>(j)][k]));
    }
  }
  out += fmt::format("  <edge id=\"{}\" from=\"depot\" to=\"{}\" numLanes=\"1\" speed=\"{}\" length=\"{}\" "
                     "priority=\"1\" allow=\"bus\"/>\n",
                     net.depot_edge, station_node(0), num(kLaneSpeed), num(kDepotLength));
  for (const Signal& sg : net.signals) {
    out += fmt::format("  <edge id=\"{0}_xin\" from=\"{0}_out\" to=\"{0}\" numLanes=\"1\" speed=\"{1}\" length=\"{2}\" "
                       "priority=\"1\"/>\n",
                       sg.id, num(kLaneSpeed), num(kCrossLength));
    out += fmt::format("  <edge id=\"{0}_xout\" from=\"{0}\" to=\"{0}_in\" numLanes=\"1\" speed=\"{1}\" length=\"{2}\" "
                       "priority=\"1\"/>\n",
                       sg.id, num(kLaneSpeed), num(kCrossLength));
  }
  return out + "</edges>\n";
}

// Straight on only: the corridor lane by lane, the cross street across (no turns).
std::string connections_xml(const Network& net) {
  std::string out = "<connections>\n";
  const int n = static_cast<int>(net.edges.size());
  for (int j = 0; j < n; ++j) {
    const auto& e = net.edges[static_cast<size_t>(j)];
    for (size_t k = 0; k < e.size(); ++k) {
      const std::string& to = k + 1 < e.size() ? e[k + 1] : net.edges[static_cast<size_t>((j + 1) % n)][0];
      for (int lane = 0; lane < 2; ++lane)
        out += fmt::format("  <connection from=\"{}\" to=\"{}\" fromLane=\"{}\" toLane=\"{}\"/>\n", e[k], to, lane, lane);
    }
  }
  for (const Signal& sg : net.signals)
    out += fmt::format("  <connection from=\"{0}_xin\" to=\"{0}_xout\" fromLane=\"0\" toLane=\"0\"/>\n", sg.id);
  out += fmt::format("  <connection from=\"{}\" to=\"{}\" fromLane=\"0\" toLane=\"0\"/>\n", net.depot_edge, net.edges[0][0]);
  return out + "</connections>\n";
}

// Two phases, each followed by yellow: links 0-1 the corridor's lanes, link 2 the cross street.
std::string tll_xml(const Network& net) {
  std::string out = "<tlLogics>\n";
  for (const Signal& sg : net.signals) {
    const double y = net.plan.yellow;
    out += fmt::format("  <tlLogic id=\"{}\" type=\"static\" programID=\"0\" offset=\"{}\">\n", sg.id, num(sg.offset));
    out += fmt::format("    <phase duration=\"{}\" state=\"GGr\"/>\n", num(sg.green));
    if (y > 0) out += fmt::format("    <phase duration=\"{}\" state=\"yyr\"/>\n", num(y));
    out += fmt::format("    <phase duration=\"{}\" state=\"rrG\"/>\n", num(sg.cross_green));
    if (y > 0) out += fmt::format("    <phase duration=\"{}\" state=\"rry\"/>\n", num(y));
    out += "  </tlLogic>\n";
  }
  for (const Signal& sg : net.signals) {
    const auto& e = net.edges[static_cast<size_t>(sg.segment)];
    for (int lane = 0; lane < 2; ++lane)
      out += fmt::format("  <connection from=\"{}\" to=\"{}\" fromLane=\"{}\" toLane=\"{}\" tl=\"{}\" linkIndex=\"{}\"/>\n",
                         e[static_cast<size_t>(sg.index)], e[static_cast<size_t>(sg.index) + 1], lane, lane, sg.id, lane);
    out += fmt::format("  <connection from=\"{0}_xin\" to=\"{0}_xout\" fromLane=\"0\" toLane=\"0\" tl=\"{0}\" "
                       "linkIndex=\"2\"/>\n",
                       sg.id);
  }
  return out + "</tlLogics>\n";
}

std::string stops_xml(const Network& net) {
  std::string out = "<additional>\n";
  for (size_t j = 0; j < net.stops.size(); ++j)
    out += fmt::format("  <busStop id=\"{}\" lane=\"{}_0\" startPos=\"{}\" endPos=\"{}\"/>\n", net.stops[j],
                       net.edges[j][0], num(kStopStart), num(net.stop_end[j]));
  out += fmt::format("  <busStop id=\"{}\" lane=\"{}_0\" startPos=\"{}\" endPos=\"{}\"/>\n", net.depot_stop,
                     net.depot_edge, num(kDepotStopStart), num(kDepotStopEnd));
  return out + "</additional>\n";
}

double traffic_end(const Schedule& schedule) {
  const Scenario& s = schedule.scenario();
  return schedule.arrival(s.buses - 1, schedule.visits_per_bus() - 1) + 2 * schedule.cycle_time() + 3600.0;
}

std::string routes_xml(const Schedule& schedule, const Network& net, double end) {
  const Scenario& s = schedule.scenario();
  const int n = s.station_count();
  std::string out = "<routes>\n";
  // Buses: no random speed deviation or dawdling (their speed is set per segment);
  // cars: SUMO's defaults (Krauss, sigma 0.5, speed factor deviation 0.1).
  out += fmt::format("  <vType id=\"bus\" vClass=\"bus\" length=\"12\" minGap=\"2.5\" accel=\"1.2\" decel=\"4\" "
                     "sigma=\"0\" maxSpeed=\"{}\" speedFactor=\"{:.6f}\" speedDev=\"0\" guiShape=\"bus\"/>\n",
                     num(kBusMaxSpeed), kBusMaxSpeed / kLaneSpeed);
  out += "  <vType id=\"car\" vClass=\"passenger\"/>\n";
  std::string loop;
  for (int j = 0; j < n; ++j)
    for (const std::string& e : net.edges[static_cast<size_t>(j)]) loop += (loop.empty() ? "" : " ") + e;
  std::string bus_edges;
  for (int l = 0; l < s.loops; ++l) bus_edges += (bus_edges.empty() ? "" : " ") + loop;
  bus_edges += " " + net.edges[0][0];  // the final arrival at the terminal
  out += fmt::format("  <route id=\"bus_route\" edges=\"{} {}\"/>\n", net.depot_edge, bus_edges);
  // Background traffic: along each segment (entering at the station, leaving at the next)
  // and across each signal; random arrivals with the mean flow (SUMO's seed).
  for (int j = 0; j < n; ++j) {
    std::string edges;
    for (const std::string& e : net.edges[static_cast<size_t>(j)]) edges += (edges.empty() ? "" : " ") + e;
    const double f = net.along_flow[static_cast<size_t>(j)];
    if (f <= 0) continue;
    out += fmt::format("  <flow id=\"along{}\" type=\"car\" begin=\"0\" end=\"{}\" probability=\"{}\" "
                       "departLane=\"free\" departSpeed=\"max\">\n    <route edges=\"{}\"/>\n  </flow>\n",
                       j, num(end), num(std::min(1.0, f / 3600.0)), edges);
  }
  for (const Signal& sg : net.signals) {
    if (sg.cross_flow <= 0) continue;
    out += fmt::format("  <flow id=\"cross_{0}\" type=\"car\" begin=\"0\" end=\"{1}\" probability=\"{2}\" "
                       "departSpeed=\"max\">\n    <route edges=\"{0}_xin {0}_xout\"/>\n  </flow>\n",
                       sg.id, num(end), num(std::min(1.0, sg.cross_flow / 3600.0)));
  }
  // Buses in dispatch order, one stop per visit p = 0 ... L N (model.md §2.1), visit 0 at the
  // depot's stop; inserted there at SUMO's i H, a bus has reached it one step later (the
  // corridor's i H). The durations are placeholders, each replaced by the decision at the
  // arrival.
  const int visits = schedule.visits_per_bus();
  for (int i = 0; i < s.buses; ++i) {
    out += fmt::format("  <vehicle id=\"bus{}\" type=\"bus\" route=\"bus_route\" depart=\"{}\" departLane=\"0\" "
                       "departPos=\"{}\" departSpeed=\"0\">\n",
                       i, num(schedule.arrival(i, 0)), num(kDepotStopEnd));
    for (int p = 0; p < visits; ++p)
      out += fmt::format("    <stop busStop=\"{}\" duration=\"{}\"/>\n",
                         p == 0 ? net.depot_stop : net.stops[static_cast<size_t>(p % n)], p + 1 < visits ? "100000" : "1");
    out += "  </vehicle>\n";
  }
  return out + "</routes>\n";
}

NetworkFiles network_files(const std::filesystem::path& dir) {
  return {dir / "net.net.xml", dir / "routes.rou.xml", dir / "stops.add.xml", dir / "debunch.sumocfg"};
}

NetworkFiles write_network(const Schedule& schedule, const Network& net, const std::filesystem::path& dir) {
  const Scenario& s = schedule.scenario();
  std::filesystem::create_directories(dir);
  write_file_atomic(dir / "nodes.nod.xml", nodes_xml(s, net));
  write_file_atomic(dir / "edges.edg.xml", edges_xml(net));
  write_file_atomic(dir / "connections.con.xml", connections_xml(net));
  write_file_atomic(dir / "signals.tll.xml", tll_xml(net));
  NetworkFiles f = network_files(dir);
  write_file_atomic(f.stops, stops_xml(net));
  write_file_atomic(f.routes, routes_xml(schedule, net, traffic_end(schedule)));
  write_file_atomic(f.config,
                    "<configuration>\n  <input>\n    <net-file value=\"net.net.xml\"/>\n"
                    "    <route-files value=\"routes.rou.xml\"/>\n    <additional-files value=\"stops.add.xml\"/>\n"
                    "  </input>\n</configuration>\n");
  const std::filesystem::path tmp = dir / "net.net.xml.tmp";
  const std::string home = std::getenv("SUMO_HOME") ? "" : "SUMO_HOME=/usr/share/sumo ";
  const std::string cmd = home + "netconvert --node-files " + shell_quote((dir / "nodes.nod.xml").string()) +
                          " --edge-files " + shell_quote((dir / "edges.edg.xml").string()) +
                          " --connection-files " + shell_quote((dir / "connections.con.xml").string()) +
                          " --tllogic-files " + shell_quote((dir / "signals.tll.xml").string()) +
                          " --no-turnarounds true --offset.disable-normalization true --no-warnings true"
                          " --output-file " + shell_quote(tmp.string()) + " > " +
                          shell_quote((dir / "netconvert.log").string()) + " 2>&1";
  const int rc = run_command(cmd);
  if (rc != 0)
    throw Error("netconvert failed (exit " + std::to_string(rc) + ") on " + dir.string() + "; see " +
                (dir / "netconvert.log").string() +
                (rc == 127 ? ". Install SUMO: apt-get install sumo sumo-tools (scripts/setup.sh)" : ""));
  std::filesystem::rename(tmp, f.net);
  return f;
}

}  // namespace debunch::sumo
