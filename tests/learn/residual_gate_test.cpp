// The volume gate of the residual correction (docs/learning.md "Volume gate"): the formula
// g(rho) = clamp((rho - rho0) / (1 - rho0), 0, 1) on hand-worked values, a gated residual
// with random non-zero weights that decides exactly as mpc where every q_j is small
// (beijing-line-16, q_j = 1) and not where the volume cost is high, the model-file key
// (round trip; absent = no gate) and the refusal of bad values.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "debunch/control/controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/learn/observation.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/common/random.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/learn/trainer.hpp"
#include "support/cli_support.hpp"

namespace debunch {
namespace {

LearnSettings gated(double rho0) {
  LearnSettings s;
  s.observation = Observation::Extended;
  s.residual = true;
  s.residual_gate = ResidualGate::Volume;
  s.residual_gate_threshold = rho0;
  return s;
}

TEST(ResidualGate, FormulaOnWorkedValues) {
  // rho0 = 0.05: closed up to q = 5 (rho = 0.05), linear to 1 at rho = 1.
  const LearnSettings s = gated(0.05);
  EXPECT_EQ(residual_gate(s, 0.01), 0.0);  // q = 1: (0.01 - 0.05) / 0.95 < 0
  EXPECT_EQ(residual_gate(s, 0.05), 0.0);
  EXPECT_NEAR(residual_gate(s, 0.525), 0.5, 1e-15);  // 0.475 / 0.95
  EXPECT_NEAR(residual_gate(s, 0.24), 0.2, 1e-15);   // 0.19 / 0.95
  EXPECT_EQ(residual_gate(s, 1.0), 1.0);
  const LearnSettings t = gated(0.2);
  EXPECT_NEAR(residual_gate(t, 0.8), 0.75, 1e-15);  // 0.6 / 0.8
  EXPECT_EQ(residual_gate(t, 0.1), 0.0);
  EXPECT_NEAR(residual_gate(gated(0.0), 0.3), 0.3, 1e-15);  // rho0 = 0: g = rho
  LearnSettings none;
  none.residual = true;
  for (double rho : {0.0, 0.01, 0.5, 1.0}) EXPECT_EQ(residual_gate(none, rho), 1.0);
}

TEST(ResidualGate, MappingScalesTheCorrectionAndSkipsItWhenClosed) {
  SegmentRanges r;
  r.hold = {0.0, 20.0};
  r.signal = {-20.0, 20.0};
  r.cruise = {-2.0, 2.0};
  const Forces mpc{10.0, 4.0, -1.0};
  const double x[3] = {1.0, -0.5, 0.3};
  // gate 0.5: mpc + 0.5 x 0.25 x (hi - lo) tanh(x).
  const Forces u = residual_forces(x, mpc, r, {}, 0.25, 0.5);
  EXPECT_NEAR(u.hold, 10.0 + 2.5 * std::tanh(1.0), 1e-12);
  EXPECT_NEAR(u.signal, 4.0 + 5.0 * std::tanh(-0.5), 1e-12);
  EXPECT_NEAR(u.cruise, -1.0 + 0.5 * std::tanh(0.3), 1e-12);
  // gate 0: mpc's forces exactly, even for a NaN pre-squash action (x is not used).
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double bad[3] = {nan, nan, nan};
  const Forces m = residual_forces(bad, mpc, r, {}, 0.25, 0.0);
  EXPECT_EQ(m.hold, 10.0);
  EXPECT_EQ(m.signal, 4.0);
  EXPECT_EQ(m.cruise, -1.0);
}

// A linear residual with random non-zero weights and the gate at rho0 = 0.05.
PolicyModel random_gated_model(const Scenario& line, ResidualGate gate) {
  TrainOptions o;
  o.scenario_source = line.name;
  o.workers = 1;
  o.hidden = {};
  o.seed = 3;
  o.learning.observation = Observation::Extended;
  o.learning.residual = true;
  o.learning.residual_gate = gate;
  o.learning.residual_gate_threshold = 0.05;
  Trainer t(line, o);
  PolicyModel m = t.model();
  Rng rng(12345);
  Eigen::VectorXd& p = m.policy.actor().parameters();
  for (Eigen::Index i = 0; i < p.size(); ++i) p(i) = 0.3 * rng.normal();
  return parse_model(format_model(m), "gated.json");  // through the file
}

struct Comparison {
  size_t records = 0, differ = 0;
};

Comparison compare_with_mpc(const Scenario& line, const PolicyModel& model) {
  PolicyController residual(model, "drl");
  ModelPredictive mpc;
  const Schedule schedule(line);
  const Trace trace = DisturbanceModel(schedule).sample(7);
  const auto a = simulate(schedule, trace, residual), b = simulate(schedule, trace, mpc);
  EXPECT_EQ(a.size(), b.size());
  Comparison c;
  c.records = a.size();
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    const bool same = a[i].u.hold == b[i].u.hold && a[i].u.signal == b[i].u.signal &&
                      a[i].u.cruise == b[i].u.cruise && a[i].arrival == b[i].arrival && a[i].cost == b[i].cost;
    if (!same) ++c.differ;
  }
  return c;
}

TEST(ResidualGate, ExactlyMpcWhereTheVolumeCostIsSmall) {
  const Scenario low = load_scenario("beijing-line-16");  // q_j = 1: rho = 0.01 < rho0
  const Scenario high = load_scenario("beijing-line-16-high-volume");
  for (const Station& st : low.stations) ASSERT_EQ(st.volume_cost, 1.0);
  const PolicyModel gated_model = random_gated_model(low, ResidualGate::Volume);
  EXPECT_EQ(gated_model.learning.residual_gate, ResidualGate::Volume);
  const Comparison on_low = compare_with_mpc(low, gated_model);
  EXPECT_GT(on_low.records, 700u);  // 19 buses, 20 stations, 2 loops
  EXPECT_EQ(on_low.differ, 0u);  // every decision, bit for bit
  // Without the gate the same weights do change beijing-line-16's decisions ...
  const Comparison ungated = compare_with_mpc(low, random_gated_model(low, ResidualGate::None));
  EXPECT_GT(ungated.differ, on_low.records / 2);
  // ... and with it they change the high-volume line's (q_j = 60 ... 90: the gate is open).
  const Comparison on_high = compare_with_mpc(high, gated_model);
  EXPECT_GT(on_high.differ, on_high.records / 2);
}

TEST(ResidualGate, ModelFileRoundTripAndOlderModelsLoadWithout) {
  const Scenario line = load_scenario("beijing-line-16");
  const PolicyModel m = random_gated_model(line, ResidualGate::Volume);
  const std::string text = format_model(m);
  EXPECT_NE(text.find("\"gate\":\"volume\",\"gate_threshold\":0.05"), std::string::npos) << text.substr(0, 600);
  const PolicyModel back = parse_model(text, "m.json");
  EXPECT_EQ(back.learning.residual_gate, ResidualGate::Volume);
  EXPECT_EQ(back.learning.residual_gate_threshold, 0.05);
  EXPECT_EQ(format_model(back), text);
  // The hyperparameters record it too.
  EXPECT_NE(m.hyperparameters.find("\"residual_gate\":\"volume\""), std::string::npos) << m.hyperparameters;
  // Without a gate, no key: the file a model without the option always had, read as none.
  const PolicyModel plain = random_gated_model(line, ResidualGate::None);
  const std::string p = format_model(plain);
  EXPECT_EQ(p.find("gate"), std::string::npos);
  EXPECT_EQ(parse_model(p, "p.json").learning.residual_gate, ResidualGate::None);
  // The shipped model (--preset robust) is gated at rho_0 = 0.05.
  const PolicyModel shipped = load_model(std::filesystem::path(DEBUNCH_SOURCE_DIR) / "models" / "drl-robust.json");
  EXPECT_TRUE(shipped.learning.residual);
  EXPECT_EQ(shipped.learning.residual_gate, ResidualGate::Volume);
  EXPECT_EQ(shipped.learning.residual_gate_threshold, 0.05);
}

TEST(ResidualGate, BadValuesAreRefused) {
  const Scenario line = load_scenario("beijing-line-16");
  const std::string text = format_model(random_gated_model(line, ResidualGate::Volume));
  const auto replaced = [&](const std::string& from, const std::string& to) {
    return testing::replaced_once(text, from, to);
  };
  const auto refused = [](const std::string& t, const std::string& says) {
    try {
      parse_model(t, "bad.json");
      ADD_FAILURE() << "accepted: " << says;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
    }
  };
  refused(replaced("\"gate\":\"volume\"", "\"gate\":\"speed\""), "expected none or volume, got 'speed'");
  refused(replaced("\"gate_threshold\":0.05", "\"gate_threshold\":1.0"), "must be in [0, 1), got 1");
  refused(replaced("\"gate_threshold\":0.05", "\"gate_threshold\":-0.1"), "must be in [0, 1), got -0.1");
  refused(replaced(",\"gate_threshold\":0.05", ""), "gate_threshold");
  EXPECT_THROW(parse_residual_gate("wide"), Error);
  EXPECT_THROW(check_residual_gate_threshold(std::nan("")), Error);

  using testing::run_cli;
  const auto dir = testing::temp_dir("residual-gate");
  for (const char* bad : {"--residual --residual-gate wide", "--residual --residual-gate volume --residual-gate-threshold 1",
                          "--residual-gate volume", "--residual --residual-gate-threshold 0.1",
                          "--algorithm es --residual --residual-gate volume --residual-gate-threshold -0.5"}) {
    const auto b = run_cli(std::string("train ") + bad + " -q --out " + (dir / "bad").string());
    EXPECT_EQ(b.status, 2) << bad << ": " << b.output;
    EXPECT_NE(b.output.find("debunch:"), std::string::npos) << b.output;
    EXPECT_NE(b.output.find("gate"), std::string::npos) << b.output;
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "bad" / "model.json"));
}

// The CLI records the gate in the model and the checkpoint; an ES run resumed from its
// checkpoint keeps it and ends with the bytes of the uninterrupted run.
TEST(ResidualGate, EsCliRecordsAndResumes) {
  using testing::run_cli;
  const auto dir = testing::temp_dir("residual-gate-es");
  const std::string common =
      " --scenarios beijing-line-16-volume --algorithm es --residual --observation extended --hidden none"
      " --residual-gate volume --residual-gate-threshold 0.1 --es-directions 2 --es-seeds 1 --workers 1 -q";
  const auto a = run_cli("train" + common + " --es-updates 2 --out " + (dir / "a").string());
  ASSERT_EQ(a.status, 0) << a.output;
  const PolicyModel m = load_model(dir / "a" / "model.json");
  EXPECT_EQ(m.learning.residual_gate, ResidualGate::Volume);
  EXPECT_EQ(m.learning.residual_gate_threshold, 0.1);
  ASSERT_EQ(run_cli("train" + common + " --es-updates 1 --out " + (dir / "b").string()).status, 0);
  const auto r = run_cli("train --resume " + (dir / "b").string() + " --es-updates 2 -q");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(read_file(dir / "a" / "model.json"), read_file(dir / "b" / "model.json"));
}

}  // namespace
}  // namespace debunch
