#pragma once
// Counting live device buffers in tests. OpenCL frees a released buffer when its implementation
// gets to it (PoCL: on another thread, later under load or AddressSanitizer), so a buffer released
// but not yet freed is not a leak: finish the queue, then let the frees land (at most two seconds)
// before the count is compared.
#include <chrono>
#include <thread>

#include "host/cl_runtime.h"

inline long settled_live_buffers(amortile::Runtime& rt, long expected) {
  rt.queue().finish();
  long live = rt.live_buffers();
  for (int i = 0; i < 200 && live > expected; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    live = rt.live_buffers();
  }
  return live;
}
