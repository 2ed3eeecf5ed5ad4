# The orient library: one shared library, public headers in include/orient/.
# Sources are listed explicitly (no globbing); add a new file on its own line.
add_library(orient SHARED
  ekf21.cpp
  ekf21_avx2.cpp
  simulate.cpp
  errors.cpp
  units.cpp
  csv_tokenizer.cpp
  io_csv.cpp
  csv_plausibility.cpp
  orientation_io.cpp
  io_merge.cpp
  io_hdf5.cpp
  io_broad_isolated.cpp
  io_writer.cpp
  io_hdf5_writer.cpp
  analysis.cpp
  init.cpp
  madgwick.cpp
  mahony.cpp
  metrics.cpp
  calibration.cpp
  params_io.cpp
  evaluate.cpp
  filter.cpp
  report.cpp
  abi.cpp
  paper21.cpp
  paper21_avx2.cpp
  ekf21_smoother.cpp
  # [sources: add new library sources above this line]
)
add_library(orient::orient ALIAS orient)
set_target_properties(orient PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
                                        OUTPUT_NAME orient)
# orient/version.hpp: the version of project() in the top-level CMakeLists.txt, generated into the
# build tree (and installed next to the other headers).
configure_file(${PROJECT_SOURCE_DIR}/cmake/version.hpp.in ${PROJECT_BINARY_DIR}/include/orient/version.hpp @ONLY)
target_include_directories(orient PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                         $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
                                         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# fmt (header-only: nothing of it exported or needed at run time): the shortest round-trip digits of
# the CSV / JSON writers (src/io_writer.cpp).
find_package(fmt REQUIRED)
target_link_libraries(orient PUBLIC Eigen3::Eigen
                             PRIVATE $<BUILD_INTERFACE:orient_warnings> $<BUILD_INTERFACE:PkgConfig::FFTW3>
                                     $<BUILD_INTERFACE:hdf5::hdf5> $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>
                                     $<BUILD_INTERFACE:fmt::fmt-header-only>)
if(ORIENT_SANITIZE OR ORIENT_FUZZ)
  target_link_libraries(orient PUBLIC $<BUILD_INTERFACE:orient_warnings>)
endif()
target_compile_features(orient PUBLIC cxx_std_20)
# Binary interface (include/orient/export.hpp): only declarations marked ORIENT_API are exported, so
# the Eigen and standard-library template code instantiated here stays private to the library; and
# Eigen's static alignment is fixed for the library and, through the exported target, for every
# consumer, so that the class layouts do not depend on anyone's -march.
set_target_properties(orient PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_compile_definitions(orient PUBLIC EIGEN_MAX_STATIC_ALIGN_BYTES=16)
# The filters' per-sample code never reads errno after a math function: without -fno-math-errno,
# g++ keeps some std::sqrt as calls into libm (to set errno for a negative argument) instead of
# one sqrtsd, on the chain of dependent operations from one sample to the next. The IEEE results
# are the same.
set_source_files_properties(ekf21.cpp ekf21_smoother.cpp init.cpp paper21.cpp madgwick.cpp mahony.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
