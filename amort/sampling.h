#pragma once
// Sampling patterns and the frame plan (paper §3.1). Image-space convention: a phase (i, j) names the
// native pixels (a.x·s + i, a.y·t + j) with x to the right and j counted DOWN from the top image row.
// The paper's sequence counts y upward from the bottom row (OpenGL); Amortile uses the same (x, y)
// pairs read downward, i.e. the paper's pattern mirrored vertically. Any order that visits each phase
// once per cycle converges identically; this one keeps the paper's spread of consecutive samples.
#include <string>
#include <utility>
#include <vector>

#include "kernels/shared_types.h"

namespace amortile {

enum class Mode { Isotropic, Horizontal, Vertical };
Mode parse_mode(const std::string& name);   // throws InputError
const char* mode_name(Mode m);

struct LevelShape {
  int ax = 1, ay = 1;
};
LevelShape level_shape(int level, Mode mode);   // isotropic a x a, horizontal a x 1, vertical 1 x a

// The recursive quadrant sequence on the next power of two, cut to ax x ay, order kept.
std::vector<std::pair<int, int>> sampling_sequence(int ax, int ay);

// The lattice of one frame: lowW = ceil(W / ax), lowH = ceil(H / ay), the given phase.
Lattice frame_lattice(int width, int height, LevelShape shape, int phase_x, int phase_y);

}  // namespace amortile
