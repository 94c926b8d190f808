#pragma once
// Reconstruction at native resolution (paper §3.2, eq. 6) on the device, and its CPU twin.
#include <cstdint>
#include <string>
#include <vector>

#include "host/cl_runtime.h"
#include "kernels/shared_types.h"

namespace amortile {

// How a pixel that is not a sample this frame is filled (kernels/reconstruct.cl):
//  paper:  the nearer of the nearest current sample and the reprojected history sample (eq. 6);
//  robust: the same choice, but history sampled at another zoom (beyond a tolerance) or in a
//          region whose samples changed under a still camera is not used; optionally (fill) a
//          pixel left without usable history takes the bilinear interpolation of the lattice
//          samples around it instead of the nearest. Both rules converge to the same bits.
enum class ReconRule { Paper = 0, Robust = 1 };
const char* rule_name(ReconRule r);                // "paper", "robust"
ReconRule parse_rule(const std::string& name);     // throws InputError naming the choices

struct WorldPos {
  float x, y;
};
static_assert(sizeof(WorldPos) == 8, "WorldPos must match OpenCL float2");

// The CPU twin of kernels/reconstruct.cl's ping-pong kernel: same buffers, same float operations.
// as / bs: the scale each pixel's sample was taken at (world units per pixel); as may be empty for
// p.rule = paper (it is not read then).
void reconstruct_cpu(const std::vector<std::uint64_t>& u, const std::vector<std::uint64_t>& a,
                     const std::vector<WorldPos>& ap, const std::vector<float>& as, const ReconParams& p,
                     std::vector<std::uint64_t>& b, std::vector<WorldPos>& bp, std::vector<float>& bs);

class ReconstructPass {
 public:
  explicit ReconstructPass(Runtime& rt);
  // B, Bp, Bs <- reconstruct(U, A, Ap, As). Buffers are sized by the caller (native W*H; U low_w*low_h).
  void run(const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const cl::Buffer& as, const ReconParams& p,
           cl::Buffer& b, cl::Buffer& bp, cl::Buffer& bs);
  // The same for a camera that did not move or panned by whole pixels (p.prev_* the identity, p.shift_*
  // the pan, p.ring_* already moved by it, p.history set): updates A, Ap in place, writing only the
  // pixels that change, over the rectangle [x0, x0 + w) x [y0, y0 + h) (w < 0: the whole image).
  // Equal to run() for such parameters (tested). `flags`: the change tiles (p.tiles_w * p.tiles_h + 1
  // ints; read and written only with the robust rule's p.detect / p.drop_stamp).
  // `stamps`: per pixel (ring cell) the stamp of the frame that last wrote it (p.episode).
  void run_still(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, cl::Buffer& as, cl::Buffer& flags,
                 cl::Buffer& stamps, const ReconParams& p, int x0 = 0, int y0 = 0, int w = -1, int h = -1);
  // run_still over the pixels of the frame lattice's classes (x mod stride_x, y mod stride_y) =
  // `classes` only: for a still camera whose other classes hold their own samples. Equal to run_still
  // in that state (tested).
  void run_still_classes(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, cl::Buffer& as, cl::Buffer& flags,
                         cl::Buffer& stamps, const ReconParams& p, const std::vector<std::pair<int, int>>& classes);
  // run_still for pixels that hold their own sample (Ap is their world position under p): writes the
  // lattice's pixels only. Equal to run_still in that state (tested).
  void run_converged(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, cl::Buffer& as, const ReconParams& p);
  // Before an in-place frame (robust rule): marks the change tiles of the samples that differ from
  // the pixels' own earlier samples with p.stamp; true when any did (a 4-byte read back).
  // Tabulates the clamp ranges of lattice frame U (kernels/reconstruct.cl lattice_clamp_table) for
  // the kernels that run with ReconParams.clamp_table set: once per frame, before them.
  void clamp_ranges(const cl::Buffer& u, const Lattice& lat);
  // a[0, n) = u[0, n): a native frame taken as it is.
  void copy_native(const cl::Buffer& u, std::size_t n, cl::Buffer& a);
  bool detect(const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const cl::Buffer& as, cl::Buffer& flags,
              const ReconParams& p);

 private:
  Runtime& rt_;
  cl::Kernel kernel_, still_, still_classes_, converged_, detect_;
  void prepare(const ReconParams& p);
  void prepare_tables(const Lattice& l);
  void launch_lattice(cl::Kernel& k, const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap,
                      const cl::Buffer& as, const ReconParams& p, const cl::Buffer* flags);
  void launch(cl::Kernel& k, const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const cl::Buffer& as,
              const ReconParams& p, const cl::Buffer* b, const cl::Buffer* bp, const cl::Buffer* bs,
              const cl::Buffer* flags, const cl::Buffer* stamps, int x0 = 0, int y0 = 0, int w = -1, int h = -1);
  cl::Kernel clamp_table_, copy_;
  cl::Buffer params_, near_x_, near_y_, classes_;
  // clamp_ranges' table and each pixel column's and row's clamp window.
  cl::Buffer ctab_, cw_x_, cw_y_;
  std::size_t ctab_bytes_ = 0;
  int table_w_ = -1, table_h_ = -1;
  Lattice table_lat_{};
};

}  // namespace amortile
