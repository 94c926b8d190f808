#include "raster/line_walk.h"

#include <cstdlib>

namespace amortile {

namespace {

int mod(int v, int m) { return ((v % m) + m) % m; }

// A width-0 segment from (x0, y0) to (x0 + dx, y0 + dy), dx > 0, on a lattice: its major axis a and
// minor axis b (transposed: a is y), their lengths A >= B, steps ia, ib, strides and phases, and
// Bresenham's tie offset (at_tie_offset).
struct SegmentShape {
  bool transposed;
  int A, B, ia, ib, sa, pa, sb, pb, tie;
};

SegmentShape segment_shape(int dx, int dy, const Lattice& lat) {
  SegmentShape g;
  g.transposed = std::abs(dy) > dx;
  g.A = g.transposed ? std::abs(dy) : dx;
  g.B = g.transposed ? dx : std::abs(dy);
  g.ia = g.transposed ? (dy > 0 ? 1 : -1) : 1;
  g.ib = g.transposed ? 1 : (dy > 0) - (dy < 0);
  g.sa = g.transposed ? lat.stride_y : lat.stride_x;
  g.pa = g.transposed ? lat.phase_y : lat.phase_x;
  g.sb = g.transposed ? lat.stride_x : lat.stride_y;
  g.pb = g.transposed ? lat.phase_x : lat.phase_y;
  g.tie = at_tie_offset(g.ia, g.transposed ? 1 : 0);
  return g;
}

// Hit lists of a pair whose axes are not both inside the image: every lattice step of every class
// (pair, dy, r), keeping the hits in columns [0, W).
void clipped_pair_lists(LineWalkTable& t, std::size_t p, int x0, int x1, const Lattice& lat) {
  const int W = lat.native_w, H = lat.native_h, sy = lat.stride_y, dx = x1 - x0;
  for (int dy = -(H - 1); dy <= H - 1; ++dy) {
    const auto [transposed, A, B, ia, ib, sa, pa, sb, pb, tie] = segment_shape(dx, dy, lat);
    (void)sb;
    (void)pb;
    const std::size_t li = p * t.span + (dy + H - 1);
    for (int r = 0; r < sy; ++r) {
      const int a0 = transposed ? r : x0, b0 = transposed ? x0 : r;
      const int rem = mod(a0 - pa, sa);
      AtHitHead& h = t.heads[li * sy + r];
      h.begin = (at_uint)t.hits.size();
      int count = 0, vertex = 0;
      for (int n = ia > 0 ? (sa - rem) % sa : rem; n <= A; n += sa) {
        const int k = (int)((2LL * B * n + A - tie) / (2LL * A));
        const int a = a0 + ia * n, b = b0 + ib * k;
        const int x = transposed ? b : a, y = transposed ? a : b;
        if (x < 0 || x >= W || mod(x - lat.phase_x, lat.stride_x) != 0 || mod(y - lat.phase_y, sy) != 0) continue;
        if (count == 0 && n == 0) vertex = 1;
        t.hits.push_back(((y - lat.phase_y) / sy) * lat.low_w + (x - lat.phase_x) / lat.stride_x);
        ++count;
      }
      h.info = 2 * count + vertex;
    }
  }
}

LineWalkTable over_budget(const Scene& scene, const Lattice& lat, const LineWalkOptions& o, bool full_rate,
                          int min_stride) {
  // Over budget: walk instead.
  return min_stride > 0 && !full_rate ? build_line_walks(scene, lat, LineWalkOptions{o.min_stride, 0, false})
                                      : LineWalkTable{};
}

}  // namespace

LineWalkTable build_line_walks(const Scene& scene, const Lattice& lat, const LineWalkOptions& o) {
  LineWalkTable t;
  if (scene.primitive != Scene::Primitive::Lines || scene.size != 0.0f || scene.axes.size() < 2) return t;
  const bool full_rate = lat.stride_x == 1 && lat.stride_y == 1;
  const bool lists = o.max_hits > 0 && (!full_rate || o.full_rate);
  const int min_stride = o.min_stride <= 0 ? 0 : (o.min_stride < 2 ? 2 : o.min_stride);
  if (!lists && (full_rate || min_stride == 0)) return t;
  const int W = lat.native_w, H = lat.native_h, sy = lat.stride_y;
  t.span = 2 * H - 1;
  const std::size_t pairs = scene.axes.size() - 1;
  if (min_stride > 0) {
    t.walks.assign(pairs * t.span, AtLineWalk{});
    t.entries.assign(pairs * t.span * sy, AtLineEntry{-1, 0, 0, 0});
  }
  if (lists) t.heads.assign(pairs * t.span * sy, AtHitHead{0, -1});
  for (std::size_t p = 0; p < pairs; ++p) {
    const int x0 = scene.axes[p].x_pix, x1 = scene.axes[p + 1].x_pix, dx = x1 - x0;
    if (dx <= 0 || dx >= 16384) continue;   // not tabulated: the kernel walks
    if (x0 < 0 || x1 >= W) {
      // An axis outside the image (a pan pushed it out): no walk table, and hit lists by stepping,
      // keeping the hits inside the image's columns.
      if (lists) clipped_pair_lists(t, p, x0, x1, lat);
      if (lists && t.hits.size() > o.max_hits) return over_budget(scene, lat, o, full_rate, min_stride);
      continue;
    }
    for (int dy = -(H - 1); dy <= H - 1; ++dy) {
      const auto [transposed, A, B, ia, ib, sa, pa, sb, pb, tie] = segment_shape(dx, dy, lat);
      if (A >= 16384 || sa > 64 || sb > 64) continue;
      const int ma = transposed ? lat.low_w : 1, mb = transposed ? 1 : lat.low_w;
      const std::size_t li = p * t.span + (dy + H - 1);
      if (sb == 1) {
        // Every lattice step is a hit: the walk table has nothing to jump; list them by stepping.
        if (!lists) continue;
        for (int r = 0; r < sy; ++r) {
          const int a0 = transposed ? r : x0, b0 = transposed ? x0 : r;
          const int rem = mod(a0 - pa, sa);
          const int n0 = ia > 0 ? (sa - rem) % sa : rem;
          AtHitHead& h = t.heads[li * sy + r];
          h.begin = (at_uint)t.hits.size();
          int count = 0;
          for (int n = n0; n <= A; n += sa, ++count) {
            const int k = (2 * B * n + A - tie) / (2 * A);
            const int la = (a0 + ia * n - pa) / sa, lb = b0 + ib * k - pb;
            t.hits.push_back(lb * mb + la * ma);
          }
          h.info = 2 * count + (count > 0 && n0 == 0 ? 1 : 0);
        }
      } else {
        if (sb < min_stride && !lists) continue;
        const AtReturnMap rm = at_return_map(A, B, sa, sb);
        const AtLineWalk L = at_line_walk(rm, A, ia, ib, sa, sb, ma, mb);
        if (sb >= min_stride && min_stride > 0) t.walks[li] = L;
        for (int r = 0; r < sy; ++r) {
          // A representative start y0 = r; another y0 = q sy + r shifts the U index by q rows.
          const int a0 = transposed ? r : x0, b0 = transposed ? x0 : r;
          AtLineEntry E{-1, 0, 0, 0};
          if (!(ib == 0 && mod(b0 - pb, sb) != 0)) {
            const int rem = mod(a0 - pa, sa);
            const int n0 = ia > 0 ? (sa - rem) % sa : rem;
            if (n0 <= A) {
              int num = 2 * B * n0 + A - tie;
              const int rho = ib == 0 ? 0 : mod(ib * (pb - b0), sb);
              int x = at_walk_position(rm, num, rho);
              const int n = at_walk_enter(rm, 2 * B * sa, sa, n0, A, &x, &num);
              if (n >= 0) {
                const int k = num / rm.w;
                const int la = (a0 + ia * n - pa) / sa, lb = (b0 + ib * k - pb) / sb;
                E = AtLineEntry{n, x, lb * mb + la * ma, 0};
              }
            }
          }
          if (sb >= min_stride && min_stride > 0) t.entries[li * sy + r] = E;
          if (!lists) continue;
          AtHitHead& h = t.heads[li * sy + r];
          h.begin = (at_uint)t.hits.size();
          int count = 0;
          for (int n = E.n, x = E.x, idx = E.t; E.n >= 0 && n <= L.nend; ++count) {
            t.hits.push_back(idx);
            AT_WALK_NEXT(L, n, x, idx)
          }
          h.info = 2 * count + (count > 0 && E.n == 0 ? 1 : 0);
        }
      }
      if (lists && t.hits.size() > o.max_hits) return over_budget(scene, lat, o, full_rate, min_stride);
    }
  }
  return t;
}

}  // namespace amortile
