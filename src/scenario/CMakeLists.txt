# scenario: the validated, immutable Scenario; reading, writing and --set edits of its TOML
# file; the random line generator; the built-in scenarios (embedded, src/CMakeLists.txt).
target_sources(debunch_core PRIVATE scenario.cpp scenario_io.cpp scenario_format.cpp scenario_edit.cpp
               scenario_random.cpp)
