// orient — symbol visibility and the binary interface of liborient.
//
// The library is built with hidden visibility (-fvisibility=hidden -fvisibility-inlines-hidden):
// only the declarations marked ORIENT_API are exported, so the template code the library
// instantiates from Eigen and the standard library stays inside it and a consumer's own copies
// (compiled, perhaps, for another instruction set) never replace the library's, nor the reverse.
//
// Class layouts: Eigen aligns its fixed-size vectorisable members (Vector4d, Quaterniond, ...) to
// EIGEN_MAX_STATIC_ALIGN_BYTES, which by default follows the instruction set of the translation
// unit (16 bytes for SSE2, 32 with -mavx, 64 with -mavx512f). The public classes (Ekf21, Madgwick,
// Mahony, the state structs) hold such members, so a consumer compiled with -march=native would
// see other sizes and offsets than the library. The exported CMake target orient::orient therefore
// sets EIGEN_MAX_STATIC_ALIGN_BYTES=16 for the library and, as an INTERFACE definition, for every
// target linking it. orient/rotation.hpp, which every header with Eigen members includes, stops a
// build that uses another value with a clear message instead of a silent layout mismatch; a
// consumer that does not use CMake passes -DEIGEN_MAX_STATIC_ALIGN_BYTES=16 itself.
// orient/abi.hpp compares the layouts at run time.
#pragma once

#if defined(_WIN32) || defined(__CYGWIN__)
#define ORIENT_API
#else
/// Marks a class or function of the public interface: exported from liborient.
#define ORIENT_API __attribute__((visibility("default")))
#endif

/// The static alignment (bytes) liborient's Eigen members are built with; orient/rotation.hpp
/// stops a build that uses another (see the comment at the top).
#define ORIENT_EIGEN_STATIC_ALIGN 16
