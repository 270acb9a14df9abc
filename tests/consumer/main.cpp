// One run of the built-in scenario beijing-line-16 without control, through the installed
// library: the steps of `debunch simulate --scenario beijing-line-16 --controller none`.
// Prints every measure as "name value"; tests/consumer/run.sh compares them with the
// summary.json of the installed command line.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "debunch/common/error.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/control/controllers.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/model/schedule.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sim/simulation.hpp"

int main(int argc, char** argv) {
  try {
    const uint64_t seed = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 1;
    const debunch::Scenario scenario = debunch::load_scenario("beijing-line-16");
    const debunch::Schedule schedule(scenario);
    const debunch::NamedController named = debunch::make_controller("none", {});
    debunch::Trace trace = debunch::DisturbanceModel(schedule).sample(seed);
    trace.rider_seed = seed;
    auto controller = named.make();
    debunch::Simulation simulation(schedule, debunch::options_for(*controller));
    debunch::run(simulation, trace, *controller);
    const debunch::Measures m = debunch::measure(schedule, simulation.records());
    std::printf("scenario %s controller %s seed %llu\n", scenario.name.c_str(), named.name.c_str(),
                static_cast<unsigned long long>(seed));
    for (size_t i = 0; i < debunch::measure_count(scenario); ++i)
      std::printf("%s %.17g\n", std::string(debunch::measure_name(i)).c_str(), m[i]);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
}
