// Points stage: every row of every panel is a point; size 1 bins it into the pixel that holds it
// (Datashader's rule, via the exact cell edges), larger sizes draw an anti-aliased disc of that
// diameter in native pixels. Only this frame's lattice samples are evaluated (the footprint contract).
// Host prepends shared_types.h and accumulate.h.

__kernel void raster_points(__global const float* table_arg, __global const AxisMap* maps_arg,
                            __global const float* edges_arg, __global const PanelDesc* panels_arg,
                            __global const RasterParams* params, uint launch,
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
  for (int k = 0; k < p.nitems; ++k) {
    const AxisMap mx = maps[panels[k].xmap];
    const AxisMap my = maps[panels[k].ymap];
    __global const float* xs = table + (ulong)mx.column * p.nrows;
    __global const float* ys = table + (ulong)my.column * p.nrows;
    if (p.size == 1.0f) {
      for (uint r = first; r < last; ++r) {
        if (p.cat_column >= 0 && cat[r] != p.cat_code) continue;
        int cx = at_cell(mx, edges, xs[r]);
        if (cx < 0) continue;
        int cy = at_cell(my, edges, ys[r]);
        if (cy < 0) continue;
        int i = at_lattice_index(lat, at_cell_pixel(mx, cx), at_cell_pixel(my, cy));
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
