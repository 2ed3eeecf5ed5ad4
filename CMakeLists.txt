cmake_minimum_required(VERSION 3.25)
project(orient VERSION 0.1.0 DESCRIPTION "IMU orientation estimation (AHRS) toolkit" LANGUAGES C CXX)

# ---- options (all prefixed ORIENT_) -------------------------------------------------------------
option(ORIENT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ORIENT_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(ORIENT_BUILD_APPS "Build the orient command-line tool" ON)
option(ORIENT_BUILD_PYTHON "Build the pybind11 module (import orient)" ON)
option(ORIENT_SANITIZE "Build with -fsanitize=address,undefined" OFF)
option(ORIENT_NATIVE "Build with -march=native" OFF)
option(ORIENT_FUZZ "Build the libFuzzer targets in fuzz/ (clang only)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(nlohmann_json 3 REQUIRED)

# Project-wide warning/sanitizer settings, applied per target (never as global flags).
add_library(orient_warnings INTERFACE)
target_compile_options(orient_warnings INTERFACE -Wall -Wextra -Wpedantic)
if(ORIENT_SANITIZE)
  target_compile_options(orient_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                   -fno-sanitize-recover=all)
  target_link_options(orient_warnings INTERFACE -fsanitize=address,undefined)
endif()
if(ORIENT_NATIVE)
  target_compile_options(orient_warnings INTERFACE -march=native)
endif()
if(ORIENT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "ORIENT_FUZZ needs clang (CC=clang CXX=clang++)")
  endif()
  target_compile_options(orient_warnings INTERFACE -fsanitize=fuzzer-no-link,address,undefined -g
                                                   -fno-sanitize-recover=all)
  target_link_options(orient_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(src)
if(ORIENT_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  find_package(fmt REQUIRED)
  add_subdirectory(apps)
endif()
if(ORIENT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(ORIENT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(ORIENT_FUZZ)
  add_subdirectory(fuzz)
endif()
if(ORIENT_BUILD_PYTHON AND NOT ORIENT_SANITIZE)
  add_subdirectory(python)
endif()

# ---- install + exported CMake package --------------------------------------------------------
include(CMakePackageConfigHelpers)
install(DIRECTORY include/orient DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/include/orient/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/orient)
install(TARGETS orient orient_warnings EXPORT orientTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT orientTargets NAMESPACE orient:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/orient)
configure_package_config_file(cmake/orientConfig.cmake.in ${PROJECT_BINARY_DIR}/orientConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/orient)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/orientConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/orientConfig.cmake ${PROJECT_BINARY_DIR}/orientConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/orient)
