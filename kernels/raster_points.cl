// Points stage: every row of every panel is a point; size 1 bins it into the pixel that holds it
// (Datashader's rule, via the exact cell edges), larger sizes draw an anti-aliased disc of that
// diameter in native pixels. Only this frame's lattice samples are evaluated (the footprint contract).
// Host prepends shared_types.h and accumulate.h.

// Axis classes (SPLOM): maps of one column with the same cells, which panels in one grid column or
// row share (shared_types.h AT_CLASS_OF; nc = classes[0] = 0: none, draw panel by panel).
#define AT_MAX_CLASSES 16
// AT_DISC_BOX = 0: every disc by its chords, 8 pixels at a time where they fit (the benchmarks'
// baseline for the boxes);
// 1: native boxes of 8-wide rows only; 2: 1x1 and 4x4 boxes too, on every lattice.
#ifndef AT_DISC_BOX
#define AT_DISC_BOX 2
#endif
#define AT_MAX_PANELS 64
#define AT_DISC_BLOCK 64
// Rows per block of the cells' adds (raster_cells, raster_cells_owned). AT_CELLS_BLOCK = 0: raster_cells
// adds a native frame's points one by one behind a branch (the benchmarks' baseline for the blocks).
#define AT_OWNED_BLOCK 64
#ifndef AT_CELLS_BLOCK
#define AT_CELLS_BLOCK 1
#endif

// The image pixels a disc of reach `reach` at (u, v) (relative to the anchor) can give a weight
// above 0: x in [bx0, bx1], y in [by0, by1], as (bx0, by0, bx1, by1); see the boxes below.
static inline int4 at_disc_bounds(const float u, const float v, const float reach, const int ax, const int ay) {
  return (int4)(at_ifloor(u - (reach + 0.5f)) + 1 + ax, at_ifloor(v - (reach + 0.5f)) + 1 + ay,
                at_ifloor(u + (reach - 0.5f)) + ax, at_ifloor(v + (reach - 0.5f)) + ay);
}

__kernel void raster_points(__global const float* table_arg, __global const AxisMap* maps_arg,
                            __global const float* edges_arg, __global const PanelDesc* panels_arg,
                            __global const int* classes, __global const RasterParams* params, uint launch,
                            __global uint* images) {
  // Parameters come from a buffer, one entry per launch, and every argument is read once, before
  // any control flow: Mesa's Rusticl (llvmpipe) miscompiles kernel-argument loads inside loops.
  const RasterParams p = params[launch];
  __global const float* table = table_arg;
  __global const AxisMap* maps = maps_arg;
  __global const float* edges = edges_arg;
  __global const PanelDesc* panels = panels_arg;
  const Lattice lat = p.lat;
  __global uint* img = AT_IMAGE(images, lat.low_w * lat.low_h);
  AT_ROW_SLICE(p, first, last);
  __global const float* cat = p.cat_column >= 0 ? table + (ulong)p.cat_column * p.nrows : table;
  const int nc = classes[0];
#ifndef AT_POINTS_PANEL_MAJOR
  if (p.size == 1.0f && nc > 0 && nc <= AT_MAX_CLASSES && p.nitems <= AT_MAX_PANELS) {
    // Row by row: each class's cell once per row (not once per panel), then every panel's pixel
    // from its classes' cells: pixel = base + sign * cell along each axis.
    int cls_x[AT_MAX_PANELS], cls_y[AT_MAX_PANELS], bx[AT_MAX_PANELS], by[AT_MAX_PANELS], sx[AT_MAX_PANELS],
        sy[AT_MAX_PANELS];
    for (int k = 0; k < p.nitems; ++k) {
      const AxisMap mx = maps[panels[k].xmap], my = maps[panels[k].ymap];
      cls_x[k] = AT_CLASS_OF(classes, panels[k].xmap);
      cls_y[k] = AT_CLASS_OF(classes, panels[k].ymap);
      bx[k] = at_cell_base(mx);
      sx[k] = at_cell_step(mx);
      by[k] = at_cell_base(my);
      sy[k] = at_cell_step(my);
    }
    int cell[AT_MAX_CLASSES];
    // A native lattice needs no division per point (at_lattice_index's are most of a point's cost).
    const int full = at_full_lattice(lat);
    for (uint r = first; r < last; ++r) {
      if (p.cat_column >= 0 && cat[r] != p.cat_code) continue;
      for (int c = 0; c < nc; ++c) {
        const AxisMap m = maps[classes[1 + c]];
        cell[c] = at_cell(m, edges, table[(ulong)m.column * p.nrows + r]);
      }
      for (int k = 0; k < p.nitems; ++k) {
        const int cx = cell[cls_x[k]], cy = cell[cls_y[k]];
        if (cx < 0 || cy < 0) continue;
        const int x = bx[k] + sx[k] * cx, y = by[k] + sy[k] * cy;
        if (full) {
          if (x >= 0 && y >= 0 && x < lat.native_w && y < lat.native_h) AT_ADD(img, y * lat.low_w + x, AT_WEIGHT_ONE);
        } else {
          const int i = at_lattice_index(lat, x, y);
          if (i >= 0) AT_ADD(img, i, AT_WEIGHT_ONE);
        }
      }
    }
    return;
  }
#endif
  for (int k = 0; k < p.nitems; ++k) {
    const AxisMap mx = maps[panels[k].xmap];
    const AxisMap my = maps[panels[k].ymap];
    __global const float* xs = table + (ulong)mx.column * p.nrows;
    __global const float* ys = table + (ulong)my.column * p.nrows;
    if (p.size == 1.0f) {
      const int full = at_full_lattice(lat);
      for (uint r = first; r < last; ++r) {
        if (p.cat_column >= 0 && cat[r] != p.cat_code) continue;
        int cx = at_cell(mx, edges, xs[r]);
        if (cx < 0) continue;
        int cy = at_cell(my, edges, ys[r]);
        if (cy < 0) continue;
        const int x = at_cell_pixel(mx, cx), y = at_cell_pixel(my, cy);
        if (full) {
          if (x >= 0 && y >= 0 && x < lat.native_w && y < lat.native_h) AT_ADD(img, y * lat.low_w + x, AT_WEIGHT_ONE);
          continue;
        }
        int i = at_lattice_index(lat, x, y);
        if (i >= 0) AT_ADD(img, i, AT_WEIGHT_ONE);
      }
    } else {
      // Rows within reach of the centre, and on each only the columns inside the disc's chord there:
      // every pixel outside has weight 0 (the twin scans whole boxes), so this changes no bit.
      const float reach = p.size * 0.5f + 0.5f;
#if !AT_OWNER_ATOMIC
      // A disc whose box lies inside the image: a box of pixels from the box's corner, the same
      // for every disc, so that no branch depends on the disc. A pixel row y gets a weight above 0
      // only where |y + 0.5 - v| < reach (at_disc_weight), so for y in (v - reach - 0.5, v + reach
      // - 0.5): floor(v - (reach + 0.5)) + 1 .. floor(v + (reach - 0.5)), at most ceil(2 reach)
      // rows (and alike for the columns). Forming those bounds in float errs by at most ulp(v) / 2
      // < 1/1024 for |u|, |v| < 8192, where the weights are below 1/512 and at_fixed rounds them
      // to 0: no pixel outside the bounds has a weight. The box's other pixels have weight 0, and
      // adding 0 changes nothing. Each lane's weight is at_disc_weight's, formed from its integer
      // pixel in the same operations, so the bits are those of the chords below. Of a frame's
      // lattice, box_rows native rows hold at most lw columns and lh rows, and the box is:
      // - one pixel where lw = lh = 1 (a lattice frame's stride as wide as the disc);
      // - 4 x 4 lattice pixels as one 16-lane vector where lw, lh <= 4 (native discs of diameter
      //   3 and below, and larger ones on strided lattices);
      // - on a native lattice, box_rows rows of box_vecs 8-pixel vectors.
      const int box_rows = (int)ceil(2.0f * reach), box_vecs = (box_rows + 7) / 8;
      const int lw = (box_rows + lat.stride_x - 1) / lat.stride_x, lh = (box_rows + lat.stride_y - 1) / lat.stride_y;
      const int one = AT_DISC_BOX >= 2 && lw == 1 && lh == 1;
      const int small = AT_DISC_BOX >= 2 && !one && lw <= 4 && lh <= 4;
      const int wide = AT_DISC_BOX && !one && !small && at_full_lattice(lat) && box_vecs <= 3;
      const int side = one ? 1 : 4;
      const float inv_sx = 1.0f / (float)lat.stride_x, inv_sy = 1.0f / (float)lat.stride_y;
      // The lattice columns and rows inside the image (low_w, low_h hold every phase's: at some
      // phases the last lies past the image, where the twin draws nothing).
      const int in_w = (lat.native_w - lat.phase_x + lat.stride_x - 1) / lat.stride_x;
      const int in_h = (lat.native_h - lat.phase_y + lat.stride_y - 1) / lat.stride_y;
#endif
      for (uint r0 = first; r0 < last; r0 += AT_DISC_BLOCK) {
        const uint nb = min((uint)AT_DISC_BLOCK, last - r0);
#if !AT_OWNER_ATOMIC
        // The one-pixel and 4x4 boxes a block of rows at a time: first each row's box (its corner and
        // whether it lies inside the image and holds the disc, the conditions above) in a loop with
        // no branch, which the compiler vectorizes, then the adds. A row whose box fails, -1, takes
        // the path below (the 8-wide rows or the chords).
        int at[AT_DISC_BLOCK], ox[AT_DISC_BLOCK], oy[AT_DISC_BLOCK];
        float ua[AT_DISC_BLOCK], va[AT_DISC_BLOCK];
        if (one || small) {
          for (uint i = 0; i < nb; ++i) {
            const float xv = xs[r0 + i], yv = ys[r0 + i];
            const int keep = (p.cat_column < 0 || cat[r0 + i] == p.cat_code) && xv >= mx.lo && xv <= mx.hi && yv >= my.lo &&
                             yv <= my.hi;
            const float u = at_coord(mx, xv, p.anchor_x), v = at_coord(my, yv, p.anchor_y);
            const int4 b = at_disc_bounds(u, v, reach, p.anchor_x, p.anchor_y);
            const int bx0 = b.x, by0 = b.y, bx1 = b.z, by1 = b.w;
            // The box's first lattice column and row at or past the bounds' first.
            const int s0 = at_lattice_ceil(bx0 - lat.phase_x, lat.stride_x, inv_sx);
            const int t0 = at_lattice_ceil(by0 - lat.phase_y, lat.stride_y, inv_sy);
            const int x0 = lat.phase_x + s0 * lat.stride_x, y0 = lat.phase_y + t0 * lat.stride_y;
            const int ok = fmax(fabs(u), fabs(v)) < 8192.0f && bx0 >= 0 && by0 >= 0 && s0 + side <= in_w &&
                           t0 + side <= in_h && x0 + side * lat.stride_x > bx1 && y0 + side * lat.stride_y > by1;
            at[i] = keep ? (ok ? t0 * lat.low_w + s0 : -1) : -2;
            ua[i] = u;
            va[i] = v;
            ox[i] = x0 - p.anchor_x;
            oy[i] = y0 - p.anchor_y;
          }
        }
#endif
        for (uint r = r0; r < r0 + nb; ++r) {
#if !AT_OWNER_ATOMIC
          if (one || small) {
            const int a = at[r - r0];
            if (a == -2) continue;
            if (a >= 0) {
              const float u = ua[r - r0], v = va[r - r0];
              __global uint* q = img + a;
              if (one) {
                *q += at_disc_weight(u, v, p.size, ox[r - r0], oy[r - r0]);
                continue;
              }
              const float4 dx = (convert_float4((int4)ox[r - r0] + (int4)(0, 1, 2, 3) * lat.stride_x) + 0.5f) - u;
              const float4 dy = (convert_float4((int4)oy[r - r0] + (int4)(0, 1, 2, 3) * lat.stride_y) + 0.5f) - v;
              const float4 dxx = dx * dx, dyy = dy * dy;
              // Two rows per 8 lanes (16-lane builtins take a 512-bit register that AVX2 lacks: clang
              // warned of the ABI on every fresh build there; the lanes and so the bits are the same).
              const float8 d01 = (float8)(dxx + dyy.s0, dxx + dyy.s1), d23 = (float8)(dxx + dyy.s2, dxx + dyy.s3);
              const uint8 f01 = at_fixed_clamped8(reach - sqrt(d01)), f23 = at_fixed_clamped8(reach - sqrt(d23));
              vstore4(vload4(0, q) + f01.s0123, 0, q);
              q += lat.low_w;
              vstore4(vload4(0, q) + f01.s4567, 0, q);
              q += lat.low_w;
              vstore4(vload4(0, q) + f23.s0123, 0, q);
              q += lat.low_w;
              vstore4(vload4(0, q) + f23.s4567, 0, q);
              continue;
            }
          }
#endif
          if (p.cat_column >= 0 && cat[r] != p.cat_code) continue;
          float xv = xs[r], yv = ys[r];
          if (!(xv >= mx.lo && xv <= mx.hi && yv >= my.lo && yv <= my.hi)) continue;   // at_cell < 0: NaN or outside
          // u, v relative to the anchor; x, y image pixels.
          float u = at_coord(mx, xv, p.anchor_x), v = at_coord(my, yv, p.anchor_y);
          const float rr = reach + 0.25f + fmax(fabs(u), fabs(v)) * 4e-6f;
#if !AT_OWNER_ATOMIC
          const int4 b = at_disc_bounds(u, v, reach, p.anchor_x, p.anchor_y);
          const int bx0 = b.x, by0 = b.y, bx1 = b.z, by1 = b.w;
          if (wide && fmax(fabs(u), fabs(v)) < 8192.0f && bx0 >= 0 && by0 >= 0 && bx0 + 8 * box_vecs <= lat.native_w &&
              by0 + box_rows <= lat.native_h && bx1 < bx0 + 8 * box_vecs && by1 < by0 + box_rows) {
            float8 dxx[3];
            for (int k = 0; k < box_vecs; ++k) {
              const float8 dx = (convert_float8((int8)(bx0 + 8 * k - p.anchor_x) + (int8)(0, 1, 2, 3, 4, 5, 6, 7)) + 0.5f) - u;
              dxx[k] = dx * dx;
            }
            __global uint* q = img + by0 * lat.low_w + bx0;
            for (int j = 0; j < box_rows; ++j, q += lat.low_w) {
              const float cy = (float)(by0 + j - p.anchor_y) + 0.5f - v;
              const float dy2 = cy * cy;
              for (int k = 0; k < box_vecs; ++k) {
                vstore8(vload8(0, q + 8 * k) + at_fixed_clamped8(reach - sqrt(dxx[k] + dy2)), 0, q + 8 * k);
              }
            }
            continue;
          }
#endif
          const int y0 = max(at_ifloor(v - rr) + p.anchor_y, 0);
          const int y1 = min(at_ifloor(v + rr) + p.anchor_y, lat.native_h - 1);
          int y = at_first_on_lattice(y0, lat.phase_y, lat.stride_y);
          for (int ly = at_lattice_of(y, lat.phase_y, lat.stride_y); y <= y1; y += lat.stride_y, ++ly) {
            const float cy = (float)(y - p.anchor_y) + 0.5f - v;
            const float h2 = rr * rr - cy * cy;
            if (h2 <= 0.0f) continue;
            const float hx = sqrt(h2);
            const int x0 = max(-at_ifloor(hx + 0.5f - u) + p.anchor_x, 0);      // ceil(u - hx - 0.5)
            const int x1 = min(at_ifloor(u + hx - 0.5f) + p.anchor_x, lat.native_w - 1);
            int x = at_first_on_lattice(x0, lat.phase_x, lat.stride_x);
            if (x > x1) continue;
            const int lx = at_lattice_of(x, lat.phase_x, lat.stride_x);
            __global uint* q = img + ly * lat.low_w + lx;
            // at_disc_weight with the row's dy * dy formed once and the pixel centre stepped (exact).
            const float dy2 = cy * cy, rim = p.size * 0.5f + 0.5f, dpx = (float)lat.stride_x;
#if !AT_OWNER_ATOMIC
            // The chord 8 lattice pixels at a time, as one vector each, while the 8 lie in the image's
            // row: a pixel past the chord's end has weight 0 (it lies farther than rr), so adding it
            // changes nothing. Each lane's centre is formed from its integer pixel as the loop below
            // forms it, so the weights are the same bits. A private image's adds only.
            const int cnt = (lat.stride_x == 1 ? x1 - x : (x1 - x) / lat.stride_x) + 1;
            int done = 0;
            for (; done < cnt && lx + done + 8 <= in_w; done += 8) {
              const int8 xi = (int8)(x + lat.stride_x * done - p.anchor_x) + (int8)(0, 1, 2, 3, 4, 5, 6, 7) * lat.stride_x;
              const float8 dx = (convert_float8(xi) + 0.5f) - u;
              vstore8(vload8(0, q + done) + at_fixed_clamped8(rim - sqrt(dx * dx + dy2)), 0, q + done);
            }
            if (done >= cnt) continue;
            x += lat.stride_x * done;
            q += done;
#endif
            float px = (float)(x - p.anchor_x) + 0.5f;
            for (; x <= x1; x += lat.stride_x, ++q, px += dpx) {
              const float dx = px - u;
              AT_ADD(q, 0, at_fixed(at_clamp01(rim - sqrt(dx * dx + dy2))));
            }
          }
        }
      }
    }
  }
}

// Cells then panels (size-1 points with axis classes on private images: the CPU path). point_cells
// finds a class's cell for rows [b0, b1) of the launch once, one launch per class: cells[cls * (b1 -
// b0) + i] for row b0 + i, -1 outside the class's range or for a row the category filter drops.
// raster_cells then draws panel by panel from those cells, so that each work-item's adds stay within
// one panel of its image at a time (a panel fits the cache where a frame does not).
// Each work-item takes a contiguous slice of the rows (AT_SLICE): a GPU launches one work-item per
// row (a slice of one), a CPU a few per core, each looping over its slice. point_cells_near: every
// class passed one_step_exact (the usual case); its loop has no inner loop and no branch, so that the
// compiler vectorizes it (PoCL does not vectorize the one-row-per-work-item form of it across
// work-items: its edge lookups are gathers).
#define AT_CELL_BLOCK 64
#define AT_POINT_CELLS(NAME, CELL)                                                                     \
  __kernel void NAME(__global const float* restrict table_arg, __global const AxisMap* restrict maps_arg, \
                     __global const float* restrict edges_arg, __global const int* restrict classes_arg, \
                     __global const RasterParams* restrict params, uint launch, uint b0, uint b1, int cls, \
                     float margin,                                                                    \
                     __global short* restrict cells_arg) {                                            \
    const RasterParams p = params[launch];                                                            \
    __global const float* table = table_arg;                                                          \
    __global const AxisMap* maps = maps_arg;                                                          \
    __global const float* edges = edges_arg;                                                          \
    __global const int* classes = classes_arg;                                                        \
    __global short* cells = cells_arg;                                                                \
    const AxisMap m = maps[classes[1 + cls]];                                                         \
    const int off = AT_CLASS_OFFSET(classes, cls);                                                    \
    const uint n = b1 - b0;                                                                           \
    AT_SLICE(0u, n, first, last);                                                                     \
    __global const float* restrict col = table + (ulong)m.column * p.nrows + b0;                      \
    __global short* restrict out = cells + (ulong)cls * n;                                            \
    if (margin >= 0.5f) {                                                                             \
      for (uint i = first; i < last; ++i) out[i] = (short)at_cell_stored(CELL(m, edges, col[i]), off); \
    } else {                                                                                          \
      /* The float estimate alone (no edge lookups: gathers), a block at a time in a loop with no  */ \
      /* branch; a block where some value lies within `margin` of a cell's end takes CELL for all. */ \
      const float lo = m.lo, hi = m.hi, scale = m.scale, top = 1.0f - margin;                         \
      const int ncells = m.ncells;                                                                    \
      for (uint b = first; b < last; b += AT_CELL_BLOCK) {                                           \
        const uint e = min(last, b + AT_CELL_BLOCK);                                                  \
        int unsure = 0;                                                                               \
        for (uint i = b; i < e; ++i) {                                                                \
          const float v = col[i];                                                                     \
          const int in = v >= lo && v <= hi;                                                          \
          const float t = ((in ? v : lo) - lo) * scale;                                               \
          const int c = (int)t;                                                                       \
          const float f = t - (float)c; /* exact */                                                   \
          out[i] = (short)(in ? at_cell_stored(c, off) : -1);                                         \
          unsure |= in & (f < margin | f > top | c >= ncells);                                        \
        }                                                                                             \
        if (unsure)                                                                                   \
          for (uint i = b; i < e; ++i) out[i] = (short)at_cell_stored(CELL(m, edges, col[i]), off);   \
      }                                                                                               \
    }                                                                                                 \
    if (p.cat_column >= 0) {                                                                          \
      __global const float* restrict cat = table + (ulong)p.cat_column * p.nrows + b0;                \
      for (uint i = first; i < last; ++i)                                                             \
        if (cat[i] != p.cat_code) out[i] = -1;                                                        \
    }                                                                                                 \
  }
AT_POINT_CELLS(point_cells, at_cell)
AT_POINT_CELLS(point_cells_near, at_cell_near)

// The stored cells of a panel (pixel = base + step * cell along each axis, nx, ny cells stored
// from the class's offset on) whose pixels lie inside a native w x h image, [lo, lo + span] on each
// axis, so that -1 and the cells outside fail one unsigned comparison; 0 when none.
inline int at_cells_inside(const int bx, const int sx, const int nx, const int by, const int sy, const int ny,
                           const int w, const int h, int* xlo, int* ylo, uint* xspan, uint* yspan) {
  *xlo = max(0, sx > 0 ? -bx : bx - w + 1);
  *ylo = max(0, sy > 0 ? -by : by - h + 1);
  const int xhi = min(nx - 1, sx > 0 ? w - 1 - bx : bx);
  const int yhi = min(ny - 1, sy > 0 ? h - 1 - by : by);
  if (xhi < *xlo || yhi < *ylo) return 0;
  *xspan = (uint)(xhi - *xlo);
  *yspan = (uint)(yhi - *ylo);
  return 1;
}

// Declares panel k's stored cells for the block's n rows (cx, cy: its x and y classes' cells; pixel =
// base + step * stored cell along each axis: bx, sx, by, sy, the class's offset in the base) and, in
// `inside`, whether any of its cells' pixels lie inside the native w x h image, [xlo, xlo + xspan] x
// [ylo, ylo + yspan] (at_cells_inside). Needs cells, maps, panels and classes in scope.
#define AT_PANEL_CELLS(k, n, w, h)                                                                   \
  const AxisMap at_mx_ = maps[panels[k].xmap], at_my_ = maps[panels[k].ymap];                        \
  const int at_cx_ = AT_CLASS_OF(classes, panels[k].xmap), at_cy_ = AT_CLASS_OF(classes, panels[k].ymap); \
  const int at_ox_ = AT_CLASS_OFFSET(classes, at_cx_), at_oy_ = AT_CLASS_OFFSET(classes, at_cy_);    \
  __global const short* cx = cells + (ulong)at_cx_ * (n);                                            \
  __global const short* cy = cells + (ulong)at_cy_ * (n);                                            \
  const int sx = at_cell_step(at_mx_), bx = at_cell_base(at_mx_) + sx * at_ox_;                      \
  const int sy = at_cell_step(at_my_), by = at_cell_base(at_my_) + sy * at_oy_;                      \
  int xlo = 0, ylo = 0;                                                                              \
  uint xspan = 0, yspan = 0;                                                                         \
  const int inside = at_cells_inside(bx, sx, at_mx_.ncells - at_ox_, by, sy, at_my_.ncells - at_oy_, (w), (h), \
                                     &xlo, &ylo, &xspan, &yspan)

__kernel void raster_cells(__global const short* cells_arg, __global const AxisMap* maps_arg,
                           __global const PanelDesc* panels_arg, __global const int* classes_arg,
                           __global const RasterParams* params, uint launch, uint b0, uint b1,
                           __global uint* images) {
  const RasterParams p = params[launch];
  __global const short* cells = cells_arg;
  __global const AxisMap* maps = maps_arg;
  __global const PanelDesc* panels = panels_arg;
  __global const int* classes = classes_arg;
  const Lattice lat = p.lat;
  __global uint* img = AT_IMAGE(images, lat.low_w * lat.low_h);
  // This work-item's share of the block's rows.
  const uint n = b1 - b0;
  AT_SLICE(0u, n, first, last);
  const int full = at_full_lattice(lat);
  for (int k = 0; k < p.nitems; ++k) {
    AT_PANEL_CELLS(k, n, lat.native_w, lat.native_h);
    if (!inside) continue;   // no pixel of the panel in the image, on any lattice
    if (full) {
      const int base = by * lat.low_w + bx, step_y = sy * lat.low_w;
#if AT_CELLS_BLOCK && !AT_OWNER_ATOMIC
      // A block's pixels in a loop with no branch, which the compiler vectorizes, then the adds; a
      // point outside the image goes to one of this image's spare slots past the last image
      // (bench_native, flights-3m SPLOM on PoCL: 14.2 against 20.0 ms at 1920x1080, 54.4 against
      // 52.6 at 3840x2160). The spare slots' offsets from this image take 32 bits: where the
      // images pass 2^31 words (8 GiB), the loop below.
      const ulong G = get_global_size(0), g = get_global_id(0), np = (ulong)lat.low_w * lat.low_h;
      if (G * (np + AT_SPARE_STRIDE) < 0x80000000ul) {
        const int spare = (int)((G - g) * np + AT_SPARE_STRIDE * g);
        for (uint i0 = first; i0 < last; i0 += AT_OWNED_BLOCK) {
          const uint e = min(last - i0, (uint)AT_OWNED_BLOCK);
          int at[AT_OWNED_BLOCK];
          for (uint j = 0; j < e; ++j) {
            const int a = cx[i0 + j], b = cy[i0 + j];
            at[j] = (uint)(a - xlo) <= xspan && (uint)(b - ylo) <= yspan ? base + b * step_y + sx * a : spare + (int)(j & (AT_SPARE_SLOTS - 1));
          }
          for (uint j = 0; j < e; ++j) img[at[j]] += AT_WEIGHT_ONE;
        }
        continue;   // the next panel
      }
#endif
      for (uint i = first; i < last; ++i) {
        const int a = cx[i], b = cy[i];
        if ((uint)(a - xlo) <= xspan && (uint)(b - ylo) <= yspan) AT_ADD(img, base + b * step_y + sx * a, AT_WEIGHT_ONE);
      }
    } else {
      const AtLatticeMag mag = at_lattice_mag(lat);
      for (uint i = first; i < last; ++i) {
        const int a = cx[i], b = cy[i];
        if (a < 0 || b < 0) continue;
        const int idx = at_lattice_index_mag(lat, mag, bx + sx * a, by + sy * b);
        if (idx >= 0) AT_ADD(img, idx, AT_WEIGHT_ONE);
      }
    }
  }
}

// raster_cells on a native lattice with image rows as owners (the CPU path of a native frame): the
// G work-items each take every row of the block, and work-item g adds only the points in the image
// rows y with y mod G = g, straight into the 64-bit accumulation U (zeroed before the frame's first
// launch; no private images to zero and sum, no 32-bit bound on the rows of a launch). y / G is
// mul_hi(y, divm), which the host checks for every row of the image. The adds are found a block
// at a time in a loop with no branch, which the compiler vectorizes; a point of another owner (or
// outside the image) is added to one of this work-item's spare slots past U's pixels instead, so
// that the adds take no branch either (a list of this work-item's adds, formed without a branch, was
// slower on PoCL). Integer sums: the same bits in any order. Each work-item reads every panel's cells:
// the host takes this path for one panel (a scatter), where it saves the images' clear and sum.
// raster_cells_counts: the same into 32-bit counts of points (1 each, not AT_WEIGHT_ONE), for a
// frame read back to the host (RasterPass::render_into), which widens them: half the words to clear,
// add into and read back (bench_native, flights-3m scatter at 1920x1080: the clear 0.46 -> 0.23 ms,
// the read-back 0.53 -> 0.31 ms).
#define AT_CELLS_OWNED(NAME, T, ONE, STRIDE)                                                                     \
  __kernel void NAME(__global const short* cells_arg, __global const AxisMap* maps_arg,                          \
                   __global const PanelDesc* panels_arg, __global const int* classes_arg,                        \
                   __global const RasterParams* params, uint launch, uint b0, uint b1, uint divm,                \
                   __global T* u_arg) {                                                                          \
    const RasterParams p = params[launch];                                                                       \
    __global const short* cells = cells_arg;                                                                     \
    __global const AxisMap* maps = maps_arg;                                                                     \
    __global const PanelDesc* panels = panels_arg;                                                               \
    __global const int* classes = classes_arg;                                                                   \
    __global T* u = u_arg;                                                                                       \
    const Lattice lat = p.lat;                                                                                   \
    const uint n = b1 - b0, G = (uint)get_global_size(0), g = (uint)get_global_id(0);                            \
    const int spare = lat.low_w * lat.low_h + (STRIDE) * (int)g;                                                 \
    for (int k = 0; k < p.nitems; ++k) {                                                                         \
      AT_PANEL_CELLS(k, n, lat.native_w, lat.native_h);                                                          \
      if (!inside) continue;                                                                                     \
      const int base = by * lat.low_w + bx, step_y = sy * lat.low_w;                                             \
      for (uint i0 = 0; i0 < n; i0 += AT_OWNED_BLOCK) {                                                          \
        const uint e = min(n - i0, (uint)AT_OWNED_BLOCK);                                                        \
        int at[AT_OWNED_BLOCK];                                                                                  \
        for (uint j = 0; j < e; ++j) {                                                                           \
          const int a = cx[i0 + j], b = cy[i0 + j];                                                              \
          const uint y = (uint)(by + sy * b);                                                                    \
          const int mine = (uint)(a - xlo) <= xspan && (uint)(b - ylo) <= yspan && y - mul_hi(y, divm) * G == g; \
          at[j] = mine ? base + b * step_y + sx * a : spare + (int)(j & (AT_SPARE_SLOTS - 1));                   \
        }                                                                                                        \
        for (uint j = 0; j < e; ++j) u[at[j]] += (ONE);                                                          \
      }                                                                                                          \
    }                                                                                                            \
  }
AT_CELLS_OWNED(raster_cells_owned, ulong, AT_WEIGHT_ONE, AT_SPARE_STRIDE / 2)
AT_CELLS_OWNED(raster_cells_counts, uint, 1, AT_SPARE_STRIDE)

// Colour-by counts of 1-pixel points in one pass over the rows (RasterPass::render_category_counts):
// every row of the block [b0, b1) that has a category adds 1 to its pixel's count of that category,
// counts[pixel * ncat + code] (uint32, categories innermost as Datashader's count_cat aggregate;
// row 0 = the top, or with bottom_up the bottom, as Datashader's y ascending), with global atomics (integer adds: any order gives the same counts). The
// cells come from point_cells (no category filter); a native lattice. Each work-item takes a slice
// of the block (a row each on a GPU).
__kernel void raster_cells_categories(__global const short* cells_arg, __global const AxisMap* maps_arg,
                                      __global const PanelDesc* panels_arg, __global const int* classes_arg,
                                      __global const RasterParams* params, uint launch, uint b0, uint b1,
                                      __global const float* table_arg, int cat_column, uint ncat, int bottom_up,
                                      __global uint* counts_arg) {
  const RasterParams p = params[launch];
  __global const short* cells = cells_arg;
  __global const AxisMap* maps = maps_arg;
  __global const PanelDesc* panels = panels_arg;
  __global const int* classes = classes_arg;
  __global uint* counts = counts_arg;
  __global const float* code = table_arg + (ulong)cat_column * p.nrows + b0;
  const Lattice lat = p.lat;
  const uint n = b1 - b0;
  AT_SLICE(0u, n, first, last);
  const float top = (float)ncat;
  for (int k = 0; k < p.nitems; ++k) {
    AT_PANEL_CELLS(k, n, lat.native_w, lat.native_h);
    if (!inside) continue;
    // Pixel (x, y) of cells (a, b): x = bx + sx * a, y = by + sy * b; bottom-up rows are native_h - 1 - y.
    const int base = (bottom_up ? lat.native_h - 1 - by : by) * lat.native_w + bx;
    const int step_y = (bottom_up ? -sy : sy) * lat.native_w;
    for (uint i = first; i < last; ++i) {
      const int a = cx[i], b = cy[i];
      const float c = code[i];
      // A code is a whole number in [0, ncat); NaN (no category) fails the comparisons.
      if ((uint)(a - xlo) <= xspan && (uint)(b - ylo) <= yspan && c >= 0.0f && c < top && c == floor(c))
        atomic_inc(&counts[(ulong)(base + b * step_y + sx * a) * ncat + (uint)c]);
    }
  }
}
