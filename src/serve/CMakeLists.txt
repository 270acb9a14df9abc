# serve: `debunch serve` / `debunch replay`, optional, built when cpp-httplib (its
# pkg-config flags used as given: OpenSSL, zlib, brotli) and SQLite are found.
set(DEBUNCH_HAVE_SERVE OFF)
set(DEBUNCH_HAVE_SERVE OFF PARENT_SCOPE)
if(DEBUNCH_BUILD_SERVE)
  find_package(PkgConfig QUIET)
  find_package(SQLite3 QUIET GLOBAL)
  if(PkgConfig_FOUND)
    pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET GLOBAL cpp-httplib)
  endif()
  if(HTTPLIB_FOUND AND SQLite3_FOUND)
    set(DEBUNCH_HAVE_SERVE ON)
  else()
    message(STATUS "debunch serve: skipped (needs libcpp-httplib-dev and libsqlite3-dev, and then protobuf; scripts/setup.sh)")
  endif()
endif()
if(DEBUNCH_HAVE_SERVE)
  set(DEBUNCH_HAVE_SERVE ON PARENT_SCOPE)
  # GTFS-realtime in (POST .../gtfs-rt): the C++ classes of proto/gtfs-realtime.proto,
  # generated at build time by Debian's protoc (protobuf-compiler, libprotobuf-dev). The
  # generated code is built without warnings and is outside clang-tidy's files (it lives
  # in the build tree, included as a system header).
  find_package(Protobuf REQUIRED GLOBAL)
  set(DEBUNCH_PROTO_DIR ${PROJECT_BINARY_DIR}/generated/proto)
  set(DEBUNCH_PROTO_SOURCES ${DEBUNCH_PROTO_DIR}/gtfs-realtime.pb.cc ${DEBUNCH_PROTO_DIR}/gtfs-realtime.pb.h)
  file(MAKE_DIRECTORY ${DEBUNCH_PROTO_DIR})
  add_custom_command(
    OUTPUT ${DEBUNCH_PROTO_SOURCES}
    COMMAND protobuf::protoc --cpp_out=${DEBUNCH_PROTO_DIR} -I${PROJECT_SOURCE_DIR}/proto
            ${PROJECT_SOURCE_DIR}/proto/gtfs-realtime.proto
    DEPENDS ${PROJECT_SOURCE_DIR}/proto/gtfs-realtime.proto protobuf::protoc
    COMMENT "Generating the GTFS-realtime C++ classes (protoc)")
  add_custom_target(debunch_gtfs_rt_generated DEPENDS ${DEBUNCH_PROTO_SOURCES})
  add_library(debunch_gtfs_rt_proto STATIC ${DEBUNCH_PROTO_DIR}/gtfs-realtime.pb.cc)
  target_include_directories(debunch_gtfs_rt_proto SYSTEM PUBLIC ${DEBUNCH_PROTO_DIR})
  target_link_libraries(debunch_gtfs_rt_proto PUBLIC protobuf::libprotobuf)
  target_compile_options(debunch_gtfs_rt_proto PRIVATE -w)
  set_target_properties(debunch_gtfs_rt_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

  add_library(debunch_serve STATIC dashboard.cpp gtfs_rt.cpp http.cpp replay.cpp service.cpp store.cpp)
  target_include_directories(debunch_serve PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(debunch_serve PUBLIC debunch_core PkgConfig::HTTPLIB SQLite::SQLite3
                        PRIVATE debunch_gtfs_rt_proto nlohmann_json::nlohmann_json fmt::fmt)
endif()

