#pragma once
// CPU twins of the raster stages: plain C++ with the kernels' buffer layout and footprint functions
// (kernels/shared_types.h), but their own choice of candidate pixels: the cell by binary search
// over the edges, Bresenham as the textbook error loop, anti-aliasing over whole bounding boxes.
#include <cstdint>
#include <vector>

#include "host/table.h"
#include "kernels/shared_types.h"
#include "raster/layout.h"

namespace amortile {

std::vector<std::uint64_t> raster_cpu(const Table& table, const Scene& scene, const Lattice& lat,
                                      int cat_column = -1, float cat_code = 0.0f);

// The textbook Bresenham loop with Datashader's tie rule (glyphs/line.py _bresenham: a tie steps the
// minor axis when the major step is positive), in image coordinates: Datashader's y axis points up
// (its row 0 is the bottom), so its positive y step is our negative one. Calls emit(x, y) for every
// pixel from (x0, y0) to (x1, y1), the first one only when include_first.
template <class Emit>
void bresenham_loop(int x0, int y0, int x1, int y1, bool include_first, Emit emit) {
  int dx = x1 - x0, dy = y1 - y0;
  int ix = (dx > 0) - (dx < 0), iy = (dy > 0) - (dy < 0);
  dx = dx < 0 ? -dx : dx;
  dy = dy < 0 ? -dy : dy;
  if (include_first) emit(x0, y0);
  if (dx >= dy) {
    int error = 2 * dy - dx;
    while (x0 != x1) {
      if (error >= 0 && (error != 0 || ix > 0)) { error -= 2 * dx; y0 += iy; }
      error += 2 * dy;
      x0 += ix;
      emit(x0, y0);
    }
  } else {
    int error = 2 * dx - dy;
    while (y0 != y1) {
      if (error >= 0 && (error != 0 || iy < 0)) { error -= 2 * dy; x0 += ix; }
      error += 2 * dx;
      y0 += iy;
      emit(x0, y0);
    }
  }
}

}  // namespace amortile
