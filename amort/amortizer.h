#pragma once
// The amortizer: one native frame per call for a given camera, rendered at 1/a of the native
// resolution on a jittered lattice and reconstructed against the reprojected previous frame.
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "amort/lattice_source.h"
#include "amort/reconstruct.h"
#include "amort/sampling.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"

namespace amortile {

enum class PhaseAnchor {
  World,    // the phase follows the accumulated whole-pixel pan: every pixel is sampled within a
            // cycle at any pan speed (the default)
  Screen,   // the paper's phase, fixed to the screen: some pan speeds never sample some pixels
};

struct FrameInfo {
  long frame = 0;
  int level = 1;
  Mode mode = Mode::Isotropic;
  int phase_x = 0, phase_y = 0;
  double render_ms = 0, reconstruct_ms = 0, total_ms = 0;
  // Robust rule: this frame's samples differed from the history at the same place (a scene change
  // the caller did not announce); the changed regions' history is dropped on the next frame.
  bool change_detected = false;
  double hook_ms = 0;   // in the lattice hook (MPI: summing the ranks' frames), between the two
};

class Amortizer {
 public:
  // bucket_points: draw 1-pixel points from per-lattice-class buckets (built once per zoom and level
  // shape) and width-0 PCP segments from (axis pair, dy) buckets (built once per zoom) instead of
  // reading every row of the table each frame.
  Amortizer(Runtime& rt, RasterPass& raster, const DeviceTable& table, const SceneBuilder& scenes,
            PhaseAnchor anchor = PhaseAnchor::World, bool bucket_points = true);

  // Renders the next frame at `level` / `mode` for `camera`. A level or mode change keeps the
  // history (its world positions stay valid); the sequence restarts at its first phase.
  FrameInfo render(const Camera& camera, int level, Mode mode);
  // Sorts now what a frame of `camera` at `level` / `mode` would read sorted (point or segment
  // buckets), as if its zoom had settled: for a caller whose view rests after a zoom, so that the
  // next frame does not pay the sort. Draws nothing. Returns whether it sorted.
  bool prepare(const Camera& camera, int level, Mode mode);
  // The native accumulation of the last frame (row 0 = top), read back from the device.
  std::vector<std::uint64_t> accumulation();
  std::vector<WorldPos> world_positions();
  // to_coverage(accumulation()), straight from the device buffer (mapped, one pass).
  std::vector<float> coverage();
  // The same into out (width x height), and the accumulation added to sum (when not null).
  void coverage_into(float* out, std::uint64_t* sum);
  // Drops the history: the next frame is a first frame.
  void refresh();
  // The reconstruction rule (default robust) and, for robust, how far (relative) a history sample's
  // scale may be from the current one and still count as taken at it (default kScaleTolerance: any
  // change of scale counts), and whether still frames look for samples that changed (default on).
  // (bench_cases, flights-100k 240x136 a = 4, history at another scale clamped: tolerance 0 and 0.02
  // gave the best SSIM on every zoom case, 0.05 and 0.15 lost scatter frames below bilinear.)
  static constexpr float kScaleTolerance = 0.0f;
  // Device memory per native pixel: two accumulations, world positions and scales, a stamp.
  static constexpr std::size_t kBytesPerPixel = 2 * (8 + sizeof(WorldPos) + 4) + 4;
  void set_rule(ReconRule rule) { rule_ = rule; }
  ReconRule rule() const { return rule_; }
  void set_scale_tolerance(float tol) { scale_tol_ = tol; }
  void set_change_detection(bool on) { detect_ = on; }
  // Robust: fill pixels without usable history with the bilinear interpolation of the lattice
  // instead of the nearest sample. Off by default: measured worse (bench_cases --fill bilinear:
  // density interpolated between point samples loses to the nearest sample after eq_hist).
  void set_bilinear_fill(bool on) { bilinear_fill_ = on; }
  // Robust: the same on a frame without any history only (a first frame, or after refresh). On for
  // the parts of a PCP CategoryAmortizer: there the nearest sample gives a block one sample's hue,
  // and a first PCP frame coloured by 22 regions fell 0.021 SSIM below the bilinear upscale
  // (bench_cases color-by-changed, flights-100k 480x272, a = 4: nearest 0.709, interpolated 0.734,
  // bilinear 0.730); later frames do better with the nearest sample (0.748 against 0.744), and so
  // do scatter's first frames (0.904 against 0.893, bilinear 0.857).
  void set_first_frame_fill(bool on) { first_fill_ = on; }
  // Robust: history taken at another scale kept, clamped to the range of the current lattice samples
  // around it (on), or dropped for the current frame's nearest sample (off).
  void set_scale_clamp(bool on) { clamp_ = on; }
  // A new table or scene of the same size (rows filtered or appended, another point size): the
  // history is kept (the robust rule's change detection clears what changed under a still camera;
  // call refresh() as well to drop it all). Both must outlive the amortizer or the next set_scene.
  void set_scene(const DeviceTable& table, const SceneBuilder& scenes);
  // Frames whose samples changed under a still camera, so far.
  long changes_detected() const { return changes_; }
  // Called with each frame's low-resolution accumulation U (lat.low_w x lat.low_h 64-bit fixed
  // point, on the device) after the raster and before the reconstruction: processes that each
  // render a part of the table (MPI ranks) sum their U there, into the one process that holds the
  // history. Returns whether this process reconstructs the frame (false: it only renders; its
  // accumulation() is then not the frame's).
  using LatticeHook = std::function<bool(const cl::Buffer& u, const Lattice& lat)>;
  void set_lattice_hook(LatticeHook hook) { lattice_hook_ = std::move(hook); }
  // Level 1 frames as the native render alone (a copy, no reconstruction; the next frame at another
  // level starts without history): what --amort auto draws where amortizing does not pay.
  void set_native_level_one(bool on) { native_level_one_ = on; }
  // Only the rows whose column `column` holds `code` (a --color-by category); -1: every row. Such
  // frames keep the history; 1-pixel points are bucketed from the category's rows where the raster
  // pass keeps them in category order (a resident one-chunk table), else read from the rows.
  void set_category(int column, float code);

  int width() const { return width_; }
  int height() const { return height_; }
  // The native scene of the last frame's camera.
  const Scene& scene() const { return source_.scene(); }
  // How many times point or segment buckets were sorted (once per settled zoom and level shape).
  long sorts() const { return source_.sorts(); }
  // Sort at every new zoom, even while the zoom keeps changing (the behaviour before sorts waited
  // for a settled zoom; for benchmarks).
  void set_eager_sort(bool eager) { eager_sort_ = eager; }
  // false: a still camera's first cycle runs the full in-place rule on every pixel (for comparisons;
  // the default runs it on the classes not sampled yet, the same bits).
  void set_class_still(bool on) { class_still_ = on; }
  long class_still_frames() const { return class_still_frames_; }   // frames that took that path

 private:
  Runtime& rt_;
  RasterPass& raster_;
  ReconstructPass reconstruct_;
  PhaseAnchor anchor_;
  int width_, height_;
  cl::Buffer acc_[2], pos_[2], scl_[2];   // ping-pong: [cur_] is the last output
  std::size_t acc_bytes_ = 0;             // each acc_'s (RasterPass::u_bytes_for the view's pixels)
  cl::Buffer flags_;                      // change tiles + 1 summary slot (ReconParams.detect)
  cl::Buffer stamps_;                     // per ring cell, the frame stamp that last wrote it
  int episode_ = 0;                       // the stamp of the frame that first found the current change (0: none)
  long last_change_ = 0;                  // the frame that last found one
  long zoom_frame_ = -(1L << 40);         // the last frame whose zoom differed from its history's
  int tiles_w_ = 0, tiles_h_ = 0;
  ReconRule rule_ = ReconRule::Robust;
  float scale_tol_ = kScaleTolerance;
  bool detect_ = true;
  bool bilinear_fill_ = false;
  bool first_fill_ = false;
  bool clamp_ = true;
  long changes_ = 0;
  int cur_ = 0;
  bool history_ = false;
  Camera prev_camera_;
  // The ring offsets of acc_ / pos_ (ReconParams.ring_*): whole-pixel pans move them instead of the data.
  int ring_x_ = 0, ring_y_ = 0;
  // The camera offsets of the frames of the current stable run (same zoom and level shape, whole-pixel
  // pans or none, since the last ping-pong reconstruction), the last cycle's worth; and the run's length.
  // A pixel in view for a whole cycle of such frames holds its own sample (the world-anchored phase
  // visits every world pixel's class once per cycle), so only the bands that came into view within
  // the cycle need the full rule; elsewhere a frame writes its lattice only.
  std::deque<std::pair<double, double>> run_offsets_;
  long run_length_ = 0;
  // The lattice classes (phases) sampled by the run's earlier frames while the camera stood still
  // at one level shape: their pixels hold their own samples, so a frame of the first cycle runs the
  // full rule on the classes not sampled yet only (ReconstructPass::run_still_classes).
  std::deque<std::pair<int, int>> run_phases_;
  LevelShape run_shape_{0, 0};
  bool class_still_ = true;
  long class_still_frames_ = 0;
  template <class T>
  std::vector<T> read_unrotated(const cl::Buffer& buf, const char* what);
  long frame_ = 0;
  std::size_t seq_index_ = 0;
  int last_level_ = 0;
  Mode last_mode_ = Mode::Isotropic;
  std::vector<std::pair<int, int>> sequence_;
  bool eager_sort_ = false;
  LatticeSource source_;   // the frames' U: buckets or rows
  LatticeHook lattice_hook_;
  bool native_level_one_ = false;
};

// One amortizer per category of a categorical column (--color-by), or one for every row: the same
// camera, level and phases for each, each drawing its category's rows only, so that after a cycle
// at rest every category's accumulation is its native one and the shaded mix is the native image.
// A frame's times are the sums of its parts'. A PCP with categories fills a first frame's (no
// history) pixels from the bilinear interpolation of each category's lattice (set_first_frame_fill).
class CategoryAmortizer {
 public:
  // column < 0: one amortizer for every row (ncat ignored). Throws InputError when the categories'
  // buffers (Amortizer::kBytesPerPixel each) would take more than half the device's memory.
  CategoryAmortizer(Runtime& rt, RasterPass& raster, const DeviceTable& table, const SceneBuilder& scenes,
                    int column, std::size_t ncat, const std::string& column_name, PhaseAnchor anchor = PhaseAnchor::World);
  FrameInfo render(const Camera& camera, int level, Mode mode);
  bool prepare(const Camera& camera, int level, Mode mode);   // every category's (Amortizer::prepare)
  // Per category (one entry without categories): coverage, or the fixed-point accumulation.
  // total: also every category's coverage together, from their summed fixed point.
  std::vector<std::vector<float>> coverage(std::vector<float>* total = nullptr);
  // The same into `out` (one vector per category) and `total`, keeping their buffers where they are
  // large enough (a view's frames: no fresh buffers to allocate and fault in per frame).
  void coverage_into(std::vector<std::vector<float>>& out, std::vector<float>* total = nullptr);
  std::vector<std::vector<std::uint64_t>> accumulation();
  void refresh();
  void set_scene(const DeviceTable& table, const SceneBuilder& scenes);
  void set_rule(ReconRule rule);
  void set_native_level_one(bool on);
  void set_lattice_hook(const Amortizer::LatticeHook& hook);
  bool categorical() const { return column_ >= 0; }
  std::size_t size() const { return parts_.size(); }
  Amortizer& part(std::size_t k) { return *parts_.at(k); }
  const Scene& scene() const { return parts_.front()->scene(); }
  long changes_detected() const;

 private:
  int column_;
  std::vector<std::unique_ptr<Amortizer>> parts_;
};

}  // namespace amortile
