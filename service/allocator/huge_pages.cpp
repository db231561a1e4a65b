// tcmalloc's memory from the system in transparent huge pages (compiled into every program that
// links tcmalloc: armpc_link_allocator in the top CMakeLists.txt).
//
// Why: ten thousand loops are about 550 MB of small objects (each loop's controller, its solver
// chains, Cyclone's instances of its topics), and every sample touches a few dozen of them in
// pages no other sample touched since: a TLB miss each, and on a virtual machine a two-level page
// walk. In 2 MB pages the same memory needs 512 times fewer translations (docs/performance-notes.md,
// "Scale, fourth pass", has the profile and the figures).
//
// How: tcmalloc asks its SysAllocator for at least a megabyte at a time and uses all it is given
// (actual_size). This one maps 2 MB-aligned multiples of 2 MB and advises huge pages for them
// (madvise MADV_HUGEPAGE), which the kernel honours when /sys/kernel/mm/transparent_hugepage/enabled
// is "always" or "madvise"; with "never" it is plain memory. Anything it cannot map goes to
// tcmalloc's own allocator (sbrk, then mmap), so the process never runs out because of it.
#include <gperftools/malloc_extension.h>
#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <new>

namespace {

constexpr std::size_t kHugePage = std::size_t{2} << 20;

std::size_t round_up(std::size_t n, std::size_t to) { return (n + to - 1) / to * to; }

class HugePageSystemAllocator final : public SysAllocator {
 public:
  explicit HugePageSystemAllocator(SysAllocator* fallback) : fallback_(fallback) {}

  void* Alloc(std::size_t size, std::size_t* actual_size, std::size_t alignment) override {
    const std::size_t align = alignment > kHugePage ? round_up(alignment, kHugePage) : kHugePage;
    if (size == 0 || size > (SIZE_MAX >> 2)) return fallback_->Alloc(size, actual_size, alignment);
    const std::size_t length = round_up(size, kHugePage);
    void* mapped = mmap(nullptr, length + align, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (mapped == MAP_FAILED) return fallback_->Alloc(size, actual_size, alignment);
    // Keep the aligned part: unmap the head before it and the tail after it.
    const auto start = reinterpret_cast<std::uintptr_t>(mapped);
    const std::uintptr_t aligned = round_up(start, align);
    if (aligned > start) munmap(mapped, aligned - start);
    const std::size_t tail = start + length + align - (aligned + length);
    if (tail > 0) munmap(reinterpret_cast<void*>(aligned + length), tail);
    void* block = reinterpret_cast<void*>(aligned);
    madvise(block, length, MADV_HUGEPAGE);  // advice: a kernel without THP ignores it
    if (actual_size) *actual_size = length;
    return block;
  }

 private:
  SysAllocator* fallback_;
};

// Installed before main(): tcmalloc, a shared library, has initialised itself by then, and the
// loops' memory is all allocated later. Never destroyed: tcmalloc keeps the pointer until the
// process ends, and may grow its heap while other static objects are destroyed.
alignas(HugePageSystemAllocator) unsigned char storage[sizeof(HugePageSystemAllocator)];

struct Install {
  Install() {
    MallocExtension* tcmalloc = MallocExtension::instance();
    tcmalloc->SetSystemAllocator(new (storage) HugePageSystemAllocator(tcmalloc->GetSystemAllocator()));
  }
} install;

}  // namespace
