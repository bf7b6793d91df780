// Test utility: replaces the global operator new/delete with counting versions, so a test
// can prove that a call allocates nothing outside Eigen (std::vector, std::string, ...).
// Include it in exactly one translation unit of a test executable (it defines the
// replacement functions, which may exist once per program).
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

namespace tcmpc::testing {
/// Number of calls to the global operator new / new[] so far.
inline std::atomic<long> g_new_calls{0};
}  // namespace tcmpc::testing

void* operator new(std::size_t size) {
  ++tcmpc::testing::g_new_calls;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  ++tcmpc::testing::g_new_calls;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
