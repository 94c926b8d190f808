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
  device_table_ = &session_.device_table(job_, table_key(job_), *table_, quiet);
  pass_ = &session_.pass(job_);
  if (!job_.color_by.empty()) {   // (prepare_render checked the column)
    cat_column_ = (int)table_->column_index(job_.color_by);
    ncat_ = table_->columns[(std::size_t)cat_column_].categories.size();
  }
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
  amortizer_ = std::make_unique<CategoryAmortizer>(session_.rt(), *pass_, *device_table_, *scenes_, cat_column_, ncat_,
                                                   job_.color_by, job_.anchor);
  amortizer_->set_rule(job_.rule);
  // Level 1 (the controller's, or a fixed one): the native render as it is, as `render` has it: a
  // reconstruction would give the same pixels (each is its own sample) and cost a full-size pass.
  amortizer_->set_native_level_one(true);
  if (hook_) set_frame_hook(hook_);
  still_frames_ = 0;
  have_frame_ = false;
  converged_ = false;
}

void View::set_frame_hook(FrameHook hook) {
  hook_ = std::move(hook);
  amortizer_->set_lattice_hook([this](const cl::Buffer& u, const Lattice& lat) {
    return hook_(u, lat, camera_, width_, height_);
  });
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
    level_ = level;
  }
  if (mode != mode_) converged_ = false;
  mode_ = mode;
  if (resting_level() != rendered_level_) converged_ = false;
}

void View::set_shading(How how, const std::string& cmap) {
  colormap(cmap);   // throws on an unknown name
  if (how == job_.shade.how && cmap == job_.shade.cmap) return;
  job_.shade.how = how;
  job_.shade.cmap = cmap;
  reshade_ = have_frame_;
}

long View::cycle(int level) const {
  const LevelShape s = level_shape(level, mode_);
  return (long)s.ax * s.ay;
}

int View::resting_level() const { return controller_ ? std::min(level_, kRestLevel) : level_; }

bool View::needs_frame() const {
  return !have_frame_ || reshade_ || resend_ || !(camera_ == last_camera_) || !converged_;
}

bool View::prepare() {
  if (!have_frame_) return false;
  if (prepare_hook_) prepare_hook_(camera_, level_shape(level_, mode_), width_, height_);
  return amortizer_->prepare(camera_, level_, mode_);
}

long View::sorts() const {
  long n = 0;
  for (std::size_t k = 0; k < amortizer_->size(); ++k) n += amortizer_->part(k).sorts();
  return n;
}

void View::refresh() {
  amortizer_->refresh();
  converged_ = false;
  still_frames_ = 0;
  have_frame_ = false;
}

std::shared_ptr<const RgbaImage> View::shaded() {
  if (!shade_frames_) return nullptr;
  last_.image.reset();
  // The last buffer again unless a caller still holds the frame it showed.
  if (!image_ || image_.use_count() > 1) image_ = std::make_shared<RgbaImage>();
  if (cat_column_ < 0) shade_into(*image_, coverage_, width_, height_, job_.shade);
  else *image_ = shade_categorical(parts_, width_, height_, category_colors(ncat_), job_.shade);
  return image_;
}

ViewFrame View::render() {
  using Clock = std::chrono::steady_clock;
  const bool moved = !have_frame_ || !(camera_ == last_camera_);
  if (!moved && resend_ && converged_ && !reshade_) {
    resend_ = false;
    last_.moved = false;
    return last_;
  }
  resend_ = false;
  if (!moved && reshade_ && converged_) {
    // Only the shading changed on a converged view: shade the same accumulation again.
    const auto t0 = Clock::now();
    std::shared_ptr<const RgbaImage> image = shaded();
    last_.image = std::move(image);
    last_.shade_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    reshade_ = false;
    return last_;
  }
  // While the camera moves the level is the controller's (or the fixed one). While it rests the
  // level holds, so that the view converges at it; an automatic level drops to at most kRestLevel
  // there, whose cycle ends soon (level 16 would need 256 frames; bench/serve_bench.py).
  const int level = moved ? level_ : resting_level();
  if (moved || level != rendered_level_) still_frames_ = 0;
  ViewFrame f;
  f.info = amortizer_->render(camera_, level, mode_);
  const auto t0 = Clock::now();
  if (cat_column_ < 0) {   // into the buffer of the frame before (coverage_ is the last one's until then)
    amortizer_->coverage_into(spare_);
    coverage_.swap(spare_[0]);
    parts_.clear();
  } else {   // the total from the summed fixed point, as the native render's
    amortizer_->coverage_into(parts_, &coverage_);
  }
  f.image = shaded();
  f.shade_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  // The controller is fed what a moving frame costs the viewer: raster, reconstruction and shading.
  if (controller_ && moved) level_ = controller_->feed(f.info.total_ms + f.shade_ms);
  ++still_frames_;
  rendered_level_ = level;
  f.camera = camera_;
  f.moved = moved;
  // The ticks follow the camera (and the layout, whose change drops the frame: moved).
  f.axes = moved ? scene_ticks(amortizer_->scene(), *scenes_, *table_, kLabelPx) : last_.axes;
  // Every phase of the level drawn at this camera (a native frame is exact at once).
  f.converged = level == 1 || still_frames_ >= cycle(level);
  converged_ = f.converged;
  last_camera_ = camera_;
  have_frame_ = true;
  reshade_ = false;
  last_ = f;
  return f;
}

}  // namespace amortile
