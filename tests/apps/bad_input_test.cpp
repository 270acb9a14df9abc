// The bad-input suite: every malformed file in tests/bad_inputs/ goes through the
// real `debunch` executable, which must
//   - exit with status 2 (a debunch::Error: not 0, not 3 "internal error", not a signal,
//     not a sanitizer report, not a hang),
//   - print a message naming the file and the key or line,
//   - leave nothing behind in the --out directory.
// Then every file (and the fuzz seed corpus) goes through the fuzz harnesses' in-process
// checks (fuzz/fuzz_support.hpp), which turn each fuzzer finding into a regression test.
//
// Companion files that are valid on purpose live in tests/bad_inputs/valid/. Every other
// file in tests/bad_inputs/ must have a row in kCases (checked below), so a new bad input
// cannot be dropped in without saying what its error must name.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz/fuzz_support.hpp"
#include "support/cli_support.hpp"

namespace fs = std::filesystem;

namespace {

enum class Kind {
  Scenario,   // simulate --scenario FILE (and evaluate --scenario FILE)
  Empirical,  // a valid scenario whose [disturbance.delay].file is FILE
  Trace,      // simulate --scenario valid/tiny.toml --trace FILE
  Model,      // simulate --scenario valid/tiny.toml --controller drl --model FILE
  Checkpoint, // train --resume DIR, with FILE copied to DIR/checkpoint.json (so the
              // message names DIR/checkpoint.json); made on beijing-line-16-train
};

struct Case {
  const char* file;                    // in tests/bad_inputs/
  Kind kind;
  std::vector<const char*> expect;     // substrings of the message, besides the file name
  bool evaluate_too = false;           // also through `debunch evaluate` (same loaders)
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.file; }

// What each error must name. A case that fails here while the others pass usually means a
// missing check or limit in the parser (see the comment on the row).
const std::vector<Case> kCases = {
    // --- scenario TOML (model.md §5) ---
    {"scenario-empty.toml", Kind::Scenario, {"[service]", "missing"}},
    {"scenario-binary-junk.toml", Kind::Scenario, {":1:"}},
    {"scenario-truncated.toml", Kind::Scenario, {":7:"}},
    {"scenario-wrong-type-buses.toml", Kind::Scenario, {"[service].buses", "line 2"}},
    {"scenario-fractional-buses.toml", Kind::Scenario, {"[service].buses", "whole number"}},
    {"scenario-nan-headway.toml", Kind::Scenario, {"[service].headway", "finite"}},
    {"scenario-inf-run-time.toml", Kind::Scenario, {"[stations].run_time[1]", "finite"}},
    {"scenario-negative-run-time.toml", Kind::Scenario, {"[stations].run_time[2]", "> 0"}},
    {"scenario-zero-headway.toml", Kind::Scenario, {"[service].headway", "> 0"}},
    {"scenario-negative-slack.toml", Kind::Scenario, {"[stations].slack", ">= 0"}},
    {"scenario-duplicate-key.toml", Kind::Scenario, {":5:", "buses"}},
    {"scenario-duplicate-table.toml", Kind::Scenario, {":8:", "service"}},
    {"scenario-unknown-key.toml", Kind::Scenario, {"[service].bsues", "unknown key", "line 5"}, true},
    {"scenario-unknown-table.toml", Kind::Scenario, {"[controls]", "unknown table"}},
    {"scenario-unequal-arrays.toml", Kind::Scenario, {"[stations].demand_rate", "2 entries"}},
    {"scenario-contradictory-speeds.toml", Kind::Scenario, {"[stations].speed_min[0]", "speed_max"}},
    {"scenario-contradictory-delay-bounds.toml", Kind::Scenario, {"[disturbance.delay].min", "max"}},
    {"scenario-contradictory-demand-bounds.toml", Kind::Scenario, {"[disturbance.demand].min", "max"}},
    {"scenario-negative-move.toml", Kind::Scenario, {"segment 0", "[control].signal_max", "> 0 s"}, true},
    {"scenario-too-few-buses.toml", Kind::Scenario, {"[service].buses", "at least 3 buses"}},
    {"scenario-wrong-type-array.toml", Kind::Scenario, {"[stations].demand_rate[0]", "number"}},
    {"scenario-bad-terminal.toml", Kind::Scenario, {"[service].terminal", "\"loop\""}},
    {"scenario-count-overflow.toml", Kind::Scenario, {"[stations].signals", "out of range"}},
    {"scenario-negative-signals.toml", Kind::Scenario, {"[stations].signals[1]", ">= 0"}},
    {"scenario-huge-reward-weight.toml", Kind::Scenario, {"[reward].headway", "at most 1e+06"}},
    {"scenario-huge-volume-cost.toml", Kind::Scenario, {"[stations].volume_cost[1]", "at most 1e+06"}},
    // valid key by key; the run diverges (dwell feeding on headway) and must say so
    {"scenario-diverges.toml", Kind::Scenario, {"the run diverged", "bus 0 would reach visit 34", "demand_rate"}, true},
    {"scenario-demand-rate-one.toml", Kind::Scenario, {"[stations].demand_rate[1]", "< 1"}},
    {"scenario-vc-zero-major.toml", Kind::Scenario, {"[stations].volume_vc[1]", "major"}},
    {"scenario-both-volume-keys.toml", Kind::Scenario, {"[stations].volume_vc", "not both"}},
    {"scenario-empirical-missing-file.toml", Kind::Scenario, {"[disturbance.delay].file", "no-such-delays.csv"}},
    {"scenario-empirical-without-file.toml", Kind::Scenario, {"[disturbance.delay].file", "required"}},
    // toml++ 3.3.0 asserts in debug builds (and assumes in release) on this header; the
    // error must still be the parser's, with its line.
    {"scenario-bad-table-header.toml", Kind::Scenario, {":8:"}},
    // toml++ 3.3.0 reaches __builtin_unreachable() on U+00A1-U+0499 where it expects
    // whitespace (undefined behaviour in the library); the error must name the line.
    {"scenario-latin1-after-number.toml", Kind::Scenario, {":8:"}},
    // Limits (scenario.hpp): times beyond kMaxSeconds lose every digit of
    // a second in the clock (the fuzzer's first finding); at most kMaxVisits visits per run
    // and kMaxStations stations.
    {"scenario-huge-run-time.toml", Kind::Scenario, {"[stations].run_time[1]"}},
    {"scenario-too-many-visits.toml", Kind::Scenario, {"[service]", "visits"}},
    {"scenario-huge-array.toml", Kind::Scenario, {"[stations]", "stations"}},
    // --- [passengers] (model.md §9) ---
    {"scenario-passengers-wrong-length.toml", Kind::Scenario, {"[passengers].arrival_rate", "2 entries"}, true},
    {"scenario-passengers-share-above-one.toml", Kind::Scenario, {"[passengers].alight_share[1]", "[0, 1]"}},
    {"scenario-passengers-nan-share.toml", Kind::Scenario, {"[passengers].alight_share[1]", "finite"}},
    {"scenario-passengers-negative-board-time.toml", Kind::Scenario, {"[passengers].board_time", ">= 0"}},
    {"scenario-passengers-bad-doors.toml", Kind::Scenario, {"[passengers].doors", "\"front\""}},
    {"scenario-passengers-with-demand-rate.toml", Kind::Scenario, {"[stations].demand_rate", "passenger mode"}, true},
    {"scenario-passengers-with-demand-noise.toml", Kind::Scenario, {"[disturbance.demand]", "passenger mode"}},
    {"scenario-passengers-negative-capacity.toml", Kind::Scenario, {"[passengers].capacity", ">= 0"}},
    {"scenario-passengers-fractional-capacity.toml", Kind::Scenario, {"[passengers].capacity", "whole number"}},
    {"scenario-passengers-unknown-key.toml", Kind::Scenario, {"[passengers].board_tme", "unknown key"}},
    {"scenario-passengers-rate-too-high.toml", Kind::Scenario, {"[passengers].arrival_rate[0]", "< 1"}},
    {"scenario-passengers-missing-rate.toml", Kind::Scenario, {"[passengers].arrival_rate", "missing"}},
    {"scenario-signals-green-too-long.toml", Kind::Scenario, {"[signals].green[1]", "min_green"}},
    {"scenario-signals-unknown-key.toml", Kind::Scenario, {"[signals].cycles", "unknown key"}},

    // --- empirical delay CSV (model.md §2.3), read through a scenario ---
    {"empirical-empty.csv", Kind::Empirical, {"[disturbance.delay].file", "empty"}},
    {"empirical-bad-header.csv", Kind::Empirical, {":1:", "header"}},
    {"empirical-nan.csv", Kind::Empirical, {":3:", "delay"}},
    {"empirical-inf.csv", Kind::Empirical, {":4:", "delay"}},
    {"empirical-segment-out-of-range.csv", Kind::Empirical, {":4:", "segment 3"}},
    {"empirical-missing-segment.csv", Kind::Empirical, {"segment 1"}},
    {"empirical-wrong-type.csv", Kind::Empirical, {":3:", "segment"}},
    {"empirical-binary.csv", Kind::Empirical, {":1:", "header"}},
    // The move-length rule of validate() must say where the lowest delay came from.
    {"empirical-negative-move.csv", Kind::Empirical, {"segment 1", "> 0 s"}},
    // Delays are bounded like every time (fuzz finding: 7.9e20 s made a move of length 0).
    {"empirical-huge-delay.csv", Kind::Empirical, {":3:", "delay"}},

    // --- disturbance trace CSV (model.md §2.7) for valid/tiny.toml ---
    {"trace-empty.csv", Kind::Trace, {"empty"}},
    {"trace-header-only.csv", Kind::Trace, {"missing row", "(bus 0, visit 0)"}},
    {"trace-bad-header.csv", Kind::Trace, {":1:", "header"}},
    {"trace-missing-row.csv", Kind::Trace, {"missing row", "(bus 1, visit 2)"}},
    {"trace-repeated-row.csv", Kind::Trace, {":6:", "repeated", "line 3"}},
    {"trace-nan.csv", Kind::Trace, {":4:", "delay"}},
    {"trace-inf.csv", Kind::Trace, {":6:", "demand_noise"}},
    {"trace-wrong-type.csv", Kind::Trace, {":5:", "bus"}},
    {"trace-bus-out-of-range.csv", Kind::Trace, {":8:", "bus 2"}},
    {"trace-visit-out-of-range.csv", Kind::Trace, {":7:", "visit 3"}},
    {"trace-negative-visit.csv", Kind::Trace, {":7:", "visit -1"}},
    {"trace-truncated.csv", Kind::Trace, {":7:", "columns"}},
    {"trace-extra-column.csv", Kind::Trace, {":4:", "columns"}},
    {"trace-binary.csv", Kind::Trace, {":2:"}},
    // "Out-of-range row" (model.md §2.7): values that make a move of zero or negative length, or
    // a demand rate outside (-1, 1), are refused on their line like a bad number (fuzz
    // findings: demand noise 9.2e19 and delay 1e308 were replayed into a broken run).
    {"trace-negative-move.csv", Kind::Trace, {":3:", "delay"}},
    {"trace-huge-delay.csv", Kind::Trace, {":3:", "delay"}},
    {"trace-huge-demand-noise.csv", Kind::Trace, {":3:", "demand_noise"}},

    // --- model JSON (model.md §4) ---
    {"model-empty.json", Kind::Model, {"empty"}},
    {"model-truncated.json", Kind::Model, {"truncated"}},
    {"model-binary.json", Kind::Model, {"not valid JSON"}},
    {"model-wrong-version.json", Kind::Model, {"version 2"}, true},
    {"model-wrong-format.json", Kind::Model, {"format"}},
    {"model-wrong-sizes.json", Kind::Model, {"actor", "wrong network size"}},
    {"model-short-bias.json", Kind::Model, {"actor.layers[1].bias", "wrong network size"}},
    {"model-wrong-type.json", Kind::Model, {"downstream"}},
    {"model-checksum-mismatch.json", Kind::Model, {"checksum"}, true},
    {"model-nan.json", Kind::Model, {"not valid JSON"}},
    // Fuzz finding: nlohmann::json throws out_of_range (not parse_error) for 1e400, which
    // reached main() as an "internal error"; it is a refusal naming the file.
    {"model-number-overflow.json", Kind::Model, {"log_std"}},
    // A duplicated key is ambiguous (nlohmann would keep the last one silently).
    {"model-duplicate-key.json", Kind::Model, {"downstream", "duplicate"}},
    // 100000 nested arrays: nlohmann's dump() recursed once per level (stack overflow);
    // nesting is limited (strict_json.hpp).
    {"model-deep-nesting.json", Kind::Model, {"hyperparameters"}},
    // Two 4096-wide layers: 134 MB of parameters were allocated before the layers were
    // checked (100 such layers in a 1 kB file: 13 GB); now a parameter-count limit.
    {"model-huge-network.json", Kind::Model, {"actor.sizes"}},

    // --- training checkpoint JSON (model.md §4, train --resume) ---
    {"checkpoint-truncated.json", Kind::Checkpoint, {"truncated"}},
    {"checkpoint-wrong-version.json", Kind::Checkpoint, {"version 7"}},
    {"checkpoint-wrong-sizes.json", Kind::Checkpoint, {"wrong sizes"}},
    {"checkpoint-missing-reward-row.json", Kind::Checkpoint, {"reward log"}},
    // Same nlohmann out_of_range as model-number-overflow.json (parse_checkpoint).
    {"checkpoint-number-overflow.json", Kind::Checkpoint, {"adam"}},
    // Found by fuzz_checkpoint: an RNG state beyond 2^64 was read as a double and converted
    // to uint64_t (undefined behaviour; UBSan stopped there). Integers must be integers.
    {"checkpoint-float-rng-state.json", Kind::Checkpoint, {"update_rng"}},
    // 5000 stored workers were accepted, each with its own simulation; the CLI allows at
    // most 1024 (--workers), and so does the checkpoint.
    {"checkpoint-huge-workers.json", Kind::Checkpoint, {"workers"}},
    // Found by fuzz_checkpoint: a float where an integer belongs (1.9e60 as the seed) was
    // converted by nlohmann unchecked (undefined behaviour).
    {"checkpoint-float-seed.json", Kind::Checkpoint, {"seed", "integer"}},
};

const fs::path kInputs = fs::path(DEBUNCH_SOURCE_DIR) / "tests" / "bad_inputs";

std::string quote(const fs::path& p) {
  std::string q = "'";  // (not "'" + s: GCC 12 warns falsely, -Wrestrict, on that form)
  q += p.string();
  q += '\'';
  return q;
}

struct CliRun {
  int status = 0;       // exit status, or 128 + signal
  std::string output;   // stdout and stderr
};

// Runs the CLI with a generous time limit (a hang is a finding, not a stuck test suite; a
// slow sanitizer build on a loaded machine is not: only the exit code and message count). Under
// ASan the child neither symbolizes (a deep stack overflow would take seconds to print)
// nor checks for leaks at exit (100 ms a process; the in-process tests below run the same
// parsers with leak checking on).
CliRun run_cli(const std::string& args) {
  const std::string cmd = "ASAN_OPTIONS=\"${ASAN_OPTIONS:-}:symbolize=0:detect_leaks=0\" timeout -k 10 300 " +
                          std::string(DEBUNCH_CLI) + " " + args + " 2>&1";
  CliRun r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed"};
  std::array<char, 4096> buf{};
  size_t n = 0;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int st = pclose(pipe);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return r;
}

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The command lines a bad file is tried with, for its kind.
std::vector<std::string> commands(const Case& c, const fs::path& work, const fs::path& out) {
  const fs::path file = kInputs / c.file;
  const fs::path tiny = kInputs / "valid" / "tiny.toml";
  const std::string o = " --out " + quote(out);
  switch (c.kind) {
    case Kind::Scenario:
      if (!c.evaluate_too) return {"simulate --scenario " + quote(file) + o};
      return {"simulate --scenario " + quote(file) + o,
              "evaluate --seeds 2 --threads 1 --scenario " + quote(file) + o};
    case Kind::Empirical: {
      const fs::path scenario = work / "empirical.toml";
      std::ofstream(scenario) << debunch::fuzz::kTinyScenario
                              << "[disturbance.delay]\ndistribution = \"empirical\"\nfile = \""
                              << file.string() << "\"\n";
      return {"simulate --scenario " + quote(scenario) + o};
    }
    case Kind::Trace:
      return {"simulate --scenario " + quote(tiny) + " --trace " + quote(file) + o};
    case Kind::Checkpoint: {
      const fs::path dir = work / "resume";
      fs::create_directories(dir);
      fs::copy_file(file, dir / "checkpoint.json");
      return {"train --quiet --resume " + quote(dir) + o};
    }
    case Kind::Model:
      if (!c.evaluate_too)
        return {"simulate --scenario " + quote(tiny) + " --controller drl --model " + quote(file) + o};
      return {"simulate --scenario " + quote(tiny) + " --controller drl --model " + quote(file) + o,
              "evaluate --seeds 2 --threads 1 --scenario " + quote(tiny) +
                  " --controllers none,drl --model " + quote(file) + o};
  }
  return {};
}

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
  std::string n = info.param.file;
  for (char& ch : n)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return n;
}

class BadInput : public ::testing::TestWithParam<Case> {};

TEST_P(BadInput, RefusedWithAMessageAndNoOutput) {
  const Case& c = GetParam();
  ASSERT_TRUE(fs::is_regular_file(kInputs / c.file)) << c.file;
  const fs::path work = debunch::testing::temp_dir("bad-input-" + case_name({GetParam(), 0}));
  fs::remove_all(work);
  fs::create_directories(work);
  const fs::path out = work / "out";
  for (const std::string& args : commands(c, work, out)) {
    SCOPED_TRACE("debunch " + args);
    const CliRun r = run_cli(args);
    EXPECT_EQ(r.status, 2) << "expected exit 2 (a refused input); 3 is an internal error, 124 a "
                              "hang, >= 128 a signal. Output:\n"
                           << r.output;
    const std::string named = c.kind == Kind::Checkpoint ? "checkpoint.json" : c.file;
    EXPECT_THAT(r.output, ::testing::HasSubstr(named)) << "the message must name the file";
    for (const char* e : c.expect) EXPECT_THAT(r.output, ::testing::HasSubstr(e));
    EXPECT_THAT(r.output, ::testing::Not(::testing::HasSubstr("internal error")));
    EXPECT_THAT(r.output, ::testing::Not(::testing::HasSubstr("Sanitizer")));
    EXPECT_THAT(r.output, ::testing::Not(::testing::HasSubstr("runtime error")));
    std::vector<std::string> left;
    if (fs::exists(out))
      for (const auto& e : fs::recursive_directory_iterator(out)) left.push_back(e.path().string());
    EXPECT_TRUE(left.empty()) << "output left behind, e.g. " << (left.empty() ? "" : left.front());
  }
  fs::remove_all(work);
}

INSTANTIATE_TEST_SUITE_P(Files, BadInput, ::testing::ValuesIn(kCases), case_name);

TEST(BadInputs, EveryFileHasACaseAndEveryCaseAFile) {
  std::set<std::string> listed;
  for (const Case& c : kCases) {
    EXPECT_TRUE(listed.insert(c.file).second) << "listed twice: " << c.file;
    EXPECT_TRUE(fs::is_regular_file(kInputs / c.file)) << "missing file: " << c.file;
  }
  for (const std::string& f : files_in(kInputs))
    EXPECT_TRUE(listed.count(f)) << "tests/bad_inputs/" << f << " has no row in kCases";
  EXPECT_GE(listed.size(), 30U);
}

// A path that is not a regular file (a FIFO here; /dev/zero, /dev/stdin alike) must be
// refused before reading: read_file() would block on a FIFO and read /dev/zero until the
// memory is gone. (A FIFO cannot be checked in, so it is made here.)
TEST(BadInputs, NonRegularFilesAreRefused) {
  const fs::path work = debunch::testing::temp_dir("bad-input-fifo");
  fs::remove_all(work);
  fs::create_directories(work);
  const fs::path fifo = work / "scenario-fifo.toml";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  const CliRun r = run_cli("simulate --scenario " + quote(fifo) + " --out " + quote(work / "out"));
  EXPECT_EQ(r.status, 2) << "124 is a hang. Output:\n" << r.output;
  EXPECT_THAT(r.output, ::testing::HasSubstr("scenario-fifo.toml"));
  EXPECT_FALSE(fs::exists(work / "out"));
  fs::remove_all(work);
}

TEST(BadInputs, TinyScenarioFileMatchesTheFuzzHarness) {
  EXPECT_EQ(read(kInputs / "valid" / "tiny.toml"), std::string(debunch::fuzz::kTinyScenario));
}

// Each fuzz target's one-input check over its seed corpus and over the bad inputs of its
// format: no violation (non-debunch exception, broken run invariant), and under the asan
// preset no sanitizer report either. A fuzzer finding becomes a file in tests/bad_inputs/.
void check_all(const char* target, const std::string& prefix, void (*check)(std::string_view)) {
  std::vector<fs::path> inputs;
  const fs::path corpus = fs::path(DEBUNCH_SOURCE_DIR) / "fuzz" / "corpus" / target;
  for (const std::string& f : files_in(corpus)) inputs.push_back(corpus / f);
  for (const std::string& f : files_in(kInputs))
    if (f.rfind(prefix, 0) == 0) inputs.push_back(kInputs / f);
  EXPECT_FALSE(inputs.empty()) << target << " " << prefix;
  for (const fs::path& p : inputs) {
    try {
      check(read(p));
    } catch (const debunch::fuzz::Violation& v) {
      ADD_FAILURE() << p.string() << ": " << v.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << p.string() << ": unexpected exception: " << e.what();
    }
  }
}

TEST(FuzzRegression, Scenario) { check_all("scenario", "scenario-", debunch::fuzz::check_scenario); }
TEST(FuzzRegression, Trace) { check_all("trace", "trace-", debunch::fuzz::check_trace); }
TEST(FuzzRegression, Empirical) { check_all("empirical", "empirical-", debunch::fuzz::check_empirical); }
TEST(FuzzRegression, GtfsCsv) { check_all("gtfs_csv", "gtfs-csv-", debunch::fuzz::check_gtfs_csv); }
TEST(FuzzRegression, Model) { check_all("model", "model-", debunch::fuzz::check_model); }
TEST(FuzzRegression, Checkpoint) {
  // The seeds are for the tiny line, the bad checkpoints for beijing-line-16-train.
  check_all("checkpoint", "-", [](std::string_view t) { debunch::fuzz::check_checkpoint(t); });
  static const debunch::Scenario train = debunch::load_scenario("beijing-line-16-train");
  check_all("-", "checkpoint-", [](std::string_view t) { debunch::fuzz::check_checkpoint(t, train); });
}

// The seeds must stay valid inputs (else the fuzzer starts from nothing): every seed parses.
TEST(FuzzRegression, SeedsAreValidInputs) {
  const fs::path root = fs::path(DEBUNCH_SOURCE_DIR) / "fuzz" / "corpus";
  const fs::path fixture = debunch::fuzz::fixture_dir();
  const debunch::Scenario& tiny = debunch::fuzz::tiny_scenario();
  for (const std::string& f : files_in(root / "scenario"))
    EXPECT_NO_THROW(debunch::parse_scenario(read(root / "scenario" / f), f, fixture)) << f;
  for (const std::string& f : files_in(root / "trace"))
    EXPECT_NO_THROW(debunch::parse_trace(read(root / "trace" / f), f, tiny)) << f;
  for (const std::string& f : files_in(root / "empirical"))
    EXPECT_NO_THROW(debunch::parse_empirical_delays(read(root / "empirical" / f), f, 3)) << f;
  for (const std::string& f : files_in(root / "model"))
    EXPECT_NO_THROW(debunch::parse_model(read(root / "model" / f), f))
        << f << " (regenerate the seed when the model format changes)";
  // Made by `debunch train --scenario tests/bad_inputs/valid/tiny.toml --episodes 4
  // --workers 1 --hidden 2 --out DIR` (DIR/checkpoint.json).
  for (const std::string& f : files_in(root / "checkpoint"))
    EXPECT_NO_THROW(debunch::Trainer(tiny, read(root / "checkpoint" / f), f, 1, 0))
        << f << " (regenerate the seed when the checkpoint format changes)";
}

}  // namespace
