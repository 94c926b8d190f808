#include "raster/line_walk.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <thread>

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

// Hit lists of a pair whose axes are not both inside the image: every lattice step of each class
// (pair, dy, r) of one dy, keeping the hits in columns [0, W).
void clipped_class_lists(LineWalkTable& t, std::vector<at_int>& hits, std::size_t p, int dy, int x0, int x1,
                         const Lattice& lat) {
  const int W = lat.native_w, H = lat.native_h, sy = lat.stride_y, dx = x1 - x0;
  {
    const auto [transposed, A, B, ia, ib, sa, pa, sb, pb, tie] = segment_shape(dx, dy, lat);
    const std::size_t li = p * t.span + (dy + H - 1);
    for (int r = 0; r < sy; ++r) {
      const int a0 = transposed ? r : x0, b0 = transposed ? x0 : r;
      const int rem = mod(a0 - pa, sa);
      AtHitHead& h = t.heads[li * sy + r];
      h.begin = (at_uint)hits.size();
      int count = 0, vertex = 0;
      // Step n by sa from the first n whose major coordinate a lies on the lattice (so every step's
      // does), with Bresenham's minor step k = floor((2 B n + A - tie) / 2 A) and the minor
      // coordinate's residue mod sb carried from step to step: no division per step.
      const int n0 = ia > 0 ? (sa - rem) % sa : rem;
      const long long den = 2LL * A, inc = 2LL * B * sa;
      const int dq = (int)(inc / den), sbr = mod(ib * dq, sb);
      const long long dr = inc % den;
      long long num = 2LL * B * n0 + A - tie;
      int k = (int)(num / den);
      long long kr = num % den;
      int bres = mod(b0 + ib * k - pb, sb);
      for (int n = n0; n <= A; n += sa) {
        const int a = a0 + ia * n, b = b0 + ib * k;
        const int x = transposed ? b : a, y = transposed ? a : b;
        if (x >= 0 && x < W && bres == 0) {
          if (count == 0 && n == 0) vertex = 1;
          hits.push_back(((y - lat.phase_y) / sy) * lat.low_w + (x - lat.phase_x) / lat.stride_x);
          ++count;
        }
        k += dq;
        bres += sbr;
        kr += dr;
        if (kr >= den) {
          kr -= den;
          ++k;
          bres += ib;
        }
        bres = bres >= sb ? bres - sb : bres < 0 ? bres + sb : bres;   // from [-1, 2 sb)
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
  auto tabulated = [&](std::size_t p) {
    const int dx = scene.axes[p + 1].x_pix - scene.axes[p].x_pix;
    return dx > 0 && dx < 16384;   // else not tabulated: the kernel walks
  };
  auto clipped = [&](std::size_t p) { return scene.axes[p].x_pix < 0 || scene.axes[p + 1].x_pix >= W; };
  // The classes (pair, dy) in chunks of the flat range [0, pairs * span), which the threads take in
  // turn (a pan makes some pairs' classes far slower: clipped pairs step): each chunk lists its hits
  // on its own, from 0; they are then joined in order and each chunk's heads moved by its offset, so
  // that the table is the same for any number of threads.
  const std::size_t classes = pairs * (std::size_t)t.span;
  std::size_t parts = o.threads ? o.threads : std::min<std::size_t>(std::max(1u, std::thread::hardware_concurrency()), 8);
  if (!o.threads) parts = std::min(parts, classes * sy / 4096);
  parts = std::clamp<std::size_t>(parts, 1, classes);
  const std::size_t chunks = parts == 1 ? 1 : std::min<std::size_t>(classes, 32 * parts);
  std::vector<std::vector<at_int>> chunk_hits(chunks);
  std::atomic<bool> over{false};
  std::atomic<std::size_t> next{0}, listed{0};
  auto one_chunk = [&](std::size_t chunk) {
    std::vector<at_int>& hits = chunk_hits[chunk];
    const std::size_t f0 = classes * chunk / chunks, f1 = classes * (chunk + 1) / chunks;
    for (std::size_t f = f0; f < f1 && !over.load(std::memory_order_relaxed); ++f) {
      const std::size_t before = hits.size();
      // Over the budget (all chunks' lists together): stop; the table walks instead.
      struct Count {
        std::atomic<std::size_t>& listed;
        std::atomic<bool>& over;
        const std::vector<at_int>& hits;
        std::size_t before, max;
        ~Count() {
          if (listed.fetch_add(hits.size() - before) + hits.size() - before > max) over = true;
        }
      } count{listed, over, hits, before, o.max_hits};
      const std::size_t p = f / t.span;
      const int dy = (int)(f % t.span) - (H - 1);
      if (!tabulated(p)) continue;
      const int x0 = scene.axes[p].x_pix, dx = scene.axes[p + 1].x_pix - x0;
      if (clipped(p)) {
        // An axis outside the image (a pan pushed it out): no walk table, and hit lists by
        // stepping, keeping the hits inside the image's columns.
        if (lists) clipped_class_lists(t, hits, p, dy, x0, x0 + dx, lat);
        continue;
      }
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
          h.begin = (at_uint)hits.size();
          int count = 0;
          for (int n = n0; n <= A; n += sa, ++count) {
            const int k = (2 * B * n + A - tie) / (2 * A);
            const int la = (a0 + ia * n - pa) / sa, lb = b0 + ib * k - pb;
            hits.push_back(lb * mb + la * ma);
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
          h.begin = (at_uint)hits.size();
          int count = 0;
          for (int n = E.n, x = E.x, idx = E.t; E.n >= 0 && n <= L.nend; ++count) {
            hits.push_back(idx);
            AT_WALK_NEXT(L, n, x, idx)
          }
          h.info = 2 * count + (count > 0 && E.n == 0 ? 1 : 0);
        }
      }
    }
  };
  auto run = [&] {
    for (std::size_t c; !over.load(std::memory_order_relaxed) && (c = next.fetch_add(1)) < chunks;) one_chunk(c);
  };
  std::vector<std::thread> threads;
  for (std::size_t part = 1; part < parts; ++part) threads.emplace_back(run);
  run();
  for (std::thread& th : threads) th.join();
  std::size_t total = 0;
  for (const auto& h : chunk_hits) total += h.size();
  if (lists && (over || total > o.max_hits)) return over_budget(scene, lat, o, full_rate, min_stride);
  if (lists) {
    t.hits.reserve(total);
    for (std::size_t chunk = 0; chunk < chunks; ++chunk) {
      const at_uint offset = (at_uint)t.hits.size();
      const std::size_t f0 = classes * chunk / chunks, f1 = classes * (chunk + 1) / chunks;
      for (std::size_t f = f0; f < f1; ++f)
        for (int r = 0; r < sy; ++r)
          if (t.heads[f * sy + r].info >= 0) t.heads[f * sy + r].begin += offset;
      t.hits.insert(t.hits.end(), chunk_hits[chunk].begin(), chunk_hits[chunk].end());
    }
  }
  return t;
}

}  // namespace amortile
