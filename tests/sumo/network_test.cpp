// The SUMO network of a scenario (docs/sumo.md) and the optional [signals]
// table: plain data and XML text, no SUMO needed.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "support/cli_support.hpp"
#include "debunch/common/error.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sumo/network.hpp"

namespace {

using debunch::Error;
using testing::HasSubstr;
namespace sumo = debunch::sumo;

const std::string kTiny = std::string(DEBUNCH_SOURCE_DIR) + "/scenarios/examples/sumo-tiny-ring.toml";

std::string base(const std::string& tail = "") {
  return "[service]\nbuses = 3\nheadway = 100\n\n[stations]\nrun_time = [50, 60, 70]\n"
         "demand_rate = [0.1, 0.2, 0.0]\nsignals = [1, 0, 2]\n\n" +
         tail;
}
debunch::Scenario parse(const std::string& text) { return debunch::parse_scenario(text, "scenario.toml"); }

TEST(SumoNetwork, TinyRingPlan) {
  const debunch::Scenario s = debunch::load_scenario(kTiny);
  const sumo::Network net = sumo::plan_network(s);
  ASSERT_EQ(net.signals.size(), 2u);
  EXPECT_EQ(net.edges[0].size(), 2u);
  EXPECT_EQ(net.edges[2].size(), 1u);
  EXPECT_DOUBLE_EQ(net.piece_length[0][0], 150.0);
  EXPECT_DOUBLE_EQ(net.signals[0].position, 150.0);
  EXPECT_DOUBLE_EQ(net.signals[1].offset, 20.0);
  EXPECT_DOUBLE_EQ(net.signals[0].cross_green, 24.0);  // 60 - 30 - 2 x 3
  // Eq. 15-16 with q = 2 on one signal: 1 + x_x / 0.5 = 2, so x_x = 0.5; flow
  // 0.5 x 1800 veh/h x 24 / 60 = 360 veh/h.
  EXPECT_DOUBLE_EQ(net.signals[0].cross_saturation, 0.5);
  EXPECT_DOUBLE_EQ(net.signals[0].cross_flow, 360.0);
  // Along: two lanes at x_c = 0.5 of 1800 x 30 / 60, or of 1800 without a signal.
  EXPECT_DOUBLE_EQ(net.along_flow[0], 900.0);
  EXPECT_DOUBLE_EQ(net.along_flow[2], 1800.0);
  EXPECT_EQ(net.stops[1], "stop1");
}

TEST(SumoNetwork, VolumeCostOfOneGivesTheLeastCrossTrafficAndLargeOnesTheMost) {
  debunch::Scenario s = parse(base());  // volume_cost 1: x_x = 0, raised to the minimum 0.1
  sumo::Network net = sumo::plan_network(s);
  ASSERT_EQ(net.signals.size(), 3u);
  EXPECT_DOUBLE_EQ(net.signals[0].cross_saturation, 0.1);
  s.stations[2].volume_cost = 80.0;  // two signals: 1 + x / 0.5 = 40 would be x = 19.5: capped
  net = sumo::plan_network(s);
  EXPECT_DOUBLE_EQ(net.signals[1].cross_saturation, 0.9);
  EXPECT_DOUBLE_EQ(net.signals[2].cross_saturation, 0.9);
}

TEST(SumoNetwork, XmlHasThePlanTheStopsAndOneStopPerVisit) {
  const debunch::Schedule schedule(debunch::load_scenario(kTiny));
  const sumo::Network net = sumo::plan_network(schedule.scenario());
  const std::string tll = sumo::tll_xml(net);
  EXPECT_THAT(tll, HasSubstr("<tlLogic id=\"t1_0\" type=\"static\" programID=\"0\" offset=\"20\">"));
  EXPECT_THAT(tll, HasSubstr("<phase duration=\"24\" state=\"rrG\"/>"));
  EXPECT_THAT(sumo::stops_xml(net), HasSubstr("<busStop id=\"stop2\" lane=\"c2_0_0\" startPos=\"5\" endPos=\"45\"/>"));
  const std::string routes = sumo::routes_xml(schedule, net, 1000.0);
  size_t stops = 0;
  for (size_t at = routes.find("<stop "); at != std::string::npos; at = routes.find("<stop ", at + 1)) ++stops;
  EXPECT_EQ(stops, 3u * 7u);  // 3 buses x (L N + 1) visits
  // Bus 2 is dispatched at 2 H = 160 s (SUMO's clock; the corridor's is one step behind).
  EXPECT_THAT(routes, HasSubstr("<vehicle id=\"bus2\" type=\"bus\" route=\"bus_route\" depart=\"160\""));
  EXPECT_THAT(routes, HasSubstr("edges=\"depot c0_0 c0_1 c1_0 c1_1 c2_0 c0_0 c0_1 c1_0 c1_1 c2_0 c0_0\""));
  EXPECT_THAT(routes, HasSubstr("departSpeed=\"0\">\n    <stop busStop=\"depot\" duration=\"100000\"/>\n"
                                "    <stop busStop=\"stop1\""));
  EXPECT_THAT(sumo::stops_xml(net), HasSubstr("<busStop id=\"depot\" lane=\"depot_0\" startPos=\"8\" endPos=\"38\"/>"));
  EXPECT_THAT(sumo::edges_xml(net), HasSubstr("<edge id=\"depot\" from=\"depot\" to=\"s0\" numLanes=\"1\""));
  EXPECT_THAT(sumo::connections_xml(net), HasSubstr("<connection from=\"depot\" to=\"c0_0\""));
  EXPECT_THAT(sumo::edges_xml(net), HasSubstr("<edge id=\"c0_1\" from=\"t0_0\" to=\"s1\" numLanes=\"2\""));
}

TEST(SumoNetwork, ASegmentTooShortForItsSignalsIsRefused) {
  debunch::Scenario s = parse(base());
  s.stations[2].length = 150.0;  // 2 signals: 50 m pieces
  EXPECT_THAT([&] { sumo::plan_network(s); },
              testing::ThrowsMessage<Error>(HasSubstr("segment 2 is 150 m long with 2 signals")));
}

TEST(SignalsTable, DefaultsAbsentAndParsed) {
  EXPECT_FALSE(parse(base()).signal_plan.has_value());
  const debunch::Scenario s = parse(base("[signals]\ncycle = 100\ngreen = [40, 50, 60]\noffset = 7\n"));
  ASSERT_TRUE(s.signal_plan.has_value());
  EXPECT_DOUBLE_EQ(s.signal_plan->cycle, 100.0);
  EXPECT_EQ(s.signal_plan->green, (std::vector<double>{40, 50, 60}));
  EXPECT_EQ(s.signal_plan->offset, (std::vector<double>{7, 7, 7}));
  EXPECT_DOUBLE_EQ(s.signal_plan->yellow, 3.0);
  // The table enters the hash only when present: the paper's scenarios keep theirs.
  EXPECT_NE(debunch::scenario_hash(s), debunch::scenario_hash(parse(base())));
  EXPECT_EQ(debunch::scenario_hash(parse(base())), debunch::scenario_hash(parse(base())));
}

TEST(SignalsTable, BadValuesNameTheKey) {
  EXPECT_THAT([] { parse(base("[signals]\ngreen = 80\n")); },
              testing::ThrowsMessage<Error>(HasSubstr("scenario.toml: [signals].green[0]: the corridor green")));
  EXPECT_THAT([] { parse(base("[signals]\nphase = 3\n")); },
              testing::ThrowsMessage<Error>(HasSubstr("[signals].phase: unknown key")));
  EXPECT_THAT([] { parse(base("[signals]\noffset = [1, 2]\n")); },
              testing::ThrowsMessage<Error>(HasSubstr("[signals].offset: has 2 entries, the line has 3 stations")));
  EXPECT_THAT([] { parse(base("[signals]\ncorridor_saturation = 1.5\n")); },
              testing::ThrowsMessage<Error>(HasSubstr("[signals].corridor_saturation: a V/C ratio in [0, 1]")));
}

}  // namespace

namespace {

// Built without SUMO, `debunch sumo` says how to install it; with SUMO, a bad scenario is
// refused like everywhere else. Exit 2 either way, with a debunch: message.
TEST(SumoCliWithoutSumo, SaysHowToInstallItOrRefusesBadInput) {
  const auto r = debunch::testing::run_cli("sumo --scenario no-such-scenario --out " +
                                           (debunch::testing::process_temp_root() / "x").string());
  EXPECT_EQ(r.status, 2) << r.output;
#ifdef DEBUNCH_HAVE_SUMO
  EXPECT_THAT(r.output, HasSubstr("debunch: no built-in scenario and no file named \"no-such-scenario\""));
#else
  EXPECT_THAT(r.output, HasSubstr("debunch: this debunch was built without SUMO"));
  EXPECT_THAT(r.output, HasSubstr("apt-get install sumo sumo-tools"));
#endif
}

}  // namespace
