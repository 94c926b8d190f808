// Point buckets: a 1-pixel point lands in exactly one lattice class (x mod ax, y mod ay of its native
// pixel), and a whole-pixel pan moves every point by the same whole pixels, so an amortized frame
// needs only the points of its own class. bucket_count / bucket_fill sort the points of a scene by
// class once (a counting sort over slices of rows, without atomics); raster_bucket then draws one
// class. Entries are the pixel at bucketing
// time, x and y biased by 32768 into 16 bits each. Host prepends shared_types.h and accumulate.h.

typedef struct {
  RasterParams raster;   // rows, panels, lattice strides (phase unused)
  int bias;              // 32768
  // Bins (bands > 0): the classes are bands of the bins' rows, (y - bin_y0) * band_mag >> 21, and
  // class `bands` the points beyond the bins (bin_w x bin_h native pixels from (bin_x0, bin_y0)).
  int bands;
  uint band_mag;
  int bin_x0, bin_y0, bin_w, bin_h;
  int pad0;
} BucketParams;

static inline int at_floor_mod(int v, int m) {
  int r = v % m;
  return r < 0 ? r + m : r;
}

// A pixel's class: its lattice class (x mod stride_x, y mod stride_y) or, with bins, its band.
static inline int at_bucket_class(const BucketParams bp, int x, int y) {
  if (bp.bands == 0)
    return at_floor_mod(x, bp.raster.lat.stride_x) + bp.raster.lat.stride_x * at_floor_mod(y, bp.raster.lat.stride_y);
  const uint rx = (uint)(x - bp.bin_x0), ry = (uint)(y - bp.bin_y0);
  if (rx >= (uint)bp.bin_w || ry >= (uint)bp.bin_h) return bp.bands;
  return (int)((ry * bp.band_mag) >> 21);
}

// Calls BODY(x, y) for the pixel of each (panel, row) of this work-item's slice of rows.
#define AT_FOR_POINT_PIXELS(bp, ...)                                                     \
  const RasterParams p = (bp).raster;                                                    \
  AT_ROW_SLICE(p, first, last);                                                          \
  for (uint r = first; r < last; ++r) {                                                  \
    for (int k = 0; k < p.nitems; ++k) {                                                 \
      const AxisMap mx = maps[panels[k].xmap];                                           \
      const AxisMap my = maps[panels[k].ymap];                                           \
      int cx = at_cell(mx, edges, table[(ulong)mx.column * p.nrows + r]);                \
      if (cx < 0) continue;                                                              \
      int cy = at_cell(my, edges, table[(ulong)my.column * p.nrows + r]);                \
      if (cy < 0) continue;                                                              \
      int x = at_cell_pixel(mx, cx), y = at_cell_pixel(my, cy);                          \
      __VA_ARGS__                                                                        \
    }                                                                                    \
  }

// Work-item g counts its slice into its own row of counts (classes + 1 entries, the last for points
// beyond the entry range) and fills from its own cursors: no atomics, and the same entry order on
// every run (the host lays the cursors out class by class, work-item by work-item).
__kernel void bucket_count(__global const float* table, __global const AxisMap* maps, __global const float* edges,
                           __global const PanelDesc* panels, __global const BucketParams* params,
                           __global uint* counts_arg) {
  const BucketParams bp = params[0];
  const int classes = bp.bands ? bp.bands + 1 : bp.raster.lat.stride_x * bp.raster.lat.stride_y;
  __global uint* counts = counts_arg + (ulong)get_global_id(0) * (ulong)(classes + 1);
  AT_FOR_POINT_PIXELS(bp, {
    if (x < -bp.bias || y < -bp.bias || x >= bp.bias || y >= bp.bias) { ++counts[classes]; continue; }
    ++counts[at_bucket_class(bp, x, y)];
  })
}

__kernel void bucket_fill(__global const float* table, __global const AxisMap* maps, __global const float* edges,
                          __global const PanelDesc* panels, __global const BucketParams* params,
                          __global uint* cursors_arg, __global uint* entries) {
  const BucketParams bp = params[0];
  const int classes = bp.bands ? bp.bands + 1 : bp.raster.lat.stride_x * bp.raster.lat.stride_y;
  __global uint* cursors = cursors_arg + (ulong)get_global_id(0) * (ulong)classes;
  AT_FOR_POINT_PIXELS(bp, {
    if (x < -bp.bias || y < -bp.bias || x >= bp.bias || y >= bp.bias) continue;
    const int c = at_bucket_class(bp, x, y);
    entries[cursors[c]++] = ((uint)(y + bp.bias) << 16) | (uint)(x + bp.bias);
  })
}

// The same two passes from the cells of a block of rows [b0, b1) (raster_points.cl point_cells:
// classes[0] classes of n = b1 - b0 rows each), panel by panel over this work-item's slice of the
// block. A pixel's class takes a multiply and a shift, not two divisions, where 0 <= x, y and
// x * stride < 2^21 (in the image, always).
#define AT_FOR_CELL_PIXELS(bp, ...)                                                                     \
  const RasterParams p = (bp).raster;                                                                   \
  const uint n = b1 - b0;                                                                               \
  AT_SLICE(0u, n, first, last);                                                                         \
  const int sx_ = p.lat.stride_x, sy_ = p.lat.stride_y;                                                 \
  const uint xmag = ((1u << 21) + (uint)sx_ - 1) / (uint)sx_, ymag = ((1u << 21) + (uint)sy_ - 1) / (uint)sy_; \
  const int xlim = (1 << 21) / sx_, ylim = (1 << 21) / sy_;                                             \
  for (int k = 0; k < p.nitems; ++k) {                                                                  \
    const AxisMap mx = maps[panels[k].xmap], my = maps[panels[k].ymap];                                 \
    const int clx = AT_CLASS_OF(classes, panels[k].xmap), cly = AT_CLASS_OF(classes, panels[k].ymap);  \
    __global const short* cxs = cells + (ulong)clx * n;                                                 \
    __global const short* cys = cells + (ulong)cly * n;                                                 \
    const int stx = at_cell_step(mx), bx = at_cell_base(mx) + stx * AT_CLASS_OFFSET(classes, clx);      \
    const int sty = at_cell_step(my), by = at_cell_base(my) + sty * AT_CLASS_OFFSET(classes, cly);      \
    for (uint i = first; i < last; ++i) {                                                               \
      const int a = cxs[i], b = cys[i];                                                                 \
      if (a < 0 || b < 0) continue;                                                                     \
      const int x = bx + stx * a, y = by + sty * b;                                                     \
      int cls;                                                                                          \
      if (bp.bands)                                                                                     \
        cls = at_bucket_class(bp, x, y);                                                                \
      else if (x >= 0 && y >= 0 && x < xlim && y < ylim)                                                \
        cls = (x - (int)(((ulong)x * xmag) >> 21) * sx_) + sx_ * (y - (int)(((ulong)y * ymag) >> 21) * sy_); \
      else                                                                                              \
        cls = at_floor_mod(x, sx_) + sx_ * at_floor_mod(y, sy_);                                        \
      __VA_ARGS__                                                                                       \
    }                                                                                                   \
  }

__kernel void bucket_count_cells(__global const short* cells, __global const AxisMap* maps,
                                 __global const PanelDesc* panels, __global const int* classes,
                                 __global const BucketParams* params, uint b0, uint b1, __global uint* counts_arg) {
  const BucketParams bp = params[0];
  const int nclass = bp.bands ? bp.bands + 1 : bp.raster.lat.stride_x * bp.raster.lat.stride_y;
  __global uint* counts = counts_arg + (ulong)get_global_id(0) * (ulong)(nclass + 1);
  AT_FOR_CELL_PIXELS(bp, {
    if (x < -bp.bias || y < -bp.bias || x >= bp.bias || y >= bp.bias) { ++counts[nclass]; continue; }
    ++counts[cls];
  })
}

__kernel void bucket_fill_cells(__global const short* cells, __global const AxisMap* maps,
                                __global const PanelDesc* panels, __global const int* classes,
                                __global const BucketParams* params, uint b0, uint b1, __global uint* cursors_arg,
                                __global uint* entries) {
  const BucketParams bp = params[0];
  const int nclass = bp.bands ? bp.bands + 1 : bp.raster.lat.stride_x * bp.raster.lat.stride_y;
  __global uint* cursors = cursors_arg + (ulong)get_global_id(0) * (ulong)nclass;
  AT_FOR_CELL_PIXELS(bp, {
    if (x < -bp.bias || y < -bp.bias || x >= bp.bias || y >= bp.bias) continue;
    entries[cursors[cls]++] = ((uint)(y + bp.bias) << 16) | (uint)(x + bp.bias);
  })
}

// Draws entries [begin, end) shifted by (dx, dy) whole pixels onto this frame's lattice.
// A class's entries all lie on the frame's phase once shifted, so a lattice coordinate is an exact
// quotient: a multiply and a shift (checked by multiplying back), not a division per axis.
__kernel void raster_bucket(__global const uint* entries, __global const RasterParams* params, uint launch,
                            int dx, int dy, int bias, __global uint* images) {
  const RasterParams p = params[launch];
  const Lattice lat = p.lat;
  __global uint* img = AT_IMAGE(images, lat.low_w * lat.low_h);
  AT_ROW_SLICE(p, first, last);
  const AtLatticeMag mag = at_lattice_mag(lat);
  for (uint e = first; e < last; ++e) {
    uint v = entries[e];
    int x = (int)(v & 0xFFFFu) - bias + dx, y = (int)(v >> 16) - bias + dy;
    const int i = at_lattice_index_mag(lat, mag, x, y);
    if (i >= 0) AT_ADD(img, i, AT_WEIGHT_ONE);
  }
}

// raster_bucket for few entries (RasterPass::draw_entries): one work-item adds them straight into
// the 64-bit accumulation U, with no private images to clear and sum (a view zoomed far in keeps a
// few thousand points beyond its bins, and summing two 800x600 images took most of its frame).
__kernel void raster_bucket_u(__global const uint* entries, __global const RasterParams* params, uint launch,
                              int dx, int dy, int bias, __global ulong* u) {
  const RasterParams p = params[launch];
  const Lattice lat = p.lat;
  const AtLatticeMag mag = at_lattice_mag(lat);
  for (uint e = p.row_begin; e < p.row_end; ++e) {
    const uint v = entries[e];
    const int i = at_lattice_index_mag(lat, mag, (int)(v & 0xFFFFu) - bias + dx, (int)(v >> 16) - bias + dy);
    if (i >= 0) u[i] += AT_WEIGHT_ONE;
  }
}

// Bins: the points that lie in a region around the view at bucketing time (bw x bh native pixels
// from the biased pixel (x0, y0)), counted per pixel, so that a frame of any lattice reads its
// pixels' counts as a window instead of adding point by point. The entries are sorted by band of
// the region's rows (BucketParams.bands): work-item k zeroes and counts band k's rows from band k's
// entries, [offsets[k], offsets[k + 1]) (no atomics; integer counts are exact in any order).
__kernel void bucket_bin(__global const uint* entries, __global const uint* offsets, uint band_mag, int x0, int y0,
                         int bw, int bh, __global uint* bins) {
  const uint k = (uint)get_global_id(0);
  for (uint r = 0; r < (uint)bh; ++r)
    if (((r * band_mag) >> 21) == k)
      for (uint i = r * (uint)bw; i < (r + 1) * (uint)bw; ++i) bins[i] = 0;
  for (uint e = offsets[k]; e < offsets[k + 1]; ++e) {
    const uint v = entries[e];
    ++bins[(uint)((int)(v >> 16) - y0) * (uint)bw + (uint)((int)(v & 0xFFFFu) - x0)];
  }
}

// A frame's U from the bins: its low-resolution pixel (s, t) is bin (ox + s * sx, oy + t * sy)
// (the lattice's strides), each count a full-coverage weight; outside the bins, and in the
// lattice's columns from `cols` and rows from `rows` on (beyond the native image), 0 (the entries
// beyond the bins are drawn after, onto U). One work-item per row.
__kernel void bucket_window(__global const uint* bins, int bw, int bh, int ox, int oy, int sx, int sy, int low_w,
                            int low_h, int cols, int rows, __global ulong* u) {
  const int t = (int)get_global_id(0);
  if (t >= low_h) return;
  __global ulong* row = u + (ulong)t * (ulong)low_w;
  const int v = oy + t * sy;
  if (v < 0 || v >= bh || t >= rows) {
    for (int s = 0; s < low_w; ++s) row[s] = 0;
    return;
  }
  __global const uint* b = bins + (ulong)v * (ulong)bw;
  // The columns s with 0 <= ox + s * sx < bw.
  const int s0 = clamp(ox >= 0 ? 0 : (-ox + sx - 1) / sx, 0, cols);
  const int s1 = clamp(bw > ox ? (bw - ox + sx - 1) / sx : 0, s0, cols);
  for (int s = 0; s < s0; ++s) row[s] = 0;
  if (sx == 1)
    for (int s = s0; s < s1; ++s) row[s] = (ulong)b[s + ox] * AT_WEIGHT_ONE;
  else
    for (int s = s0; s < s1; ++s) row[s] = (ulong)b[ox + s * sx] * AT_WEIGHT_ONE;
  for (int s = s1; s < low_w; ++s) row[s] = 0;
}
