#include "amort/reconstruct.h"

#include <cmath>
#include <limits>

#include "host/error.h"

namespace amortile {

const char* rule_name(ReconRule r) { return r == ReconRule::Paper ? "paper" : "robust"; }

ReconRule parse_rule(const std::string& name) {
  if (name == "paper") return ReconRule::Paper;
  if (name == "robust") return ReconRule::Robust;
  throw InputError("--reconstruct '" + name + "': use robust (the default) or paper");
}

void reconstruct_cpu(const std::vector<std::uint64_t>& u, const std::vector<std::uint64_t>& a,
                     const std::vector<WorldPos>& ap, const std::vector<float>& as, const ReconParams& p,
                     std::vector<std::uint64_t>& b, std::vector<WorldPos>& bp, std::vector<float>& bs) {
  const Lattice& l = p.lat;
  const int W = l.native_w, H = l.native_h;
  const float inf = std::numeric_limits<float>::infinity();
  b.assign((std::size_t)W * H, 0);
  bp.assign((std::size_t)W * H, WorldPos{inf, inf});
  bs.assign((std::size_t)W * H, 0.0f);
  auto scale_ok = [&](float s) {
    const float d = s - p.world_sx;
    return (d < 0.0f ? -d : d) <= p.scale_tol * p.world_sx;
  };
  auto world = [&](int x, int y) {
    return WorldPos{((float)x + 0.5f) * p.world_sx + p.world_ox, ((float)y + 0.5f) * p.world_sy + p.world_oy};
  };
  for (int y = 0; y < H; ++y) {
    const int cy = at_nearest_sample(y, l.stride_y, l.phase_y, H);
    for (int x = 0; x < W; ++x) {
      const std::size_t i = (std::size_t)y * W + x;
      const WorldPos w = world(x, y);
      const int cx = at_nearest_sample(x, l.stride_x, l.phase_x, W);
      // The candidates: the nearest current sample and the reprojected history sample.
      bool have_c = cx >= 0 && cy >= 0;
      std::uint64_t uc = have_c ? u[(std::size_t)((cy - l.phase_y) / l.stride_y) * l.low_w + (cx - l.phase_x) / l.stride_x] : 0;
      if (have_c && cx == x && cy == y) {
        b[i] = uc;
        bp[i] = w;
        bs[i] = p.world_sx;
        continue;
      }
      WorldPos wc = have_c ? world(cx, cy) : WorldPos{inf, inf};
      float dc = inf;
      if (have_c) {
        float ex = wc.x - w.x, ey = wc.y - w.y;
        dc = ex * ex + ey * ey;
      }
      float dh = inf;
      long h = -1;
      bool off_scale = false;
      if (p.history) {
        float qx = ((float)x + 0.5f) * p.prev_sx + p.prev_ox;
        float qy = ((float)y + 0.5f) * p.prev_sy + p.prev_oy;
        if (qx >= 0.0f && qy >= 0.0f && qx < (float)W && qy < (float)H) {
          h = (long)(int)qy * W + (int)qx;
          float ex = ap[h].x - w.x, ey = ap[h].y - w.y;
          dh = ex * ex + ey * ey;
          if (!(dh < inf)) dh = inf;
          off_scale = p.rule && !scale_ok(as[h]);
          if (off_scale && !p.clamp) dh = inf;
        }
      }
      if (dc <= dh) {
        b[i] = p.rule && p.fill && !(dh < inf) ? at_bilinear(l, u.data(), x, y) : uc;
        bp[i] = wc;
        bs[i] = p.world_sx;
      } else {
        b[i] = off_scale ? at_lattice_clamp(l, u.data(), x, y, a[h]) : a[h];
        bp[i] = ap[h];
        bs[i] = as[h];
      }
    }
  }
}

ReconstructPass::ReconstructPass(Runtime& rt)
    : rt_(rt), kernel_(rt.kernel("reconstruct.cl", "reconstruct")), still_(rt.kernel("reconstruct.cl", "reconstruct_still")),
      still_classes_(rt.kernel("reconstruct.cl", "reconstruct_still_classes")),
      converged_(rt.kernel("reconstruct.cl", "reconstruct_converged")),
      detect_(rt.kernel("reconstruct.cl", "reconstruct_detect")),
      clamp_table_(rt.kernel("reconstruct.cl", "lattice_clamp_table")),
      copy_(rt.kernel("reconstruct.cl", "copy_native")) {
  params_ = rt.buffer(CL_MEM_READ_ONLY, sizeof(ReconParams));
}

// Each pixel's clamp window along one axis (at_clamp_window).
static std::vector<cl_int> clamp_windows(int n, int stride, int phase) {
  std::vector<cl_int> t(std::max(n, 1), -1);
  for (int x = 0; x < n; ++x) t[x] = at_clamp_window(x, stride, phase, n);
  return t;
}

// The separable nearest-sample search along one axis, as (coordinate, lattice index) per pixel.
static std::vector<cl_int2> nearest_table(int n, int stride, int phase) {
  std::vector<cl_int2> t(std::max(n, 1));
  for (int x = 0; x < n; ++x) {
    int c = at_nearest_sample(x, stride, phase, n);
    t[x] = cl_int2{{c, c >= 0 ? (c - phase) / stride : -1}};
  }
  return t;
}

void ReconstructPass::prepare(const ReconParams& p) {
  prepare_tables(p.lat);
  rt_.queue().enqueueWriteBuffer(params_, CL_TRUE, 0, sizeof(ReconParams), &p);
}

void ReconstructPass::prepare_tables(const Lattice& l) {
  if (l.native_w == table_w_ && l.native_h == table_h_ && l.stride_x == table_lat_.stride_x &&
      l.stride_y == table_lat_.stride_y && l.phase_x == table_lat_.phase_x && l.phase_y == table_lat_.phase_y)
    return;
  auto tx = nearest_table(l.native_w, l.stride_x, l.phase_x);
  auto ty = nearest_table(l.native_h, l.stride_y, l.phase_y);
  auto wx = clamp_windows(l.native_w, l.stride_x, l.phase_x);
  auto wy = clamp_windows(l.native_h, l.stride_y, l.phase_y);
  rt_.queue().finish();
  near_x_ = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, tx.size() * sizeof(cl_int2), tx.data());
  near_y_ = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, ty.size() * sizeof(cl_int2), ty.data());
  cw_x_ = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, wx.size() * sizeof(cl_int), wx.data());
  cw_y_ = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, wy.size() * sizeof(cl_int), wy.data());
  const std::size_t bytes = (std::size_t)(l.low_w + 1) * (l.low_h + 1) * 2 * sizeof(cl_ulong);
  if (bytes > ctab_bytes_) {
    ctab_ = rt_.buffer(CL_MEM_READ_WRITE, bytes);
    ctab_bytes_ = bytes;
  }
  table_w_ = l.native_w;
  table_h_ = l.native_h;
  table_lat_ = l;
}

void ReconstructPass::clamp_ranges(const cl::Buffer& u, const Lattice& l) {
  try {
    prepare_tables(l);
    const int mx = at_axis_samples(l.stride_x, l.phase_x, l.native_w);
    const int my = at_axis_samples(l.stride_y, l.phase_y, l.native_h);
    if (mx <= 0 || my <= 0) return;
    int a = 0;
    clamp_table_.setArg(a++, u);
    for (int v : {l.stride_x, l.stride_y, l.phase_x, l.phase_y, l.native_w, l.native_h, l.low_w})
      clamp_table_.setArg(a++, (cl_int)v);
    clamp_table_.setArg(a++, ctab_);
    rt_.queue().enqueueNDRangeKernel(clamp_table_, cl::NullRange, cl::NDRange(round_up(mx + 1, 64), my + 1),
                                     cl::NDRange(64, 1));
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reconstructing a frame on " + rt_.device_label());
  }
}

void ReconstructPass::launch(cl::Kernel& k, const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap,
                             const cl::Buffer& as, const ReconParams& p, const cl::Buffer* b, const cl::Buffer* bp,
                             const cl::Buffer* bs, const cl::Buffer* flags, const cl::Buffer* stamps, int x0, int y0, int w,
                             int h) {
  if (w < 0) {
    x0 = y0 = 0;
    w = p.lat.native_w;
    h = p.lat.native_h;
  }
  if (w <= 0 || h <= 0) return;
  ReconParams q = p;
  q.x_end = x0 + w;
  try {
    prepare(q);
    // Both kernels take (u, a, ap, as, params, near_x, near_y) first; then the ping-pong one
    // (b, bp, bs), the in-place one the change flags.
    k.setArg(0, u);
    k.setArg(1, a);
    k.setArg(2, ap);
    k.setArg(3, as);
    k.setArg(4, params_);
    k.setArg(5, near_x_);
    k.setArg(6, near_y_);
    if (b) k.setArg(7, *b);
    if (bp) k.setArg(8, *bp);
    if (bs) k.setArg(9, *bs);
    if (flags) k.setArg(7, *flags);
    if (stamps) k.setArg(8, *stamps);
    const int c = b ? 10 : 9;   // then the clamp ranges
    k.setArg(c, ctab_);
    k.setArg(c + 1, cw_x_);
    k.setArg(c + 2, cw_y_);
    rt_.queue().enqueueNDRangeKernel(k, cl::NDRange(x0, y0), cl::NDRange(round_up(w, 64), h), cl::NDRange(64, 1));
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reconstructing a frame on " + rt_.device_label());
  }
}

void ReconstructPass::run(const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const cl::Buffer& as,
                          const ReconParams& p, cl::Buffer& b, cl::Buffer& bp, cl::Buffer& bs) {
  launch(kernel_, u, a, ap, as, p, &b, &bp, &bs, nullptr, nullptr);
}

void ReconstructPass::run_still(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, cl::Buffer& as, cl::Buffer& flags,
                                cl::Buffer& stamps, const ReconParams& p, int x0, int y0, int w, int h) {
  launch(still_, u, a, ap, as, p, nullptr, nullptr, nullptr, &flags, &stamps, x0, y0, w, h);
}

void ReconstructPass::run_still_classes(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, cl::Buffer& as,
                                        cl::Buffer& flags, cl::Buffer& stamps, const ReconParams& p,
                                        const std::vector<std::pair<int, int>>& classes) {
  if (classes.empty()) return;
  ReconParams q = p;
  q.x_end = p.lat.native_w;
  try {
    prepare(q);
    std::vector<cl_int2> ks;
    for (auto [kx, ky] : classes) ks.push_back(cl_int2{{kx, ky}});
    classes_ = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, ks.size() * sizeof(cl_int2), ks.data());
    cl::Kernel& k = still_classes_;
    int i = 0;
    for (const cl::Buffer* b : std::initializer_list<const cl::Buffer*>{&u, &a, &ap, &as, &params_, &near_x_, &near_y_,
                                                                          &flags, &stamps, &ctab_, &cw_x_, &cw_y_, &classes_})
      k.setArg(i++, *b);
    const std::size_t cols = (std::size_t)(p.lat.native_w + p.lat.stride_x - 1) / p.lat.stride_x;
    const std::size_t rows = (std::size_t)(p.lat.native_h + p.lat.stride_y - 1) / p.lat.stride_y;
    rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(round_up(cols, 64), rows, ks.size()),
                                     cl::NDRange(64, 1, 1));
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reconstructing a frame on " + rt_.device_label());
  }
}

// The kernels with one work-item per lattice sample take (u, a, ap, as, params[, flags]).
void ReconstructPass::launch_lattice(cl::Kernel& k, const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap,
                                     const cl::Buffer& as, const ReconParams& p, const cl::Buffer* flags) {
  ReconParams q = p;
  q.x_end = p.lat.native_w;
  prepare(q);
  k.setArg(0, u);
  k.setArg(1, a);
  k.setArg(2, ap);
  k.setArg(3, as);
  k.setArg(4, params_);
  if (flags) k.setArg(5, *flags);
  rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(round_up(p.lat.low_w, 64), p.lat.low_h),
                                   cl::NDRange(64, 1));
}

void ReconstructPass::run_converged(const cl::Buffer& u, cl::Buffer& a, cl::Buffer& ap, cl::Buffer& as,
                                    const ReconParams& p) {
  try {
    launch_lattice(converged_, u, a, ap, as, p, nullptr);
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reconstructing a frame on " + rt_.device_label());
  }
}

bool ReconstructPass::detect(const cl::Buffer& u, const cl::Buffer& a, const cl::Buffer& ap, const cl::Buffer& as,
                             cl::Buffer& flags, const ReconParams& p) {
  cl_int last = 0;
  try {
    launch_lattice(detect_, u, a, ap, as, p, &flags);
    rt_.queue().enqueueReadBuffer(flags, CL_TRUE, (std::size_t)p.tiles_w * p.tiles_h * sizeof(cl_int), sizeof last,
                                  &last);
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "looking for scene changes on " + rt_.device_label());
  }
  return last == p.stamp;
}

void ReconstructPass::copy_native(const cl::Buffer& u, std::size_t n, cl::Buffer& a) {
  copy_.setArg(0, u);
  copy_.setArg(1, (cl_ulong)n);
  copy_.setArg(2, a);
  const std::size_t items = (n + 15) / 16;
  rt_.queue().enqueueNDRangeKernel(copy_, cl::NullRange, cl::NDRange((items + 63) / 64 * 64), cl::NDRange(64));
}

}  // namespace amortile
