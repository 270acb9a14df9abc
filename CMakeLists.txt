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
option(DEBUNCH_MPI "Spread work over MPI ranks when MPI is found (include/debunch/common/parallel.hpp)" ON)
option(DEBUNCH_BUILD_SERVE "Build debunch serve (needs libcpp-httplib-dev, libsqlite3-dev; then libprotobuf-dev, protobuf-compiler)" ON)
option(DEBUNCH_BUILD_SUMO "Build the SUMO backend (needs the sumo and sumo-tools packages)" ON)
option(DEBUNCH_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang only)" OFF)
option(DEBUNCH_BUILD_PYTHON "Build the Python module" ON)
set(DEBUNCH_SANITIZE "" CACHE STRING
    "Sanitizers for every target, as for -fsanitize=: e.g. address,undefined or thread")

# Every dependency is a Debian 12 package (scripts/setup.sh installs them).
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)      # GTFS feeds (.zip)
pkg_check_modules(LIBCRYPTO REQUIRED IMPORTED_TARGET libcrypto)  # SHA-256 of a feed

add_compile_options(-Wall -Wextra)

# Install layout (GNU): bin/, lib/, include/debunch/, share/debunch/figures/, share/man/.
include(GNUInstallDirs)
set(DEBUNCH_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/debunch)

# --- Quality gates: sanitizers and fuzzing ------------------------------------------------
# Set before any target, so that every target of every folder below gets them. The presets
# in CMakePresets.json (asan, tsan, fuzz) set these; scripts/check.sh runs them.
set(DEBUNCH_SANITIZE_FLAGS "${DEBUNCH_SANITIZE}")
set(_debunch_coverage "")
if(DEBUNCH_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "DEBUNCH_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  if(DEBUNCH_SANITIZE_FLAGS STREQUAL "")
    set(DEBUNCH_SANITIZE_FLAGS "address,undefined")
  endif()
  # The library is instrumented for coverage so that libFuzzer can steer into it.
  set(_debunch_coverage "-fsanitize=fuzzer-no-link")
endif()
if(NOT DEBUNCH_SANITIZE_FLAGS STREQUAL "")
  add_compile_options(-fsanitize=${DEBUNCH_SANITIZE_FLAGS} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer ${_debunch_coverage})
  add_link_options(-fsanitize=${DEBUNCH_SANITIZE_FLAGS})
endif()

# The library: one folder per module under src/ (docs/architecture.md), each with its own
# CMakeLists.txt; the optional worlds (serve, SUMO) are their own libraries.
add_subdirectory(src)
add_subdirectory(apps)

if(DEBUNCH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(DEBUNCH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB DEBUNCH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
  if(DEBUNCH_BENCH_SOURCES)
    add_executable(debunch_bench ${DEBUNCH_BENCH_SOURCES})
    target_link_libraries(debunch_bench PRIVATE debunch_core benchmark::benchmark)
  endif()
endif()

if(DEBUNCH_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

if(DEBUNCH_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# --- Install and packaging ------------------------------------------------------------
# `cmake --install build --prefix P`: bin/debunch and its man pages (apps/), the static
# libraries, headers and the CMake package `debunch` (src/), the Python module (python/),
# and here the figure scripts and example scenarios the commands look for beside the
# executable (P/share/debunch/figures/plot.py, apps/cmd_reproduce.cpp).
# `cpack -G DEB` in the build tree makes the Debian package (cmake/debunch_cpack.cmake).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/figures DESTINATION ${CMAKE_INSTALL_DATADIR}/debunch
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/scenarios/examples DESTINATION ${CMAKE_INSTALL_DATADIR}/debunch/scenarios)

include(CMakePackageConfigHelpers)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/debunch-config.cmake.in
  ${PROJECT_BINARY_DIR}/debunch-config.cmake INSTALL_DESTINATION ${DEBUNCH_CMAKE_INSTALL_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/debunch-config-version.cmake
  COMPATIBILITY SameMinorVersion)  # 0.x: a new minor version may break the API
install(FILES ${PROJECT_BINARY_DIR}/debunch-config.cmake ${PROJECT_BINARY_DIR}/debunch-config-version.cmake
        DESTINATION ${DEBUNCH_CMAKE_INSTALL_DIR})

include(${PROJECT_SOURCE_DIR}/cmake/debunch_cpack.cmake)
