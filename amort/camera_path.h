#pragma once
// Camera paths: a JSON list of steps, each {"frames": N, "pan_px": [dx, dy], "zoom": f,
// "about_px": [x, y]} -- pan in native pixels per frame, zoom factor per frame about a native pixel
// position (default the image centre); pan and zoom optional. "refresh": true drops the amortizer's
// history before the step's first frame (an announced scene change: that frame is a first frame).
#include <string>
#include <vector>

#include "raster/layout.h"

namespace amortile {

struct CameraStep {
  long frames = 0;
  double pan_x = 0, pan_y = 0;
  double zoom = 1;
  double about_x = 0, about_y = 0;
  bool refresh = false;
};

constexpr long kMaxFrames = 100000;
constexpr double kMaxTotalZoom = 1e6;   // the camera's zoom stays within [1e-6, 1e6]

// Throws InputError naming `source`, the step and the field.
std::vector<CameraStep> parse_camera_path(const std::string& json_text, const std::string& source, int width,
                                          int height);
std::vector<CameraStep> load_camera_path(const std::string& path, int width, int height);

// The camera of every frame: frame f applies its step's pan, then its zoom, to frame f - 1's camera.
std::vector<Camera> camera_frames(const std::vector<CameraStep>& steps);
// Per frame, whether the history is dropped before it (the first frame of a "refresh" step).
std::vector<bool> refresh_frames(const std::vector<CameraStep>& steps);

}  // namespace amortile
