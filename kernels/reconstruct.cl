// Reconstruction stage (paper §3.2, eq. 6), on accumulations, before shading: the native frame B from
// this frame's lattice samples U and the previous native frame A, with world positions Ap -> Bp.
// A pixel that is a sample this frame takes U. Any other pixel takes whichever is nearer in world
// space: the nearest current sample (separable per-axis search) or its reprojected history sample;
// ties go to the new sample, and invalid history (first frame, reprojected outside the image,
// never written) is infinitely far. Values are copied, never blended: a static view converges to the
// native render bit for bit. The robust rule (ReconParams.rule = 1) decides the same way, but
// history taken at another scale or in a changed region is invalid, and a pixel without usable
// history takes the bilinear interpolation of its lattice samples instead of the nearest one.
// Every pixel also keeps the scale it was sampled at (sc: world units per pixel). Host prepends
// shared_types.h.

// near_x[x] = (the nearest lattice column to x, its lattice index), near_y likewise for rows: the
// separable search, tabulated on the host by at_nearest_sample (-1: none).

// Pixel (x, y)'s world position w and this frame's nearest sample: its value uc, world position wc
// and squared distance dc (infinite when the lattice has none); is_sample when it is the pixel itself.
typedef struct {
  float2 w, wc;
  ulong uc;
  float dc;
  int is_sample;
} AtCurrent;

static inline float2 at_world(const ReconParams p, int x, int y) {
  return (float2)(((float)x + 0.5f) * p.world_sx + p.world_ox, ((float)y + 0.5f) * p.world_sy + p.world_oy);
}

static inline AtCurrent at_current(const ReconParams p, __global const ulong* u, __global const int2* near_x,
                                   __global const int2* near_y, int x, int y) {
  AtCurrent c;
  c.w = at_world(p, x, y);
  c.wc = (float2)(INFINITY, INFINITY);
  c.uc = 0;
  c.dc = INFINITY;
  c.is_sample = 0;
  const int2 nx = near_x[x], ny = near_y[y];
  if (nx.x >= 0 && ny.x >= 0) {
    c.uc = u[ny.y * p.lat.low_w + nx.y];
    c.is_sample = nx.x == x && ny.x == y;
    c.wc = at_world(p, nx.x, ny.x);
    const float ex = c.wc.x - c.w.x, ey = c.wc.y - c.w.y;
    c.dc = ex * ex + ey * ey;
  }
  return c;
}

// Squared world distance to a history position; infinite for a pixel never written (or NaN).
static inline float at_history_distance(float2 wh, float2 w) {
  const float ex = wh.x - w.x, ey = wh.y - w.y;
  const float d = ex * ex + ey * ey;
  return d < INFINITY ? d : INFINITY;
}

// The ring cell of screen pixel (x, y) (ReconParams.ring_*).
static inline int at_ring_cell(const ReconParams p, int x, int y) {
  int cx = x - p.ring_x, cy = y - p.ring_y;
  cx += cx < 0 ? p.lat.native_w : 0;
  cy += cy < 0 ? p.lat.native_h : 0;
  return cy * p.lat.native_w + cx;
}

// Robust rule: a history sample taken at another scale (zoom) is invalid.
static inline int at_scale_ok(const ReconParams p, float s) {
  const float d = s - p.world_sx;
  return (d < 0.0f ? -d : d) <= p.scale_tol * p.world_sx;
}

// The clamp ranges of this frame's lattice, one per pair of windows (at_clamp_window along x and
// y, (mx + 1) x (my + 1) of them): the lowest and highest sample of each window's samples, so that
// a pixel with history at another scale takes two loads instead of at_lattice_clamp's 16 and its
// divisions (the same values). cw_x[x], cw_y[y]: each pixel column's and row's window.
__kernel void lattice_clamp_table(__global const ulong* u, int stride_x, int stride_y, int phase_x, int phase_y,
                                  int native_w, int native_h, int low_w, __global ulong2* table) {
  const int mx = at_axis_samples(stride_x, phase_x, native_w);
  const int my = at_axis_samples(stride_y, phase_y, native_h);
  const int wx = (int)get_global_id(0), wy = (int)get_global_id(1);
  if (wx > mx || wy > my || mx <= 0 || my <= 0) return;
  const int xa = at_clamp_window_lo(wx), xb = at_clamp_window_hi(wx, mx);
  const int ya = at_clamp_window_lo(wy), yb = at_clamp_window_hi(wy, my);
  ulong lo = u[ya * low_w + xa], hi = lo;
  for (int j = ya; j <= yb; ++j)
    for (int i = xa; i <= xb; ++i) {
      const ulong w = u[j * low_w + i];
      lo = w < lo ? w : lo;
      hi = w > hi ? w : hi;
    }
  table[wy * (mx + 1) + wx] = (ulong2)(lo, hi);
}

// v clamped to the range of the lattice samples around (x, y): from the table when the host made
// one (p.clamp_table), else at_lattice_clamp.
static inline ulong at_clamp(const ReconParams p, __global const ulong* u, __global const ulong2* table,
                             __global const int* cw_x, __global const int* cw_y, int x, int y, ulong v) {
  if (!p.clamp_table) return at_lattice_clamp(p.lat, u, x, y, v);
  const int wx = cw_x[x], wy = cw_y[y];
  if (wx < 0 || wy < 0) return v;
  const ulong2 r = table[wy * (at_axis_samples(p.lat.stride_x, p.lat.phase_x, p.lat.native_w) + 1) + wx];
  return v < r.x ? r.x : v > r.y ? r.y : v;
}

// Robust rule, in-place kernel: the pixel's change tile or one of its neighbours was marked with
// drop_stamp (a sample there changed while the camera stood still): its history is invalid.
static inline int at_dropped(const ReconParams p, __global const int* flags, int x, int y) {
  if (p.drop_stamp <= 0) return 0;
  const int tx = x / AT_CHANGE_TILE, ty = y / AT_CHANGE_TILE;
  for (int j = ty - 1; j <= ty + 1; ++j)
    for (int i = tx - 1; i <= tx + 1; ++i)
      if (i >= 0 && j >= 0 && i < p.tiles_w && j < p.tiles_h && flags[j * p.tiles_w + i] == p.drop_stamp) return 1;
  return 0;
}

// A sample that lands on a pixel holding its own earlier sample (same world position and scale)
// with another value: the scene changed there. Marks its tile and the grid's summary slot.
static inline void at_detect(const ReconParams p, __global int* flags, int x, int y, ulong old_v, float2 old_w,
                             float old_s, ulong v, float2 w) {
  if (p.detect && old_w.x == w.x && old_w.y == w.y && old_s == p.world_sx && old_v != v) {
    flags[(y / AT_CHANGE_TILE) * p.tiles_w + x / AT_CHANGE_TILE] = p.stamp;
    atomic_max(&flags[p.tiles_w * p.tiles_h], p.stamp);
  }
}

// The value a pixel takes from the current frame when it is not a sample: the nearest sample's, or
// (robust) where it has no usable history at all (dh infinite) the bilinear interpolation of the
// lattice instead of a block.
static inline ulong at_current_value(const ReconParams p, __global const ulong* u, const AtCurrent c, int x, int y,
                                     float dh) {
  return p.rule && p.fill && !(dh < INFINITY) ? at_bilinear(p.lat, u, x, y) : c.uc;
}

// The ping-pong kernel's start: this work-item's native pixel (x, y), index i, and its current sample c.
#define AT_RECON_PIXEL(p, W, H, x, y, i, c)                                  \
  const ReconParams p = params[0];                                           \
  const int W = p.lat.native_w, H = p.lat.native_h;                          \
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);            \
  if (x >= W || y >= H) return;                                              \
  const int i = y * W + x;                                                   \
  const AtCurrent c = at_current(p, u, near_x, near_y, x, y);

__kernel void reconstruct(__global const ulong* u, __global const ulong* a, __global const float2* ap,
                          __global const float* as, __global const ReconParams* params, __global const int2* near_x,
                          __global const int2* near_y, __global ulong* b, __global float2* bp, __global float* bs,
                          __global const ulong2* ctab, __global const int* cw_x, __global const int* cw_y) {
  AT_RECON_PIXEL(p, W, H, x, y, i, c)
  if (c.is_sample) {
    b[i] = c.uc;
    bp[i] = c.w;
    bs[i] = p.world_sx;
    return;
  }
  float dh = INFINITY;
  int h = -1, off_scale = 0;
  if (p.history) {
    const float qx = ((float)x + 0.5f) * p.prev_sx + p.prev_ox;
    const float qy = ((float)y + 0.5f) * p.prev_sy + p.prev_oy;
    if (qx >= 0.0f && qy >= 0.0f && qx < (float)W && qy < (float)H) {
      h = at_ring_cell(p, (int)qx, (int)qy);
      dh = at_history_distance(ap[h], c.w);
      off_scale = p.rule && !at_scale_ok(p, as[h]);
      if (off_scale && !p.clamp) dh = INFINITY;
    }
  }
  if (c.dc <= dh) {
    b[i] = at_current_value(p, u, c, x, y, dh);
    bp[i] = c.wc;
    bs[i] = p.world_sx;
  } else {
    b[i] = off_scale ? at_clamp(p, u, ctab, cw_x, cw_y, x, y, a[h]) : a[h];
    bp[i] = ap[h];
    bs[i] = as[h];
  }
}

// The same rule for a camera that did not move or panned by whole pixels (M_t a translation by
// shift): with the ring moved by the pan, pixel i's history is its own cell, so B overwrites A in
// place, and a pixel that keeps its history is not written at all. After a cycle that is most pixels:
// the frame costs a read of the positions, not a copy of everything. A pixel the pan brought into
// view has no history (its cell holds what left the other side). (A pixel without a current sample
// keeps its history; with none, it already holds 0 at infinity.) Launched over the whole image or
// over rectangles of it (global offsets).
static inline void at_still_pixel(const ReconParams p, __global const ulong* u, __global ulong* acc,
                                  __global float2* pos, __global float* sc, __global const int2* near_x,
                                  __global const int2* near_y, __global int* flags, __global int* st,
                                  __global const ulong2* ctab, __global const int* cw_x, __global const int* cw_y,
                                  int x, int y) {
  const int W = p.lat.native_w, H = p.lat.native_h;
  const AtCurrent c = at_current(p, u, near_x, near_y, x, y);
  const int cell = at_ring_cell(p, x, y);
  const int px = x - p.shift_x, py = y - p.shift_y;
  int valid = p.history && px >= 0 && py >= 0 && px < W && py < H;
  if (c.is_sample) {
    acc[cell] = c.uc;
    pos[cell] = c.w;
    sc[cell] = p.world_sx;
    st[cell] = p.stamp;
    return;
  }
  const int off_scale = valid && p.rule && !at_scale_ok(p, sc[cell]);
  if (valid && p.rule && ((off_scale && !p.clamp) || (at_dropped(p, flags, x, y) && st[cell] < p.episode))) valid = 0;
  const float dh = valid ? at_history_distance(pos[cell], c.w) : INFINITY;
  if (!valid || (c.dc < INFINITY && c.dc <= dh)) {
    acc[cell] = at_current_value(p, u, c, x, y, dh);
    pos[cell] = c.wc;
    sc[cell] = p.world_sx;
    st[cell] = p.stamp;
  } else if (off_scale) {
    acc[cell] = at_clamp(p, u, ctab, cw_x, cw_y, x, y, acc[cell]);
  }
}

__kernel void reconstruct_still(__global const ulong* u, __global ulong* acc, __global float2* pos,
                                __global float* sc, __global const ReconParams* params, __global const int2* near_x,
                                __global const int2* near_y, __global int* flags, __global int* st,
                                __global const ulong2* ctab, __global const int* cw_x, __global const int* cw_y) {
  const ReconParams p = params[0];
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= p.x_end) return;   // the rectangle's padding to whole work-groups
  if (x >= p.lat.native_w || y >= p.lat.native_h) return;
  at_still_pixel(p, u, acc, pos, sc, near_x, near_y, flags, st, ctab, cw_x, cw_y, x, y);
}

// reconstruct_still for the pixels of some lattice classes only: class k = get_global_id(2) is the
// pixels (classes[k].x + s stride_x, classes[k].y + t stride_y). A still camera's first cycle
// (amort/amortizer.cpp): a class sampled earlier in the run holds its own samples, which no other
// sample is nearer than, so only the classes not yet sampled can change.
__kernel void reconstruct_still_classes(__global const ulong* u, __global ulong* acc, __global float2* pos,
                                        __global float* sc, __global const ReconParams* params,
                                        __global const int2* near_x, __global const int2* near_y,
                                        __global int* flags, __global int* st, __global const ulong2* ctab,
                                        __global const int* cw_x, __global const int* cw_y,
                                        __global const int2* classes) {
  const ReconParams p = params[0];
  const int2 k = classes[get_global_id(2)];
  const int x = k.x + (int)get_global_id(0) * p.lat.stride_x, y = k.y + (int)get_global_id(1) * p.lat.stride_y;
  if (x >= p.lat.native_w || y >= p.lat.native_h) return;
  at_still_pixel(p, u, acc, pos, sc, near_x, near_y, flags, st, ctab, cw_x, cw_y, x, y);
}

// The same rule once every pixel holds its own sample (pos[i] is pixel i's world position: every
// pixel has been in view for a whole cycle of whole-pixel pans or a still camera, amort/amortizer.cpp). A non-sample pixel's nearest
// current sample is another pixel, farther than its own history at distance 0, so only the lattice's
// pixels are written: one work-item per sample instead of one per native pixel. Equal to
// reconstruct_still in that state (tested).
__kernel void reconstruct_converged(__global const ulong* u, __global ulong* acc, __global float2* pos,
                                    __global float* sc, __global const ReconParams* params) {
  const ReconParams p = params[0];
  const int s = (int)get_global_id(0), t = (int)get_global_id(1);
  if (s >= p.lat.low_w || t >= p.lat.low_h) return;
  const int x = p.lat.phase_x + s * p.lat.stride_x, y = p.lat.phase_y + t * p.lat.stride_y;
  if (x >= p.lat.native_w || y >= p.lat.native_h) return;
  const int cell = at_ring_cell(p, x, y);
  acc[cell] = u[t * p.lat.low_w + s];
  pos[cell] = at_world(p, x, y);
  sc[cell] = p.world_sx;
}

// Change detection alone, before a frame's reconstruction (robust rule): every lattice sample that
// lands on a pixel holding its own earlier sample with another value marks its tile (at_detect),
// so that the same frame's reconstruction can drop the history around it. Writes flags only.
__kernel void reconstruct_detect(__global const ulong* u, __global const ulong* acc, __global const float2* pos,
                                 __global const float* sc, __global const ReconParams* params, __global int* flags) {
  const ReconParams p = params[0];
  const int s = (int)get_global_id(0), t = (int)get_global_id(1);
  if (s >= p.lat.low_w || t >= p.lat.low_h) return;
  const int x = p.lat.phase_x + s * p.lat.stride_x, y = p.lat.phase_y + t * p.lat.stride_y;
  if (x >= p.lat.native_w || y >= p.lat.native_h) return;
  const int px = x - p.shift_x, py = y - p.shift_y;
  if (!(p.history && px >= 0 && py >= 0 && px < p.lat.native_w && py < p.lat.native_h)) return;
  const int cell = at_ring_cell(p, x, y);
  at_detect(p, flags, x, y, acc[cell], pos[cell], sc[cell], u[t * p.lat.low_w + s], at_world(p, x, y));
}

// Level 1's native frame, copied into the history as it is: 16 values a work-item (a kernel: the
// copy of a 1920x1080 frame took 15 ms with clEnqueueCopyBuffer on PoCL, which copies on one core).
__kernel void copy_native(__global const ulong* u, ulong n, __global ulong* a) {
  const ulong i0 = get_global_id(0) * 16;
  for (ulong i = i0; i < min(n, i0 + 16); ++i) a[i] = u[i];
}
