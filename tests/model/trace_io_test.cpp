// Disturbance traces (model.md §2.7), empirical delay CSV (model.md §2.3) and the file helpers.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace fs = std::filesystem;
using debunch::Error;
using debunch::Scenario;
using debunch::Trace;
using testing::HasSubstr;

namespace {

// 2 buses, 3 stations, one loop: 3 moves per bus, 6 trace rows.
Scenario line() {
  return debunch::parse_scenario(
      "[service]\nbuses = 2\nheadway = 100\nloops = 1\n"
      "[stations]\nrun_time = [50, 60, 70]\ndemand_rate = [0.1, 0.2, 0.0]\n",
      "line.toml");
}

const char* kGood =
    "bus,visit,delay,demand_noise\n"
    "1,2,3.5,0.01\n"
    "0,0,-5,0\n"
    "0,1,1e-3,-0.02\n"
    "0,2,30,0.015\n"
    "1,0,0.1,-0.001\n"
    "1,1,100,0.5\n";

std::string trace_error(const std::string& csv) {
  try {
    debunch::parse_trace(csv, "trace.csv", line());
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string delays_error(const std::string& csv, int segments = 3) {
  try {
    debunch::parse_empirical_delays(csv, "delays.csv", segments);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

fs::path temp_dir(const std::string& tag) {
  return fs::temp_directory_path() / ("debunch-" + tag + "-" + std::to_string(::getpid()));
}

}  // namespace

TEST(TraceIo, ParsesRowsInAnyOrder) {
  const Trace t = debunch::parse_trace(kGood, "trace.csv", line());
  EXPECT_EQ(t.buses, 2);
  EXPECT_EQ(t.moves, 3);
  EXPECT_EQ(t.delay[t.index(0, 0)], -5.0);  // used as given, not clipped
  EXPECT_EQ(t.delay[t.index(0, 1)], 0.001);
  EXPECT_EQ(t.delay[t.index(1, 1)], 100.0);
  EXPECT_EQ(t.demand_noise[t.index(1, 1)], 0.5);
  EXPECT_EQ(t.demand_noise[t.index(1, 2)], 0.01);
}

TEST(TraceIo, RoundTripIsExact) {
  Trace t(2, 3);
  // Delays, then demand noise: awkward doubles within the trace's ranges (model.md §2.7).
  const double values[] = {0.1, 1.0 / 3.0, -0.0, 1e-300, 12345.678901234567, -5.0,
                           std::nextafter(0.03, 1.0), 2.0 / 70.0, -1e-22, 4.9e-324, 0.02, -0.019999999999999997};
  for (size_t k = 0; k < t.delay.size(); ++k) {
    t.delay[k] = values[k];
    t.demand_noise[k] = values[k + 6];
  }
  const std::string text = debunch::format_trace(t);
  EXPECT_EQ(text.substr(0, text.find('\n')), "bus,visit,delay,demand_noise");
  EXPECT_THAT(text, HasSubstr("\n0,0,0.1,"));
  const Trace back = debunch::parse_trace(text, "trace.csv", line());
  ASSERT_EQ(back.delay.size(), t.delay.size());
  for (size_t k = 0; k < t.delay.size(); ++k) {
    EXPECT_TRUE(same_bits(back.delay[k], t.delay[k])) << k;
    EXPECT_TRUE(same_bits(back.demand_noise[k], t.demand_noise[k])) << k;
  }
  EXPECT_EQ(debunch::format_trace(back), text);
}

TEST(TraceIo, FormatIsSortedByBusThenVisit) {
  const Trace t = debunch::parse_trace(kGood, "trace.csv", line());
  EXPECT_EQ(debunch::format_trace(t),
            "bus,visit,delay,demand_noise\n0,0,-5,0\n0,1,0.001,-0.02\n0,2,30,0.015\n"
            "1,0,0.1,-0.001\n1,1,100,0.5\n1,2,3.5,0.01\n");
}

TEST(TraceIo, CrLfAndNoTrailingNewline) {
  std::string crlf;
  for (const char* p = kGood; *p; ++p) crlf += *p == '\n' ? std::string("\r\n") : std::string(1, *p);
  const Trace a = debunch::parse_trace(kGood, "trace.csv", line());
  const Trace b = debunch::parse_trace(crlf, "trace.csv", line());
  std::string bare = kGood;
  bare.pop_back();
  const Trace c = debunch::parse_trace(bare, "trace.csv", line());
  EXPECT_EQ(a.delay, b.delay);
  EXPECT_EQ(a.demand_noise, b.demand_noise);
  EXPECT_EQ(a.delay, c.delay);
}

TEST(TraceIo, MissingRowNamesBusAndVisit) {
  std::string csv = kGood;
  csv.erase(csv.find("1,0,0.1,-0.001\n"), std::strlen("1,0,0.1,-0.001\n"));
  EXPECT_THAT(trace_error(csv), HasSubstr("trace.csv: missing row for (bus 1, visit 0)"));
  EXPECT_THAT(trace_error("bus,visit,delay,demand_noise\n0,0,1,0\n"),
              HasSubstr("missing row for (bus 0, visit 1) and 4 more"));
}

TEST(TraceIo, RepeatedRowNamesItsLine) {
  const std::string e = trace_error(std::string(kGood) + "0,1,2,0\n");
  EXPECT_THAT(e, HasSubstr("trace.csv:8: repeated row for (bus 0, visit 1), first given on line 4"));
}

TEST(TraceIo, BadRowsNameTheirLine) {
  EXPECT_THAT(trace_error(std::string(kGood).replace(std::string(kGood).find("1e-3"), 4, "abc")),
              HasSubstr("trace.csv:4: delay must be a number, got \"abc\""));
  EXPECT_THAT(trace_error(std::string(kGood) + "x,1,2,0\n"), HasSubstr("trace.csv:8: bus must be an integer"));
  EXPECT_THAT(trace_error(std::string(kGood) + "1.5,1,2,0\n"), HasSubstr("trace.csv:8: bus must be an integer"));
  EXPECT_THAT(trace_error(std::string(kGood) + "1,1,2\n"), HasSubstr("trace.csv:8: expected 4 columns, got 3"));
  EXPECT_THAT(trace_error(std::string(kGood) + "1,1,2,0,0\n"), HasSubstr("trace.csv:8: expected 4 columns, got 5"));
  EXPECT_THAT(trace_error(std::string(kGood) + "2,0,1,0\n"), HasSubstr("trace.csv:8: bus 2 out of range 0..1"));
  EXPECT_THAT(trace_error(std::string(kGood) + "-1,0,1,0\n"), HasSubstr("trace.csv:8: bus -1 out of range"));
  EXPECT_THAT(trace_error(std::string(kGood) + "0,3,1,0\n"), HasSubstr("trace.csv:8: visit 3 out of range 0..2"));
  EXPECT_THAT(trace_error(std::string(kGood) + "0,3,nan,0\n"), HasSubstr("trace.csv:8: visit 3"));
  std::string nan_row = kGood;
  nan_row.replace(nan_row.find("3.5"), 3, "nan");
  EXPECT_THAT(trace_error(nan_row), HasSubstr("trace.csv:2: delay must be finite, got nan"));
  std::string inf_row = kGood;
  inf_row.replace(inf_row.find("0.015"), 5, "inf");
  EXPECT_THAT(trace_error(inf_row), HasSubstr("trace.csv:5: demand_noise must be finite"));
}

TEST(TraceIo, HeaderAndEmptyFile) {
  EXPECT_THAT(trace_error(""), HasSubstr("trace.csv: empty file"));
  EXPECT_THAT(trace_error("\n\n"), HasSubstr("trace.csv: empty file"));
  EXPECT_THAT(trace_error("bus,visit,delay\n0,0,1\n"), HasSubstr("trace.csv:1: expected the header"));
  EXPECT_THAT(trace_error("0,0,1,0\n"), HasSubstr("trace.csv:1: expected the header bus,visit,delay,demand_noise"));
  EXPECT_THAT(trace_error("bus,visit,demand_noise,delay\n"), HasSubstr("expected the header"));
  EXPECT_THAT(trace_error("bus,visit,delay,demand_noise\n"), HasSubstr("missing row for (bus 0, visit 0)"));
}

TEST(TraceIo, LoadFromFile) {
  const fs::path dir = temp_dir("trace-io");
  debunch::write_file_atomic(dir / "t.csv", kGood);
  const Trace t = debunch::load_trace(dir / "t.csv", line());
  EXPECT_EQ(t.delay[t.index(1, 2)], 3.5);
  debunch::write_file_atomic(dir / "bad.csv", std::string(kGood) + "0,0,1,1\n");
  try {
    debunch::load_trace(dir / "bad.csv", line());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr((dir / "bad.csv").string() + ":8: repeated row"));
  }
  fs::remove_all(dir);
  EXPECT_THROW(debunch::load_trace(dir / "t.csv", line()), Error);
}

TEST(EmpiricalDelays, LoadsPerSegment) {
  const auto s = debunch::parse_empirical_delays("segment,delay\n2,5.5\n0,-1\r\n0,3\n1,0\n\n", "delays.csv", 3);
  EXPECT_EQ(s, (std::vector<std::vector<double>>{{-1, 3}, {0}, {5.5}}));
}

TEST(EmpiricalDelays, Errors) {
  EXPECT_THAT(delays_error("segment,delay\n0,1\n2,1\n"),
              HasSubstr("delays.csv: segment 1 has no delays"));
  EXPECT_THAT(delays_error("segment,delay\n0,1\n3,1\n"), HasSubstr("delays.csv:3: segment 3 out of range 0..2"));
  EXPECT_THAT(delays_error("segment,delay\n0,x\n"), HasSubstr("delays.csv:2: delay must be a number"));
  EXPECT_THAT(delays_error("segment,delay\n0,nan\n"), HasSubstr("delays.csv:2: delay must be finite"));
  EXPECT_THAT(delays_error("segment,delay\n0\n"), HasSubstr("delays.csv:2: expected 2 columns, got 1"));
  EXPECT_THAT(delays_error("seg,delay\n0,1\n"), HasSubstr("delays.csv:1: expected the header segment,delay"));
  EXPECT_THAT(delays_error(""), HasSubstr("delays.csv: empty file"));
}

TEST(FileIo, FormatDouble) {
  EXPECT_EQ(debunch::format_double(300.0), "300");
  EXPECT_EQ(debunch::format_double(-5.0), "-5");
  EXPECT_EQ(debunch::format_double(0.1), "0.1");
  EXPECT_EQ(debunch::format_double(5659.0), "5659");
  EXPECT_EQ(debunch::format_double(std::numeric_limits<double>::quiet_NaN()), "nan");
  EXPECT_EQ(debunch::format_double(-std::numeric_limits<double>::quiet_NaN()), "nan");
  EXPECT_EQ(debunch::format_double(std::numeric_limits<double>::infinity()), "inf");
  for (double x : {1.0 / 3.0, 2.0 / 3.0 * 1e300, 4.9e-324, 0.1 + 0.2, -123.456}) {
    const std::string s = debunch::format_double(x);
    double back = 0;
    std::from_chars(s.data(), s.data() + s.size(), back);
    EXPECT_TRUE(same_bits(back, x)) << s;
  }
}

TEST(FileIo, WriteAtomicCreatesDirectoriesAndReplaces) {
  const fs::path dir = temp_dir("file-io");
  const fs::path path = dir / "a" / "b" / "out.txt";
  debunch::write_file_atomic(path, "first");
  EXPECT_EQ(debunch::read_file(path), "first");
  debunch::write_file_atomic(path, std::string("second\0line", 11));
  EXPECT_EQ(debunch::read_file(path), std::string("second\0line", 11));
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(path.parent_path())) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1u);  // no temporary left behind
  fs::remove_all(dir);
}

TEST(FileIo, ReadFileNamesMissingFile) {
  const fs::path missing = temp_dir("file-io-missing") / "nope.toml";
  try {
    debunch::read_file(missing);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(missing.string()));
  }
}
