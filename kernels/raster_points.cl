// Points stage: every row of every panel is a point; size 1 bins it into the pixel that holds it
// (Datashader's rule, via the exact cell edges), larger sizes draw an anti-aliased disc of that
// diameter in native pixels. Only this frame's lattice samples are evaluated (the footprint contract).
// Host prepends shared_types.h and accumulate.h.

// Axis classes (SPLOM): maps of one column with the same cells, which panels in one grid column or
// row share. classes[0] = nc (0: none, draw panel by panel), classes[1 .. nc] = a representative map
// per class, classes[1 + nc + m] = the class of map m.
#define AT_MAX_CLASSES 16
#define AT_MAX_PANELS 64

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
      cls_x[k] = classes[1 + nc + panels[k].xmap];
      cls_y[k] = classes[1 + nc + panels[k].ymap];
      bx[k] = mx.flip ? mx.pix0 + mx.ncells - 1 : mx.pix0;
      sx[k] = mx.flip ? -1 : 1;
      by[k] = my.flip ? my.pix0 + my.ncells - 1 : my.pix0;
      sy[k] = my.flip ? -1 : 1;
    }
    int cell[AT_MAX_CLASSES];
    // A native lattice needs no division per point (at_lattice_index's are most of a point's cost).
    const int full = lat.stride_x == 1 && lat.stride_y == 1 && lat.phase_x == 0 && lat.phase_y == 0;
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
      const int full = lat.stride_x == 1 && lat.stride_y == 1 && lat.phase_x == 0 && lat.phase_y == 0;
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
      const float reach = p.size * 0.5f + 1.0f;
      for (uint r = first; r < last; ++r) {
        if (p.cat_column >= 0 && cat[r] != p.cat_code) continue;
        float xv = xs[r], yv = ys[r];
        if (at_cell(mx, edges, xv) < 0 || at_cell(my, edges, yv) < 0) continue;
        float u = at_coord(mx, xv), v = at_coord(my, yv);
        int x0 = max((int)floor(u - reach), 0), x1 = min((int)floor(u + reach), lat.native_w - 1);
        int y0 = max((int)floor(v - reach), 0), y1 = min((int)floor(v + reach), lat.native_h - 1);
        for (int y = at_first_on_lattice(y0, lat.phase_y, lat.stride_y); y <= y1; y += lat.stride_y) {
          for (int x = at_first_on_lattice(x0, lat.phase_x, lat.stride_x); x <= x1; x += lat.stride_x) {
            uint w = at_disc_weight(u, v, p.size, x, y);
            if (w) AT_ADD(img, ((y - lat.phase_y) / lat.stride_y) * lat.low_w + (x - lat.phase_x) / lat.stride_x, w);
          }
        }
      }
    }
  }
}
