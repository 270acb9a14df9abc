// Small scenarios built in code for tests, so they do not depend on the TOML loader.
#pragma once

#include "debunch/model/disturbance.hpp"
#include "debunch/scenario/scenario.hpp"

namespace debunch::testing {

// The hand-worked example of tests/sim/simulation_test.cpp: 2 buses, 3 stations, H = 100 s,
// one loop, r = (50, 60, 70) s, beta = (0.1, 0.2, 0), slack 5 s, q = (1, 2, 0).
inline Scenario tiny_line() {
  Scenario s;
  s.name = "tiny-line";
  s.buses = 2;
  s.headway = 100.0;
  s.loops = 1;
  const double run[3] = {50, 60, 70}, beta[3] = {0.1, 0.2, 0.0}, q[3] = {1, 2, 0};
  for (int j = 0; j < 3; ++j) {
    Station st;
    st.run_time = run[j];
    st.demand_rate = beta[j];
    st.slack = 5.0;
    st.volume_cost = q[j];
    st.length = 4.0 * run[j];
    st.signals = 1;
    s.stations.push_back(st);
  }
  return s;
}

// The hand-made trace of that worked example: w and delta-beta per (bus, visit).
inline Trace tiny_trace() {
  Trace t(2, 3);
  const double w[2][3] = {{2, -1, 3}, {10, 0, -2}};
  const double db[2][3] = {{0.01, 0, -0.02}, {0, 0.02, 0}};
  for (int i = 0; i < 2; ++i)
    for (int p = 0; p < 3; ++p) {
      t.delay[t.index(i, p)] = w[i][p];
      t.demand_noise[t.index(i, p)] = db[i][p];
    }
  return t;
}

// Beijing line 16 (paper Table 2) with `buses` buses and `loops` loops.
inline Scenario beijing(int buses = 19, int loops = 2) {
  const double run[20] = {257, 253, 257, 259, 246, 247, 260, 256, 240, 252,
                          246, 240, 256, 250, 242, 251, 242, 250, 248, 257};
  const double beta[20] = {0.08, 0.05, 0.03, 0.09, 0.07, 0.11, 0.06, 0.11, 0.05, 0.10,
                           0.05, 0.11, 0.04, 0.12, 0.07, 0.08, 0.05, 0.11, 0.08, 0.04};
  Scenario s;
  s.name = "beijing-test";
  s.buses = buses;
  s.headway = 300.0;
  s.loops = loops;
  for (int j = 0; j < 20; ++j) {
    Station st;
    st.run_time = run[j];
    st.demand_rate = beta[j];
    st.length = 4.0 * run[j];
    s.stations.push_back(st);
  }
  return s;
}

}  // namespace debunch::testing
