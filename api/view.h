#pragma once
// One interactive view of a session's table: its own size, camera, amortizer, level controller and
// shading, on the session's device and uploaded table. The server keeps one per client; nothing in
// it knows of sockets. Frames are rendered on demand: after a camera change, until the view has
// converged to the exact native render of the resting camera, and once more when only the shading
// changed (shading applies to the accumulation, so it keeps the history). An automatic level holds
// the target frame rate while the camera moves and drops to at most 4 while it rests, so that the
// exact still comes within 16 frames.
#include <functional>
#include <memory>
#include <string>

#include "amort/amortizer.h"
#include "amort/controller.h"
#include "api/session.h"
#include "host/image_io.h"
#include "raster/axes.h"

namespace amortile {

struct ViewFrame {
  FrameInfo info;
  Camera camera;            // the camera this frame shows
  bool converged = false;   // every pixel is the native render's of `camera`
  bool moved = false;       // the camera changed for this frame (more input may be on its way)
  // The shaded frame (null where the view does not shade its frames). The view shades its next frame
  // into the same buffer once nothing else holds this one.
  std::shared_ptr<const RgbaImage> image;
  double shade_ms = 0;
  std::vector<AxisTicks> axes;   // the ticks and labels of `camera` (scene_ticks, 11 px labels)
};

class View {
 public:
  // `job` (validated, its table loaded by prepare_render) gives the plot, columns, ranges, sizes and
  // shading; width x height is the view's own size. Throws InputError (size, layout).
  View(Session& session, const RenderJob& job, std::shared_ptr<Table> table, int width, int height);

  void pan(double dx, double dy);
  void zoom_about(double factor, double px, double py);
  void set_camera(const Camera& camera);
  void reset() { set_camera({}); }
  // A new size re-lays the view (its history starts again).
  void resize(int width, int height);
  // level 0: automatic, holding target_fps (the controller of the job, default model).
  void set_level(int level, Mode mode, double target_fps);
  void set_shading(How how, const std::string& cmap);
  // false: frames are not shaded (image stays null), for a caller that takes the accumulation only.
  void set_shade_frames(bool on) { shade_frames_ = on; }
  // Drops the history: the next frame starts the level's cycle again from its current samples.
  void refresh();
  // Called with each lattice frame before it is reconstructed, with the camera and view size it is
  // of (Amortizer::LatticeHook): rank 0 of `mpirun amortile serve` adds the other ranks' frames.
  using FrameHook = std::function<bool(const cl::Buffer& u, const Lattice& lat, const Camera& camera, int width, int height)>;
  void set_frame_hook(FrameHook hook);
  // Called by prepare() before this process sorts, with what it sorts for (the camera, the level's
  // shape, the view size): rank 0 of `mpirun amortile serve` has the other ranks sort their rows too.
  using PrepareHook = std::function<void(const Camera& camera, LevelShape shape, int width, int height)>;
  void set_prepare_hook(PrepareHook hook) { prepare_hook_ = std::move(hook); }
  // The last frame's accumulation (units of full coverage, row 0 = top): every category's together.
  const std::vector<float>& coverage() const { return coverage_; }
  // With --color-by: each category's, in the column's code order (empty without).
  const std::vector<std::vector<float>>& category_coverage() const { return parts_; }

  // Whether a frame would show something new: the camera moved, the view has not converged, or the
  // shading changed since the last frame.
  bool needs_frame() const;
  ViewFrame render();
  // Once more, the last frame as it is (no rendering), unless the camera moves first: for a front end
  // that sent a converged frame in a lossy form while the camera moved and owes the lossless still.
  void want_still() { resend_ = true; }
  // For a front end whose view rests: sorts what the next moving frame at this zoom would sort (the
  // buckets of 1-pixel points and width-0 PCP segments; after a zoom the first frame that holds it
  // sorts, ~170 ms for flights-3m's SPLOM), so that a pan after the rest does not wait for it.
  // Renders nothing; the frames are the same. Returns whether it sorted.
  bool prepare();
  long sorts() const;   // buckets sorted so far (every category's)

  const Camera& camera() const { return camera_; }
  int width() const { return width_; }
  int height() const { return height_; }
  int level() const { return level_; }
  bool automatic() const { return controller_ != nullptr; }
  Mode mode() const { return mode_; }
  double target_fps() const { return controller_ ? 1000.0 / controller_->params().target_ms : 1000.0 / job_.control.target_ms; }
  const ShadeOptions& shading() const { return job_.shade; }
  const SceneBuilder& scenes() const { return *scenes_; }
  const std::string& color_by() const { return job_.color_by; }

 private:
  Session& session_;
  RenderJob job_;
  std::shared_ptr<Table> table_;
  const DeviceTable* device_table_ = nullptr;
  RasterPass* pass_ = nullptr;
  int width_ = 0, height_ = 0;
  std::unique_ptr<SceneBuilder> scenes_;
  std::unique_ptr<CategoryAmortizer> amortizer_;
  int cat_column_ = -1;           // --color-by's column, or -1
  std::size_t ncat_ = 0;
  std::unique_ptr<LevelController> controller_;
  FrameHook hook_;
  PrepareHook prepare_hook_;
  Camera camera_, last_camera_;
  int level_ = 1, fixed_level_ = 1;
  Mode mode_ = Mode::Isotropic;
  static constexpr int kRestLevel = 4;
  static constexpr int kLabelPx = 11;    // the page's label font   // the highest automatic level while the camera rests
  long still_frames_ = 0;   // frames at this camera and level
  int rendered_level_ = 0;  // the level of the last frame
  bool have_frame_ = false, reshade_ = false, converged_ = false, resend_ = false;
  bool shade_frames_ = true;
  std::vector<float> coverage_;   // the last frame's accumulation, for re-shading
  std::vector<std::vector<float>> parts_;   // per category (--color-by), for re-shading
  std::vector<std::vector<float>> spare_;   // the buffer of the frame before coverage_ (no categories)
  std::shared_ptr<RgbaImage> image_;        // the last shaded frame's buffer
  std::shared_ptr<const RgbaImage> shaded();
  ViewFrame last_;
  void relayout();
  long cycle(int level) const;
  int resting_level() const;
};

}  // namespace amortile
