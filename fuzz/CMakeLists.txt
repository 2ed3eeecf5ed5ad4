# libFuzzer targets (clang only): configure a separate build with
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DORIENT_FUZZ=ON -DORIENT_BUILD_TESTS=OFF \
#     -DORIENT_BUILD_BENCH=OFF -DORIENT_BUILD_PYTHON=OFF -DORIENT_BUILD_APPS=OFF
# and run e.g. build-fuzz/bin/fuzz_csv -max_total_time=600 fuzz/corpus/csv (see fuzz/README.md).
foreach(t fuzz_csv fuzz_hdf5 fuzz_ekf21)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE orient::orient orient_warnings)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
if(EXISTS ${PROJECT_SOURCE_DIR}/fuzz/fuzz_params_json.cpp)
  add_executable(fuzz_params_json fuzz_params_json.cpp)
  target_link_libraries(fuzz_params_json PRIVATE orient::orient orient_warnings)
  target_link_options(fuzz_params_json PRIVATE -fsanitize=fuzzer)
endif()
