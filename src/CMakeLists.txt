# The orient library: one shared library, public headers in include/orient/.
# Sources are listed explicitly (no globbing); add a new file on its own line.
add_library(orient SHARED
  ekf21.cpp
  ekf21_avx2.cpp
  simulate.cpp
  io_csv.cpp
  io_hdf5.cpp
  io_broad_isolated.cpp
  io_writer.cpp
  analysis.cpp
  madgwick.cpp
  mahony.cpp
  metrics.cpp
  calibration.cpp
  params_io.cpp
  evaluate.cpp
  report.cpp
  paper21.cpp
  # [sources: add new library sources above this line]
)
add_library(orient::orient ALIAS orient)
set_target_properties(orient PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
                                        OUTPUT_NAME orient)
target_include_directories(orient PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(orient PUBLIC Eigen3::Eigen
                             PRIVATE $<BUILD_INTERFACE:orient_warnings> $<BUILD_INTERFACE:PkgConfig::FFTW3>
                                     $<BUILD_INTERFACE:hdf5::hdf5> $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
if(ORIENT_SANITIZE OR ORIENT_FUZZ)
  target_link_libraries(orient PUBLIC $<BUILD_INTERFACE:orient_warnings>)
endif()
target_compile_features(orient PUBLIC cxx_std_20)
# The filters' per-sample code never reads errno after a math function: without -fno-math-errno,
# g++ keeps some std::sqrt as calls into libm (to set errno for a negative argument) instead of
# one sqrtsd, on the chain of dependent operations from one sample to the next. The IEEE results
# are the same.
set_source_files_properties(ekf21.cpp paper21.cpp madgwick.cpp mahony.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
