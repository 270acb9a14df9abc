# The library, one folder per module (docs/architecture.md). debunch_core holds every
# module a core command needs; serve and sumo add their own libraries when their Debian
# packages are found. Public headers live under include/debunch/<module>/; a module's
# private headers sit beside its sources and are included as "<module>/x.hpp".

# Built-in scenarios and shipped models: scenarios/*.toml and models/*.json embedded into
# the library (cmake/embed_files.cmake), so they work from any directory.
file(GLOB DEBUNCH_SCENARIO_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scenarios/*.toml)
set(DEBUNCH_EMBEDDED ${PROJECT_BINARY_DIR}/generated/builtin_scenarios.cpp)
add_custom_command(
  OUTPUT ${DEBUNCH_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${DEBUNCH_EMBEDDED} -DDIR=${PROJECT_SOURCE_DIR}/scenarios -DEXT=toml
          -DTYPE=BuiltinScenario -DFUNCTION=builtin_scenarios -DHEADER=scenario/builtin_scenarios.hpp
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${DEBUNCH_SCENARIO_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding built-in scenarios")
file(GLOB DEBUNCH_MODEL_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/models/*.json)
set(DEBUNCH_EMBEDDED_MODELS ${PROJECT_BINARY_DIR}/generated/builtin_models.cpp)
add_custom_command(
  OUTPUT ${DEBUNCH_EMBEDDED_MODELS}
  COMMAND ${CMAKE_COMMAND} -DOUT=${DEBUNCH_EMBEDDED_MODELS} -DDIR=${PROJECT_SOURCE_DIR}/models -DEXT=json
          -DTYPE=BuiltinModel -DFUNCTION=builtin_models -DHEADER=learn/builtin_models.hpp -DSHA=ON
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${DEBUNCH_MODEL_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding shipped models")

add_library(debunch_core STATIC ${DEBUNCH_EMBEDDED} ${DEBUNCH_EMBEDDED_MODELS})
target_include_directories(debunch_core
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(debunch_core
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json fmt::fmt PkgConfig::LIBZIP PkgConfig::LIBCRYPTO)
set_target_properties(debunch_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The modules, in the order data flows through them.
add_subdirectory(common)
add_subdirectory(scenario)
add_subdirectory(model)
add_subdirectory(sim)
add_subdirectory(control)
add_subdirectory(learn)
add_subdirectory(eval)
add_subdirectory(experiments)
add_subdirectory(gtfs)
add_subdirectory(serve)
add_subdirectory(sumo)

# For the tests, fuzz targets and the other libraries that reach a module's private header.
set(DEBUNCH_PRIVATE_INCLUDE ${PROJECT_SOURCE_DIR}/src PARENT_SCOPE)
set(DEBUNCH_HAVE_MPI ${DEBUNCH_HAVE_MPI} PARENT_SCOPE)
set(DEBUNCH_HAVE_SERVE ${DEBUNCH_HAVE_SERVE} PARENT_SCOPE)
set(DEBUNCH_HAVE_SUMO ${DEBUNCH_HAVE_SUMO} PARENT_SCOPE)

# --- Install: the libraries, their headers and the CMake package (debunch::core, ...) ---
# debunch-config.cmake (cmake/debunch-config.cmake.in) finds what the static libraries
# need at link time; one export set per library, so that debunch::core does not need
# the dependencies of serve or SUMO. tests/consumer/ builds a program against it.
add_library(debunch::core ALIAS debunch_core)
set_target_properties(debunch_core PROPERTIES EXPORT_NAME core)
install(TARGETS debunch_core EXPORT debunch-core ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/debunch DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp"
        REGEX "/serve$" EXCLUDE)
install(EXPORT debunch-core NAMESPACE debunch:: FILE debunch-core-targets.cmake
        DESTINATION ${DEBUNCH_CMAKE_INSTALL_DIR})
set(DEBUNCH_EXPORTS core)
if(DEBUNCH_HAVE_SERVE)
  add_library(debunch::serve ALIAS debunch_serve)
  set_target_properties(debunch_serve PROPERTIES EXPORT_NAME serve)
  # The generated GTFS-realtime classes are linked into serve's users: installed too, but
  # their headers stay private (no public header of serve includes them).
  set_target_properties(debunch_gtfs_rt_proto PROPERTIES EXPORT_NAME gtfs_rt_proto
    INTERFACE_INCLUDE_DIRECTORIES "$<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated/proto>"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "$<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated/proto>")
  install(TARGETS debunch_serve debunch_gtfs_rt_proto EXPORT debunch-serve
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/debunch/serve
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/debunch FILES_MATCHING PATTERN "*.hpp")
  install(EXPORT debunch-serve NAMESPACE debunch:: FILE debunch-serve-targets.cmake
          DESTINATION ${DEBUNCH_CMAKE_INSTALL_DIR})
endif()
if(DEBUNCH_HAVE_SUMO)
  add_library(debunch::sumo ALIAS debunch_sumo)
  set_target_properties(debunch_sumo PROPERTIES EXPORT_NAME sumo)
  install(TARGETS debunch_sumo EXPORT debunch-sumo ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT debunch-sumo NAMESPACE debunch:: FILE debunch-sumo-targets.cmake
          DESTINATION ${DEBUNCH_CMAKE_INSTALL_DIR})
endif()
