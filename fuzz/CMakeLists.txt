# libFuzzer targets, one per input format. Configured by the top-level
# CMakeLists.txt when DEBUNCH_BUILD_FUZZ=ON (preset `fuzz`): debunch_core is then compiled
# with -fsanitize=fuzzer-no-link,address,undefined; the targets add libFuzzer's main.
#
#   cmake --preset fuzz && cmake --build --preset fuzz
#   fuzz/run.sh scenario 600     # or: fuzz/run.sh all 60
#
# Seed corpora are in fuzz/corpus/<target>/ (checked in); the working corpus grows in
# build-fuzz/corpus/<target>/, crash and timeout reproducers land in build-fuzz/findings/.

# The TOML parser is a prebuilt shared library (Debian's libtomlplusplus3) that carries no
# coverage instrumentation, so libFuzzer would be blind inside it. Use toml++ header-only
# here, compiled (and instrumented) together with scenario_io.cpp.
# toml++ 3.3.0's own debug assertions are off, as in the release library the program links:
# its parse_key() asserts on a table header such as `[?x]` before it reports the error
# (tests/bad_inputs/scenario-bad-table-header.toml checks that the error is reported).
set_property(TARGET tomlplusplus::tomlplusplus PROPERTY INTERFACE_COMPILE_OPTIONS
             "-DTOML_ASSERT(expr)=static_assert(true)")
set_property(TARGET tomlplusplus::tomlplusplus PROPERTY INTERFACE_COMPILE_DEFINITIONS TOML_HEADER_ONLY=1)
# toml++ 3.3.0 also reaches __builtin_unreachable() in is_non_ascii_horizontal_whitespace()
# for a code point in U+00A1-U+0499 or U+2D3E-U+3137 where it looks for whitespace, e.g.
# `slack = 5.é` (tests/bad_inputs/scenario-latin1-after-number.toml). That is undefined
# behaviour inside the library (upstream bug, reported to the scenario_io owner); the release
# library happens to report a parse error. UBSan's unreachable check is off for the one file
# that includes toml++, so the fuzzer can get past it; every other check stays on.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/scenario/scenario_io.cpp TARGET_DIRECTORY debunch_core
                            PROPERTIES COMPILE_OPTIONS -fno-sanitize=unreachable)

set(DEBUNCH_FUZZ_TARGETS scenario trace empirical model checkpoint gtfs_csv)
if(DEBUNCH_HAVE_SERVE)
  list(APPEND DEBUNCH_FUZZ_TARGETS request gtfs_rt)  # request bodies of `debunch serve`: JSON, FeedMessage
endif()
foreach(name IN LISTS DEBUNCH_FUZZ_TARGETS)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE debunch_core nlohmann_json::nlohmann_json)
  if(name STREQUAL "request" OR name STREQUAL "gtfs_rt")
    target_link_libraries(fuzz_${name} PRIVATE debunch_serve)
  endif()
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,${DEBUNCH_SANITIZE_FLAGS}
                         -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,${DEBUNCH_SANITIZE_FLAGS})
endforeach()
add_custom_target(fuzz_all)
foreach(name IN LISTS DEBUNCH_FUZZ_TARGETS)
  add_dependencies(fuzz_all fuzz_${name})
endforeach()
