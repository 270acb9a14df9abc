# model: the schedule (Eq. 1) and force ranges, disturbances and their traces, riders.
target_sources(debunch_core PRIVATE schedule.cpp disturbance.cpp trace_io.cpp passengers.cpp)
# The delay chains (model.md §2.3) round every operation on their own: no fused multiply-add.
set_source_files_properties(disturbance.cpp TARGET_DIRECTORY debunch_core PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
