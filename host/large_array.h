#pragma once
// Uninitialized host memory for large arrays (a table's packed columns, counts per pixel and
// category), aligned to 4096 bytes, as a device that shares the host's memory needs to use it in
// place (CL_MEM_USE_HOST_PTR), and from 2 MiB up fresh pages of their own (mmap), aligned to 2 MiB
// and advised as transparent huge pages (Linux madvise): they read zero until written, so counts
// need no clearing pass, pages never touched cost nothing, and a first touch faults once per 2 MiB
// instead of once per 4 KiB page (the zeroing of a 182 MB std::vector took 135 ms on the 2-core
// VM, most of it page faults).
#include <cstddef>
#include <memory>

namespace amortile {

// `bytes` (at least 1) of such memory; throws std::bad_alloc. *zeroed (when given): whether every
// byte reads zero (true from 2 MiB up).
std::shared_ptr<void> large_alloc(std::size_t bytes, bool* zeroed = nullptr);

template <class T>
struct LargeArray {
  bool zeroed = false;            // every value read zero when allocated (set by large_alloc)
  std::shared_ptr<void> memory;   // what owns data (hand it on to keep the values alive)
  T* data = nullptr;
  std::size_t size = 0;
  LargeArray() = default;
  explicit LargeArray(std::size_t n)
      : memory(large_alloc(n * sizeof(T) / sizeof(T) == n ? n * sizeof(T) : throw std::bad_alloc(), &zeroed)),
        data(static_cast<T*>(memory.get())),
        size(n) {}
  bool empty() const { return size == 0; }
};

}  // namespace amortile
