include(GoogleTest)

# orient_add_test(NAME SOURCES...): one GoogleTest executable per concern.
function(orient_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE orient::orient orient_warnings GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE ORIENT_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
                                             ORIENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             ORIENT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  # A hang fails its test after 10 min instead of stalling the whole run.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

orient_add_test(test_rotation test_rotation.cpp)
orient_add_test(test_ekf21 test_ekf21.cpp)
orient_add_test(test_ekf21_regressions test_ekf21_regressions.cpp)
orient_add_test(test_ekf21_smoother test_ekf21_smoother.cpp)
orient_add_test(test_io test_io.cpp)
orient_add_test(test_csv_tokenizer test_csv_tokenizer.cpp)
orient_add_test(test_analysis test_analysis.cpp)
orient_add_test(test_baselines test_baselines.cpp)
orient_add_test(test_metrics test_metrics.cpp)
orient_add_test(test_calibration test_calibration.cpp)
# Long-run test: not in the default run (CONFIGURATIONS long); run it with
#   ctest --test-dir build -C long -L long --output-on-failure
add_executable(test_long test_long.cpp)
target_link_libraries(test_long PRIVATE orient::orient orient_warnings GTest::gtest GTest::gtest_main)
add_test(NAME ekf21_long_run COMMAND test_long CONFIGURATIONS long)
set_tests_properties(ekf21_long_run PROPERTIES LABELS long TIMEOUT 3600)
orient_add_test(test_params_io test_params_io.cpp)
orient_add_test(test_calibration_effect test_calibration_effect.cpp)
if(TARGET orient_cli)  # runs the binary: only with ORIENT_BUILD_APPS
  orient_add_test(test_calibration_cli test_calibration_cli.cpp)
  target_compile_definitions(test_calibration_cli PRIVATE ORIENT_CLI_PATH="$<TARGET_FILE:orient_cli>")
  add_dependencies(test_calibration_cli orient_cli)
endif()
orient_add_test(test_evaluate test_evaluate.cpp)
orient_add_test(test_filter test_filter.cpp)
orient_add_test(test_report test_report.cpp)
target_link_libraries(test_report PRIVATE nlohmann_json::nlohmann_json)
orient_add_test(test_ekf21_reference test_ekf21_reference.cpp)
orient_add_test(test_no_alloc test_no_alloc.cpp)
if(TARGET orient_cli)
  orient_add_test(test_cli test_cli.cpp)
  target_link_libraries(test_cli PRIVATE nlohmann_json::nlohmann_json)
  target_compile_definitions(test_cli PRIVATE ORIENT_CLI_PATH="$<TARGET_FILE:orient_cli>")
  add_dependencies(test_cli orient_cli)
endif()
if(TARGET orient_cli)
  orient_add_test(test_cli_run test_cli_run.cpp)
  target_link_libraries(test_cli_run PRIVATE hdf5::hdf5)
  target_compile_definitions(test_cli_run PRIVATE ORIENT_CLI_PATH="$<TARGET_FILE:orient_cli>")
  add_dependencies(test_cli_run orient_cli)
endif()
orient_add_test(test_fuzz_regressions test_fuzz_regressions.cpp)
# the child-process reader's fault injection uses the library's internal header
target_include_directories(test_fuzz_regressions PRIVATE ${PROJECT_SOURCE_DIR}/src)
# the AVX2 covariance kernels against dense formulas (internal header)
orient_add_test(test_kernels test_kernels.cpp)
target_include_directories(test_kernels PRIVATE ${PROJECT_SOURCE_DIR}/src)
# Ekf21 and Paper21 have two covariance code paths (src/ekf21_kernels.hpp): the discovered tests run
# the one this CPU selects; these run the filter-level checks again on the portable path.
foreach(prog test_ekf21_reference test_no_alloc test_kernels test_paper21)
  add_test(NAME ${prog}.PortablePath COMMAND ${prog})
  set_tests_properties(${prog}.PortablePath PROPERTIES ENVIRONMENT ORIENT_SIMD=generic)
endforeach()
# Stress recordings of the simulator through Ekf21d (regression thresholds at today's figures).
orient_add_test(test_stress test_stress.cpp)
# The figures Ekf21d should reach on the stress recordings but does not yet: not in the default run
# (CONFIGURATIONS targets, as the long run above); run them with
#   ctest --test-dir build -C targets -L targets --output-on-failure
add_executable(test_stress_targets test_stress_targets.cpp)
target_link_libraries(test_stress_targets PRIVATE orient::orient orient_warnings GTest::gtest GTest::gtest_main)
add_test(NAME ekf21_stress_targets COMMAND test_stress_targets CONFIGURATIONS targets)
set_tests_properties(ekf21_stress_targets PROPERTIES LABELS targets TIMEOUT 600)
if(TARGET orient_cli)
  orient_add_test(test_cli_newuser test_cli_newuser.cpp)
  target_link_libraries(test_cli_newuser PRIVATE nlohmann_json::nlohmann_json)
  target_compile_definitions(test_cli_newuser PRIVATE ORIENT_CLI_PATH="$<TARGET_FILE:orient_cli>")
  add_dependencies(test_cli_newuser orient_cli)
endif()
orient_add_test(test_paper21 test_paper21.cpp)
# the AVX2 kernels of Paper21 (internal header src/paper21_kernels.hpp)
target_include_directories(test_paper21 PRIVATE ${PROJECT_SOURCE_DIR}/src)
# Sensors at their own rates (library; with the CLI built, the CLI cases too).
orient_add_test(test_multirate test_multirate.cpp)
if(TARGET orient_cli)
  target_compile_definitions(test_multirate PRIVATE ORIENT_CLI_PATH="$<TARGET_FILE:orient_cli>")
  add_dependencies(test_multirate orient_cli)
endif()
# [tests: add new test executables above this line]
