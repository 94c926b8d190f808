#include "raster/line_walk.h"

#include <cstdlib>

namespace amortile {

namespace {

int mod(int v, int m) { return ((v % m) + m) % m; }

}  // namespace

LineWalkTable build_line_walks(const Scene& scene, const Lattice& lat, int min_stride) {
  LineWalkTable t;
  if (scene.primitive != Scene::Primitive::Lines || scene.size != 0.0f || scene.axes.size() < 2) return t;
  if ((lat.stride_x == 1 && lat.stride_y == 1) || min_stride <= 0) return t;
  if (min_stride < 2) min_stride = 2;
  const int W = lat.native_w, H = lat.native_h, sy = lat.stride_y;
  t.span = 2 * H - 1;
  const std::size_t pairs = scene.axes.size() - 1;
  t.walks.assign(pairs * t.span, AtLineWalk{});
  t.entries.assign(pairs * t.span * sy, AtLineEntry{-1, 0, 0, 0});
  for (std::size_t p = 0; p < pairs; ++p) {
    const int x0 = scene.axes[p].x_pix, x1 = scene.axes[p + 1].x_pix, dx = x1 - x0;
    if (dx <= 0 || x0 < 0 || x1 >= W) continue;   // not tabulated: the kernel clips and walks
    for (int dy = -(H - 1); dy <= H - 1; ++dy) {
      const bool transposed = std::abs(dy) > dx;
      const int A = transposed ? std::abs(dy) : dx, B = transposed ? dx : std::abs(dy);
      const int ia = transposed ? (dy > 0 ? 1 : -1) : 1;
      const int ib = transposed ? 1 : (dy > 0) - (dy < 0);
      const int sa = transposed ? lat.stride_y : lat.stride_x, pa = transposed ? lat.phase_y : lat.phase_x;
      const int sb = transposed ? lat.stride_x : lat.stride_y, pb = transposed ? lat.phase_x : lat.phase_y;
      if (sb < min_stride || A >= 16384 || sa > 64 || sb > 64) continue;
      const AtReturnMap rm = at_return_map(A, B, sa, sb);
      const int ma = transposed ? lat.low_w : 1, mb = transposed ? 1 : lat.low_w;
      const std::size_t li = p * t.span + (dy + H - 1);
      t.walks[li] = at_line_walk(rm, A, ia, ib, sa, sb, ma, mb);
      const int tie = ia > 0 ? 0 : 1;
      for (int r = 0; r < sy; ++r) {
        // A representative start y0 = r; another y0 = q sy + r shifts the U index by q rows.
        const int a0 = transposed ? r : x0, b0 = transposed ? x0 : r;
        if (ib == 0 && mod(b0 - pb, sb) != 0) continue;
        const int rem = mod(a0 - pa, sa);
        const int n0 = ia > 0 ? (sa - rem) % sa : rem;
        if (n0 > A) continue;
        int num = 2 * B * n0 + A - tie;
        const int rho = ib == 0 ? 0 : mod(ib * (pb - b0), sb);
        int x = at_walk_position(rm, num, rho);
        const int n = at_walk_enter(rm, 2 * B * sa, sa, n0, A, &x, &num);
        if (n < 0) continue;
        const int k = num / rm.w;
        const int la = (a0 + ia * n - pa) / sa, lb = (b0 + ib * k - pb) / sb;
        AtLineEntry& E = t.entries[li * sy + r];
        E.n = n;
        E.x = x;
        E.t = lb * mb + la * ma;
      }
    }
  }
  return t;
}

}  // namespace amortile
