// An allocator for the large arrays of a solve (Jacobians, the reduced camera system) that asks
// the kernel for transparent huge pages (madvise MADV_HUGEPAGE) on blocks of 1 MiB or more, so
// that first touching them costs one page fault per 2 MiB instead of one per 4 KiB: on the
// virtual machines this project is measured on a fault costs about 10 us, and a BAL solve
// touches tens of MiB fresh (BENCHMARKS.md, "The Schur minimiser"). Smaller blocks, and systems
// where transparent huge pages are off, get ordinary memory; the contents are never affected.
#ifndef RBA_HUGE_PAGE_ALLOCATOR_H_
#define RBA_HUGE_PAGE_ALLOCATOR_H_

#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <new>

namespace rba {

template <typename T>
class HugePageAllocator {
 public:
  using value_type = T;
  static constexpr size_t kHugePage = size_t{2} << 20;
  static constexpr size_t kMinimum = size_t{1} << 20;

  HugePageAllocator() = default;
  template <typename U>
  HugePageAllocator(const HugePageAllocator<U>&) {}  // NOLINT: allocators convert implicitly.

  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kMinimum) return static_cast<T*>(::operator new(bytes));
    const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (p == nullptr) throw std::bad_alloc();
    madvise(p, rounded, MADV_HUGEPAGE);  // Advice only: ignored where unsupported.
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) {
    if (n * sizeof(T) < kMinimum) {
      ::operator delete(p);
    } else {
      std::free(p);
    }
  }

  template <typename U>
  bool operator==(const HugePageAllocator<U>&) const {
    return true;
  }
  template <typename U>
  bool operator!=(const HugePageAllocator<U>&) const {
    return false;
  }
};

}  // namespace rba

#endif  // RBA_HUGE_PAGE_ALLOCATOR_H_
