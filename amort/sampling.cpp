#include "amort/sampling.h"

#include "host/error.h"

namespace amortile {

Mode parse_mode(const std::string& name) {
  if (name == "isotropic") return Mode::Isotropic;
  if (name == "horizontal") return Mode::Horizontal;
  if (name == "vertical") return Mode::Vertical;
  throw InputError("--mode '" + name + "': use isotropic, horizontal or vertical");
}

const char* mode_name(Mode m) {
  switch (m) {
    case Mode::Isotropic: return "isotropic";
    case Mode::Horizontal: return "horizontal";
    case Mode::Vertical: return "vertical";
  }
  return "?";
}

LevelShape level_shape(int level, Mode mode) {
  if (level < 1) throw InputError("level " + std::to_string(level) + " is not a level; use 1 or more");
  switch (mode) {
    case Mode::Isotropic: return {level, level};
    case Mode::Horizontal: return {level, 1};
    case Mode::Vertical: return {1, level};
  }
  return {level, level};
}

std::vector<std::pair<int, int>> sampling_sequence(int ax, int ay) {
  int e = 0;
  while ((1 << e) < std::max(ax, ay)) ++e;
  const int n = 1 << e;
  static const int P[4][2] = {{0, 0}, {1, 1}, {0, 1}, {1, 0}};
  std::vector<std::pair<int, int>> out;
  for (long long t = 0; t < (long long)n * n; ++t) {
    int x = 0, y = 0;
    long long q4 = t;
    for (int d = 0; d < e; ++d) {
      int q = (int)(q4 % 4);
      q4 /= 4;
      x += P[q][0] << (e - 1 - d);
      y += P[q][1] << (e - 1 - d);
    }
    if (x < ax && y < ay) out.emplace_back(x, y);
  }
  return out;
}

Lattice frame_lattice(int width, int height, LevelShape shape, int phase_x, int phase_y) {
  Lattice l{};
  l.stride_x = shape.ax;
  l.stride_y = shape.ay;
  l.phase_x = phase_x;
  l.phase_y = phase_y;
  l.native_w = width;
  l.native_h = height;
  l.low_w = (width + shape.ax - 1) / shape.ax;
  l.low_h = (height + shape.ay - 1) / shape.ay;
  return l;
}

}  // namespace amortile
