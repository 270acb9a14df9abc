# eval: measures, run files (visits.csv, summary.json), evaluation over seeds, the
# clairvoyant bound, sweeps and the benchmark.
target_sources(debunch_core PRIVATE measures.cpp output.cpp evaluation.cpp bounds.cpp sweep.cpp benchmark.cpp)
