#include "host/large_array.h"

#include <cstdint>
#include <cstdlib>
#include <new>

#include <sys/mman.h>

namespace amortile {

std::shared_ptr<void> large_alloc(std::size_t bytes, bool* zeroed) {
  constexpr std::size_t kPage = 4096, kHuge = std::size_t(2) << 20;
  if (zeroed) *zeroed = false;
  if (bytes == 0) bytes = 1;
  if (bytes > SIZE_MAX / 2) throw std::bad_alloc();
  if (bytes < kHuge) {
    const std::size_t size = (bytes + kPage - 1) / kPage * kPage;
    void* p = std::aligned_alloc(kPage, size);
    if (!p) throw std::bad_alloc();
    return std::shared_ptr<void>(p, std::free);
  }
  // Fresh anonymous pages (glibc's aligned_alloc of 2 MiB alignment maps and unmaps them too, and
  // measured slower): zero until written (the kernel zeroes each as it is first touched, and
  // pages never touched cost nothing), aligned to 2 MiB by trimming a larger mapping.
  const std::size_t size = (bytes + kHuge - 1) / kHuge * kHuge;
  void* m = ::mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (m == MAP_FAILED) throw std::bad_alloc();
  const std::uintptr_t at = reinterpret_cast<std::uintptr_t>(m), start = (at + kHuge - 1) / kHuge * kHuge;
  if (start > at) ::munmap(m, start - at);
  if (at + kHuge > start) ::munmap(reinterpret_cast<void*>(start + size), at + kHuge - start);
  void* p = reinterpret_cast<void*>(start);
#ifdef MADV_HUGEPAGE
  ::madvise(p, size, MADV_HUGEPAGE);   // advice only: no error is fatal
#endif
  if (zeroed) *zeroed = true;
  return std::shared_ptr<void>(p, [size](void* q) { ::munmap(q, size); });
}

}  // namespace amortile
