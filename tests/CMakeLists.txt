# The test suite: one folder per module (tests/<module>/), shared fixtures in tests/support/.
# debunch_tests holds every module's tests; the serve and SUMO tests are their own
# executables (they need their world's libraries, which the rest of the suite does not).
find_package(GTest REQUIRED)
include(GoogleTest)

# What every test executable shares: the fixtures, private headers, the executable it runs.
function(debunch_test_target target)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src
                             ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
    DEBUNCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DEBUNCH_CLI="$<TARGET_FILE:debunch>")
  add_dependencies(${target} debunch)
endfunction()

set(DEBUNCH_TEST_MODULES common scenario model sim control learn eval experiments gtfs apps)
set(DEBUNCH_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/sumo/network_test.cpp)
foreach(module IN LISTS DEBUNCH_TEST_MODULES)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp)
  list(APPEND DEBUNCH_TEST_SOURCES ${sources})
endforeach()
add_executable(debunch_tests ${DEBUNCH_TEST_SOURCES})
target_link_libraries(debunch_tests PRIVATE debunch_core GTest::gtest_main GTest::gmock
                      nlohmann_json::nlohmann_json fmt::fmt PkgConfig::LIBZIP)
debunch_test_target(debunch_tests)
if(DEBUNCH_HAVE_SUMO)
  target_compile_definitions(debunch_tests PRIVATE DEBUNCH_HAVE_SUMO)
endif()
gtest_discover_tests(debunch_tests DISCOVERY_TIMEOUT 60)

if(DEBUNCH_HAVE_SERVE)
  file(GLOB DEBUNCH_SERVE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/serve/*_test.cpp)
  add_executable(debunch_serve_tests ${DEBUNCH_SERVE_TEST_SOURCES})
  target_link_libraries(debunch_serve_tests PRIVATE debunch_serve debunch_gtfs_rt_proto GTest::gtest_main
                        nlohmann_json::nlohmann_json)
  debunch_test_target(debunch_serve_tests)
  gtest_discover_tests(debunch_serve_tests DISCOVERY_TIMEOUT 60)
endif()

# The SUMO tests: ctest runs every test as its own process, as libsumo's one simulation per
# process demands. libsumo's own allocations that live until exit are not debunch's leaks:
# suppressed by library name only for these tests (sumo/lsan.supp).
if(DEBUNCH_HAVE_SUMO)
  add_executable(debunch_sumo_tests ${CMAKE_CURRENT_SOURCE_DIR}/sumo/sumo_corridor_test.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/sumo/reproduce_sumo_test.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/sumo/sumo_lines_test.cpp)
  target_link_libraries(debunch_sumo_tests PRIVATE debunch_sumo GTest::gtest_main fmt::fmt nlohmann_json::nlohmann_json)
  debunch_test_target(debunch_sumo_tests)
  gtest_discover_tests(debunch_sumo_tests DISCOVERY_TIMEOUT 60 TEST_PREFIX "sumo." PROPERTIES LABELS sumo
    ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sumo/lsan.supp")
endif()

# The MPI build under `mpirun -np 2` against one process (needs mpirun on PATH).
find_program(DEBUNCH_MPIRUN mpirun)
if(DEBUNCH_HAVE_MPI AND DEBUNCH_MPIRUN)
  add_test(NAME mpi_two_ranks COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_test.sh $<TARGET_FILE:debunch>)
  set_tests_properties(mpi_two_ranks PROPERTIES LABELS mpi TIMEOUT 300)
endif()
