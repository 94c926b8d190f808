#pragma once
// Reconstruction at native resolution (paper §3.2, eq. 6) on the device, and its CPU twin.
#include <cstdint>
#include <vector>

#include "host/cl_runtime.h"
#include "kernels/shared_types.h"

namespace amortile {

struct WorldPos {
  float x, y;
};
static_assert(sizeof(WorldPos) == 8, "WorldPos must match OpenCL float2");

// The CPU twin of kernels/reconstruct.cl: same buffers, same float operations.
void reconstruct_cpu(const std::vector<std::uint64_t>& u, const std::vector<std::uint64_t>& a,
                     const std::vector<WorldPos>& ap, const ReconParams& p, std::vector<std::uint64_t>& b,
                     std::vector<WorldPos>& bp);

class ReconstructPass {
 public:
  explicit ReconstructPass(Runtime& rt);
  // B, Bp <- reconstruct(U, A, Ap). Buffers are sized by the caller (native W*H; U low_w*low_h).
  void run(const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const ReconParams& p, cl::Buffer& b,
           cl::Buffer& bp);
  // The same for a camera that did not move or panned by whole pixels (p.prev_* the identity, p.shift_*
  // the pan, p.ring_* already moved by it, p.history set): updates A, Ap in place, writing only the
  // pixels that change, over the rectangle [x0, x0 + w) x [y0, y0 + h) (w < 0: the whole image).
  // Equal to run() for such parameters (tested).
  void run_still(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, const ReconParams& p, int x0 = 0, int y0 = 0,
                 int w = -1, int h = -1);
  // run_still for pixels that hold their own sample (Ap is their world position under p): writes the
  // lattice's pixels only. Equal to run_still in that state (tested).
  void run_converged(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, const ReconParams& p);

 private:
  Runtime& rt_;
  cl::Kernel kernel_, still_, converged_;
  void prepare(const ReconParams& p);
  void launch(cl::Kernel& k, const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const ReconParams& p,
              const cl::Buffer* b, const cl::Buffer* bp, int x0 = 0, int y0 = 0, int w = -1, int h = -1);
  cl::Buffer params_, near_x_, near_y_;
  int table_w_ = -1, table_h_ = -1;
  Lattice table_lat_{};
};

}  // namespace amortile
