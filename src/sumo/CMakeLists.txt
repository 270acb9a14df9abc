# sumo: the SUMO backend (docs/sumo.md): optional, built when SUMO's CMake package is
# found (Debian: sumo-tools ships /usr/share/sumo/cmake/SUMOConfig.cmake, sumo the library).
# The network generator (src/sumo/network.cpp) needs no SUMO library and is in the core.
set(DEBUNCH_HAVE_SUMO OFF)
set(DEBUNCH_HAVE_SUMO OFF PARENT_SCOPE)
target_sources(debunch_core PRIVATE network.cpp)
if(DEBUNCH_BUILD_SUMO)
  find_package(SUMO CONFIG QUIET GLOBAL PATHS /usr/share/sumo/cmake)
  if(TARGET SUMO::libsumocpp)
    set(DEBUNCH_HAVE_SUMO ON)
    set(DEBUNCH_HAVE_SUMO ON PARENT_SCOPE)
    message(STATUS "debunch: SUMO found: debunch sumo and evaluate --backend sumo are built")
  else()
    message(STATUS "debunch: SUMO not found: debunch sumo is skipped (apt-get install sumo sumo-tools; scripts/setup.sh)")
  endif()
endif()
if(DEBUNCH_HAVE_SUMO)
  add_library(debunch_sumo STATIC sumo_corridor.cpp)
  target_include_directories(debunch_sumo PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(debunch_sumo PUBLIC debunch_core SUMO::libsumocpp
                        PRIVATE nlohmann_json::nlohmann_json fmt::fmt)
endif()

