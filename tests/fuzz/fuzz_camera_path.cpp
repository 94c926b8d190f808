// libFuzzer harness for camera paths: JSON text in; an InputError or cameras that build finite
// scenes out (SceneBuilder refuses a camera that went too far with an InputError too).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "amort/camera_path.h"
#include "host/error.h"
#include "raster/layout.h"

using namespace amortile;

namespace {
void require(bool ok) {
  if (!ok) std::abort();
}

const Table& tiny() {
  static Table t = [] {
    Table t;
    t.rows = 3;
    t.columns = {Column{"x", {0, 1, 2}, {}}, Column{"y", {2, 0, 1}, {}}};
    return t;
  }();
  return t;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<CameraStep> steps;
  try {
    steps = parse_camera_path(text, "path.json", 64, 48);
  } catch (const InputError&) {
    return 0;
  }
  long total = 0;
  for (const CameraStep& s : steps) {
    require(s.frames >= 0 && std::isfinite(s.zoom) && s.zoom > 0 && std::isfinite(s.pan_x) && std::isfinite(s.pan_y));
    total += s.frames;
  }
  require(total <= kMaxFrames);
  std::vector<Camera> cams = camera_frames(steps);
  require((long)cams.size() == total);
  PlotSpec spec;
  spec.columns = {"x", "y"};
  spec.width = 64;
  spec.height = 48;
  SceneBuilder scenes(tiny(), spec);
  // Every 97th camera and the last (building 100,000 scenes per input would slow the fuzzer).
  std::vector<std::size_t> picks;
  for (std::size_t i = 0; i < cams.size(); i += 97) picks.push_back(i);
  if (!cams.empty()) picks.push_back(cams.size() - 1);
  for (std::size_t i : picks) {
    require(std::isfinite(cams[i].zoom) && std::isfinite(cams[i].off_x) && std::isfinite(cams[i].off_y));
    try {
      Scene s = scenes.build(cams[i]);
      require(s.width == 64 && s.height == 48);
    } catch (const InputError&) {
    }
  }
  return 0;
}
