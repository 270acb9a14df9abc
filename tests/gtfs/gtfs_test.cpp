// GTFS import (model.md §10), the CSV reader, import-avl and the stop labels of a scenario.
// Every expected number is worked out by hand in the comments from the tiny feeds below.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <zip.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>

#include "support/cli_support.hpp"
#include "debunch/common/error.hpp"
#include "debunch/gtfs/avl.hpp"
#include "debunch/gtfs/csv.hpp"
#include "debunch/gtfs/import.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/model/schedule.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace fs = std::filesystem;
using debunch::Error;
using debunch::Scenario;
using debunch::gtfs::CsvReader;
using debunch::gtfs::ImportOptions;
using ::testing::HasSubstr;
using ::testing::Not;

namespace {

// A fresh directory unique to this process and test.
fs::path fresh_dir(const std::string& name) {
  std::string tmpl = (fs::temp_directory_path() / ("debunch-gtfs-" + name + "-XXXXXX")).string();
  if (!::mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
  return tmpl;
}

void put(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

using Files = std::map<std::string, std::string>;

fs::path write_feed(const std::string& name, const Files& files) {
  const fs::path d = fresh_dir(name);
  for (const auto& [f, text] : files) put(d / f, text);
  return d;
}

// Out-and-back route R1 (both directions), worked by hand:
//   direction 0: A1 -> X -> B; direction 1: B -> Y -> A2. A1 and A2 are 556 m apart but share
//   parent station P: the closing joint merges by parent_station; the middle joint is the same
//   stop_id B. Stations: 0 A1 (terminal), 1 X, 2 B (joint), 3 Y; N = 4.
//   Pattern trips direction 0: T1 08:00, T2 08:10, T3 08:20 (T4 08:30 skips X: another pattern,
//   1 trip against 3, so left out). Headway: gaps 600, 600 -> H = 600.
//   A1->X: 300 (T1), 360 (T2), 240 (T3) -> median 300; r_0 = 300 - min(0.01*600, 150) = 294.
//   dwell at X: 30 (T1, two rows of X merged: arrival 08:05:00, departure 08:05:30), 0, 60 -> s_1 = 30.
//   X->B: 270, 300, 300 -> 300; r_1 = 294.
//   direction 1: U1 08:15, U2 08:27, U3 08:40. B->Y: 300, 360, 240 -> 300, r_2 = 294;
//   Y->A2: 360, 360, 240 -> 360, r_3 = 354; dwell at Y 0 -> s_3 = 0.
//   Matching trips: U1 after T1 (block b1): 08:15 - 08:10 = 300; U2 after T2 (b2): 08:27 - 08:21
//   = 360; U3's block b3 ran Z (route R2, 08:31) after T3, so U3 has no matching trip.
//   Slack at the joint B: median(300, 360) = 330. Terminal slack 0.
//   C = 4*6 + (0 + 30 + 330 + 0) + (294 + 294 + 294 + 354) = 1620; M = ceil(1620/600) = 3;
//   L = max(1, floor(3600 / 1800 + 1/2)) = 2 for the window 08:00-09:00.
// The files carry the robust-reading cases: a BOM and CRLF (stops.txt), a quoted name with a
// comma and quotes, unknown columns and an unknown file, no final newline (trips.txt),
// one-digit and space-padded hours, repeated consecutive stops (X in T1).
Files out_and_back(bool with_blocks = true, const std::string& b2_coords = "") {
  Files f;
  f["agency.txt"] = "agency_id,agency_name,agency_url,agency_timezone\nA,Test,http://x,UTC\n";
  f["routes.txt"] = "route_id,route_short_name,route_long_name,route_type\nR1,1,Main Line,3\nR2,2,Other,3\n";
  std::string stops =
      "\xEF\xBB\xBFstop_id,stop_name,stop_lat,stop_lon,parent_station,wheelchair_boarding\r\n"
      "P,Terminal Station,0.0025,0,,\r\n"
      "A1,\"Terminal, bay \"\"1\"\"\",0,0,P,1\r\n"
      "X,Middle,0,0.01,,\r\n"
      "B,Far End,0,0.02,,\r\n"
      "Y,Back,0.005,0.01,,\r\n"
      "A2,Terminal bay 2,0.005,0,P,\r\n";
  if (!b2_coords.empty()) stops += "B2,Far End 2," + b2_coords + ",,\r\n";
  f["stops.txt"] = stops;
  f["calendar.txt"] =
      "service_id,monday,tuesday,wednesday,thursday,friday,saturday,sunday,start_date,end_date\n"
      "WK,1,1,1,1,1,0,0,20260101,20261231\n";
  f["calendar_dates.txt"] = "service_id,date,exception_type\nWK,20260610,2\n";
  auto blk = [&](const char* id) { return with_blocks ? std::string(id) : std::string(); };
  f["trips.txt"] = "route_id,service_id,trip_id,direction_id,block_id,extra\n"
                   "R1,WK,T1,0," + blk("b1") + ",x\nR1,WK,T2,0," + blk("b2") + ",x\nR1,WK,T3,0," + blk("b3") +
                   ",x\nR1,WK,T4,0,,x\nR1,WK,U1,1," + blk("b1") + ",x\nR1,WK,U2,1," + blk("b2") +
                   ",x\nR1,WK,U3,1," + blk("b3") + ",x\nR2,WK,Z,0," + blk("b3") + ",x";  // no final newline
  const std::string first1 = b2_coords.empty() ? "B" : "B2";
  f["stop_times.txt"] =
      "trip_id,arrival_time,departure_time,stop_id,stop_sequence,pickup_type\n"
      "T1,8:00:00,8:00:00,A1,1,0\n"
      "T1,08:05:00,08:05:00,X,2,0\n"
      "T1,08:05:20,08:05:30,X,3,0\n"
      "T1, 8:10:00, 8:10:00,B,4,0\n"
      // T2 out of stop_sequence order in the file
      "T2,08:21:00,08:21:00,B,30,0\n"
      "T2,08:10:00,08:10:00,A1,10,0\n"
      "T2,08:16:00,08:16:00,X,20,0\n"
      "T3,08:20:00,08:20:00,A1,1,0\n"
      "T3,08:24:00,08:25:00,X,2,0\n"
      "T3,08:30:00,08:30:00,B,3,0\n"
      "T4,08:30:00,08:30:00,A1,1,0\n"
      "T4,08:38:00,08:38:00,B,2,0\n"
      "U1,08:15:00,08:15:00," + first1 + ",1,0\n"
      "U1,08:20:00,08:20:00,Y,2,0\n"
      "U1,08:26:00,08:26:00,A2,3,0\n"
      "U2,08:27:00,08:27:00," + first1 + ",1,0\n"
      "U2,08:33:00,08:33:00,Y,2,0\n"
      "U2,08:39:00,08:39:00,A2,3,0\n"
      "U3,08:40:00,08:40:00," + first1 + ",1,0\n"
      "U3,08:44:00,08:44:00,Y,2,0\n"
      "U3,08:48:00,08:48:00,A2,3,0\n"
      "Z,08:31:00,08:31:00,Y,1,0\n"
      "Z,08:35:00,08:35:00,X,2,0\n";
  f["notes.txt"] = "an unknown file\n";
  return f;
}

ImportOptions options(const std::string& route = "R1") {
  ImportOptions o;
  o.route = route;
  o.date = 20260609;  // a Tuesday
  o.from = 8 * 3600;
  o.to = 9 * 3600;
  return o;
}

Scenario parse(const std::string& toml) { return debunch::parse_scenario(toml, "imported.toml"); }

std::vector<double> run_times(const Scenario& s) {
  std::vector<double> v;
  for (const auto& st : s.stations) v.push_back(st.run_time);
  return v;
}
std::vector<double> slacks(const Scenario& s) {
  std::vector<double> v;
  for (const auto& st : s.stations) v.push_back(st.slack);
  return v;
}

// Great-circle distance by the spherical law of cosines (a second formula to the haversine).
double cosine_law(double lat1, double lon1, double lat2, double lon2) {
  const double r = std::numbers::pi / 180;
  const double c = std::sin(lat1 * r) * std::sin(lat2 * r) +
                   std::cos(lat1 * r) * std::cos(lat2 * r) * std::cos((lon2 - lon1) * r);
  return 6371000.0 * std::acos(std::min(1.0, c));
}

}  // namespace

TEST(GtfsCsv, QuotesCrlfBomAndNoFinalNewline) {
  CsvReader r(debunch::gtfs::string_source("\xEF\xBB\xBF" "a, b ,c\r\n1,\"x, \"\"y\"\"\",3\r\n\r\n\"multi\nline\",,\n4,5,6"),
              "t.txt");
  EXPECT_EQ(r.header(), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(r.column("b"), 1);
  ASSERT_TRUE(r.next());
  EXPECT_EQ(r.field(1), "x, \"y\"");
  EXPECT_EQ(r.line(), 2u);
  ASSERT_TRUE(r.next());  // the blank line is skipped
  EXPECT_EQ(r.field(0), "multi\nline");
  EXPECT_EQ(r.field(2), "");
  EXPECT_EQ(r.field_count(), 3u);
  EXPECT_EQ(r.line(), 4u);
  ASSERT_TRUE(r.next());
  EXPECT_EQ(r.field(2), "6");
  EXPECT_EQ(r.line(), 6u);  // the quoted newline counts as a line
  EXPECT_FALSE(r.next());
}

TEST(GtfsCsv, RecordsAcrossChunksAndErrorsNameTheLine) {
  // 100 000 rows cross the reader's 256 KiB chunks; every row must come back whole.
  std::string text = "id,name\n";
  for (int i = 0; i < 100000; ++i) text += std::to_string(i) + ",\"n," + std::to_string(i) + "\"\n";
  CsvReader r(debunch::gtfs::string_source(text), "big.txt");
  int rows = 0;
  while (r.next()) {
    ASSERT_EQ(r.field(0), std::to_string(rows));
    ASSERT_EQ(r.field(1), "n," + std::to_string(rows));
    ++rows;
  }
  EXPECT_EQ(rows, 100000);
  CsvReader bad(debunch::gtfs::string_source("a,b\n1,\"open\n"), "bad.txt");
  try {
    bad.next();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("bad.txt:2: unterminated quoted field"));
  }
}

TEST(GtfsCsv, Times) {
  EXPECT_EQ(debunch::gtfs::parse_time("08:05:30"), 8 * 3600 + 5 * 60 + 30);
  EXPECT_EQ(debunch::gtfs::parse_time("8:05:30"), 8 * 3600 + 5 * 60 + 30);
  EXPECT_EQ(debunch::gtfs::parse_time(" 8:05:30"), 8 * 3600 + 5 * 60 + 30);
  EXPECT_EQ(debunch::gtfs::parse_time("25:10:05"), 25 * 3600 + 10 * 60 + 5);
  EXPECT_EQ(debunch::gtfs::parse_time(""), -1);
  EXPECT_EQ(debunch::gtfs::parse_time("8:5:00"), -2);
  EXPECT_EQ(debunch::gtfs::parse_time("08:60:00"), -2);
  EXPECT_EQ(debunch::gtfs::parse_time("ab:00:00"), -2);
}

TEST(GtfsImport, OutAndBackMergedByStopIdAndParentStation) {
  const fs::path feed = write_feed("outback", out_and_back());
  const auto r = debunch::gtfs::import_route(feed, options());
  const Scenario s = parse(r.toml);
  ASSERT_EQ(s.station_count(), 4);
  EXPECT_EQ(s.labels.id, (std::vector<std::string>{"A1", "X", "B", "Y"}));
  EXPECT_EQ(s.labels.name[0], "Terminal, bay \"1\"");
  EXPECT_EQ(s.headway, 600);
  EXPECT_EQ(run_times(s), (std::vector<double>{294, 294, 294, 354}));
  EXPECT_EQ(slacks(s), (std::vector<double>{0, 30, 330, 0}));
  EXPECT_EQ(s.buses, 3);
  EXPECT_EQ(s.loops, 2);
  for (const auto& st : s.stations) EXPECT_EQ(st.demand_rate, 0.01);
  EXPECT_EQ(debunch::Schedule(s).cycle_time(), 1620);
  // Lengths: straight lines along the trips' own stops (Y -> A2 for the last segment).
  EXPECT_NEAR(s.stations[0].length, cosine_law(0, 0, 0, 0.01), 1e-3);
  EXPECT_NEAR(s.stations[2].length, cosine_law(0, 0.02, 0.005, 0.01), 1e-3);
  EXPECT_NEAR(s.stations[3].length, cosine_law(0.005, 0.01, 0.005, 0), 1e-3);
  // 1.112 km segments: round(1.112) = 1 signal; speed band 0.97 and 1.035 of l/r.
  EXPECT_EQ(s.stations[0].signals, 1);
  EXPECT_DOUBLE_EQ(s.stations[0].speed_min, 0.97 * s.stations[0].length / 294);
  EXPECT_DOUBLE_EQ(s.stations[0].speed_max, 1.035 * s.stations[0].length / 294);
  EXPECT_THAT(r.summary, HasSubstr("same parent station P"));
  EXPECT_THAT(r.summary, HasSubstr("slack 330 s, median over 2 of 3 trips with a matching trip"));
  EXPECT_THAT(r.toml, HasSubstr("id = [\"A1\", \"X\", \"B\", \"Y\"]"));
  EXPECT_THAT(r.toml, HasSubstr("[source]\nfeed = "));
  EXPECT_THAT(r.toml, HasSubstr("directions = \"0,1\""));
  fs::remove_all(feed);
}

TEST(GtfsImport, BlockGapSegmentAndJointTime) {
  // Direction 1 starts at B2, 333 m north of B, no parent station: the joint is a segment.
  // Without timepoints its run time is the median of the matching gaps, (300 + 360) / 2 = 330,
  // less the dwell 6: 324. Stations A1, X, B, B2, Y (N = 5); slack at B and B2 is their dwell, 0.
  // (The default, --timepoints joints, splits that gap: GtfsTimepoints.BlockGapIsSplit.)
  const fs::path feed = write_feed("gap", out_and_back(true, "0.003,0.02"));
  ImportOptions none = options();
  none.timepoints = debunch::gtfs::TimepointMode::None;
  const Scenario s = parse(debunch::gtfs::import_route(feed, none).toml);
  EXPECT_EQ(s.labels.id, (std::vector<std::string>{"A1", "X", "B", "B2", "Y"}));
  EXPECT_EQ(run_times(s), (std::vector<double>{294, 294, 324, 294, 354}));
  EXPECT_EQ(slacks(s), (std::vector<double>{0, 30, 0, 0, 0}));
  EXPECT_NEAR(s.stations[2].length, cosine_law(0, 0.02, 0.003, 0.02), 1e-3);
  fs::remove_all(feed);

  // Without block_id no trip has a matching trip: refused unless --joint-time (200 - 6 = 194).
  const fs::path nob = write_feed("noblock", out_and_back(false, "0.003,0.02"));
  try {
    debunch::gtfs::import_route(nob, options());
    FAIL() << "imported";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("the joint from B Far End to B2 Far End 2"));
    EXPECT_THAT(std::string(e.what()), HasSubstr("--joint-time"));
  }
  ImportOptions o = options();
  o.joint_time = 200;
  const auto r = debunch::gtfs::import_route(nob, o);
  EXPECT_EQ(parse(r.toml).stations[2].run_time, 194);
  EXPECT_THAT(r.summary, HasSubstr("200 s from --joint-time: no matching trip"));
  // With timepoints (the default) and no matching trip, --joint-time is the whole gap and the
  // deadhead, so B2 keeps its own scheduled wait (0) as its slack; it is still the timepoint.
  EXPECT_EQ(slacks(parse(r.toml)), (std::vector<double>{0, 30, 0, 0, 0}));
  EXPECT_THAT(r.toml, HasSubstr("timepoint = [false, false, false, true, false]"));
  o.timepoints = debunch::gtfs::TimepointMode::None;
  EXPECT_EQ(parse(debunch::gtfs::import_route(nob, o).toml).stations[2].run_time, 194);
  fs::remove_all(nob);
}

TEST(GtfsImport, OneDirectionIsRefusedUnlessALoop) {
  const fs::path feed = write_feed("onedir", out_and_back());
  ImportOptions o = options();
  o.direction = "0";
  try {
    debunch::gtfs::import_route(feed, o);
    FAIL() << "imported";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("not a loop; try --direction both"));
  }
  fs::remove_all(feed);
}

TEST(GtfsImport, CalendarDatesRemoval) {
  // 2026-06-10 is a Wednesday of WK, removed by calendar_dates.txt: no trips that day.
  const fs::path feed = write_feed("caldates", out_and_back());
  ImportOptions o = options();
  o.date = 20260610;
  try {
    debunch::gtfs::import_route(feed, o);
    FAIL() << "imported";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("no trips on 20260610"));
    EXPECT_THAT(std::string(e.what()), HasSubstr("(0 trips that day)"));
  }
  o.date = 20260613;  // a Saturday: not in WK
  EXPECT_THROW(debunch::gtfs::import_route(feed, o), Error);
  fs::remove_all(feed);
}

// A loop on frequencies.txt, with times past 24:00: template trip F1 L0 24:00:00, L1 24:04:00 /
// 24:04:20, L2 24:09:00, L0 24:13:00. Entries 06:00-08:00 every 900 s, 08:00-10:00 every 600 s.
// Window 08:30-10:00: H = 600 (the entry covering 08:30). Dwell planned 0.01*600 = 6:
// r = 240-6, 280-6, 240-6 = 234, 274, 234; slack 0, 20, 0. C = 18 + 20 + 742 = 780, M = 2,
// L = floor(5400 / 1200 + 1/2) = 5.
Files frequency_loop() {
  Files f;
  f["routes.txt"] = "route_id,route_short_name\nLOOP,L\n";
  f["stops.txt"] = "stop_id,stop_name,stop_lat,stop_lon\nL0,Zero,10,20\nL1,One,10.001,20.002\nL2,Two,10.002,20\n";
  f["calendar.txt"] = "service_id,monday,tuesday,wednesday,thursday,friday,saturday,sunday,start_date,end_date\n"
                      "S,1,1,1,1,1,1,1,20260101,20261231\n";
  f["trips.txt"] = "route_id,service_id,trip_id\nLOOP,S,F1\n";
  f["frequencies.txt"] = "trip_id,start_time,end_time,headway_secs, exact_times\nF1,06:00:00,08:00:00,900,0\n"
                         "F1,08:00:00,10:00:00,600,0\n";
  f["stop_times.txt"] = "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n"
                        "F1,24:00:00,24:00:00,L0,1\nF1,24:04:00,24:04:20,L1,2\nF1,24:09:00,24:09:00,L2,3\n"
                        "F1,24:13:00,24:13:00,L0,4\n";
  return f;
}

TEST(GtfsImport, FrequenciesLoop) {
  const fs::path feed = write_feed("freq", frequency_loop());
  ImportOptions o = options("L");  // by route_short_name
  o.from = 8 * 3600 + 1800;
  o.to = 10 * 3600;
  const auto r = debunch::gtfs::import_route(feed, o);
  const Scenario s = parse(r.toml);
  EXPECT_EQ(s.labels.id, (std::vector<std::string>{"L0", "L1", "L2"}));
  EXPECT_EQ(s.headway, 600);
  EXPECT_EQ(run_times(s), (std::vector<double>{234, 274, 234}));
  EXPECT_EQ(slacks(s), (std::vector<double>{0, 20, 0}));
  EXPECT_EQ(s.buses, 2);
  EXPECT_EQ(s.loops, 5);
  EXPECT_THAT(r.summary, HasSubstr("loop as it stands (same stop)"));
  // 05:00-06:30: no entry covers 05:00; the first entry in the window (06:00-08:00) gives 900.
  o.from = 5 * 3600;
  o.to = 6 * 3600 + 1800;
  const auto early = debunch::gtfs::import_route(feed, o);
  EXPECT_EQ(parse(early.toml).headway, 900);
  EXPECT_THAT(early.summary, HasSubstr("none covers 05:00"));
  fs::remove_all(feed);
}

TEST(GtfsImport, ShapeDistTraveledUnitIsDetected) {
  // The loop's straight-line length is about 3 x 240 m; shape_dist_traveled in km of 0, 0.3,
  // 0.6, 0.9 reads as kilometres (0.9 km vs ~0.72 km straight: ratio 1.25, closest to 1.2), so
  // every segment is 300 m.
  Files f = frequency_loop();
  f["stop_times.txt"] = "trip_id,arrival_time,departure_time,stop_id,stop_sequence,shape_dist_traveled\n"
                        "F1,24:00:00,24:00:00,L0,1,0\nF1,24:04:00,24:04:20,L1,2,0.3\nF1,24:09:00,24:09:00,L2,3,0.6\n"
                        "F1,24:13:00,24:13:00,L0,4,0.9\n";
  const fs::path feed = write_feed("dist", f);
  ImportOptions o = options("LOOP");
  o.from = 8 * 3600;
  const auto r = debunch::gtfs::import_route(feed, o);
  for (const auto& st : parse(r.toml).stations) EXPECT_NEAR(st.length, 300, 1e-9);
  EXPECT_THAT(r.summary, HasSubstr("read as kilometres"));
  fs::remove_all(feed);
}

TEST(GtfsImport, ShapesTxtProjection) {
  // A shape through the three stops and back (L0 -> L1 -> L2 -> L0 as the polyline): the
  // projected lengths equal the great-circle legs between the stops.
  Files f = frequency_loop();
  f["trips.txt"] = "route_id,service_id,trip_id,shape_id\nLOOP,S,F1,SH\n";
  f["shapes.txt"] = "shape_id,shape_pt_lat,shape_pt_lon,shape_pt_sequence\nSH,10,20,1\nSH,10.001,20.002,2\n"
                    "SH,10.002,20,3\nSH,10,20,4\n";
  const fs::path feed = write_feed("shape", f);
  ImportOptions o = options("LOOP");
  const auto r = debunch::gtfs::import_route(feed, o);
  const Scenario s = parse(r.toml);
  EXPECT_NEAR(s.stations[0].length, cosine_law(10, 20, 10.001, 20.002), 0.01);
  EXPECT_NEAR(s.stations[1].length, cosine_law(10.001, 20.002, 10.002, 20), 0.01);
  EXPECT_NEAR(s.stations[2].length, cosine_law(10.002, 20, 10, 20), 0.01);
  EXPECT_THAT(r.summary, HasSubstr("shapes.txt, shape SH"));
  fs::remove_all(feed);
}

namespace {

std::string import_error(const Files& f, const ImportOptions& o) {
  const fs::path feed = write_feed("refuse", f);
  std::string what = "imported";
  try {
    debunch::gtfs::import_route(feed, o);
  } catch (const Error& e) {
    what = e.what();
  }
  fs::remove_all(feed);
  return what;
}

}  // namespace

TEST(GtfsImport, Refusals) {
  Files f = out_and_back();
  f.erase("stop_times.txt");
  EXPECT_THAT(import_error(f, options()), HasSubstr("missing required file stop_times.txt"));

  f = out_and_back();
  f["trips.txt"] = "route_id,trip_id\nR1,T1\n";
  EXPECT_THAT(import_error(f, options()), HasSubstr("trips.txt:1: missing required column service_id"));

  f = out_and_back();
  f["stop_times.txt"] += "T3,08:3:00,08:31:00,B,9,0\n";
  EXPECT_THAT(import_error(f, options()),
              HasSubstr("stop_times.txt:25: column arrival_time: malformed time \"08:3:00\""));

  EXPECT_THAT(import_error(out_and_back(), options("R3")), HasSubstr("near matches: R1 (1), R2 (2)"));

  ImportOptions late = options();
  late.from = 20 * 3600;
  late.to = 21 * 3600;
  EXPECT_THAT(import_error(out_and_back(), late), HasSubstr("no trips on 20260609 with a first departure in 20:00-21:00"));

  // A loop whose every trip serves one stop (repeated rows merge into one stop).
  f = frequency_loop();
  f["stop_times.txt"] = "trip_id,arrival_time,departure_time,stop_id,stop_sequence\nF1,08:00:00,08:00:00,L0,1\n"
                        "F1,08:01:00,08:01:00,L0,2\n";
  EXPECT_THAT(import_error(f, options("LOOP")), HasSubstr("its pattern has 1 station (at least 2 are needed)"));

  f = out_and_back();
  f["stops.txt"] = "stop_id,stop_name,stop_lat,stop_lon\nA1,a,north,0\n";
  EXPECT_THAT(import_error(f, options()), HasSubstr("stops.txt:2: column stop_lat: expected a latitude, got \"north\""));
}

TEST(GtfsImport, InputLimitsAndZipBomb) {
  ImportOptions o = options();
  o.limits.max_file_bytes = 400;  // stop_times.txt (~900 bytes) is larger, the other files are smaller
  EXPECT_THAT(import_error(out_and_back(), o), HasSubstr("stop_times.txt: larger than the input limit of 400 bytes"));

  // A zip whose stop_times.txt inflates 8 MiB of one repeated line from a few kB.
  const fs::path dir = fresh_dir("bomb");
  const fs::path zip_path = dir / "bomb.zip";
  int err = 0;
  zip_t* z = zip_open(zip_path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  ASSERT_NE(z, nullptr);
  std::string big = "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n";
  while (big.size() < (8u << 20)) big += "T1,08:00:00,08:00:00,A1,1\n";
  const Files small = out_and_back();
  for (const auto& [name, text] : small) {
    const std::string& body = name == "stop_times.txt" ? big : text;
    zip_source_t* src = zip_source_buffer(z, body.data(), body.size(), 0);
    ASSERT_GE(zip_file_add(z, name.c_str(), src, ZIP_FL_OVERWRITE), 0);
  }
  ASSERT_EQ(zip_close(z), 0);
  try {
    debunch::gtfs::import_route(zip_path, options());
    FAIL() << "imported";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("stop_times.txt: inflates from"));
    EXPECT_THAT(std::string(e.what()), HasSubstr("zip bomb"));
  }
  fs::remove_all(dir);
}

TEST(GtfsImport, ZipFeedGivesTheSameScenarioAsTheFolder) {
  const Files f = out_and_back();
  const fs::path dir = fresh_dir("zip");
  int err = 0;
  zip_t* z = zip_open((dir / "feed.zip").c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  ASSERT_NE(z, nullptr);
  for (const auto& [name, text] : f)
    ASSERT_GE(zip_file_add(z, name.c_str(), zip_source_buffer(z, text.data(), text.size(), 0), 0), 0);
  ASSERT_EQ(zip_close(z), 0);
  const Scenario a = parse(debunch::gtfs::import_route(dir / "feed.zip", options()).toml);
  const fs::path folder = write_feed("folder", f);
  const Scenario b = parse(debunch::gtfs::import_route(folder, options()).toml);
  EXPECT_EQ(debunch::scenario_hash(a), debunch::scenario_hash(b));
  fs::remove_all(dir);
  fs::remove_all(folder);
}

TEST(GtfsCli, RefusedImportLeavesNothingAndListWorks) {
  const fs::path feed = write_feed("cli", out_and_back());
  const fs::path out = fresh_dir("cli-out");
  const auto r = debunch::testing::run_cli("import-gtfs " + feed.string() + " --route R9 --date 20260609 --from 08:00 --to 09:00 --out " +
                                           (out / "x.toml").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("debunch: routes.txt: no route"));
  EXPECT_TRUE(fs::is_empty(out));
  const auto ok = debunch::testing::run_cli("import-gtfs " + feed.string() + " --route R1 --date 20260609 --from 08:00 --to 09:00 --out " +
                                            (out / "x.toml").string());
  EXPECT_EQ(ok.status, 0) << ok.output;
  EXPECT_THAT(ok.output, HasSubstr("buses M = ceil(C / H) = 3"));
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 1);  // no temporary left
  // Trips per weekday: R1 has 7 trips of WK (Mon-Fri), R2 one.
  const auto list = debunch::testing::run_cli("import-gtfs " + feed.string() + " --list");
  EXPECT_EQ(list.status, 0);
  EXPECT_THAT(list.output, HasSubstr("R1\t1\t7\t7\t7\t7\t7\t0\t0\t0\tMain Line"));
  EXPECT_THAT(list.output, HasSubstr("R2\t2\t1\t1\t1\t1\t1\t0\t0\t0\tOther"));
  fs::remove_all(feed);
  fs::remove_all(out);
}

TEST(GtfsCli, BuiltinBullRunnerIsRegeneratedByteForByte) {
  const fs::path src = DEBUNCH_SOURCE_DIR;
  const fs::path out = fresh_dir("bullrunner");
  const auto r = debunch::testing::run_cli(
      "import-gtfs " + (src / "data/gtfs/usf-bullrunner/bullrunner-gtfs.zip").string() +
      " --route D --date 20190520 --from 07:00 --to 10:00 --name usf-bullrunner-d --out " + (out / "d.toml").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(debunch::read_file(out / "d.toml"), debunch::read_file(src / "scenarios/usf-bullrunner-d.toml"));
  fs::remove_all(out);
}

TEST(ScenarioLabels, IdsGiveAStationIdColumnOnly) {
  const std::string base = "[service]\nbuses = 2\nheadway = 300\nloops = 1\n[stations]\nrun_time = [250, 250]\n"
                           "demand_rate = 0.01\n";
  const Scenario plain = parse(base);
  EXPECT_TRUE(plain.labels.id.empty());
  const Scenario with = parse(base + "id = [\"s,1\", \"2\"]\nname = [\"One\", \"Two\"]\nlat = [1.5, 2]\nlon = [3, 4]\n"
                                     "[source]\nfeed = \"f.zip\"\n");
  EXPECT_EQ(with.labels.id, (std::vector<std::string>{"s,1", "2"}));
  EXPECT_EQ(with.labels.lat, (std::vector<double>{1.5, 2}));
  EXPECT_EQ(with.provenance.size(), 1u);
  // Labels are not part of the model.
  EXPECT_EQ(debunch::scenario_hash(plain), debunch::scenario_hash(with));
  const std::string header = std::string(debunch::kVisitsHeader);
  std::vector<debunch::VisitRecord> records(static_cast<size_t>(2 * 3));
  const std::string a = debunch::visits_csv(debunch::Schedule(plain), records);
  const std::string b = debunch::visits_csv(debunch::Schedule(with), records);
  EXPECT_EQ(a.substr(0, a.find('\n')), header);
  EXPECT_EQ(b.substr(0, b.find('\n')), header + ",station_id");
  EXPECT_THAT(b, HasSubstr(",\"s,1\"\n"));  // quoted: it holds a comma
  // Every row of b is the row of a plus the station's id.
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), std::count(b.begin(), b.end(), '\n'));

  for (const auto& [extra, msg] : std::vector<std::pair<std::string, std::string>>{
           {"id = [\"a\"]\n", "[stations].id: has 1 entries but run_time has 2"},
           {"id = \"a\"\n", "[stations].id: expected an array"},
           {"lat = [91, 0]\nlon = [0, 0]\n", "[stations].lat[0]: must be a finite number of degrees in [-90, 90]"},
           {"lat = [0, 0]\n", "[stations].lon: give lat and lon together"},
           {"name = [1, 2]\n", "[stations].name[0]: expected a string"},
           {"[source]\nfeed = 3\n", "[source].feed: expected a string"}}) {
    try {
      parse(base + extra);
      ADD_FAILURE() << extra;
    } catch (const Error& e) {
      EXPECT_THAT(std::string(e.what()), HasSubstr("imported.toml: " + msg)) << extra;
    }
  }
}

TEST(ImportAvl, DelaysFromAGeneratedLog) {
  // The frequency loop above, imported: H = 600, beta = 0.01, r = 234, 274, 234, slack 0, 20, 0,
  // so the scheduled arrival-to-arrival times are 240, 300, 240 s.
  // The log is generated here: three trips with known delays per segment, times in the three
  // formats (ISO 8601 with Z, plain seconds, GTFS HH:MM:SS), rows shuffled, plus a stop not on
  // the line (ignored):
  //   t1: +5, 0, +20   t2: -3, +7, 0   t3: +10, +1, -2.
  const fs::path feed = write_feed("avl", frequency_loop());
  ImportOptions o = options("LOOP");
  o.from = 8 * 3600 + 1800;
  o.to = 10 * 3600;
  const fs::path dir = fresh_dir("avl-out");
  put(dir / "loop.toml", debunch::gtfs::import_route(feed, o).toml);
  const Scenario s = debunch::load_scenario((dir / "loop.toml").string());
  std::string log = "trip_id,stop_id,arrival_time,vehicle_id,date\n";
  log += "t1,L1,2026-06-09T08:04:05Z,,20260609\n";  // 08:00:00 + 240 + 5
  log += "t1,L0,2026-06-09T08:00:00Z,,20260609\n";
  log += "t1,L2,2026-06-09T08:09:05Z,,20260609\n";  // + 300 + 0
  log += "t1,L0,2026-06-09T08:13:25Z,,20260609\n";  // + 240 + 20
  log += "t2,L0,1000,,20260609\nt2,L1,1237,,20260609\nt2,L2,1544,,20260609\nt2,L0,1784,,20260609\n";
  log += "t3,L0,09:00:00,,20260609\nt3,L1,09:04:10,,20260609\nt3,ZZ,09:05:00,,20260609\n";
  log += "t3,L2,09:09:11,,20260609\nt3,L0,09:13:09,,20260609\n";
  put(dir / "log.csv", log);
  const auto r = debunch::gtfs::import_avl(dir / "log.csv", s);
  EXPECT_EQ(r.csv, "segment,delay\n0,5\n0,-3\n0,10\n1,0\n1,7\n1,1\n2,20\n2,0\n2,-2\n");
  // The file is a valid empirical delay file of the scenario, through the CLI too.
  const auto cli = debunch::testing::run_cli("import-avl " + (dir / "log.csv").string() + " --scenario " +
                                             (dir / "loop.toml").string() + " --out " + (dir / "delays.csv").string());
  ASSERT_EQ(cli.status, 0) << cli.output;
  EXPECT_EQ(debunch::load_empirical_delays(dir / "delays.csv", 3)[2], (std::vector<double>{20, 0, -2}));
  // A segment without observations is refused unless filled.
  put(dir / "short.csv", "trip_id,stop_id,arrival_time\nt1,L0,0\nt1,L1,250\n");
  EXPECT_THROW(debunch::gtfs::import_avl(dir / "short.csv", s), Error);
  EXPECT_EQ(debunch::gtfs::import_avl(dir / "short.csv", s, true).csv, "segment,delay\n0,10\n1,0\n2,0\n");
  EXPECT_DOUBLE_EQ(debunch::gtfs::parse_log_time("1970-01-02T01:00:00+01:00"), 86400);
  fs::remove_all(feed);
  fs::remove_all(dir);
}

TEST(GtfsImport, BoardingsGiveDemandRates) {
  // 36 boardings per hour at A1: lambda = 0.01 /s, beta = lambda * 2 s = 0.02; X: 72/h -> 0.04;
  // B and Y absent -> 0 (named in the summary). Run times change with the planned dwell:
  // r_0 = 300 - 0.02*600 = 288, r_1 = 300 - 0.04*600 = 276, r_2 = 300 - 0, r_3 = 360 - 0.
  const fs::path feed = write_feed("boardings", out_and_back());
  put(feed / "boardings.csv", "stop_id,boardings_per_hour\nA1,36\nX,72\n");
  ImportOptions o = options();
  o.boardings_file = (feed / "boardings.csv").string();
  const auto r = debunch::gtfs::import_route(feed, o);
  const Scenario s = parse(r.toml);
  EXPECT_DOUBLE_EQ(s.stations[0].demand_rate, 0.02);
  EXPECT_DOUBLE_EQ(s.stations[1].demand_rate, 0.04);
  EXPECT_EQ(s.stations[2].demand_rate, 0);
  EXPECT_EQ(run_times(s), (std::vector<double>{288, 276, 300, 360}));
  EXPECT_THAT(r.summary, HasSubstr("no boardings given for stops B, Y"));
  EXPECT_THAT(r.toml, HasSubstr("--boardings boardings.csv"));
  // Passenger mode (model.md §9): lambda_j written as [passengers].arrival_rate, no demand_rate.
  ASSERT_TRUE(s.passengers.has_value());
  EXPECT_DOUBLE_EQ(s.passengers->arrival_rate[0], 0.01);
  EXPECT_DOUBLE_EQ(s.passengers->arrival_rate[1], 0.02);
  EXPECT_EQ(s.passengers->arrival_rate[2], 0);
  EXPECT_DOUBLE_EQ(s.passengers->alight_share[1], 0.2);
  EXPECT_DOUBLE_EQ(s.passengers->board_time, 2.0);
  EXPECT_THAT(r.toml, Not(HasSubstr("demand_rate = [")));
  fs::remove_all(feed);
}

// Timepoints (model.md §10 step 7, §2.4). The feeds are those of GtfsImport above.
namespace {

using debunch::gtfs::TimepointMode;

std::vector<bool> timepoints(const Scenario& s) {
  std::vector<bool> v;
  for (const auto& st : s.stations) v.push_back(st.timepoint);
  return v;
}

ImportOptions with_mode(TimepointMode m, ImportOptions o = options()) {
  o.timepoints = m;
  return o;
}

// out_and_back() with a stop_times.timepoint column: X's rows of T1 get `t1_first` (the row
// of stop_sequence 2) and `t1_last` (3); T2's X is empty (GTFS: 1); T3's X is 0; every other
// row is 1.
Files with_timepoint_column(const std::string& t1_first, const std::string& t1_last) {
  Files f = out_and_back();
  std::string out;
  std::string text = f["stop_times.txt"];
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    const std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    std::string v = "1";
    if (line.rfind("trip_id", 0) == 0) v = "timepoint";
    else if (line == "T1,08:05:00,08:05:00,X,2,0") v = t1_first;
    else if (line == "T1,08:05:20,08:05:30,X,3,0") v = t1_last;
    else if (line == "T2,08:16:00,08:16:00,X,20,0") v = "";
    else if (line == "T3,08:24:00,08:25:00,X,2,0") v = "0";
    out += line + "," + v + "\n";
  }
  f["stop_times.txt"] = out;
  return f;
}

}  // namespace

TEST(GtfsTimepoints, MergedJointIsTheTimepointByDefault) {
  // The out-and-back line: stations A1 (terminal), X, B (the merged joint), Y. Direction 1
  // starts at B, so B is the timepoint, holding the layover as its slack: median(300, 360) =
  // 330 s, the same slack as without timepoints. The closing joint A2 -> A1 is the terminal:
  // never a timepoint. So timepoint = [false, false, true, false], and C = 1620 as before.
  const fs::path feed = write_feed("tp-merged", out_and_back());
  const auto r = debunch::gtfs::import_route(feed, options());
  const Scenario s = parse(r.toml);
  EXPECT_EQ(timepoints(s), (std::vector<bool>{false, false, true, false}));
  EXPECT_EQ(slacks(s), (std::vector<double>{0, 30, 330, 0}));
  EXPECT_EQ(debunch::Schedule(s).cycle_time(), 1620);
  EXPECT_THAT(r.toml, HasSubstr("timepoint = [false, false, true, false]\n"));
  EXPECT_THAT(r.summary, HasSubstr("  timepoints: 2 B Far End (slack 330 s)\n"));
  EXPECT_THAT(r.toml, Not(HasSubstr("--timepoints")));  // the default is not recorded

  // --timepoints none: the same numbers, no timepoint key, and the flag in [source].
  const auto n = debunch::gtfs::import_route(feed, with_mode(TimepointMode::None));
  const Scenario sn = parse(n.toml);
  EXPECT_EQ(timepoints(sn), (std::vector<bool>(4, false)));
  EXPECT_EQ(slacks(sn), slacks(s));
  EXPECT_EQ(run_times(sn), run_times(s));
  EXPECT_THAT(n.toml, Not(HasSubstr("timepoint =")));
  EXPECT_THAT(n.toml, HasSubstr(" --timepoints none\""));
  EXPECT_THAT(n.summary, HasSubstr("  timepoints: none (--timepoints none)\n"));
  fs::remove_all(feed);
}

TEST(GtfsTimepoints, MergedJointWithoutMatchingTripNeedsJointTime) {
  // Without block_id no trip of direction 1 has a matching trip, so B's layover is unknown:
  // refused naming the joint, unless --joint-time gives it (240 s -> slack 240 at B). With
  // --timepoints none the import behaves as before timepoints: slack 0, said in the summary.
  const fs::path feed = write_feed("tp-nomatch", out_and_back(false));
  try {
    debunch::gtfs::import_route(feed, options());
    FAIL() << "imported";
  } catch (const Error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("at the joint B Far End -> B Far End (same stop)"));
    EXPECT_THAT(std::string(e.what()), HasSubstr("give --joint-time SECONDS"));
  }
  ImportOptions o = options();
  o.joint_time = 240;
  const auto r = debunch::gtfs::import_route(feed, o);
  EXPECT_EQ(slacks(parse(r.toml)), (std::vector<double>{0, 30, 240, 0}));
  EXPECT_EQ(timepoints(parse(r.toml)), (std::vector<bool>{false, false, true, false}));
  EXPECT_THAT(r.summary, HasSubstr("slack 240 s from --joint-time: no matching trip"));
  const auto n = debunch::gtfs::import_route(feed, with_mode(TimepointMode::None));
  EXPECT_EQ(slacks(parse(n.toml)), (std::vector<double>{0, 30, 0, 0}));
  EXPECT_THAT(n.summary, HasSubstr("slack 0: no matching trip"));
  fs::remove_all(feed);
}

TEST(GtfsTimepoints, BlockGapIsSplitIntoDeadheadAndLayover) {
  // Direction 1 starts at B2 (0.003, 0.02), 333.6 m north of B: a gap joint, whose matching
  // gaps are 300 and 360 s, median 330. Stations A1, X, B, B2, Y.
  // The route's median scheduled speed over its inner segments (straight-line lengths):
  //   A1->X 1111.95 m / 300 s = 3.7065, X->B 1111.95 / 300 = 3.7065,
  //   B2->Y 1133.97 / 300 = 3.780, Y->A2 1111.95 / 360 = 3.089  -> median 3.7065 m/s.
  // Deadhead: 0.003 deg of latitude against 0.01 deg of longitude on the equator at 300 s,
  // 333.585 / 3.7065 = 90 s (rounded to the second; >= 60). The gap segment keeps 90 s:
  // r_2 = 90 - min(6, 45) = 84; the other 330 - 90 = 240 s are B2's slack, and B2 (station 3)
  // is the timepoint.
  // C = 5 * 6 + (30 + 240) + (294 + 294 + 84 + 294 + 354) = 1620, as without the split.
  const fs::path feed = write_feed("tp-gap", out_and_back(true, "0.003,0.02"));
  const auto r = debunch::gtfs::import_route(feed, options());
  const Scenario s = parse(r.toml);
  const std::vector<double> rt = run_times(s);
  ASSERT_EQ(rt.size(), 5u);
  EXPECT_EQ(rt[2], 84);
  EXPECT_EQ(rt[0], 294);
  EXPECT_EQ(rt[3], 294);
  EXPECT_EQ(rt[4], 354);
  const std::vector<double> sl = slacks(s);
  EXPECT_EQ(sl[3], 240);
  EXPECT_EQ(sl[1], 30);
  EXPECT_EQ(timepoints(s), (std::vector<bool>{false, false, false, true, false}));
  EXPECT_EQ(debunch::Schedule(s).cycle_time(), 1620);
  EXPECT_THAT(r.summary, HasSubstr("90 s deadhead (334 m at the route's median scheduled speed 3.71 m/s"));
  EXPECT_THAT(r.summary, HasSubstr("the layover 240 s at B2 Far End 2; the gap is 330 s, median over 2 of 3"));
  EXPECT_THAT(r.summary, HasSubstr("timepoints: 3 B2 Far End 2 (slack 240 s)"));

  // --joint-time 100 is the deadhead: r_2 = 100 - 6 = 94, slack 330 - 100 = 230.
  ImportOptions o = options();
  o.joint_time = 100;
  const Scenario j = parse(debunch::gtfs::import_route(feed, o).toml);
  EXPECT_EQ(j.stations[2].run_time, 94);
  EXPECT_EQ(j.stations[3].slack, 230);
  // A deadhead longer than the gap (400 > 330) keeps the whole gap: r_2 = 324, slack 0.
  o.joint_time = 400;
  const auto longer = debunch::gtfs::import_route(feed, o);
  EXPECT_EQ(parse(longer.toml).stations[2].run_time, 324);
  EXPECT_EQ(parse(longer.toml).stations[3].slack, 0);
  EXPECT_THAT(longer.summary, HasSubstr("longer than the gap, so the whole gap"));
  fs::remove_all(feed);

  // At least 60 s: B2 at (0.001, 0.02) is 111.2 m from B, a gap with a 50 m radius. The
  // estimate 0.1 * 300 = 30 s (the median speed stays 3.7065: B2->Y is 1119 m / 300 s = 3.73)
  // is raised to 60: r_2 = 60 - min(6, 30) = 54, B2's slack 330 - 60 = 270.
  const fs::path near = write_feed("tp-gap-near", out_and_back(true, "0.001,0.02"));
  ImportOptions n = options();
  n.same_place_radius = 50;
  const Scenario sn = parse(debunch::gtfs::import_route(near, n).toml);
  ASSERT_EQ(sn.station_count(), 5);
  EXPECT_EQ(sn.stations[2].run_time, 54);
  EXPECT_EQ(sn.stations[3].slack, 270);
  EXPECT_TRUE(sn.stations[3].timepoint);
  fs::remove_all(near);
}

TEST(GtfsTimepoints, FeedModeReadsStopTimesTimepoint) {
  // --timepoints feed adds stations j != 0 with a positive median slack and timepoint 1 on at
  // least half of their direction's pattern trips. X (slack 30): T1's X is two rows, of which
  // the last decides (1), T2's is empty (1), T3's is 0: 2 of 3 >= 1.5, so X is marked. Y has
  // timepoint 1 everywhere but slack 0: not marked. B is the joint's timepoint anyway.
  const fs::path feed = write_feed("tp-feed", with_timepoint_column("0", "1"));
  const auto r = debunch::gtfs::import_route(feed, with_mode(TimepointMode::Feed));
  EXPECT_EQ(timepoints(parse(r.toml)), (std::vector<bool>{false, true, true, false}));
  EXPECT_THAT(r.summary, HasSubstr("1 X Middle (slack 30 s, stop_times.timepoint 1 on 2 of 3 trips); 2 B Far End"));
  EXPECT_THAT(r.toml, HasSubstr(" --timepoints feed\""));
  // The default ignores the column: only B.
  EXPECT_EQ(timepoints(parse(debunch::gtfs::import_route(feed, options()).toml)),
            (std::vector<bool>{false, false, true, false}));
  fs::remove_all(feed);

  // T1's last X row 0 instead: 1 of 3 < 1.5, X is not marked.
  const fs::path last0 = write_feed("tp-feed0", with_timepoint_column("1", "0"));
  EXPECT_EQ(timepoints(parse(debunch::gtfs::import_route(last0, with_mode(TimepointMode::Feed)).toml)),
            (std::vector<bool>{false, false, true, false}));
  fs::remove_all(last0);

  // No timepoint column: every row counts as 1, so X (3 of 3) is marked.
  const fs::path plain = write_feed("tp-feed-plain", out_and_back());
  EXPECT_EQ(timepoints(parse(debunch::gtfs::import_route(plain, with_mode(TimepointMode::Feed)).toml)),
            (std::vector<bool>{false, true, true, false}));
  fs::remove_all(plain);

  // A value other than 0, 1 or empty is an error naming the file, line and column with
  // `feed`; the other modes do not read the column, so it cannot refuse their imports.
  EXPECT_THAT(import_error(with_timepoint_column("2", "1"), with_mode(TimepointMode::Feed)),
              HasSubstr("stop_times.txt:3: column timepoint: expected 0 or 1, got \"2\""));
  EXPECT_EQ(import_error(with_timepoint_column("2", "1"), options()), "imported");
}

TEST(GtfsTimepoints, OneDirectionLoopHasNoJointTimepoint) {
  // The frequency loop L0, L1, L2: its only joint closes the loop at station 0, the terminal,
  // so the default marks nothing (and writes no timepoint key). With `feed`, L1 (slack 20, no
  // timepoint column, so 1 on 1 of 1 trips) becomes one.
  const fs::path feed = write_feed("tp-loop", frequency_loop());
  ImportOptions o = options("LOOP");
  o.from = 8 * 3600 + 1800;
  o.to = 10 * 3600;
  const auto r = debunch::gtfs::import_route(feed, o);
  EXPECT_THAT(r.toml, Not(HasSubstr("timepoint")));
  EXPECT_THAT(r.summary, HasSubstr("  timepoints: none (no joint but the terminal)\n"));
  const auto f = debunch::gtfs::import_route(feed, with_mode(TimepointMode::Feed, o));
  EXPECT_EQ(timepoints(parse(f.toml)), (std::vector<bool>{false, true, false}));
  fs::remove_all(feed);
}

TEST(GtfsCli, TimepointsFlag) {
  const fs::path feed = write_feed("cli-tp", out_and_back());
  const fs::path out = fresh_dir("cli-tp-out");
  const std::string base = "import-gtfs " + feed.string() + " --route R1 --date 20260609 --from 08:00 --to 09:00 --out " +
                           (out / "x.toml").string();
  const auto bad = debunch::testing::run_cli(base + " --timepoints some");
  EXPECT_NE(bad.status, 0);
  EXPECT_THAT(bad.output, HasSubstr("--timepoints"));
  EXPECT_FALSE(fs::exists(out / "x.toml"));
  const auto none = debunch::testing::run_cli(base + " --timepoints none");
  ASSERT_EQ(none.status, 0) << none.output;
  EXPECT_THAT(none.output, HasSubstr("timepoints: none (--timepoints none)"));
  EXPECT_THAT(debunch::read_file(out / "x.toml"), Not(HasSubstr("timepoint =")));
  const auto def = debunch::testing::run_cli(base);
  ASSERT_EQ(def.status, 0) << def.output;
  EXPECT_THAT(def.output, HasSubstr("timepoints: 2 B Far End (slack 330 s)"));
  EXPECT_TRUE(debunch::load_scenario((out / "x.toml").string()).stations[2].timepoint);
  fs::remove_all(feed);
  fs::remove_all(out);
}
