#pragma once
// Datashader's rules transcribed for the tests: references independent of the raster code.
#include <cstdlib>
#include <utility>
#include <vector>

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

}  // namespace amortile::test
