// Host/kernel contract: this header is compiled both as C++ (host, CPU twins) and as OpenCL C (the host
// prepends it to every kernel file). Structs here must keep the same layout in both languages: the
// static_asserts at the bottom check it on the host side. The footprint functions below are *the*
// definition of what a primitive contributes to a native pixel; kernels and twins both call them, so
// only the choice of candidate pixels differs between a kernel and its twin.
#ifndef AMORTILE_SHARED_TYPES_H
#define AMORTILE_SHARED_TYPES_H

#ifdef __OPENCL_VERSION__
#pragma OPENCL FP_CONTRACT OFF
typedef int at_int;
typedef uint at_uint;
typedef float at_float;
typedef ulong at_acc;
#define AT_GLOBAL __global
#define AT_INLINE static inline
#define AT_SQRT sqrt
#define AT_FABS fabs
#define AT_FMIN fmin
#define AT_FMAX fmax
#define AT_FLOOR floor
#else
#include <cmath>
#include <cstdint>
typedef std::int32_t at_int;
typedef std::uint32_t at_uint;
typedef float at_float;
typedef std::uint64_t at_acc;
#define AT_GLOBAL
#define AT_INLINE inline
#define AT_SQRT std::sqrt
#define AT_FABS std::fabs
#define AT_FMIN std::fmin
#define AT_FMAX std::fmax
#define AT_FLOOR std::floor
#endif

// Fixed-point unit of accumulation: full coverage of one native pixel. A 1-pixel point adds exactly
// AT_WEIGHT_ONE; accumulators are 64-bit, so 2^56 full-coverage hits fit before anything wraps.
#define AT_WEIGHT_ONE 256

// The spare slots past a frame's images (or U) where a worker's adds that land nowhere go, so that
// its loop of adds takes no branch: 8 per worker, each worker's in a 64-byte cache line of its own
// (AT_SPARE_STRIDE 32-bit words apart). Two workers' slots in one line made every such add a
// cache-line transfer between cores (raster_cells_owned with 32-bit counts: 4.6 against 1.8 ms).
#define AT_SPARE_SLOTS 8
#define AT_SPARE_STRIDE 16

// Maps the values of one table column onto the cells of one screen axis. Cell c holds the values in
// [edges[c], edges[c+1]); the last cell also holds v == edges[ncells] (both ends inclusive, as in
// Datashader). edges[] are exact: the host picks edges[c] as the smallest float with
// (edges[c] - lo) * ncells >= c * (hi - lo) in exact arithmetic, so the float estimate below is only a
// starting guess and the comparisons against edges[] decide.
typedef struct {
  at_float lo;           // edges[0]: values below are dropped
  at_float hi;           // edges[ncells]: values above are dropped
  at_float scale;        // cells per unit of value (the continuous map, also used for anti-aliasing)
  at_int pix0;           // image coordinate of the start of cell 0
  at_int ncells;         // cells along the axis
  at_int flip;           // 0: cell c is pixel pix0 + c; 1: pixel pix0 + ncells - 1 - c (y axes)
  at_uint edge_offset;   // index of edges[win0] in the edge table
  at_int column;         // table column this axis reads
  // The cells whose edges the table holds, edges[win0 .. win1] (0 and ncells unless zoomed far in:
  // then the cells near the view, raster/layout.cpp). Cells in [win0, win1) are exact; a value below
  // edges[win0] or at or past edges[win1] gets the float estimate, kept outside the window.
  at_int win0, win1;
} AxisMap;

// One SPLOM panel (or the one scatter panel): indices into the AxisMap array.
typedef struct {
  at_int xmap;
  at_int ymap;
} PanelDesc;

// One parallel-coordinates axis: where it stands on screen and how its column maps to rows.
typedef struct {
  AxisMap y;
  at_int x_pix;          // image column of the axis (aliased lines)
  at_float x_u;          // continuous x of the axis relative to Scene::anchor_x (anti-aliased lines)
  at_int pad0, pad1;
} PcpAxis;

// The sample lattice of one frame: the native pixels (stride_x * s + phase_x, stride_y * t + phase_y)
// with image row 0 at the top. Output buffer U is low_w x low_h; U(s, t) is that native pixel.
typedef struct {
  at_int stride_x, stride_y;
  at_int phase_x, phase_y;
  at_int low_w, low_h;
  at_int native_w, native_h;
} Lattice;

// What a raster launch draws, besides the arrays. Shared by points and lines.
typedef struct {
  Lattice lat;
  at_uint row_begin, row_end;   // table rows of this launch
  at_uint nrows;                // rows per table column (column c starts at c * nrows)
  at_int nitems;                // panels (points) or axes (lines)
  at_float size;                // point diameter / line width in native pixels
  at_int cat_column;            // -1: every row; else only rows whose cat_column value is cat_code
  at_float cat_code;
  at_int walk_span;              // lines: dy entries per axis pair in the walk table (0: none)
  at_int hit_lists;              // lines: 1 when the frame's hit lists (raster/line_walk.h) are set
  at_int anchor_x, anchor_y;     // Scene::anchor_*: anti-aliased footprints are evaluated relative to it
} RasterParams;

// One reconstruction (paper eq. 6) at native resolution. Pixel coordinates are continuous image
// coordinates (pixel centre x + 0.5); world coordinates are the camera's base pixel coordinates.
typedef struct {
  Lattice lat;                     // this frame's lattice (U is low_w x low_h)
  at_float world_sx, world_ox;     // current pixel coordinate -> world: w = p * s + o (per axis)
  at_float world_sy, world_oy;
  at_float prev_sx, prev_ox;       // current pixel coordinate -> the previous frame's (M_t)
  at_float prev_sy, prev_oy;
  at_int history;                  // 0: no valid history (first frame, refresh, resize)
  // The accumulation is stored as a ring that follows whole-pixel pans: screen pixel (x, y) lives in
  // cell ((x - ring_x) mod W, (y - ring_y) mod H), 0 <= ring_x < W, 0 <= ring_y < H (the ping-pong
  // kernel reads A so and writes B unrotated). shift: the whole-pixel pan since the last frame, for
  // the in-place kernels (a pixel whose previous screen position x - shift_x lies outside the image
  // has no history).
  at_int ring_x, ring_y;
  at_int shift_x, shift_y;
  at_int x_end;                    // a rectangle launch's end column (exclusive; set by the host)
  // The rule (amort/reconstruct.h ReconRule): 0 the paper's, 1 robust. Robust: a history sample is
  // invalid when taken at another scale (its world units per pixel differ from world_sx by more
  // than scale_tol * world_sx) or, in the in-place kernel, when its change tile or a neighbour of it
  // holds drop_stamp (> 0); with `fill`, a pixel left without usable history takes the integer
  // bilinear interpolation of its four lattice samples instead of the nearest one.
  at_int rule;
  at_float scale_tol;
  // Change detection (robust, reconstruct_detect before an in-place frame): a sample landing on a
  // pixel that holds its own earlier sample (same world position and scale) with another value
  // marks the pixel's AT_CHANGE_TILE-square tile with `stamp` and raises the grid's last slot
  // (index tiles_w * tiles_h) to it.
  at_int detect, stamp, drop_stamp;
  at_int tiles_w, tiles_h;
  at_int fill;   // robust: a pixel without usable history takes 0 the nearest sample, 1 the bilinear estimate
  // Robust: a history sample taken at another scale is 0 dropped, 1 kept with its value clamped to
  // the range of the current lattice samples around the pixel (at_lattice_clamp).
  at_int clamp;
  // Robust, in-place kernel: a dropped tile's pixel keeps its history when it was written at or
  // after `episode` (the stamp of the frame that first found the change: written since, it shows the
  // scene as it is now). Each write stamps its pixel with `stamp`.
  at_int episode;
  // Robust with clamp: 1 when the host has tabulated the clamp ranges of this frame's lattice
  // (reconstruct.cl lattice_clamp_table; the same values as at_lattice_clamp per pixel, which
  // forms them when 0).
  at_int clamp_table;
} ReconParams;

#define AT_CHANGE_TILE 16

// ---- the footprint contract --------------------------------------------------------------------

// The cell of value v along an axis, or -1 when v is NaN or outside [lo, hi].
// The float estimate of the cell of v in [lo, hi], clamped to the cells: the start of every search.
AT_INLINE at_int at_cell_estimate(AxisMap m, at_float v) {
  at_int c = (at_int)((v - m.lo) * m.scale);
  if (c > m.ncells - 1) c = m.ncells - 1;
  if (c < 0) c = 0;
  return c;
}

AT_INLINE at_int at_cell(AxisMap m, AT_GLOBAL const at_float* edges, at_float v) {
  if (!(v >= m.lo && v <= m.hi)) return -1;
  at_int c = at_cell_estimate(m, v);
  AT_GLOBAL const at_float* ed = edges + m.edge_offset;   // ed[k]: the edge of cell win0 + k
  const at_int w0 = m.win0, w1 = m.win1;
  if (v < ed[0]) return c < w0 - 1 ? c : w0 - 1;   // below the window (w0 > 0: ed[0] = lo otherwise)
  if (w1 < m.ncells && v >= ed[w1 - w0]) return c > w1 ? c : w1;
  if (c < w0) c = w0;
  if (c > w1 - 1) c = w1 - 1;
  while (c > w0 && v < ed[c - w0]) --c;
  while (c < w1 - 1 && v >= ed[c + 1 - w0]) ++c;
  return c;
}

// at_cell for an axis whose estimate is never more than one cell off (the host checks every cell:
// raster/layout.h one_step_exact; never for a windowed axis): one step down or up, no loop and no
// branch, so that it vectorizes.
AT_INLINE at_int at_cell_near(AxisMap m, AT_GLOBAL const at_float* edges, at_float v) {
  const int in = v >= m.lo && v <= m.hi;
  const at_float w = in ? v : m.lo;   // NaN and outside: a harmless value, dropped below
  at_int c = at_cell_estimate(m, w);
  AT_GLOBAL const at_float* ed = edges + m.edge_offset;
  c -= w < ed[c] ? 1 : 0;                                  // c = 0: ed[0] = lo <= w
  c += ((c < m.ncells - 1) & (w >= ed[c + 1])) ? 1 : 0;
  return in ? c : -1;
}

// Cell c's image coordinate is at_cell_base(m) + at_cell_step(m) * c.
AT_INLINE at_int at_cell_base(AxisMap m) { return m.flip ? m.pix0 + m.ncells - 1 : m.pix0; }
AT_INLINE at_int at_cell_step(AxisMap m) { return m.flip ? -1 : 1; }
AT_INLINE at_int at_cell_pixel(AxisMap m, at_int cell) { return at_cell_base(m) + at_cell_step(m) * cell; }

// Axis classes of a points scene (raster/raster_pass.h axis_classes): classes[0] = nc (0: none),
// classes[1 .. nc] = a representative map per class, classes[1 + nc + c] = class c's cell offset,
// classes[1 + 2 nc + m] = the class of map m. Cells stored as shorts (point_cells) are a class's cells
// minus its offset, in [0, AT_CELLS_SPAN); -1 for none or a cell beyond that window (whose pixel lies
// outside the image: the host picks the offset so that every cell in view fits).
#define AT_CLASS_OF(classes, m) (classes)[1 + 2 * (classes)[0] + (m)]
#define AT_CLASS_OFFSET(classes, c) (classes)[1 + (classes)[0] + (c)]
#define AT_CELLS_SPAN 32767
AT_INLINE at_int at_cell_stored(at_int cell, at_int offset) {
  return (at_uint)(cell - offset) < (at_uint)AT_CELLS_SPAN ? cell - offset : -1;
}

// Continuous image coordinate of value v (pixel p spans [p, p + 1), its centre is p + 0.5), relative
// to the whole pixel `anchor` (Scene::anchor_*). A pan by whole pixels moves pix0 and the anchor
// alike, so pix0 - anchor, and with it every float of a footprint evaluated in these coordinates
// (at_disc_weight, at_segment_weight at x - anchor_x, y - anchor_y), stays the same.
AT_INLINE at_float at_coord(AxisMap m, at_float v, at_int anchor) {
  at_float t = (v - m.lo) * m.scale;
  return m.flip ? (at_float)(m.pix0 + m.ncells - anchor) - t : (at_float)(m.pix0 - anchor) + t;
}

// floor(v) as an integer for |v| < 2^31, without a call (a span's bounds, per column).
AT_INLINE at_int at_ifloor(at_float v) {
  const at_int i = (at_int)v;
  return i - (v < (at_float)i ? 1 : 0);
}

AT_INLINE at_float at_clamp01(at_float x) { return x < 0.0f ? 0.0f : (x > 1.0f ? 1.0f : x); }

// Coverage -> fixed point, round half up. coverage is in [0, 1].
AT_INLINE at_uint at_fixed(at_float coverage) {
  return (at_uint)(coverage * (at_float)AT_WEIGHT_ONE + 0.5f);
}

// Anti-aliased disc of diameter `size` centred at (u, v), at the centre of pixel (x, y):
// coverage 1 - linearstep(r - 0.5, r + 0.5, d), r = size / 2.
AT_INLINE at_uint at_disc_weight(at_float u, at_float v, at_float size, at_int x, at_int y) {
  at_float dx = ((at_float)x + 0.5f) - u;
  at_float dy = ((at_float)y + 0.5f) - v;
  at_float d = AT_SQRT(dx * dx + dy * dy);
  return at_fixed(at_clamp01(size * 0.5f + 0.5f - d));
}

// Anti-aliased segment (ua, va)-(ub, vb) of width w at the centre of pixel (x, y): round caps,
// coverage 1 - linearstep(0.5 (w - 1), 0.5 (w + 1), d); widths under 1 are drawn at 1 with the
// intensity scaled by w. Inside a polyline a shared vertex is drawn once: a segment that continues
// one (has_prev) leaves out the half-plane behind its start, and a segment that is continued by the
// next one, towards (nx, ny) (has_next), leaves out what lies past its end unless it is also behind
// the next segment's start -- the outer wedge of the join, which it fills with its round end.
// A straight polyline therefore equals one long segment.
typedef struct {
  at_float ua, va, ub, vb;   // the ends
  at_float tx, ty;           // e / |e|^2 (e = b - a): t = (p - a) . (tx, ty), the projection's parameter
  at_float nx, ny;           // the unit normal: |(p - a) . (nx, ny)| is the distance to the segment's line
  at_float jx, jy;           // towards the next vertex from b (the join test); unused without has_next
  at_float reach;            // 0.5 (we + 1): coverage 1 - linearstep(reach - 1, reach, d)
  at_float intensity;        // w below 1, else 1
  at_int has_prev, has_next;
} AtSegment;

// The per-segment constants of at_segment_weight: one square root and three divisions per segment,
// none per pixel. A segment of length 0 has t = 0 everywhere: a round dot of the line's reach.
AT_INLINE AtSegment at_segment_make(at_float ua, at_float va, at_float ub, at_float vb, at_float w,
                                    at_int has_prev, at_int has_next, at_float nx, at_float ny) {
  AtSegment s;
  s.ua = ua; s.va = va; s.ub = ub; s.vb = vb;
  const at_float ex = ub - ua, ey = vb - va;
  const at_float l2 = ex * ex + ey * ey;
  s.tx = 0.0f; s.ty = 0.0f; s.nx = 0.0f; s.ny = 0.0f;
  if (l2 > 0.0f) {
    const at_float len = AT_SQRT(l2);
    s.tx = ex / l2; s.ty = ey / l2;
    s.nx = -ey / len; s.ny = ex / len;
  }
  s.jx = nx - ub; s.jy = ny - vb;
  s.reach = 0.5f * ((w < 1.0f ? 1.0f : w) + 1.0f);
  s.intensity = w < 1.0f ? w : 1.0f;
  s.has_prev = has_prev; s.has_next = has_next;
  return s;
}

// Anti-aliased segment at the centre of pixel (x, y) (coordinates relative to the anchor, as for
// discs). The distance d is |(p - a) . n| where the projection falls inside the segment (affine in
// the pixel: products and sums, no root) and the distance to the nearer end outside (round caps).
// Inside a polyline a shared vertex is drawn once: a segment that continues one (has_prev) leaves
// out the half-plane behind its start (t < 0), and a segment that is continued by the next one
// (has_next) leaves out what lies past its end (t >= 1) unless it is also behind the next segment's
// start -- the outer wedge of the join, which it fills with its round end. A straight polyline
// therefore equals one long segment.
AT_INLINE at_uint at_segment_weight_at(AtSegment s, at_float px, at_float py) {
  const at_float dx = px - s.ua, dy = py - s.va;
  const at_float t = dx * s.tx + dy * s.ty;
  if (s.has_prev && t < 0.0f) return 0u;
  const at_float bx = px - s.ub, by = py - s.vb;
  if (s.has_next && t >= 1.0f && bx * s.jx + by * s.jy >= 0.0f) return 0u;
  at_float d;
  if (t <= 0.0f) d = AT_SQRT(dx * dx + dy * dy);
  else if (t >= 1.0f) d = AT_SQRT(bx * bx + by * by);
  else d = AT_FABS(dx * s.nx + dy * s.ny);   // -0 and +0 give the same reach - d
  return at_fixed(AT_FMIN(AT_FMAX(s.reach - d, 0.0f), 1.0f) * s.intensity);
}

// At the centre of pixel (x, y): px = x + 0.5 is exact for |x| < 2^23, so a loop may step px by whole
// pixels instead (at_segment_weight_at) and get these bits.
AT_INLINE at_uint at_segment_weight(AtSegment s, at_int x, at_int y) {
  return at_segment_weight_at(s, (at_float)x + 0.5f, (at_float)y + 0.5f);
}

// The minor-axis half-width, in pixels, of the band of pixel centres that a segment whose slope
// along its major axis is `slope` (|slope| <= 1) can reach: reach * sqrt(1 + slope^2) is the band
// |(p - a) . n| < reach exactly (it holds the caps too); the margin covers the rounding of the band's
// centre and of the distance, about |coordinate| * 2^-22 each.
AT_INLINE at_float at_segment_halfwidth(at_float reach, at_float slope, at_float magnitude) {
  return reach * AT_SQRT(1.0f + slope * slope) + 0.25f + magnitude * 4e-6f;
}

// The nearest sample of this frame's lattice along one axis (the separable search of eq. 6): the
// lattice coordinate phase + stride * s nearest to x, ties to the lower one, falling back to the
// other neighbour at the border; -1 when the lattice has no sample inside [0, n).
AT_INLINE at_int at_nearest_sample(at_int x, at_int stride, at_int phase, at_int n) {
  at_int c = phase;
  at_int rel = x - phase;
  if (rel > 0) {
    at_int s0 = rel / stride;
    at_int r = rel - s0 * stride;
    c = phase + stride * (2 * r > stride ? s0 + 1 : s0);
  }
  if (c >= n) c -= stride;
  return c < 0 ? -1 : c;
}

// The integer bilinear interpolation of this frame's lattice samples at native pixel (x, y) (the
// robust reconstruction rule's estimate): along each axis the two samples around x (both the
// nearest one past the first or last sample inside [0, n)) weighted by their distances in whole
// pixels, rounded to nearest; 0 when the lattice has no sample inside. Exact integers: the same
// on every device. (Samples are below 2^56 and the weights' product at most stride_x * stride_y.)
AT_INLINE void at_bilinear_axis(at_int x, at_int stride, at_int phase, at_int n, at_int* s0, at_int* s1,
                                at_int* w1) {
  const at_int m = phase < n ? (n - phase + stride - 1) / stride : 0;   // samples inside [0, n)
  const at_int rel = x - phase;
  *s0 = *s1 = m > 0 ? 0 : -1;
  *w1 = 0;
  if (m <= 0 || rel <= 0) return;
  const at_int s = rel / stride;
  if (s >= m - 1) {
    *s0 = *s1 = m - 1;
    return;
  }
  *s0 = s;
  *s1 = s + 1;
  *w1 = rel - s * stride;
}

AT_INLINE at_acc at_bilinear(Lattice l, AT_GLOBAL const at_acc* u, at_int x, at_int y) {
  at_int x0, x1, wx, y0, y1, wy;
  at_bilinear_axis(x, l.stride_x, l.phase_x, l.native_w, &x0, &x1, &wx);
  at_bilinear_axis(y, l.stride_y, l.phase_y, l.native_h, &y0, &y1, &wy);
  if (x0 < 0 || y0 < 0) return 0;
  const at_acc sx = (at_acc)l.stride_x, sy = (at_acc)l.stride_y, bx = (at_acc)wx, by = (at_acc)wy;
  const at_acc u00 = u[y0 * l.low_w + x0], u10 = u[y0 * l.low_w + x1];
  const at_acc u01 = u[y1 * l.low_w + x0], u11 = u[y1 * l.low_w + x1];
  const at_acc v = (u00 * (sx - bx) + u10 * bx) * (sy - by) + (u01 * (sx - bx) + u11 * bx) * by;
  const at_acc d = sx * sy;
  return (v + d / 2) / d;
}

// v clamped to the range of the lattice samples around (x, y): the (up to) four that at_bilinear
// weighs and a ring of one more sample on each side (at most 4 x 4); v when the lattice has none.
AT_INLINE at_acc at_lattice_clamp(Lattice l, AT_GLOBAL const at_acc* u, at_int x, at_int y, at_acc v) {
  at_int x0, x1, wx, y0, y1, wy;
  at_bilinear_axis(x, l.stride_x, l.phase_x, l.native_w, &x0, &x1, &wx);
  at_bilinear_axis(y, l.stride_y, l.phase_y, l.native_h, &y0, &y1, &wy);
  if (x0 < 0 || y0 < 0) return v;
  const at_int mx = (l.native_w - l.phase_x + l.stride_x - 1) / l.stride_x;
  const at_int my = (l.native_h - l.phase_y + l.stride_y - 1) / l.stride_y;
  const at_int xa = x0 > 0 ? x0 - 1 : 0, xb = x1 + 1 < mx ? x1 + 1 : mx - 1;
  const at_int ya = y0 > 0 ? y0 - 1 : 0, yb = y1 + 1 < my ? y1 + 1 : my - 1;
  at_acc lo = u[y0 * l.low_w + x0], hi = lo;
  for (at_int j = ya; j <= yb; ++j)
    for (at_int i = xa; i <= xb; ++i) {
      const at_acc w = u[j * l.low_w + i];
      lo = w < lo ? w : lo;
      hi = w > hi ? w : hi;
    }
  return v < lo ? lo : v > hi ? hi : v;
}

// Lattice membership and the U index of native pixel (x, y); -1 when it is not a sample this frame.
// The samples of a lattice axis inside [0, n): at_bilinear_axis's m.
AT_INLINE at_int at_axis_samples(at_int stride, at_int phase, at_int n) {
  return phase < n ? (n - phase + stride - 1) / stride : 0;
}

// Which of the m + 1 windows of at_lattice_clamp pixel x's samples lie in along one axis: 0 before
// the first sample, 1 + s between samples s and s + 1, m from the last on; -1 when the axis has
// none. Window w spans the samples [at_clamp_window_lo(w), at_clamp_window_hi(w, m)].
AT_INLINE at_int at_clamp_window(at_int x, at_int stride, at_int phase, at_int n) {
  at_int s0, s1, w1;
  at_bilinear_axis(x, stride, phase, n, &s0, &s1, &w1);
  if (s0 < 0) return -1;
  const at_int m = at_axis_samples(stride, phase, n);
  if (x - phase <= 0) return 0;
  return s0 == s1 ? m : 1 + s0;
}
AT_INLINE at_int at_clamp_window_lo(at_int w) { return w >= 2 ? w - 2 : 0; }
AT_INLINE at_int at_clamp_window_hi(at_int w, at_int m) {
  const at_int x1 = w == 0 ? 0 : w >= m ? m - 1 : w;   // at_bilinear_axis's s1
  return x1 + 1 < m ? x1 + 1 : m - 1;
}

AT_INLINE at_int at_lattice_index(Lattice l, at_int x, at_int y) {
  if (x < 0 || y < 0 || x >= l.native_w || y >= l.native_h) return -1;
  at_int rx = x - l.phase_x, ry = y - l.phase_y;
  if (rx < 0 || ry < 0 || rx % l.stride_x != 0 || ry % l.stride_y != 0) return -1;
  at_int s = rx / l.stride_x, t = ry / l.stride_y;
  if (s >= l.low_w || t >= l.low_h) return -1;
  return t * l.low_w + s;
}


// ---- lattice walks of digital lines ------------------------------------------------------------
// A Bresenham line steps its major axis by sa (one lattice column in sa) and needs its minor offset
// k(n) = floor(num(n) / 2A) to be rho mod sb. Along the steps, x = (num - 2A rho) mod M with
// M = 2A sb moves by D = 2B sa mod M (a rotation of the circle of length M), and a step is a hit when
// x lies in the window [0, w), w = 2A. By the three-distance theorem the return time from a hit to the
// next is k1 (x moves by +e1), k2 (x moves by -e2) or k1 + k2: k1 is the first step count whose
// displacement lies in [0, w), k2 the first whose lies in (M - w, M). Both come out of Euclid's
// algorithm on (D, M - D) with quotients; between two hits the minor offset k advances by dk1 or dk2.
// A frame then visits its L/(sa sb) samples instead of L/sa steps. An absent k (the orbit is periodic
// with one residue in the window) has k = AT_NEVER and e = w, so that it is never taken.
#define AT_NEVER (1 << 30)
typedef struct {
  at_int k1, e1, dk1;
  at_int k2, e2, dk2;
  at_int M, D, w;
} AtReturnMap;

// Needs 2 * A * sb and 2 * B * sa * AT_NEVER-free products to fit 32 bits: A, B < 16384, sa, sb <= 64.
AT_INLINE AtReturnMap at_return_map(at_int A, at_int B, at_int sa, at_int sb) {
  AtReturnMap r;
  r.w = 2 * A;
  r.M = r.w * sb;
  const at_int dfull = 2 * B * sa;
  const at_int q = dfull / r.M;
  r.D = dfull - q * r.M;
  at_int P = r.D, kP = 1, cP = q * sb;               // after kP steps x moves by +P, k by cP
  at_int N = r.M - r.D, kN = 1, cN = (q + 1) * sb;   // after kN steps x moves by -N, k by cN
  at_int f1 = P < r.w, f2 = N < r.w;
  r.k1 = f1 ? kP : AT_NEVER; r.e1 = f1 ? P : r.w; r.dk1 = f1 ? cP : 0;
  r.k2 = f2 ? kN : AT_NEVER; r.e2 = f2 ? N : r.w; r.dk2 = f2 ? cN : 0;
  while (!(f1 && f2) && P > 0 && N > 0) {
    if (P >= N) {
      at_int t = P / N;
      if (!f1) {
        at_int need = (P - r.w) / N + 1;             // the first t with P - t N < w
        if (need <= t) {
          t = need;
          f1 = 1;
          r.k1 = kP + t * kN; r.e1 = P - t * N; r.dk1 = cP + t * cN;
        }
      }
      P -= t * N; kP += t * kN; cP += t * cN;
    } else {
      at_int t = N / P;
      if (!f2) {
        at_int need = (N - r.w) / P + 1;
        if (need <= t) {
          t = need;
          f2 = 1;
          r.k2 = kN + t * kP; r.e2 = N - t * P; r.dk2 = cN + t * cP;
        }
      }
      N -= t * P; kN += t * kP; cN += t * cP;
    }
  }
  return r;
}

// The steps from a hit at window position x to the next hit: 1 for k1, 2 for k2, 3 for k1 + k2.
// e1 + e2 >= w (the theorem; tested), so [0, w - e1) and [e2, w) do not overlap.
AT_INLINE at_int at_return_kind(AtReturnMap r, at_int x) {
  if (x + r.e1 < r.w) return 1;
  return x >= r.e2 ? 2 : 3;
}

// Bresenham's tie offset t of a segment whose major step is ia (along image rows when transposed):
// 0 when that step is positive in Datashader's frame, where y points up, else 1.
AT_INLINE at_int at_tie_offset(at_int ia, at_int transposed) {
  return (transposed ? -ia : ia) > 0 ? 0 : 1;
}

// Window position of lattice step n of a line whose minor offset must be rho mod sb, where
// num = 2 B n + A - t (t: at_tie_offset).
AT_INLINE at_int at_walk_position(AtReturnMap rm, at_int num, at_int rho) {
  return ((num - rm.w * rho) % rm.M + rm.M) % rm.M;
}

// From lattice step n (window position *x, *num as above) to the first hit at or after it, one
// lattice step (sa major steps) at a time: returns its step, or -1 when none comes by step nhi. The
// first hit comes within k1 + k2 steps, or never (a periodic orbit that misses the window).
AT_INLINE at_int at_walk_enter(AtReturnMap rm, at_int dfull, at_int sa, at_int n, at_int nhi, at_int* x,
                               at_int* num) {
  const at_int limit = rm.k1 == AT_NEVER ? rm.k2 : (rm.k2 == AT_NEVER ? rm.k1 : rm.k1 + rm.k2);
  for (at_int i = 0; *x >= rm.w; ++i) {
    if (i >= limit) return -1;
    n += sa;
    if (n > nhi) return -1;
    *x += rm.D;
    if (*x >= rm.M) *x -= rm.M;
    *num += dfull;
  }
  return n > nhi ? -1 : n;
}

// The hit-to-hit steps of a width-0 segment on a frame's lattice (ma, mb: U index steps of one
// lattice step along the major and minor axes), and one line of a frame's walk table
// (raster/line_walk.h) for PCP axis pair p and dy = y1 - y0 of an unclipped segment. w = 0: not tabulated
// (a minor stride of 1, or too large for 32 bits): the kernel walks it itself.
typedef struct {
  at_int nend;            // the last major step (the segment's major length)
  at_int w, e1, e2;       // window width and the displacements of at_return_map
  at_int n1, n2;          // major steps of a k1 / k2 return
  at_int i1, i2;          // U index advance of a k1 / k2 return
  at_int pad0, pad1;
} AtLineWalk;

AT_INLINE AtLineWalk at_line_walk(AtReturnMap rm, at_int A, at_int ia, at_int ib, at_int sa, at_int sb, at_int ma,
                                  at_int mb) {
  AtLineWalk L;
  L.nend = A;
  L.w = rm.w;
  L.e1 = rm.e1;
  L.e2 = rm.e2;
  L.n1 = rm.k1 == AT_NEVER ? 0 : sa * rm.k1;
  L.n2 = rm.k2 == AT_NEVER ? 0 : sa * rm.k2;
  L.i1 = rm.k1 == AT_NEVER ? 0 : ia * rm.k1 * ma + ib * (rm.dk1 / sb) * mb;
  L.i2 = rm.k2 == AT_NEVER ? 0 : ia * rm.k2 * ma + ib * (rm.dk2 / sb) * mb;
  L.pad0 = L.pad1 = 0;
  return L;
}

// The first hit of such a segment starting at y0 = q sy + r, entry [pair][dy][r]: its major step n
// (-1: no hit), window position x and U index t + q * low_w.
typedef struct {
  at_int n, x, t, pad0;
} AtLineEntry;

// The next hit of a walk (at_return_kind, with selects: the kind depends on the data, and a branch
// would mispredict). Host and kernels share it.
#define AT_WALK_NEXT(L, n, x, idx)                                          \
  {                                                                         \
    const at_int lt1 = (x) < (L).w - (L).e1, lt2 = (x) < (L).e2;            \
    x += lt1 ? (L).e1 : (lt2 ? (L).e1 - (L).e2 : -(L).e2);                \
    n += lt1 ? (L).n1 : (lt2 ? (L).n1 + (L).n2 : (L).n2);                 \
    idx += lt1 ? (L).i1 : (lt2 ? (L).i1 + (L).i2 : (L).i2);               \
  }

// The hit list of an unclipped PCP segment on a frame's lattice, entry [pair][dy + H - 1][y0 mod
// stride_y] of raster/line_walk.h: its hits are hits[begin .. begin + count), U indices for the
// representative start y0 = r, to which a start y0 = q stride_y + r adds q * low_w. info = count * 2 +
// (1 when the first hit is the start vertex, which a segment that shares it skips); -1: not listed
// (the kernel walks the segment itself).
typedef struct {
  at_uint begin;
  at_int info;
} AtHitHead;

#ifndef __OPENCL_VERSION__
static_assert(sizeof(AxisMap) == 40, "AxisMap layout must match kernels/shared_types.h in OpenCL C");
static_assert(sizeof(PanelDesc) == 8, "PanelDesc layout");
static_assert(sizeof(PcpAxis) == 56, "PcpAxis layout");
static_assert(sizeof(Lattice) == 32, "Lattice layout");
static_assert(sizeof(RasterParams) == 76, "RasterParams layout");
static_assert(sizeof(AtHitHead) == 8, "AtHitHead layout");
static_assert(sizeof(ReconParams) == 132, "ReconParams layout");
static_assert(sizeof(AtLineWalk) == 40, "AtLineWalk layout");
static_assert(sizeof(AtLineEntry) == 16, "AtLineEntry layout");
#endif

#endif  // AMORTILE_SHARED_TYPES_H
