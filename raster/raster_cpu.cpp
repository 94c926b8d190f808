#include "raster/raster_cpu.h"

#include <algorithm>
#include <cmath>

namespace amortile {

namespace {

// The cell by binary search: win0 and the number of the window's interior edges at or below v;
// outside the window (AxisMap::win0, win1) the float estimate, kept outside it.
int cell_by_search(const AxisMap& m, const std::vector<float>& edges, float v) {
  if (!(v >= m.lo && v <= m.hi)) return -1;
  const float* e = edges.data() + m.edge_offset;   // e[k]: the edge of cell win0 + k
  const int n = m.win1 - m.win0;
  if (m.win0 > 0 && v < e[0]) return std::min(at_cell_estimate(m, v), m.win0 - 1);
  if (m.win1 < m.ncells && v >= e[n]) return std::max(at_cell_estimate(m, v), m.win1);
  return m.win0 + (int)(std::upper_bound(e + 1, e + n, v) - (e + 1));
}

struct Sink {
  const Lattice& lat;
  std::vector<std::uint64_t>& u;
  void add(int x, int y, std::uint32_t w) {
    int i = at_lattice_index(lat, x, y);
    if (i >= 0 && w) u[i] += w;
  }
};

const float* column_of(const Table& t, int c) { return t.columns[c].data(); }

}  // namespace

std::vector<std::uint64_t> raster_cpu(const Table& base, const Scene& scene, const Lattice& lat,
                                      int cat_column, float cat_code) {
  const Table& table = scene.view_table ? *scene.view_table : base;
  std::vector<std::uint64_t> u((std::size_t)lat.low_w * lat.low_h, 0);
  Sink sink{lat, u};
  const float* cat = cat_column >= 0 ? column_of(table, cat_column) : nullptr;
  auto keep = [&](std::size_t r) { return !cat || cat[r] == cat_code; };
  if (scene.primitive == Scene::Primitive::Points) {
    for (const PanelDesc& pd : scene.panels) {
      const AxisMap& mx = scene.maps[pd.xmap];
      const AxisMap& my = scene.maps[pd.ymap];
      const float* xs = column_of(table, mx.column);
      const float* ys = column_of(table, my.column);
      for (std::size_t r = 0; r < table.rows; ++r) {
        if (!keep(r)) continue;
        int cx = cell_by_search(mx, scene.edges, xs[r]);
        int cy = cell_by_search(my, scene.edges, ys[r]);
        if (cx < 0 || cy < 0) continue;
        if (scene.size == 1.0f) {
          sink.add(at_cell_pixel(mx, cx), at_cell_pixel(my, cy), AT_WEIGHT_ONE);
          continue;
        }
        // Relative to the anchor (at_coord), as the kernels evaluate it; x, y image pixels.
        const int ax = scene.anchor_x, ay = scene.anchor_y;
        float u0 = at_coord(mx, xs[r], ax), v0 = at_coord(my, ys[r], ay);
        int reach = (int)std::ceil(scene.size * 0.5f) + 2;
        for (int y = (int)std::floor(v0) + ay - reach; y <= (int)std::floor(v0) + ay + reach; ++y)
          for (int x = (int)std::floor(u0) + ax - reach; x <= (int)std::floor(u0) + ax + reach; ++x)
            sink.add(x, y, at_disc_weight(u0, v0, scene.size, x - ax, y - ay));
      }
    }
    return u;
  }
  const std::vector<float>& edges = scene.edges;
  for (std::size_t k = 0; k + 1 < scene.axes.size(); ++k) {
    const PcpAxis& a0 = scene.axes[k];
    const PcpAxis& a1 = scene.axes[k + 1];
    const float* c0 = column_of(table, a0.y.column);
    const float* c1 = column_of(table, a1.y.column);
    for (std::size_t r = 0; r < table.rows; ++r) {
      if (!keep(r)) continue;
      int e0 = cell_by_search(a0.y, edges, c0[r]);
      int e1 = cell_by_search(a1.y, edges, c1[r]);
      if (e0 < 0 || e1 < 0) continue;
      bool skip = k > 0 && cell_by_search(scene.axes[k - 1].y, edges, column_of(table, scene.axes[k - 1].y.column)[r]) >= 0;
      if (scene.size == 0.0f) {
        bresenham_loop(a0.x_pix, at_cell_pixel(a0.y, e0), a1.x_pix, at_cell_pixel(a1.y, e1), !skip,
                       [&](int x, int y) { sink.add(x, y, AT_WEIGHT_ONE); });
      } else {
        const int ax = scene.anchor_x, ay = scene.anchor_y;
        float ua = a0.x_u, va = at_coord(a0.y, c0[r], ay), ub = a1.x_u, vb = at_coord(a1.y, c1[r], ay);
        int has_next = 0;
        float nx = 0, ny = 0;
        if (k + 2 < scene.axes.size()) {
          const AxisMap& yn = scene.axes[k + 2].y;
          float vn = column_of(table, yn.column)[r];
          if (cell_by_search(yn, edges, vn) >= 0) {
            has_next = 1;
            nx = scene.axes[k + 2].x_u;
            ny = at_coord(yn, vn, ay);
          }
        }
        float reach = 0.5f * (std::max(scene.size, 1.0f) + 1.0f) + 2.0f;
        int xlo = (int)std::floor(std::min(ua, ub) - reach) + ax, xhi = (int)std::ceil(std::max(ua, ub) + reach) + ax;
        int ylo = (int)std::floor(std::min(va, vb) - reach) + ay, yhi = (int)std::ceil(std::max(va, vb) + reach) + ay;
        xlo = std::max(xlo, 0); ylo = std::max(ylo, 0);
        xhi = std::min(xhi, lat.native_w - 1); yhi = std::min(yhi, lat.native_h - 1);
        const AtSegment seg = at_segment_make(ua, va, ub, vb, scene.size, skip, has_next, nx, ny);
        for (int y = ylo; y <= yhi; ++y)
          for (int x = xlo; x <= xhi; ++x)
            if (at_lattice_index(lat, x, y) >= 0) sink.add(x, y, at_segment_weight(seg, x - ax, y - ay));
      }
    }
  }
  return u;
}

}  // namespace amortile
