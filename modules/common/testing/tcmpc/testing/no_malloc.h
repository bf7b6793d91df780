// Test utility: the message of Eigen's runtime allocation guard, as a death-test regex.
// A death test that expects it proves the guard fired, not that the process died of
// something else (an index assertion, an abort, a segfault), which an empty regex accepts.
#pragma once

namespace tcmpc::testing {

/// POSIX extended regex for the eigen_assert of Eigen/src/Core/util/Memory.h that fires
/// when Eigen allocates under EIGEN_RUNTIME_NO_MALLOC with set_is_malloc_allowed(false).
inline constexpr const char* kEigenRuntimeMallocForbidden =
    "heap allocation is forbidden \\(EIGEN_RUNTIME_NO_MALLOC is defined and "
    "g_is_malloc_allowed is false\\)";

}  // namespace tcmpc::testing
