#pragma once
// The walk table of a lattice frame of width-0 PCP lines. An unclipped segment's hits on the frame's
// lattice depend only on its axis pair, dy = y1 - y0 and y0 mod stride_y (the axes stand at fixed
// columns): the table holds, per (pair, dy), the hit-to-hit steps of the three-distance return map
// (at_return_map in kernels/shared_types.h) and, per (pair, dy, y0 mod stride_y), the first hit. A
// frame's kernel then spends no division and no search per segment: it jumps from hit to hit.
#include <vector>

#include "kernels/shared_types.h"
#include "raster/layout.h"

namespace amortile {

struct LineWalkTable {
  int span = 0;                        // dy entries per pair (2 H - 1); 0: no table
  std::vector<AtLineWalk> walks;       // [pair][dy + H - 1]
  std::vector<AtLineEntry> entries;    // [pair][dy + H - 1][y0 mod stride_y]
};

// Entries only where the minor stride is at least min_stride (>= 2; 0: none). Empty (span 0) for a
// full-rate lattice, where the native walk is already one step per pixel.
LineWalkTable build_line_walks(const Scene& scene, const Lattice& lat, int min_stride = 2);

}  // namespace amortile
