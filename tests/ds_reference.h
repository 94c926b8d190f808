#pragma once
// Datashader's rules transcribed for the tests: references independent of the raster code.
#include <cstdint>
#include <cstdlib>
#include <random>
#include <utility>
#include <vector>

#include "host/table.h"
#include "kernels/shared_types.h"

namespace amortile::test {

// Datashader's _bresenham (datashader 0.19 glyphs/line.py) in its own frame, where y points up (row
// 0 is the bottom): the pixels of a segment from (x0, y0) to (x1, y1), in order from the start. The
// reference for the tie rule, independent of the twin's image-frame loop and the kernels' closed form.
inline std::vector<std::pair<int, int>> ds_bresenham_up(int x0, int y0, int x1, int y1) {
  std::vector<std::pair<int, int>> out{{x0, y0}};
  int dx = x1 - x0, ix = (dx > 0) - (dx < 0);
  dx = std::abs(dx) * 2;
  int dy = y1 - y0, iy = (dy > 0) - (dy < 0);
  dy = std::abs(dy) * 2;
  if (dx >= dy) {
    int error = 2 * dy - dx;
    while (x0 != x1) {
      if (error >= 0 && (error || ix > 0)) { error -= 2 * dx; y0 += iy; }
      error += 2 * dy;
      x0 += ix;
      out.push_back({x0, y0});
    }
  } else {
    int error = 2 * dx - dy;
    while (y0 != y1) {
      if (error >= 0 && (error || iy > 0)) { error -= 2 * dy; x0 += ix; }
      error += 2 * dx;
      y0 += iy;
      out.push_back({x0, y0});
    }
  }
  return out;
}

// Datashader's point cell (core.py compute_scale_and_translate, glyphs/points.py) on a double:
// s = n / (hi - lo), t = -lo * s, int(v * s + t), n -> n - 1; -1 outside [lo, hi] or NaN.
inline long long ds_cell(double v, double lo, double hi, long long n) {
  if (!(v >= lo && v <= hi)) return -1;
  const double s = (double)n / (hi - lo), t = -lo * s;
  const long long xx = (long long)(v * s + t);
  return xx >= n ? n - 1 : xx;
}

// Unix times with fractions of a second over one day from 1.7e9 s, a third of them in a cluster of
// 20 ms around noon (float32 offsets from the column's origin step by 1/256 s there).
inline std::vector<double> fractional_times(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> day(0, 86400);
  std::normal_distribution<double> near(43200, 0.02);
  std::vector<double> t(n);
  for (std::size_t r = 0; r < n; ++r) t[r] = 1700000000.0 + (r % 3 ? day(rng) : near(rng));
  return t;
}

// A table of columns t and t2 (fractional_times) and y (uniform in [0, 1)), from doubles.
inline Table fractional_times_table(std::size_t n, std::vector<std::vector<double>>* values = nullptr) {
  std::vector<std::vector<double>> v = {fractional_times(n, 7), std::vector<double>(n), fractional_times(n, 8)};
  std::mt19937_64 rng(9);
  for (double& y : v[1]) y = std::uniform_real_distribution<double>(0, 1)(rng);
  Table table;
  table.rows = n;
  table.source = "times";
  const char* names[] = {"t", "y", "t2"};
  table.columns.resize(3);
  for (int c = 0; c < 3; ++c) {
    table.columns[c].name = names[c];
    set_values(table.columns[c], v[c]);
  }
  if (values) *values = std::move(v);
  return table;
}

// The scatter of x against y by Datashader's rule on the doubles, for an x axis of nx cells starting
// at pixel px (and ny from py, flipped) in a W x H image, AT_WEIGHT_ONE per point.
inline std::vector<std::uint64_t> ds_scatter(const std::vector<double>& x, const std::vector<double>& y,
                                             double x0, double x1, long long nx, long long px, double y0, double y1,
                                             long long ny, long long py, int W, int H) {
  std::vector<std::uint64_t> h((std::size_t)W * H, 0);
  for (std::size_t r = 0; r < x.size(); ++r) {
    const long long cx = ds_cell(x[r], x0, x1, nx), cy = ds_cell(y[r], y0, y1, ny);
    if (cx < 0 || cy < 0) continue;
    const long long X = px + cx, Y = py + ny - 1 - cy;
    if (X >= 0 && X < W && Y >= 0 && Y < H) h[(std::size_t)(Y * W + X)] += AT_WEIGHT_ONE;
  }
  return h;
}

}  // namespace amortile::test
