# model: the schedule (Eq. 1) and force ranges, disturbances and their traces, riders.
target_sources(debunch_core PRIVATE schedule.cpp disturbance.cpp trace_io.cpp passengers.cpp)
