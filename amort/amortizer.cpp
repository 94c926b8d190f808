#include "amort/amortizer.h"

#include <chrono>
#include <cmath>

namespace amortile {

using Clock = std::chrono::steady_clock;

static double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

Amortizer::Amortizer(Runtime& rt, RasterPass& raster, const DeviceTable& table, const SceneBuilder& scenes,
                     PhaseAnchor anchor, bool bucket_points)
    : rt_(rt), raster_(raster), table_(table), scenes_(scenes), reconstruct_(rt), anchor_(anchor),
      width_(scenes.spec().width), height_(scenes.spec().height), bucket_points_(bucket_points), buckets_(rt), segments_(rt) {
  const std::size_t n = (std::size_t)width_ * height_;
  try {
    for (int k = 0; k < 2; ++k) {
      acc_[k] = rt.buffer(CL_MEM_READ_WRITE, n * sizeof(std::uint64_t));
      pos_[k] = rt.buffer(CL_MEM_READ_WRITE, n * sizeof(WorldPos));
    }
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "allocating the amortization buffers");
  }
}

void Amortizer::refresh() { history_ = false; }

static int floor_mod(long long v, int m) {
  long long r = v % m;
  return (int)(r < 0 ? r + m : r);
}

FrameInfo Amortizer::render(const Camera& camera, int level, Mode mode) {
  const auto t0 = Clock::now();
  const LevelShape shape = level_shape(level, mode);
  if (level != last_level_ || mode != last_mode_ || sequence_.empty()) {
    sequence_ = sampling_sequence(shape.ax, shape.ay);
    seq_index_ = 0;
    still_phases_.clear();
    last_level_ = level;
    last_mode_ = mode;
  }
  auto [sx, sy] = sequence_[seq_index_ % sequence_.size()];
  ++seq_index_;
  if (anchor_ == PhaseAnchor::World) {
    // The lattice follows the content: a world pixel that was at screen x is now at x + off.
    sx = floor_mod(sx + std::llround(camera.off_x), shape.ax);
    sy = floor_mod(sy + std::llround(camera.off_y), shape.ay);
  }
  const Lattice lat = frame_lattice(width_, height_, shape, sx, sy);
  if (!have_scene_ || !(scene_camera_ == camera)) {
    scene_ = scenes_.build(camera);
    scene_camera_ = camera;
    have_scene_ = true;
  }
  // Level 1 reads every point anyway: buckets pay only from a = 2 on.
  bool bucketed = false;
  if (bucket_points_ && shape.ax * shape.ay > 1 && scene_.primitive == Scene::Primitive::Points && scene_.size == 1.0f)
    bucketed = buckets_.serves(camera, shape) || buckets_.build(table_, scene_, camera, shape);
  bool segs = false;
  // Sorted segments pay at level 1 too (bench_amort: the native frame from them is the faster).
  if (bucket_points_ && scene_.primitive == Scene::Primitive::Lines && scene_.size == 0.0f)
    segs = segments_.serves(camera) || segments_.build(table_, scene_, camera);
  const cl::Buffer& u = bucketed ? buckets_.render(raster_, camera, lat)
                        : segs   ? segments_.render(raster_, scene_, camera, lat)
                                 : raster_.render_device(table_, scene_, lat);
  rt_.queue().finish();
  const double render_ms = ms_since(t0);

  const auto t1 = Clock::now();
  // Current pixel -> world: w = (p - off) / zoom. Current -> previous: M_t = MVP_{t-1} . MVP_t^-1,
  // in double, then rounded once to the kernel's floats.
  ReconParams p{};
  p.lat = lat;
  const double zs = 1.0 / camera.zoom;
  p.world_sx = p.world_sy = (float)zs;
  p.world_ox = (float)(-camera.off_x * zs);
  p.world_oy = (float)(-camera.off_y * zs);
  const double r = prev_camera_.zoom / camera.zoom;
  p.prev_sx = p.prev_sy = (float)r;
  p.prev_ox = (float)(prev_camera_.off_x - r * camera.off_x);
  p.prev_oy = (float)(prev_camera_.off_y - r * camera.off_y);
  p.history = history_ ? 1 : 0;
  if (history_ && camera == prev_camera_) {
    // M_t is the identity: update in place, writing only what changes.
    p.prev_sx = p.prev_sy = 1.0f;
    p.prev_ox = p.prev_oy = 0.0f;
    if ((int)still_phases_.size() == shape.ax * shape.ay) reconstruct_.run_converged(u, acc_[cur_], pos_[cur_], p);
    else reconstruct_.run_still(u, acc_[cur_], pos_[cur_], p);
    rt_.queue().finish();
  } else {
    still_phases_.clear();
    const int next = 1 - cur_;
    reconstruct_.run(u, acc_[cur_], pos_[cur_], p, acc_[next], pos_[next]);
    rt_.queue().finish();
    cur_ = next;
  }
  history_ = true;
  prev_camera_ = camera;
  still_phases_.insert({lat.phase_x, lat.phase_y});

  FrameInfo info;
  info.frame = frame_++;
  info.level = level;
  info.mode = mode;
  info.phase_x = sx;
  info.phase_y = sy;
  info.render_ms = render_ms;
  info.reconstruct_ms = ms_since(t1);
  info.total_ms = ms_since(t0);
  return info;
}

std::vector<std::uint64_t> Amortizer::accumulation() {
  std::vector<std::uint64_t> out((std::size_t)width_ * height_);
  try {
    rt_.queue().enqueueReadBuffer(acc_[cur_], CL_TRUE, 0, out.size() * sizeof(std::uint64_t), out.data());
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reading the frame back");
  }
  return out;
}

std::vector<WorldPos> Amortizer::world_positions() {
  std::vector<WorldPos> out((std::size_t)width_ * height_);
  try {
    rt_.queue().enqueueReadBuffer(pos_[cur_], CL_TRUE, 0, out.size() * sizeof(WorldPos), out.data());
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reading the world positions back");
  }
  return out;
}

}  // namespace amortile
