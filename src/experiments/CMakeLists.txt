# experiments: the paper's experiments (debunch reproduce), their results and report.
target_sources(debunch_core PRIVATE experiments.cpp experiments_output.cpp experiments_report.cpp
               experiments_sensitivity.cpp)
