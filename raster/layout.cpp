#include "raster/layout.h"

#include <cmath>
#include <limits>

#include "host/error.h"

namespace amortile {

PlotKind parse_plot(const std::string& name) {
  if (name == "scatter") return PlotKind::Scatter;
  if (name == "splom") return PlotKind::Splom;
  if (name == "pcp") return PlotKind::Pcp;
  throw InputError("--plot '" + name + "' is not a plot type; use scatter, splom or pcp");
}

int default_margin(PlotKind kind) { return kind == PlotKind::Scatter ? 0 : 8; }

std::pair<double, double> data_range(const Column& column) {
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float v : column.values) {
    if (std::isnan(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (!(lo <= hi)) return {0.0, 1.0};
  if (!std::isfinite(lo) || !std::isfinite(hi))
    throw InputError("column '" + column.name + "' holds infinite values; give an explicit range");
  if (lo == hi) return {double(lo) - 1.0, double(hi) + 1.0};
  return {lo, hi};
}

// The predicate of the Datashader rule, exact in long double for float v: is v at or past edge c,
// i.e. (v - lo) * n >= c * (hi - lo)?
static bool at_or_past(float v, long double lo, long double hi, int n, int c) {
  return ((long double)v - lo) * n >= (long double)c * (hi - lo);
}

AxisMap make_axis(double lo, double hi, int pix0, int ncells, bool flip, int column, std::vector<float>& edges) {
  if (!(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi))
    throw InputError("range " + std::to_string(lo) + "," + std::to_string(hi) +
                     " is empty or not finite; give MIN,MAX with MIN < MAX");
  if (ncells <= 0) throw InputError("internal: an axis with no cells");
  AxisMap m{};
  // The float bounds that keep exactly the floats inside [lo, hi].
  float flo = (float)lo, fhi = (float)hi;
  if ((double)flo < lo) flo = std::nextafter(flo, std::numeric_limits<float>::infinity());
  if ((double)fhi > hi) fhi = std::nextafter(fhi, -std::numeric_limits<float>::infinity());
  m.lo = flo;
  m.hi = fhi;
  m.scale = (float)(ncells / (hi - lo));
  m.pix0 = pix0;
  m.ncells = ncells;
  m.flip = flip ? 1 : 0;
  m.edge_offset = (at_uint)edges.size();
  m.column = column;
  const long double L = lo, H = hi;
  edges.push_back(flo);
  for (int c = 1; c < ncells; ++c) {
    float e = (float)(lo + (hi - lo) * c / ncells);
    const float down = -std::numeric_limits<float>::infinity(), up = -down;
    while (!at_or_past(e, L, H, ncells, c)) e = std::nextafter(e, up);
    while (at_or_past(std::nextafter(e, down), L, H, ncells, c)) e = std::nextafter(e, down);
    edges.push_back(e);
  }
  edges.push_back(fhi);
  return m;
}

static std::vector<int> resolve_columns(const Table& table, const std::vector<std::string>& names) {
  std::vector<int> out;
  for (auto& n : names) out.push_back((int)table.column_index(n));
  return out;
}

Scene build_scene(const Table& table, const PlotSpec& spec) {
  if (spec.width <= 0 || spec.height <= 0)
    throw InputError("--size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                     " is not a size; give WIDTHxHEIGHT with both at least 1");
  const int margin = spec.margin < 0 ? default_margin(spec.kind) : spec.margin;
  Scene s;
  s.width = spec.width;
  s.height = spec.height;
  std::vector<int> cols = resolve_columns(table, spec.columns);
  auto too_small = [&](const std::string& what) {
    return InputError("--size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      " leaves no room for " + what + " with --margin " + std::to_string(margin) +
                      "; use a larger --size or a smaller --margin");
  };
  if (spec.kind == PlotKind::Scatter || spec.kind == PlotKind::Splom) {
    s.primitive = Scene::Primitive::Points;
    s.size = spec.point_size;
    if (spec.kind == PlotKind::Scatter) {
      if (cols.size() != 2) throw InputError("--plot scatter needs --x COL and --y COL");
      auto xr = spec.x_range ? *spec.x_range : data_range(table.columns[cols[0]]);
      auto yr = spec.y_range ? *spec.y_range : data_range(table.columns[cols[1]]);
      int w = spec.width - 2 * margin, h = spec.height - 2 * margin;
      if (w <= 0 || h <= 0) throw too_small("the plot");
      s.maps.push_back(make_axis(xr.first, xr.second, margin, w, false, cols[0], s.edges));
      s.maps.push_back(make_axis(yr.first, yr.second, margin, h, true, cols[1], s.edges));
      s.panels.push_back({0, 1});
    } else {
      const int d = (int)cols.size();
      if (d < 2) throw InputError("--plot splom needs at least two --columns");
      std::vector<std::pair<double, double>> ranges;
      for (int c : cols) ranges.push_back(data_range(table.columns[c]));
      const int g = d - 1;   // grid of g x g cells; pair (i, j), i < j, at grid column i, row j - 1
      const int cw = spec.width / g, ch = spec.height / g;
      const int pw = cw - 2 * margin, ph = ch - 2 * margin;
      if (pw <= 0 || ph <= 0) throw too_small(std::to_string(g) + "x" + std::to_string(g) + " panels");
      for (int i = 0; i < d; ++i)
        for (int j = i + 1; j < d; ++j) {
          int xm = (int)s.maps.size();
          s.maps.push_back(make_axis(ranges[i].first, ranges[i].second, i * cw + margin, pw, false, cols[i], s.edges));
          s.maps.push_back(make_axis(ranges[j].first, ranges[j].second, (j - 1) * ch + margin, ph, true, cols[j], s.edges));
          s.panels.push_back({xm, xm + 1});
        }
    }
  } else {
    s.primitive = Scene::Primitive::Lines;
    s.size = spec.line_width;
    const int d = (int)cols.size();
    if (d < 2) throw InputError("--plot pcp needs at least two --columns");
    const int w = spec.width - 2 * margin, h = spec.height - 2 * margin;
    if (w <= 0 || h <= 0) throw too_small("the axes");
    for (int k = 0; k < d; ++k) {
      auto r = data_range(table.columns[cols[k]]);
      PcpAxis a{};
      a.y = make_axis(r.first, r.second, margin, h, true, cols[k], s.edges);
      // Axis k stands at x = k on the x-range [0, d - 1], both ends inclusive (Datashader's rule).
      int x = (int)((long long)k * w / (d - 1));
      if (x > w - 1) x = w - 1;
      a.x_pix = margin + x;
      a.x_u = (float)a.x_pix + 0.5f;
      s.axes.push_back(a);
    }
  }
  return s;
}

}  // namespace amortile
