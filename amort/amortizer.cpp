#include "amort/amortizer.h"

#include "host/error.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace amortile {

using Clock = std::chrono::steady_clock;

static double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

Amortizer::Amortizer(Runtime& rt, RasterPass& raster, const DeviceTable& table, const SceneBuilder& scenes,
                     PhaseAnchor anchor, bool bucket_points)
    : rt_(rt), raster_(raster), reconstruct_(rt), anchor_(anchor), width_(scenes.spec().width),
      height_(scenes.spec().height), source_(rt, raster, table, scenes, bucket_points) {
  const std::size_t n = (std::size_t)width_ * height_;
  acc_bytes_ = raster.u_bytes_for(n);   // U's size at level 1, so that a native frame's U can become the history
  try {
    for (int k = 0; k < 2; ++k) {
      acc_[k] = rt.scratch_buffer(acc_bytes_);
      pos_[k] = rt.scratch_buffer(n * sizeof(WorldPos));
      scl_[k] = rt.scratch_buffer(n * sizeof(float));
    }
    tiles_w_ = (width_ + AT_CHANGE_TILE - 1) / AT_CHANGE_TILE;
    tiles_h_ = (height_ + AT_CHANGE_TILE - 1) / AT_CHANGE_TILE;
    const std::vector<cl_int> zeros((std::size_t)tiles_w_ * tiles_h_ + 1, 0);
    flags_ = rt.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, zeros.size() * sizeof(cl_int),
                       const_cast<cl_int*>(zeros.data()));
    const std::vector<cl_int> no_stamps(n, 0);
    stamps_ = rt.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, n * sizeof(cl_int), const_cast<cl_int*>(no_stamps.data()));
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "allocating the amortization buffers");
  }
}

void Amortizer::refresh() { history_ = false; }

void Amortizer::set_category(int column, float code) { source_.set_category(column, code); }

void Amortizer::set_scene(const DeviceTable& table, const SceneBuilder& scenes) {
  if (scenes.spec().width != width_ || scenes.spec().height != height_)
    throw InputError("set_scene: the new scene is " + std::to_string(scenes.spec().width) + "x" +
                     std::to_string(scenes.spec().height) + ", the amortizer's " + std::to_string(width_) + "x" +
                     std::to_string(height_));
  source_.set_scene(table, scenes);
}

static int floor_mod(long long v, int m) {
  long long r = v % m;
  return (int)(r < 0 ? r + m : r);
}

bool Amortizer::prepare(const Camera& camera, int level, Mode mode) {
  const long before = source_.sorts();
  source_.sorted_for(camera, level_shape(level, mode), true);
  rt_.queue().finish();
  return source_.sorts() != before;
}

FrameInfo Amortizer::render(const Camera& camera, int level, Mode mode) {
  const auto t0 = Clock::now();
  const LevelShape shape = level_shape(level, mode);
  if (level != last_level_ || mode != last_mode_ || sequence_.empty()) {
    sequence_ = sampling_sequence(shape.ax, shape.ay);
    seq_index_ = 0;
    run_offsets_.clear();
    run_length_ = 0;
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
  // Buckets are sorted for one zoom. While the zoom changes from frame to frame a sort would serve
  // that frame only and cost more than the frame drawn from the table's rows (bench_amort --zoom), so
  // such frames read the rows, and the sort waits until the zoom has held for one frame. The first
  // frame sorts at once: a view that starts zooming is rare, and waiting cost a frame from the rows
  // (a SPLOM of flights-3m at 1920x1080, a = 4: 70 ms before the sort's 140).
  const bool settled = eager_sort_ || frame_ == 0 || camera.zoom == prev_camera_.zoom;
  const cl::Buffer& u = source_.render(camera, lat, settled);
  rt_.queue().finish();
  const double render_ms = ms_since(t0);
  const auto th = Clock::now();
  const bool reconstructs = !lattice_hook_ || lattice_hook_(u, lat);
  const double hook_ms = lattice_hook_ ? ms_since(th) : 0.0;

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
  p.ring_x = ring_x_;
  p.ring_y = ring_y_;
  p.rule = (int)rule_;
  p.scale_tol = scale_tol_;
  p.fill = bilinear_fill_ || (first_fill_ && !history_) ? 1 : 0;
  p.clamp = clamp_ ? 1 : 0;
  p.tiles_w = tiles_w_;
  p.tiles_h = tiles_h_;
  const int stamp = (int)(frame_ % 0x7ffffffe) + 1;
  const bool robust = rule_ == ReconRule::Robust;
  p.detect = robust && detect_ && history_ ? 1 : 0;
  p.stamp = stamp;
  p.episode = episode_;
  bool changed = false;
  const double pdx = camera.off_x - prev_camera_.off_x, pdy = camera.off_y - prev_camera_.off_y;
  const bool whole = history_ && camera.zoom == prev_camera_.zoom && pdx == std::floor(pdx) && pdy == std::floor(pdy) &&
                     std::abs(pdx) < width_ && std::abs(pdy) < height_;
  if (!whole || pdx != 0 || pdy != 0 || shape.ax != run_shape_.ax || shape.ay != run_shape_.ay) run_phases_.clear();
  run_shape_ = shape;
  if (!whole) {
    run_offsets_.clear();
    run_length_ = 0;
    episode_ = 0;   // the ping-pong kernel writes no stamps (and B unrotated): a later change starts anew
  }
  run_offsets_.emplace_back(camera.off_x, camera.off_y);
  ++run_length_;
  const std::size_t cycle = (std::size_t)shape.ax * shape.ay;
  while (run_offsets_.size() > cycle) run_offsets_.pop_front();
  // History taken at another zoom is clamped (robust): within two cycles of a zoom change, from a
  // table of the lattice's ranges made once per frame, not from 16 samples per pixel (a SPLOM frame
  // while zooming, flights-3m at 1920x1080, a = 4: the reconstruction took 45 ms, 13 ms unclamped).
  if (history_ && camera.zoom != prev_camera_.zoom) zoom_frame_ = frame_;
  p.clamp_table = robust && clamp_ && history_ && frame_ - zoom_frame_ <= 2 * (long)cycle ? 1 : 0;
  if (reconstructs && p.clamp_table && !(native_level_one_ && shape.ax * shape.ay == 1)) reconstruct_.clamp_ranges(u, lat);
  // Level 1 with the native shortcut: the frame is the native render, copied; no history kept.
  const bool native_copy = reconstructs && native_level_one_ && shape.ax * shape.ay == 1;
  if (reconstructs && !native_copy && whole && p.detect) {
    // Samples that differ from the pixels' own earlier ones: the scene changed there. This frame
    // drops the history around them, and every pixel is drawn for a cycle (a pixel holding its own,
    // now stale, sample is not one the lattice-only kernel fixes).
    ReconParams d = p;
    d.ring_x = floor_mod((long long)ring_x_ + (long long)pdx, width_);
    d.ring_y = floor_mod((long long)ring_y_ + (long long)pdy, height_);
    d.shift_x = (int)pdx;
    d.shift_y = (int)pdy;
    if (reconstruct_.detect(u, acc_[cur_], pos_[cur_], scl_[cur_], flags_, d)) {
      // Pixels written since the change was first found (within the cycle after it) show the scene
      // as it is: a drop keeps them, so that the view is exact a cycle after the last change.
      if (episode_ == 0 || frame_ - last_change_ >= (long)cycle) episode_ = stamp;
      last_change_ = frame_;
      p.drop_stamp = stamp;
      p.episode = episode_;
      changed = true;
      ++changes_;
      run_offsets_.assign(1, {camera.off_x, camera.off_y});
      run_length_ = 1;
      run_phases_.clear();
    }
  }
  if (!reconstructs) {
    // Another process reconstructs: nothing here to keep but the camera.
  } else if (native_copy) {
    // The frame's U becomes the history where the pass's U is this view's size (several views of
    // other sizes share one pass in a server): no copy (2.2 of a 4.5 ms frame from the bins at
    // 1920x1080, flights-3m's SPLOM).
    if (!raster_.exchange_u(u, acc_[cur_], acc_bytes_)) reconstruct_.copy_native(u, (std::size_t)width_ * height_, acc_[cur_]);
    rt_.queue().finish();
    ring_x_ = ring_y_ = 0;
  } else if (whole) {
    // M_t is a translation by whole pixels: move the ring and update in place, writing only what changes.
    const int dx = (int)pdx, dy = (int)pdy;
    ring_x_ = floor_mod((long long)ring_x_ + dx, width_);
    ring_y_ = floor_mod((long long)ring_y_ + dy, height_);
    p.ring_x = ring_x_;
    p.ring_y = ring_y_;
    p.shift_x = dx;
    p.shift_y = dy;
    p.prev_sx = p.prev_sy = 1.0f;
    p.prev_ox = (float)-dx;
    p.prev_oy = (float)-dy;
    // The bands that came into view within the last cycle (left, right, top, bottom widths).
    double l = 0, r = 0, t = 0, b = 0;
    bool moved = false;
    for (auto [ox, oy] : run_offsets_) {
      l = std::max(l, camera.off_x - ox);
      r = std::max(r, ox - camera.off_x);
      t = std::max(t, camera.off_y - oy);
      b = std::max(b, oy - camera.off_y);
      moved = moved || ox != camera.off_x || oy != camera.off_y;
    }
    const int L = (int)l, R = (int)r, T = (int)t, B = (int)b;
    const bool converged = run_length_ >= (long)cycle && (anchor_ == PhaseAnchor::World || !moved) &&
                           L + R < width_ && T + B < height_;
    if (converged) {
      const int mid = width_ - L - R;
      auto still = [&](int x0, int y0, int w, int h) {
        reconstruct_.run_still(u, acc_[cur_], pos_[cur_], scl_[cur_], flags_, stamps_, p, x0, y0, w, h);
      };
      still(0, 0, L, height_);
      still(width_ - R, 0, R, height_);
      still(L, 0, mid, T);
      still(L, height_ - B, mid, B);
      reconstruct_.run_converged(u, acc_[cur_], pos_[cur_], scl_[cur_], p);
    } else if (class_still_ && !moved && !changed && !run_phases_.empty()) {
      // A still camera within its first cycle: the classes sampled earlier in the run hold their own
      // samples, which no sample of this frame is nearer than; the rest, and this frame's, may change.
      std::vector<std::pair<int, int>> classes;
      for (int ky = 0; ky < shape.ay; ++ky)
        for (int kx = 0; kx < shape.ax; ++kx)
          if ((kx == lat.phase_x && ky == lat.phase_y) ||
              std::find(run_phases_.begin(), run_phases_.end(), std::make_pair(kx, ky)) == run_phases_.end())
            classes.emplace_back(kx, ky);
      reconstruct_.run_still_classes(u, acc_[cur_], pos_[cur_], scl_[cur_], flags_, stamps_, p, classes);
      ++class_still_frames_;
    } else {
      reconstruct_.run_still(u, acc_[cur_], pos_[cur_], scl_[cur_], flags_, stamps_, p);
    }
    rt_.queue().finish();
  } else {
    const int next = 1 - cur_;
    reconstruct_.run(u, acc_[cur_], pos_[cur_], scl_[cur_], p, acc_[next], pos_[next], scl_[next]);
    rt_.queue().finish();
    cur_ = next;
    ring_x_ = ring_y_ = 0;   // B is written unrotated
  }
  history_ = !native_copy;
  prev_camera_ = camera;
  if (reconstructs && !native_copy) {
    run_phases_.emplace_back(lat.phase_x, lat.phase_y);
    while (run_phases_.size() > cycle) run_phases_.pop_front();
  } else {
    run_phases_.clear();
  }

  FrameInfo info;
  info.frame = frame_++;
  info.level = level;
  info.mode = mode;
  info.phase_x = sx;
  info.phase_y = sy;
  info.render_ms = render_ms;
  info.hook_ms = hook_ms;
  info.reconstruct_ms = reconstructs ? ms_since(t1) : 0.0;
  info.total_ms = ms_since(t0);
  info.change_detected = changed;
  return info;
}

template <class T>
std::vector<T> Amortizer::read_unrotated(const cl::Buffer& buf, const char* what) {
  const std::size_t n = (std::size_t)width_ * height_;
  std::vector<T> cells(n);
  try {
    rt_.queue().enqueueReadBuffer(buf, CL_TRUE, 0, n * sizeof(T), cells.data());
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, std::string("reading the ") + what + " back");
  }
  if (ring_x_ == 0 && ring_y_ == 0) return cells;
  // Screen pixel (x, y) lives in cell ((x - ring_x) mod W, (y - ring_y) mod H).
  std::vector<T> out(n);
  for (int y = 0; y < height_; ++y) {
    const std::size_t cy = (std::size_t)floor_mod((long long)y - ring_y_, height_) * width_;
    const int split = width_ - ring_x_;   // screen x in [ring_x, W) maps to cells [0, split)
    std::copy(cells.begin() + cy, cells.begin() + cy + split, out.begin() + (std::size_t)y * width_ + ring_x_);
    std::copy(cells.begin() + cy + split, cells.begin() + cy + width_, out.begin() + (std::size_t)y * width_);
  }
  return out;
}

std::vector<std::uint64_t> Amortizer::accumulation() { return read_unrotated<std::uint64_t>(acc_[cur_], "frame"); }

std::vector<float> Amortizer::coverage() {
  std::vector<float> out((std::size_t)width_ * height_);
  coverage_into(out.data(), nullptr);
  return out;
}

void Amortizer::coverage_into(float* out, std::uint64_t* sum) {
  const std::size_t n = (std::size_t)width_ * height_;
  try {
    auto* cells = static_cast<const std::uint64_t*>(
        rt_.queue().enqueueMapBuffer(acc_[cur_], CL_TRUE, CL_MAP_READ, 0, n * sizeof(std::uint64_t)));
    // Screen pixel (x, y) lives in cell ((x - ring_x) mod W, (y - ring_y) mod H).
    const int split = width_ - ring_x_;
    for (int y = 0; y < height_; ++y) {
      const std::uint64_t* row = cells + (std::size_t)floor_mod((long long)y - ring_y_, height_) * width_;
      float* o = out + (std::size_t)y * width_;
      to_coverage(row, split, o + ring_x_);
      to_coverage(row + split, ring_x_, o);
      if (sum) {
        std::uint64_t* s = sum + (std::size_t)y * width_;
        for (int x = 0; x < split; ++x) s[ring_x_ + x] += row[x];
        for (int x = 0; x < ring_x_; ++x) s[x] += row[split + x];
      }
    }
    rt_.queue().enqueueUnmapMemObject(acc_[cur_], const_cast<std::uint64_t*>(cells));
    rt_.queue().finish();
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reading the frame back");
  }
}

std::vector<WorldPos> Amortizer::world_positions() { return read_unrotated<WorldPos>(pos_[cur_], "world positions"); }


CategoryAmortizer::CategoryAmortizer(Runtime& rt, RasterPass& raster, const DeviceTable& table,
                                     const SceneBuilder& scenes, int column, std::size_t ncat,
                                     const std::string& column_name, PhaseAnchor anchor)
    : column_(column) {
  const std::size_t parts = column < 0 ? 1 : std::max<std::size_t>(1, ncat);
  const std::size_t pixels = (std::size_t)scenes.spec().width * scenes.spec().height;
  // 1-pixel points add each part's bins (PointBuckets: 1.5 x 1.5 native pixels of 4 bytes; a CPU's).
  const bool bins = !rt.is_gpu() && scenes.spec().kind != PlotKind::Pcp && scenes.spec().point_size == 1.0f;
  const std::size_t per_pixel = Amortizer::kBytesPerPixel + (bins ? 9 : 0);
  const std::size_t need = parts * pixels * per_pixel, room = rt.global_mem() / 2;
  if (column >= 0 && need > room)
    throw InputError("--color-by '" + column_name + "': " + std::to_string(parts) + " categories amortized at " +
                     std::to_string(scenes.spec().width) + "x" + std::to_string(scenes.spec().height) + " need " +
                     std::to_string(need >> 20) + " MiB of device memory (" + std::to_string(per_pixel) +
                     " bytes a pixel each), more than half of the device's " + std::to_string(rt.global_mem() >> 20) +
                     " MiB; use a smaller --size, a column of fewer categories, or no --amort");
  for (std::size_t k = 0; k < parts; ++k) {
    parts_.push_back(std::make_unique<Amortizer>(rt, raster, table, scenes, anchor));
    if (column >= 0) {
      parts_.back()->set_category(column, (float)k);
      parts_.back()->set_first_frame_fill(scenes.spec().kind == PlotKind::Pcp);
    }
  }
}

bool CategoryAmortizer::prepare(const Camera& camera, int level, Mode mode) {
  bool sorted = false;
  for (auto& p : parts_) sorted = p->prepare(camera, level, mode) || sorted;
  return sorted;
}

FrameInfo CategoryAmortizer::render(const Camera& camera, int level, Mode mode) {
  FrameInfo sum;
  for (std::size_t k = 0; k < parts_.size(); ++k) {
    const FrameInfo f = parts_[k]->render(camera, level, mode);
    if (k == 0) {
      sum = f;
      continue;
    }
    sum.render_ms += f.render_ms;
    sum.reconstruct_ms += f.reconstruct_ms;
    sum.total_ms += f.total_ms;
    sum.hook_ms += f.hook_ms;
    sum.change_detected = sum.change_detected || f.change_detected;
  }
  return sum;
}

std::vector<std::vector<float>> CategoryAmortizer::coverage(std::vector<float>* total) {
  std::vector<std::vector<float>> out;
  coverage_into(out, total);
  return out;
}

void CategoryAmortizer::coverage_into(std::vector<std::vector<float>>& out, std::vector<float>* total) {
  const std::size_t n = (std::size_t)parts_[0]->width() * parts_[0]->height();
  std::vector<std::uint64_t> sum;
  if (total) sum.assign(n, 0);
  out.resize(parts_.size());
  for (std::size_t k = 0; k < parts_.size(); ++k) {
    out[k].resize(n);
    parts_[k]->coverage_into(out[k].data(), total ? sum.data() : nullptr);
  }
  if (total) {
    total->resize(n);
    to_coverage(sum.data(), n, total->data());
  }
}

std::vector<std::vector<std::uint64_t>> CategoryAmortizer::accumulation() {
  std::vector<std::vector<std::uint64_t>> out;
  for (auto& p : parts_) out.push_back(p->accumulation());
  return out;
}

void CategoryAmortizer::refresh() {
  for (auto& p : parts_) p->refresh();
}
void CategoryAmortizer::set_scene(const DeviceTable& table, const SceneBuilder& scenes) {
  for (auto& p : parts_) p->set_scene(table, scenes);
}
void CategoryAmortizer::set_rule(ReconRule rule) {
  for (auto& p : parts_) p->set_rule(rule);
}
void CategoryAmortizer::set_native_level_one(bool on) {
  for (auto& p : parts_) p->set_native_level_one(on);
}
void CategoryAmortizer::set_lattice_hook(const Amortizer::LatticeHook& hook) {
  for (auto& p : parts_) p->set_lattice_hook(hook);
}
long CategoryAmortizer::changes_detected() const {
  long n = 0;
  for (const auto& p : parts_) n += p->changes_detected();
  return n;
}

}  // namespace amortile
