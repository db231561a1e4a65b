// Heap-allocation counter for "setup allocates, step does not" tests (docs/design.md section 8).
// Include from exactly one source file of a test executable: it replaces malloc/calloc/realloc
// (forwarding to glibc's __libc_* entry points, because Eigen allocates with malloc, not
// operator new) and the global operator new/delete. Under AddressSanitizer, which brings its
// own malloc, only operator new is counted: tests that must see Eigen's allocations check
// counts_malloc() and skip.
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define ARMPC_TEST_COUNT_MALLOC 0
#else
#define ARMPC_TEST_COUNT_MALLOC 1
#endif

namespace armpc::test {
inline std::atomic<bool> g_counting{false};
inline std::atomic<long> g_allocations{0};
inline void note_allocation() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
/// True when malloc itself is counted (not under ASan).
constexpr bool counts_malloc() { return ARMPC_TEST_COUNT_MALLOC != 0; }

/// Counts the allocations made while it is alive.
class CountAllocations {
 public:
  CountAllocations() : start_(g_allocations.load()) { g_counting = true; }
  ~CountAllocations() { g_counting = false; }
  CountAllocations(const CountAllocations&) = delete;
  CountAllocations& operator=(const CountAllocations&) = delete;
  long count() const { return g_allocations.load() - start_; }

 private:
  long start_;
};
}  // namespace armpc::test

#if ARMPC_TEST_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void __libc_free(void*);
void* malloc(std::size_t size) {
  armpc::test::note_allocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  armpc::test::note_allocation();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  armpc::test::note_allocation();
  return __libc_realloc(p, size);
}
void free(void* p) { __libc_free(p); }
}
#endif

// The replaced new/delete pair is malloc/free by construction; GCC's heuristic still flags the
// free() inside a replaced operator delete after inlining.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
[[gnu::noinline]] inline void* armpc_test_acquire(std::size_t size) { return std::malloc(size == 0 ? 1 : size); }
[[gnu::noinline]] inline void armpc_test_release(void* p) noexcept { std::free(p); }
void* operator new(std::size_t size) {
#if !ARMPC_TEST_COUNT_MALLOC
  armpc::test::note_allocation();
#endif
  if (void* p = armpc_test_acquire(size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { armpc_test_release(p); }
void operator delete[](void* p) noexcept { armpc_test_release(p); }
void operator delete(void* p, std::size_t) noexcept { armpc_test_release(p); }
void operator delete[](void* p, std::size_t) noexcept { armpc_test_release(p); }
#pragma GCC diagnostic pop
