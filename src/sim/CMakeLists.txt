# sim: the corridor step interface, the arrival rules every world runs, the abstract
# Simulation and the LiveCorridor (the decision core of `debunch serve`: no HTTP, no database).
target_sources(debunch_core PRIVATE arrival_rules.cpp simulation.cpp live_corridor.cpp)
