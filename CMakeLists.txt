cmake_minimum_required(VERSION 3.25)
project(debunch VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DEBUNCH_BUILD_TESTS "Build the test suite" ON)
option(DEBUNCH_BUILD_BENCH "Build the benchmarks" ON)
option(DEBUNCH_MPI "Spread work over MPI ranks when MPI is found (include/debunch/parallel.hpp)" ON)

# Every dependency is a Debian 12 package (scripts/setup.sh installs them).
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)      # GTFS feeds (.zip), SPEC 10
pkg_check_modules(LIBCRYPTO REQUIRED IMPORTED_TARGET libcrypto)  # SHA-256 of a feed

add_compile_options(-Wall -Wextra)

# Built-in scenarios: the TOML files in scenarios/ embedded into the library.
file(GLOB DEBUNCH_SCENARIO_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/scenarios/*.toml)
set(DEBUNCH_EMBEDDED ${CMAKE_BINARY_DIR}/generated/builtin_scenarios.cpp)
add_custom_command(
  OUTPUT ${DEBUNCH_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${DEBUNCH_EMBEDDED} -DDIR=${CMAKE_SOURCE_DIR}/scenarios -DEXT=toml
          -DTYPE=BuiltinScenario -DFUNCTION=builtin_scenarios -DHEADER=builtin_scenarios.hpp
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${DEBUNCH_SCENARIO_FILES} ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding built-in scenarios")

# Shipped models (issue 13: drl-robust): models/*.json embedded the same way.
file(GLOB DEBUNCH_MODEL_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/models/*.json)
set(DEBUNCH_EMBEDDED_MODELS ${CMAKE_BINARY_DIR}/generated/builtin_models.cpp)
add_custom_command(
  OUTPUT ${DEBUNCH_EMBEDDED_MODELS}
  COMMAND ${CMAKE_COMMAND} -DOUT=${DEBUNCH_EMBEDDED_MODELS} -DDIR=${CMAKE_SOURCE_DIR}/models -DEXT=json
          -DTYPE=BuiltinModel -DFUNCTION=builtin_models -DHEADER=builtin_models.hpp -DSHA=ON
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${DEBUNCH_MODEL_FILES} ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding shipped models")

# src/serve/live_corridor.cpp is the decision core of `debunch serve` (no HTTP, no
# database), so it is part of the library; the service itself is optional (below).
file(GLOB DEBUNCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cpp ${CMAKE_SOURCE_DIR}/src/gtfs/*.cpp
     ${CMAKE_SOURCE_DIR}/src/serve/live_corridor.cpp ${CMAKE_SOURCE_DIR}/src/sumo/network.cpp)
add_library(debunch_core STATIC ${DEBUNCH_SOURCES} ${DEBUNCH_EMBEDDED} ${DEBUNCH_EMBEDDED_MODELS})
target_include_directories(debunch_core PUBLIC ${CMAKE_SOURCE_DIR}/include)
target_link_libraries(debunch_core
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json fmt::fmt PkgConfig::LIBZIP PkgConfig::LIBCRYPTO)
set_target_properties(debunch_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# MPI is optional: without it every command runs in one process (src/parallel/serial.cpp).
if(DEBUNCH_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API only, not the removed C++ bindings
  find_package(MPI COMPONENTS CXX)
endif()
if(DEBUNCH_MPI AND MPI_CXX_FOUND)
  target_sources(debunch_core PRIVATE ${CMAKE_SOURCE_DIR}/src/parallel/mpi.cpp)
  target_link_libraries(debunch_core PRIVATE MPI::MPI_CXX)
  set(DEBUNCH_HAVE_MPI ON)
  message(STATUS "debunch: MPI found (${MPI_CXX_LIBRARIES}): mpirun spreads work over ranks")
else()
  target_sources(debunch_core PRIVATE ${CMAKE_SOURCE_DIR}/src/parallel/serial.cpp)
  set(DEBUNCH_HAVE_MPI OFF)
  message(STATUS "debunch: no MPI: every command runs in one process")
endif()

# `debunch serve` / `debunch replay` (issue 15): optional, built when cpp-httplib (its
# pkg-config flags used as given: OpenSSL, zlib, brotli) and SQLite are found.
option(DEBUNCH_BUILD_SERVE "Build debunch serve (needs libcpp-httplib-dev, libsqlite3-dev; then libprotobuf-dev, protobuf-compiler)" ON)
set(DEBUNCH_HAVE_SERVE OFF)
if(DEBUNCH_BUILD_SERVE)
  find_package(PkgConfig QUIET)
  find_package(SQLite3 QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
  endif()
  if(HTTPLIB_FOUND AND SQLite3_FOUND)
    set(DEBUNCH_HAVE_SERVE ON)
  else()
    message(STATUS "debunch serve: skipped (needs libcpp-httplib-dev and libsqlite3-dev, and then protobuf; scripts/setup.sh)")
  endif()
endif()
if(DEBUNCH_HAVE_SERVE)
  # GTFS-realtime in (POST .../gtfs-rt): the C++ classes of proto/gtfs-realtime.proto,
  # generated at build time by Debian's protoc (protobuf-compiler, libprotobuf-dev). The
  # generated code is built without warnings and is outside clang-tidy's files (it lives
  # in the build tree, included as a system header).
  find_package(Protobuf REQUIRED)
  set(DEBUNCH_PROTO_DIR ${CMAKE_BINARY_DIR}/generated/proto)
  set(DEBUNCH_PROTO_SOURCES ${DEBUNCH_PROTO_DIR}/gtfs-realtime.pb.cc ${DEBUNCH_PROTO_DIR}/gtfs-realtime.pb.h)
  file(MAKE_DIRECTORY ${DEBUNCH_PROTO_DIR})
  add_custom_command(
    OUTPUT ${DEBUNCH_PROTO_SOURCES}
    COMMAND protobuf::protoc --cpp_out=${DEBUNCH_PROTO_DIR} -I${CMAKE_SOURCE_DIR}/proto
            ${CMAKE_SOURCE_DIR}/proto/gtfs-realtime.proto
    DEPENDS ${CMAKE_SOURCE_DIR}/proto/gtfs-realtime.proto protobuf::protoc
    COMMENT "Generating the GTFS-realtime C++ classes (protoc)")
  add_custom_target(debunch_gtfs_rt_generated DEPENDS ${DEBUNCH_PROTO_SOURCES})
  add_library(debunch_gtfs_rt_proto STATIC ${DEBUNCH_PROTO_DIR}/gtfs-realtime.pb.cc)
  target_include_directories(debunch_gtfs_rt_proto SYSTEM PUBLIC ${DEBUNCH_PROTO_DIR})
  target_link_libraries(debunch_gtfs_rt_proto PUBLIC protobuf::libprotobuf)
  target_compile_options(debunch_gtfs_rt_proto PRIVATE -w)
  set_target_properties(debunch_gtfs_rt_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

  file(GLOB DEBUNCH_SERVE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/serve/*.cpp)
  list(REMOVE_ITEM DEBUNCH_SERVE_SOURCES ${CMAKE_SOURCE_DIR}/src/serve/live_corridor.cpp)
  add_library(debunch_serve STATIC ${DEBUNCH_SERVE_SOURCES})
  target_link_libraries(debunch_serve PUBLIC debunch_core PkgConfig::HTTPLIB SQLite::SQLite3
                        PRIVATE debunch_gtfs_rt_proto nlohmann_json::nlohmann_json fmt::fmt)
endif()

# The SUMO backend (issue 16, docs/sumo.md): optional, built when SUMO's CMake package is
# found (Debian: sumo-tools ships /usr/share/sumo/cmake/SUMOConfig.cmake, sumo the library).
# The network generator (src/sumo/network.cpp) needs no SUMO library and is in the core.
option(DEBUNCH_BUILD_SUMO "Build the SUMO backend (needs the sumo and sumo-tools packages)" ON)
set(DEBUNCH_HAVE_SUMO OFF)
if(DEBUNCH_BUILD_SUMO)
  find_package(SUMO CONFIG QUIET PATHS /usr/share/sumo/cmake)
  if(TARGET SUMO::libsumocpp)
    set(DEBUNCH_HAVE_SUMO ON)
    message(STATUS "debunch: SUMO found: debunch sumo and evaluate --backend sumo are built")
  else()
    message(STATUS "debunch: SUMO not found: debunch sumo is skipped (apt-get install sumo sumo-tools; scripts/setup.sh)")
  endif()
endif()
if(DEBUNCH_HAVE_SUMO)
  add_library(debunch_sumo STATIC ${CMAKE_SOURCE_DIR}/src/sumo/sumo_corridor.cpp)
  target_link_libraries(debunch_sumo PUBLIC debunch_core SUMO::libsumocpp
                        PRIVATE nlohmann_json::nlohmann_json fmt::fmt)
endif()

file(GLOB DEBUNCH_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/apps/*.cpp)
if(NOT DEBUNCH_HAVE_SERVE)
  list(REMOVE_ITEM DEBUNCH_APP_SOURCES ${CMAKE_SOURCE_DIR}/apps/cmd_serve.cpp)
endif()
add_executable(debunch ${DEBUNCH_APP_SOURCES})
target_link_libraries(debunch PRIVATE debunch_core CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
if(DEBUNCH_HAVE_SERVE)
  target_link_libraries(debunch PRIVATE debunch_serve)
  target_compile_definitions(debunch PRIVATE DEBUNCH_HAVE_SERVE)
endif()
if(DEBUNCH_HAVE_SUMO)
  target_link_libraries(debunch PRIVATE debunch_sumo)
  target_compile_definitions(debunch PRIVATE DEBUNCH_HAVE_SUMO)
endif()

if(DEBUNCH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB DEBUNCH_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*_test.cpp)
  add_executable(debunch_tests ${DEBUNCH_TEST_SOURCES})
  target_link_libraries(debunch_tests PRIVATE debunch_core GTest::gtest_main GTest::gmock
                        nlohmann_json::nlohmann_json fmt::fmt PkgConfig::LIBZIP)
  target_compile_definitions(debunch_tests PRIVATE
    DEBUNCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    DEBUNCH_CLI="$<TARGET_FILE:debunch>")
  add_dependencies(debunch_tests debunch)
  if(DEBUNCH_HAVE_SUMO)
    target_compile_definitions(debunch_tests PRIVATE DEBUNCH_HAVE_SUMO)
  endif()
  # The service's tests (tests/serve/) are their own executable: they need cpp-httplib's
  # flags, which the rest of the suite does not.
  if(DEBUNCH_HAVE_SERVE)
    file(GLOB DEBUNCH_SERVE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/serve/*_test.cpp)
    add_executable(debunch_serve_tests ${DEBUNCH_SERVE_TEST_SOURCES})
    target_link_libraries(debunch_serve_tests PRIVATE debunch_serve debunch_gtfs_rt_proto GTest::gtest_main
                          nlohmann_json::nlohmann_json)
    target_compile_definitions(debunch_serve_tests PRIVATE
      DEBUNCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
      DEBUNCH_CLI="$<TARGET_FILE:debunch>")
    add_dependencies(debunch_serve_tests debunch)
    gtest_discover_tests(debunch_serve_tests DISCOVERY_TIMEOUT 60)
  endif()
  gtest_discover_tests(debunch_tests DISCOVERY_TIMEOUT 60)
  # The SUMO tests (tests/sumo/): their own executable; ctest runs every test as its own
  # process, as libsumo's one simulation per process demands.
  if(DEBUNCH_HAVE_SUMO)
    file(GLOB DEBUNCH_SUMO_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/sumo/*_test.cpp)
    add_executable(debunch_sumo_tests ${DEBUNCH_SUMO_TEST_SOURCES})
    target_link_libraries(debunch_sumo_tests PRIVATE debunch_sumo GTest::gtest_main fmt::fmt nlohmann_json::nlohmann_json)
    target_compile_definitions(debunch_sumo_tests PRIVATE
      DEBUNCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
      DEBUNCH_CLI="$<TARGET_FILE:debunch>")
    add_dependencies(debunch_sumo_tests debunch)
    # libsumo's own allocations that live until exit are not debunch's leaks: suppressed by
    # library name only for these tests (tests/sumo/lsan.supp).
    gtest_discover_tests(debunch_sumo_tests DISCOVERY_TIMEOUT 60 TEST_PREFIX "sumo." PROPERTIES LABELS sumo
      ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_SOURCE_DIR}/tests/sumo/lsan.supp")
  endif()
  # The MPI build under `mpirun -np 2` against one process (needs mpirun on PATH).
  find_program(DEBUNCH_MPIRUN mpirun)
  if(DEBUNCH_HAVE_MPI AND DEBUNCH_MPIRUN)
    add_test(NAME mpi_two_ranks COMMAND ${CMAKE_SOURCE_DIR}/tests/mpi/mpi_test.sh $<TARGET_FILE:debunch>)
    set_tests_properties(mpi_two_ranks PROPERTIES LABELS mpi TIMEOUT 300)
  endif()
endif()

if(DEBUNCH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB DEBUNCH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
  if(DEBUNCH_BENCH_SOURCES)
    add_executable(debunch_bench ${DEBUNCH_BENCH_SOURCES})
    target_link_libraries(debunch_bench PRIVATE debunch_core benchmark::benchmark)
  endif()
endif()

# --- Quality gates (issue 7): sanitizers and fuzzing -------------------------------------
# Kept at the end on purpose: the sanitizer flags go onto every target defined above in
# this directory (targets added later in this file must come before this block). The
# presets in CMakePresets.json (asan, tsan, fuzz) set these; scripts/check.sh runs them.
set(DEBUNCH_SANITIZE "" CACHE STRING
    "Sanitizers for every target, as for -fsanitize=: e.g. address,undefined or thread")
option(DEBUNCH_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang only)" OFF)
set(_debunch_sanitize "${DEBUNCH_SANITIZE}")
set(_debunch_coverage "")
if(DEBUNCH_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "DEBUNCH_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  if(_debunch_sanitize STREQUAL "")
    set(_debunch_sanitize "address,undefined")
  endif()
  # The library is instrumented for coverage so that libFuzzer can steer into it.
  set(_debunch_coverage "-fsanitize=fuzzer-no-link")
endif()
if(NOT _debunch_sanitize STREQUAL "")
  get_property(_debunch_targets DIRECTORY PROPERTY BUILDSYSTEM_TARGETS)
  foreach(_t IN LISTS _debunch_targets)
    get_target_property(_type ${_t} TYPE)
    if(_type STREQUAL "EXECUTABLE" OR _type STREQUAL "STATIC_LIBRARY" OR _type STREQUAL "OBJECT_LIBRARY")
      target_compile_options(${_t} PRIVATE -fsanitize=${_debunch_sanitize} -fno-sanitize-recover=all
                             -fno-omit-frame-pointer ${_debunch_coverage})
      target_link_options(${_t} PRIVATE -fsanitize=${_debunch_sanitize})
    endif()
  endforeach()
endif()
if(DEBUNCH_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

option(DEBUNCH_BUILD_PYTHON "Build the Python module" ON)
if(DEBUNCH_BUILD_PYTHON)
  add_subdirectory(python)
endif()
