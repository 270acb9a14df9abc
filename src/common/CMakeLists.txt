# common: errors, atomic files and number formatting, strict JSON, TOML writing, counter-based
# random numbers, the work spread over threads (parallel_for over one pool) and over processes
# (MPI when found, else one process).
target_sources(debunch_core PRIVATE io.cpp parallel_for.cpp random.cpp strict_json.cpp)
if(DEBUNCH_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API only, not the removed C++ bindings
  find_package(MPI COMPONENTS CXX GLOBAL)
endif()
if(DEBUNCH_MPI AND MPI_CXX_FOUND)
  target_sources(debunch_core PRIVATE parallel_mpi.cpp)
  target_link_libraries(debunch_core PRIVATE MPI::MPI_CXX)
  set(DEBUNCH_HAVE_MPI ON PARENT_SCOPE)
  message(STATUS "debunch: MPI found (${MPI_CXX_LIBRARIES}): mpirun spreads work over ranks")
else()
  target_sources(debunch_core PRIVATE parallel_serial.cpp)
  set(DEBUNCH_HAVE_MPI OFF PARENT_SCOPE)
  message(STATUS "debunch: no MPI: every command runs in one process")
endif()
# The portable samplers (model.md §2.3) must round every operation on its own: no fused
# multiply-add, whatever the compiler's default (clang contracts by default).
set_source_files_properties(random.cpp TARGET_DIRECTORY debunch_core PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
