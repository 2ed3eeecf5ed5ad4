# Google Benchmark programs (speed issue).
# orient-bench: per-sample cost of Ekf21 (9D/6D, double/float, batch) and of the Madgwick and
# Mahony baselines over a simulated recording. Takes Google Benchmark's flags.
add_executable(orient-bench bench_filters.cpp)
target_link_libraries(orient-bench PRIVATE orient::orient orient_warnings benchmark::benchmark)
target_compile_definitions(orient-bench PRIVATE ORIENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# orient-filter-rate: filter-only samples/s on a recording in memory (the yardstick of bench/run_io.sh).
add_executable(orient-filter-rate filter_rate.cpp)
target_link_libraries(orient-filter-rate PRIVATE orient::orient orient_warnings)
# orient-paper21-replay: Paper21 over a recorded CSV, for callgrind counts and output comparisons.
add_executable(orient-paper21-replay paper21_replay.cpp)
target_link_libraries(orient-paper21-replay PRIVATE orient::orient orient_warnings)
