// Random scenarios: valid, varied lines drawn from a seed, for training a
// policy that fits many lines and for testing it on lines it never saw. The ranges are
// listed in docs/scenario-random.md. Draws use only debunch::Rng's uniform numbers and
// exact arithmetic, rounded to coarse grids, so a seed gives the same line on any machine.
#pragma once

#include <cstdint>
#include <optional>

#include "debunch/scenario/scenario.hpp"

namespace debunch {

struct RandomScenarioOptions {
  int min_stations = 8, max_stations = 30;  // --stations A:B
  std::optional<int> buses;                 // --buses N (else drawn)
  double correlation = 0.0;                 // --correlation PHI: [disturbance.delay].correlation, not drawn
};

// A valid, varied line drawn from `seed` only (same seed -> same scenario, any machine).
// Throws debunch::Error on options out of range (2 <= A <= B <= 1000, 1 <= N <= 1000,
// 0 <= PHI < 1). PHI takes no draw: the line is the same for every PHI, and with PHI = 0
// the scenario (and its file) is exactly the one without the option.
Scenario random_scenario(uint64_t seed, const RandomScenarioOptions& options = {});

}  // namespace debunch
