# A program outside the debunch tree, built against an installed debunch through its CMake
# package: tests/consumer/run.sh installs the build tree into a temporary prefix and builds
# this with -DCMAKE_PREFIX_PATH=PREFIX.
cmake_minimum_required(VERSION 3.25)
project(debunch_consumer LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(debunch CONFIG REQUIRED)
message(STATUS "debunch ${debunch_VERSION} from ${debunch_DIR}")

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE debunch::core)
