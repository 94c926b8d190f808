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

//
// The hit lists go one step further: since such a segment's hits depend only on (pair, dy, y0 mod
// stride_y) up to a shift of q rows, the frame lists their U indices once, and a segment only reads
// its list. They hold about 2 H (pairs) (axis gap) / stride_x entries, and are built when that fits.
struct LineWalkTable {
  int span = 0;                        // dy entries per pair (2 H - 1); 0: no table
  std::vector<AtLineWalk> walks;       // [pair][dy + H - 1]
  std::vector<AtLineEntry> entries;    // [pair][dy + H - 1][y0 mod stride_y]
  std::vector<AtHitHead> heads;        // [pair][dy + H - 1][y0 mod stride_y]; empty: no hit lists
  std::vector<at_int> hits;            // the lists, U indices for y0 = y0 mod stride_y
};

struct LineWalkOptions {
  int min_stride = 2;                  // walk entries where the minor stride is at least this (>= 2; 0: none)
  std::size_t max_hits = 0;            // hit lists when they hold at most this many entries (0: none)
  bool full_rate = false;              // hit lists for a full-rate (native) lattice too
  unsigned threads = 0;                // threads building it (0: up to 8 where there is work); the same table for any
};

// Empty (span 0) for a full-rate lattice unless full_rate asks for hit lists: the native walk is
// already one step per pixel.
LineWalkTable build_line_walks(const Scene& scene, const Lattice& lat, const LineWalkOptions& options);

}  // namespace amortile
