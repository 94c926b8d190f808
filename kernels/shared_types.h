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
#define AT_FLOOR std::floor
#endif

// Fixed-point unit of accumulation: full coverage of one native pixel. A 1-pixel point adds exactly
// AT_WEIGHT_ONE; accumulators are 64-bit, so 2^56 full-coverage hits fit before anything wraps.
#define AT_WEIGHT_ONE 256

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
  at_uint edge_offset;   // index of edges[0] in the edge table
  at_int column;         // table column this axis reads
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
  at_float x_u;          // continuous x of the axis (anti-aliased lines)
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
  at_int pad0;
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
  at_int pad0, pad1, pad2;
} ReconParams;

// ---- the footprint contract --------------------------------------------------------------------

// The cell of value v along an axis, or -1 when v is NaN or outside [lo, hi].
AT_INLINE at_int at_cell(AxisMap m, AT_GLOBAL const at_float* edges, at_float v) {
  if (!(v >= m.lo && v <= m.hi)) return -1;
  at_float e = (v - m.lo) * m.scale;
  at_int c = (at_int)e;
  if (c > m.ncells - 1) c = m.ncells - 1;
  if (c < 0) c = 0;
  AT_GLOBAL const at_float* ed = edges + m.edge_offset;
  while (c > 0 && v < ed[c]) --c;
  while (c < m.ncells - 1 && v >= ed[c + 1]) ++c;
  return c;
}

AT_INLINE at_int at_cell_pixel(AxisMap m, at_int cell) {
  return m.flip ? m.pix0 + m.ncells - 1 - cell : m.pix0 + cell;
}

// Continuous image coordinate of value v (pixel p spans [p, p + 1), its centre is p + 0.5).
AT_INLINE at_float at_coord(AxisMap m, at_float v) {
  at_float t = (v - m.lo) * m.scale;
  return m.flip ? (at_float)(m.pix0 + m.ncells) - t : (at_float)m.pix0 + t;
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
AT_INLINE at_float at_project(at_float ax, at_float ay, at_float bx, at_float by, at_float px, at_float py) {
  at_float ex = bx - ax;
  at_float ey = by - ay;
  at_float l2 = ex * ex + ey * ey;
  return l2 > 0.0f ? ((px - ax) * ex + (py - ay) * ey) / l2 : 0.0f;
}

AT_INLINE at_uint at_line_weight(at_float ua, at_float va, at_float ub, at_float vb, at_float w,
                                 at_int has_prev, at_int has_next, at_float nx, at_float ny,
                                 at_int x, at_int y) {
  at_float px = (at_float)x + 0.5f;
  at_float py = (at_float)y + 0.5f;
  at_float t = at_project(ua, va, ub, vb, px, py);
  if (has_prev && t < 0.0f) return 0u;
  if (has_next && t >= 1.0f && at_project(ub, vb, nx, ny, px, py) >= 0.0f) return 0u;
  t = at_clamp01(t);
  at_float cx = ua + t * (ub - ua);
  at_float cy = va + t * (vb - va);
  at_float dx = px - cx;
  at_float dy = py - cy;
  at_float d = AT_SQRT(dx * dx + dy * dy);
  at_float we = w < 1.0f ? 1.0f : w;
  at_float intensity = w < 1.0f ? w : 1.0f;
  at_float cov = at_clamp01(0.5f * (we + 1.0f) - d);
  return at_fixed(cov * intensity);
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

// Lattice membership and the U index of native pixel (x, y); -1 when it is not a sample this frame.
AT_INLINE at_int at_lattice_index(Lattice l, at_int x, at_int y) {
  if (x < 0 || y < 0 || x >= l.native_w || y >= l.native_h) return -1;
  at_int rx = x - l.phase_x, ry = y - l.phase_y;
  if (rx < 0 || ry < 0 || rx % l.stride_x != 0 || ry % l.stride_y != 0) return -1;
  at_int s = rx / l.stride_x, t = ry / l.stride_y;
  if (s >= l.low_w || t >= l.low_h) return -1;
  return t * l.low_w + s;
}

#ifndef __OPENCL_VERSION__
static_assert(sizeof(AxisMap) == 32, "AxisMap layout must match kernels/shared_types.h in OpenCL C");
static_assert(sizeof(PanelDesc) == 8, "PanelDesc layout");
static_assert(sizeof(PcpAxis) == 48, "PcpAxis layout");
static_assert(sizeof(Lattice) == 32, "Lattice layout");
static_assert(sizeof(RasterParams) == 64, "RasterParams layout");
static_assert(sizeof(ReconParams) == 80, "ReconParams layout");
#endif

#endif  // AMORTILE_SHARED_TYPES_H
