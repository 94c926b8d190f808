#include "amort/camera_path.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "host/error.h"
#include "host/parse.h"

namespace amortile {

std::vector<CameraStep> parse_camera_path(const std::string& text, const std::string& source, int width, int height) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {   // parse errors, and numbers beyond a double
    throw InputError("camera path '" + source + "' is not valid JSON: " + e.what());
  }
  if (!doc.is_array())
    throw InputError("camera path '" + source + "' must be a list of steps like [{\"frames\": 16, \"pan_px\": [4, 0]}]");
  std::vector<CameraStep> steps;
  long total = 0;
  double log_zoom = 0;   // the camera's zoom after the steps so far, as a natural log
  for (std::size_t i = 0; i < doc.size(); ++i) {
    const auto& s = doc[i];
    const std::string where = "camera path '" + source + "', step " + std::to_string(i);
    if (!s.is_object()) throw InputError(where + " is not an object");
    for (auto it = s.begin(); it != s.end(); ++it)
      if (it.key() != "frames" && it.key() != "pan_px" && it.key() != "zoom" && it.key() != "about_px" &&
          it.key() != "refresh")
        throw InputError(where + ": unknown field \"" + it.key() + "\"" +
                         did_you_mean(it.key(), {"frames", "pan_px", "zoom", "about_px", "refresh"}) +
                         "; use frames, pan_px, zoom, about_px, refresh");
    CameraStep c;
    c.about_x = width / 2.0;
    c.about_y = height / 2.0;
    if (!s.contains("frames") || !s["frames"].is_number_integer() || s["frames"].get<long long>() < 0)
      throw InputError(where + ": \"frames\" must be a whole number >= 0");
    c.frames = (long)std::min<long long>(s["frames"].get<long long>(), kMaxFrames + 1);
    auto pair = [&](const char* key, double& a, double& b, double limit) {
      if (!s.contains(key)) return;
      const auto& v = s[key];
      if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number())
        throw InputError(where + ": \"" + key + "\" must be [x, y] numbers");
      a = v[0].get<double>();
      b = v[1].get<double>();
      if (!std::isfinite(a) || !std::isfinite(b) || std::abs(a) > limit || std::abs(b) > limit)
        throw InputError(where + ": \"" + key + "\" must be finite and within +-" + std::to_string((long)limit));
    };
    pair("pan_px", c.pan_x, c.pan_y, 1e5);
    pair("about_px", c.about_x, c.about_y, 1e6);
    if (s.contains("zoom")) {
      if (!s["zoom"].is_number()) throw InputError(where + ": \"zoom\" must be a number");
      c.zoom = s["zoom"].get<double>();
      if (!std::isfinite(c.zoom) || c.zoom < 0.1 || c.zoom > 10)
        throw InputError(where + ": \"zoom\" " + s["zoom"].dump() + " must be a factor per frame in 0.1..10");
    }
    if (s.contains("refresh")) {
      if (!s["refresh"].is_boolean()) throw InputError(where + ": \"refresh\" must be true or false");
      c.refresh = s["refresh"].get<bool>();
    }
    total += c.frames;
    if (total > kMaxFrames)
      throw InputError("camera path '" + source + "' has more than " + std::to_string(kMaxFrames) + " frames");
    // The zoom compounds frame by frame: bound it where the layout's coordinates stay meaningful.
    log_zoom += (double)c.frames * std::log(c.zoom);
    if (std::abs(log_zoom) > std::log(kMaxTotalZoom))
      throw InputError(where + ": by its last frame (frame " + std::to_string(total - 1) + ") the camera has zoomed " +
                       (log_zoom > 0 ? "in" : "out") + " beyond " + std::to_string((long)kMaxTotalZoom) +
                       "x; use fewer frames or a zoom nearer 1");
    steps.push_back(c);
  }
  return steps;
}

std::vector<CameraStep> load_camera_path(const std::string& path, int width, int height) {
  std::ifstream f(path);
  if (!f) throw InputError("cannot open camera path '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_camera_path(ss.str(), path, width, height);
}

std::vector<Camera> camera_frames(const std::vector<CameraStep>& steps) {
  std::vector<Camera> out;
  Camera c;
  for (const auto& s : steps)
    for (long f = 0; f < s.frames; ++f) {
      c.pan(s.pan_x, s.pan_y);
      if (s.zoom != 1.0) c.zoom_about(s.zoom, s.about_x, s.about_y);
      out.push_back(c);
    }
  return out;
}

std::vector<bool> refresh_frames(const std::vector<CameraStep>& steps) {
  std::vector<bool> out;
  for (const auto& s : steps)
    for (long f = 0; f < s.frames; ++f) out.push_back(s.refresh && f == 0);
  return out;
}

}  // namespace amortile
