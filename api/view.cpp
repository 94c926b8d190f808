#include "api/view.h"

#include <chrono>
#include <cmath>
#include <iostream>

#include "host/error.h"
#include "raster/shade.h"

namespace amortile {

View::View(Session& session, const RenderJob& job, std::shared_ptr<Table> table, int width, int height)
    : session_(session), job_(job), table_(std::move(table)) {
  ProgressLine quiet{false, std::cerr, {}};
  const std::string key = job.data + (job.load.bad_rows == BadRows::Skip ? "#skip" : "#error");
  device_table_ = &session_.device_table(job_, key, *table_, quiet);
  pass_ = &session_.pass(job_);
  fixed_level_ = level_ = job_.level > 0 ? job_.level : 1;
  mode_ = job_.mode;
  if (job_.auto_level) {
    controller_ = make_controller(job_.controller, job_.control);
    level_ = controller_->level();
  }
  resize(width, height);
}

void View::relayout() {
  PlotSpec spec = job_.spec;
  spec.width = width_;
  spec.height = height_;
  auto scenes = std::make_unique<SceneBuilder>(*table_, spec);   // throws before anything changes
  amortizer_.reset();
  scenes_ = std::move(scenes);
  amortizer_ = std::make_unique<Amortizer>(session_.rt(), *pass_, *device_table_, *scenes_, job_.anchor);
  still_frames_ = 0;
  have_frame_ = false;
}

void View::resize(int width, int height) {
  if (width == width_ && height == height_ && scenes_) return;
  const int old_w = width_, old_h = height_;
  width_ = width;
  height_ = height;
  try {
    relayout();
  } catch (...) {
    width_ = old_w;
    height_ = old_h;
    throw;
  }
}

void View::pan(double dx, double dy) {
  Camera c = camera_;
  c.pan(dx, dy);
  set_camera(c);
}

void View::zoom_about(double factor, double px, double py) {
  Camera c = camera_;
  c.zoom_about(factor, px, py);
  set_camera(c);
}

void View::set_camera(const Camera& camera) {
  // The same bound as camera paths (amort/camera_path.h); a camera that pans too far throws in build.
  if (!(camera.zoom >= 1e-6 && camera.zoom <= 1e6))
    throw InputError("the zoom would reach " + std::to_string(camera.zoom) + "; it stays within 1e-6..1e6");
  scenes_->build(camera);   // the view stays unchanged when this throws
  camera_ = camera;
}

void View::set_level(int level, Mode mode, double target_fps) {
  if (level == 0) {
    ControllerParams p = job_.control;
    p.target_ms = 1000.0 / target_fps;
    p.mode = mode;
    p.start_level = level_;
    controller_ = make_controller(job_.controller, p);
  } else {
    controller_.reset();
    fixed_level_ = level;
  }
  if (!controller_) level_ = fixed_level_;
  if (mode != mode_ || (!controller_ && level_ != last_.info.level)) still_frames_ = 0;
  mode_ = mode;
}

void View::set_shading(How how, const std::string& cmap) {
  colormap(cmap);   // throws on an unknown name
  if (how == job_.shade.how && cmap == job_.shade.cmap) return;
  job_.shade.how = how;
  job_.shade.cmap = cmap;
  reshade_ = have_frame_;
}

long View::cycle() const {
  const LevelShape s = level_shape(level_, mode_);
  return (long)s.ax * s.ay;
}

bool View::needs_frame() const {
  if (!have_frame_ || reshade_) return true;
  return !(camera_ == last_camera_) || still_frames_ < cycle();
}

ViewFrame View::render() {
  using Clock = std::chrono::steady_clock;
  const bool moved = !have_frame_ || !(camera_ == last_camera_);
  if (!moved && reshade_ && still_frames_ >= cycle()) {
    // Only the shading changed on a converged view: shade the same accumulation again.
    const auto t0 = Clock::now();
    last_.image = shade(coverage_, width_, height_, job_.shade);
    last_.shade_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    reshade_ = false;
    return last_;
  }
  if (moved) still_frames_ = 0;
  // While the camera rests the level holds, so that the view converges at it.
  const int level = level_;
  ViewFrame f;
  f.info = amortizer_->render(camera_, level, mode_);
  if (controller_ && moved) level_ = controller_->feed(f.info.total_ms);
  if (level_ != level) still_frames_ = 0;
  else ++still_frames_;
  f.camera = camera_;
  f.converged = !moved && level_ == level && still_frames_ >= cycle();
  if (level == 1 && level_ == 1) f.converged = true;   // a native frame is exact at once
  const auto t0 = Clock::now();
  coverage_ = amortizer_->coverage();
  f.image = shade(coverage_, width_, height_, job_.shade);
  f.shade_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  last_camera_ = camera_;
  have_frame_ = true;
  reshade_ = false;
  if (f.converged) still_frames_ = std::max(still_frames_, cycle());
  last_ = f;
  return f;
}

}  // namespace amortile
