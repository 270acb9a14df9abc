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
  PUBLIC ${PROJECT_SOURCE_DIR}/include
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
