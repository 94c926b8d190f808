#include "amort/baselines.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "host/error.h"

namespace amortile {

const char* upscaler_name(Upscaler u) {
  switch (u) {
    case Upscaler::Nearest: return "nearest";
    case Upscaler::Bilinear: return "bilinear";
    case Upscaler::Fsr: return "fsr";
  }
  return "unknown";
}

Upscaler parse_upscaler(const std::string& s) {
  for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr})
    if (s == upscaler_name(u)) return u;
  throw InputError("upscaler '" + s + "' is not one of: nearest, bilinear, fsr");
}

namespace {

constexpr int kMaxSide = 32768;

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

void check_args(const RgbaImage& low, int out_w, int out_h, Upscaler u, const FsrOptions& fsr) {
  if (u != Upscaler::Nearest && u != Upscaler::Bilinear && u != Upscaler::Fsr)
    throw InputError("upscale: unknown upscaler " + std::to_string(static_cast<int>(u)) +
                     " (the choices: nearest, bilinear, fsr)");
  if (low.width <= 0 || low.height <= 0 || low.width > kMaxSide || low.height > kMaxSide)
    throw InputError("upscale: input image " + size_text(low.width, low.height) + ": width and height must be 1.." +
                     std::to_string(kMaxSide));
  if (low.pixels.size() != static_cast<std::size_t>(low.width) * low.height * 4)
    throw InputError("upscale: input image " + size_text(low.width, low.height) + " has " +
                     std::to_string(low.pixels.size()) + " bytes, not width*height*4 = " +
                     std::to_string(static_cast<std::size_t>(low.width) * low.height * 4));
  if (out_w <= 0 || out_h <= 0 || out_w > kMaxSide || out_h > kMaxSide)
    throw InputError("upscale: output size " + size_text(out_w, out_h) + ": width and height must be 1.." +
                     std::to_string(kMaxSide));
  if (u == Upscaler::Fsr) {
    if (out_w < low.width || out_h < low.height)
      throw InputError("upscale: fsr only upscales, but the output " + size_text(out_w, out_h) +
                       " is smaller than the input " + size_text(low.width, low.height) +
                       " on an axis (nearest and bilinear can downscale)");
    if (fsr.rcas && !(std::isfinite(fsr.sharpness) && fsr.sharpness >= 0.0f))
      throw InputError("upscale: fsr sharpness " + std::to_string(fsr.sharpness) +
                       " must be a finite number of stops >= 0 (0 = strongest; the default is 0.25)");
  }
}

// The constants both the kernels and the twins use, computed once on the host.
struct Consts {
  int in_w, in_h, out_w, out_h;
  float bx, by;           // bilinear: s = in / out
  float ex, ey, eox, eoy; // EASU: FsrEasuCon's con0 = (in * (1 / out), 0.5 * in * (1 / out) - 0.5)
  float sharp;            // RCAS: 2^-sharpness
};

Consts consts(const RgbaImage& low, int out_w, int out_h, const FsrOptions& fsr) {
  Consts c{};
  c.in_w = low.width;
  c.in_h = low.height;
  c.out_w = out_w;
  c.out_h = out_h;
  c.bx = static_cast<float>(low.width) / static_cast<float>(out_w);
  c.by = static_cast<float>(low.height) / static_cast<float>(out_h);
  const float rx = 1.0f / static_cast<float>(out_w), ry = 1.0f / static_cast<float>(out_h);
  c.ex = static_cast<float>(low.width) * rx;
  c.ey = static_cast<float>(low.height) * ry;
  c.eox = 0.5f * static_cast<float>(low.width) * rx - 0.5f;
  c.eoy = 0.5f * static_cast<float>(low.height) * ry - 0.5f;
  c.sharp = std::exp2(-fsr.sharpness);
  return c;
}

// ---- The twins: kernels/upscale.cl line by line ----

inline int clampi(int v, int n) { return std::min(std::max(v, 0), n - 1); }
inline std::uint8_t to_byte(float v) {
  return static_cast<std::uint8_t>(std::floor(std::fmin(std::fmax(v, 0.0f), 255.0f) + 0.5f));
}
inline std::uint8_t to_unorm8(float v) {
  return static_cast<std::uint8_t>(std::floor(std::fmin(std::fmax(v, 0.0f), 1.0f) * 255.0f + 0.5f));
}
inline float lerp(float a, float b, float t) { return a + (b - a) * t; }

struct Px {
  std::uint8_t r, g, b, a;
};
inline Px texel(const RgbaImage& im, int x, int y) {
  const std::uint8_t* p = &im.pixels[(static_cast<std::size_t>(y) * im.width + x) * 4];
  return Px{p[0], p[1], p[2], p[3]};
}
inline void put(RgbaImage& im, int x, int y, Px p) {
  std::uint8_t* q = &im.pixels[(static_cast<std::size_t>(y) * im.width + x) * 4];
  q[0] = p.r;
  q[1] = p.g;
  q[2] = p.b;
  q[3] = p.a;
}

// float3 as OpenCL computes it: component by component.
struct F3 {
  float x, y, z;
};
inline F3 operator*(F3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
inline F3& operator+=(F3& a, F3 b) {
  a.x = a.x + b.x;
  a.y = a.y + b.y;
  a.z = a.z + b.z;
  return a;
}
inline F3 vmin(F3 a, F3 b) { return {std::fmin(a.x, b.x), std::fmin(a.y, b.y), std::fmin(a.z, b.z)}; }
inline F3 vmax(F3 a, F3 b) { return {std::fmax(a.x, b.x), std::fmax(a.y, b.y), std::fmax(a.z, b.z)}; }

void nearest_cpu(const RgbaImage& in, RgbaImage& out, const Consts& c) {
  for (int y = 0; y < c.out_h; ++y) {
    const int sy = static_cast<int>((static_cast<long long>(2 * y + 1) * c.in_h) / (2LL * c.out_h));
    for (int x = 0; x < c.out_w; ++x) {
      const int sx = static_cast<int>((static_cast<long long>(2 * x + 1) * c.in_w) / (2LL * c.out_w));
      put(out, x, y, texel(in, clampi(sx, c.in_w), clampi(sy, c.in_h)));
    }
  }
}

void bilinear_cpu(const RgbaImage& in, RgbaImage& out, const Consts& c) {
  for (int y = 0; y < c.out_h; ++y) {
    const float v = (static_cast<float>(y) + 0.5f) * c.by - 0.5f;
    const float fv = std::floor(v);
    const float ty = v - fv;
    const int y0 = clampi(static_cast<int>(fv), c.in_h), y1 = clampi(static_cast<int>(fv) + 1, c.in_h);
    for (int x = 0; x < c.out_w; ++x) {
      const float u = (static_cast<float>(x) + 0.5f) * c.bx - 0.5f;
      const float fu = std::floor(u);
      const float tx = u - fu;
      const int x0 = clampi(static_cast<int>(fu), c.in_w), x1 = clampi(static_cast<int>(fu) + 1, c.in_w);
      const Px p00 = texel(in, x0, y0), p10 = texel(in, x1, y0), p01 = texel(in, x0, y1), p11 = texel(in, x1, y1);
      auto ch = [&](std::uint8_t a00, std::uint8_t a10, std::uint8_t a01, std::uint8_t a11) {
        const float top = lerp(a00, a10, tx);
        const float bot = lerp(a01, a11, tx);
        return to_byte(lerp(top, bot, ty));
      };
      put(out, x, y,
          Px{ch(p00.r, p10.r, p01.r, p11.r), ch(p00.g, p10.g, p01.g, p11.g), ch(p00.b, p10.b, p01.b, p11.b),
             ch(p00.a, p10.a, p01.a, p11.a)});
    }
  }
}

inline F3 rgb01(Px p) {
  return {static_cast<float>(p.r) / 255.0f, static_cast<float>(p.g) / 255.0f, static_cast<float>(p.b) / 255.0f};
}
inline float luma2(Px c) { return static_cast<float>(int{c.r} + 2 * int{c.g} + int{c.b}) / 510.0f; }

// One axis of a gradient: lo, mid, hi are the lumas before, at and after the centre texel.
inline void easu_axis(float& dir, float& len, float w, float lo, float mid, float hi) {
  const float m = std::fmax(std::fabs(hi - mid), std::fabs(mid - lo));
  const float d = hi - lo;
  dir += d * w;
  float l = m > 0.0f ? std::fmin(std::fabs(d) / m, 1.0f) : 0.0f;
  l *= l;
  len += l * w;
}
inline void easu_set(float& dir_x, float& dir_y, float& len, float w, float lA, float lB, float lC, float lD,
                     float lE) {
  easu_axis(dir_x, len, w, lB, lC, lD);
  easu_axis(dir_y, len, w, lA, lC, lE);
}

inline void easu_tap(F3& acc, float& acc_w, float ox, float oy, float dir_x, float dir_y, float len_x, float len_y,
                     float lob, float clp, F3 c) {
  float vx = (ox * dir_x) + (oy * dir_y);
  float vy = (ox * (-dir_y)) + (oy * dir_x);
  vx *= len_x;
  vy *= len_y;
  float d2 = vx * vx + vy * vy;
  d2 = std::fmin(d2, clp);
  float wB = 0.4f * d2 + -1.0f;
  float wA = lob * d2 + -1.0f;
  wB *= wB;
  wA *= wA;
  wB = 1.5625f * wB + -0.5625f;
  const float w = wB * wA;
  acc += c * w;
  acc_w += w;
}

struct F4 {
  float r, g, b, a;
};

// EASU for output pixel (x, y): RGB 0..1 after deringing, and the alpha byte.
inline void easu_pixel(const RgbaImage& in, const Consts& c, int x, int y, F3& pix, std::uint8_t& alpha) {
  float ppx = static_cast<float>(x) * c.ex + c.eox;
  float ppy = static_cast<float>(y) * c.ey + c.eoy;
  const float fpx = std::floor(ppx), fpy = std::floor(ppy);
  ppx -= fpx;
  ppy -= fpy;
  const int fx = static_cast<int>(fpx), fy = static_cast<int>(fpy);
  const int c0 = clampi(fx - 1, c.in_w), c1 = clampi(fx, c.in_w), c2 = clampi(fx + 1, c.in_w),
            c3 = clampi(fx + 2, c.in_w);
  const int r0 = clampi(fy - 1, c.in_h), r1 = clampi(fy, c.in_h), r2 = clampi(fy + 1, c.in_h),
            r3 = clampi(fy + 2, c.in_h);
  const Px bb = texel(in, c1, r0), cb = texel(in, c2, r0);
  const Px eb = texel(in, c0, r1), fb = texel(in, c1, r1), gb = texel(in, c2, r1), hb = texel(in, c3, r1);
  const Px ib = texel(in, c0, r2), jb = texel(in, c1, r2), kb = texel(in, c2, r2), lb = texel(in, c3, r2);
  const Px nb = texel(in, c1, r3), ob = texel(in, c2, r3);
  const F3 b = rgb01(bb), cc = rgb01(cb), e = rgb01(eb), f = rgb01(fb), g = rgb01(gb), h = rgb01(hb),
           i = rgb01(ib), j = rgb01(jb), k = rgb01(kb), l = rgb01(lb), n = rgb01(nb), o = rgb01(ob);
  const float bL = luma2(bb), cL = luma2(cb), eL = luma2(eb), fL = luma2(fb), gL = luma2(gb), hL = luma2(hb),
              iL = luma2(ib), jL = luma2(jb), kL = luma2(kb), lL = luma2(lb), nL = luma2(nb), oL = luma2(ob);
  float dir_x = 0.0f, dir_y = 0.0f, len = 0.0f;
  easu_set(dir_x, dir_y, len, (1.0f - ppx) * (1.0f - ppy), bL, eL, fL, gL, jL);
  easu_set(dir_x, dir_y, len, ppx * (1.0f - ppy), cL, fL, gL, hL, kL);
  easu_set(dir_x, dir_y, len, (1.0f - ppx) * ppy, fL, iL, jL, kL, nL);
  easu_set(dir_x, dir_y, len, ppx * ppy, gL, jL, kL, lL, oL);
  float dirR = dir_x * dir_x + dir_y * dir_y;
  const bool zro = dirR < (1.0f / 32768.0f);
  dirR = zro ? 1.0f : 1.0f / std::sqrt(dirR);
  dir_x = zro ? 1.0f : dir_x;
  dir_x *= dirR;
  dir_y *= dirR;
  len = len * 0.5f;
  len *= len;
  const float stretch = (dir_x * dir_x + dir_y * dir_y) / std::fmax(std::fabs(dir_x), std::fabs(dir_y));
  const float len_x = 1.0f + (stretch - 1.0f) * len;
  const float len_y = 1.0f + -0.5f * len;
  const float lob = 0.5f + -0.29f * len;
  const float clp = 1.0f / lob;
  const F3 min4 = vmin(vmin(f, vmin(g, j)), k);
  const F3 max4 = vmax(vmax(f, vmax(g, j)), k);
  F3 acc{0.0f, 0.0f, 0.0f};
  float acc_w = 0.0f;
  easu_tap(acc, acc_w, 0.0f - ppx, -1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, b);
  easu_tap(acc, acc_w, 1.0f - ppx, -1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, cc);
  easu_tap(acc, acc_w, -1.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, i);
  easu_tap(acc, acc_w, 0.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, j);
  easu_tap(acc, acc_w, 0.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, f);
  easu_tap(acc, acc_w, -1.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, e);
  easu_tap(acc, acc_w, 1.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, k);
  easu_tap(acc, acc_w, 2.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, l);
  easu_tap(acc, acc_w, 2.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, h);
  easu_tap(acc, acc_w, 1.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, g);
  easu_tap(acc, acc_w, 1.0f - ppx, 2.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, o);
  easu_tap(acc, acc_w, 0.0f - ppx, 2.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, n);
  pix = vmin(max4, vmax(min4, acc * (1.0f / acc_w)));
  const float a_top = lerp(static_cast<float>(fb.a), static_cast<float>(gb.a), ppx);
  const float a_bot = lerp(static_cast<float>(jb.a), static_cast<float>(kb.a), ppx);
  alpha = to_byte(lerp(a_top, a_bot, ppy));
}

inline float rcas_lobe(float mn4, float mx4) {
  float lobe = -std::numeric_limits<float>::infinity();
  if (mx4 != 0.0f) lobe = -(mn4 / (4.0f * mx4));
  if (mn4 != 1.0f) lobe = std::fmax(lobe, (1.0f - mx4) / (4.0f * mn4 + -4.0f));
  return lobe;
}
inline float rcas_out(float lobe, float b, float d, float e, float f, float h) {
  return (lobe * b + lobe * d + lobe * h + lobe * f + e) / (4.0f * lobe + 1.0f);
}

void fsr_cpu(const RgbaImage& in, RgbaImage& out, const Consts& c, bool rcas) {
  const int W = c.out_w, H = c.out_h;
  std::vector<F4> mid(rcas ? static_cast<std::size_t>(W) * H : 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      F3 pix;
      std::uint8_t alpha;
      easu_pixel(in, c, x, y, pix, alpha);
      if (rcas)
        mid[static_cast<std::size_t>(y) * W + x] = F4{pix.x, pix.y, pix.z, static_cast<float>(alpha)};
      else
        put(out, x, y, Px{to_unorm8(pix.x), to_unorm8(pix.y), to_unorm8(pix.z), alpha});
    }
  if (!rcas) return;
  auto at = [&](int x, int y) -> const F4& { return mid[static_cast<std::size_t>(y) * W + x]; };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const F4& b = at(x, clampi(y - 1, H));
      const F4& d = at(clampi(x - 1, W), y);
      const F4& e = at(x, y);
      const F4& f = at(clampi(x + 1, W), y);
      const F4& h = at(x, clampi(y + 1, H));
      auto mn = [&](float F4::*m) { return std::fmin(std::fmin(b.*m, std::fmin(d.*m, f.*m)), h.*m); };
      auto mx = [&](float F4::*m) { return std::fmax(std::fmax(b.*m, std::fmax(d.*m, f.*m)), h.*m); };
      const float lR = rcas_lobe(mn(&F4::r), mx(&F4::r));
      const float lG = rcas_lobe(mn(&F4::g), mx(&F4::g));
      const float lB = rcas_lobe(mn(&F4::b), mx(&F4::b));
      const float lobe = std::fmax(-0.1875f, std::fmin(std::fmax(lR, std::fmax(lG, lB)), 0.0f)) * c.sharp;
      put(out, x, y,
          Px{to_unorm8(rcas_out(lobe, b.r, d.r, e.r, f.r, h.r)), to_unorm8(rcas_out(lobe, b.g, d.g, e.g, f.g, h.g)),
             to_unorm8(rcas_out(lobe, b.b, d.b, e.b, f.b, h.b)), static_cast<std::uint8_t>(e.a)});
    }
}


}  // namespace

RgbaImage upscale_cpu(const RgbaImage& low, int out_w, int out_h, Upscaler u, const FsrOptions& fsr) {
  check_args(low, out_w, out_h, u, fsr);
  const Consts c = consts(low, out_w, out_h, fsr);
  RgbaImage out = blank_image(out_w, out_h);
  switch (u) {
    case Upscaler::Nearest: nearest_cpu(low, out, c); break;
    case Upscaler::Bilinear: bilinear_cpu(low, out, c); break;
    case Upscaler::Fsr: fsr_cpu(low, out, c, fsr.rcas); break;
  }
  return out;
}

// ---- The device pass ----

UpscalePass::UpscalePass(Runtime& rt)
    : rt_(rt),
      nearest_(rt.kernel("upscale.cl", "upscale_nearest")),
      bilinear_(rt.kernel("upscale.cl", "upscale_bilinear")),
      easu_(rt.kernel("upscale.cl", "fsr_easu")),
      rcas_(rt.kernel("upscale.cl", "fsr_rcas")) {}

RgbaImage UpscalePass::run(const RgbaImage& low, int out_w, int out_h, Upscaler u, const FsrOptions& fsr) {
  check_args(low, out_w, out_h, u, fsr);
  const Consts c = consts(low, out_w, out_h, fsr);
  const bool use_mid = u == Upscaler::Fsr && fsr.rcas;
  const std::size_t in_bytes = low.pixels.size();
  const std::size_t out_bytes = static_cast<std::size_t>(out_w) * out_h * 4;
  const std::size_t mid_bytes = static_cast<std::size_t>(out_w) * out_h * 4 * sizeof(cl_float);
  RgbaImage out = blank_image(out_w, out_h);
  try {
    cl::CommandQueue& q = rt_.queue();
    // A buffer is replaced only when its size changes, and only once the queue no longer uses it.
    auto ensure = [&](cl::Buffer& buf, std::size_t& have, std::size_t bytes, cl_mem_flags flags) {
      if (bytes == have) return;
      q.finish();
      buf = cl::Buffer();
      have = 0;   // stays 0 if the allocation throws
      buf = rt_.buffer(flags, bytes);
      have = bytes;
    };
    ensure(in_, in_bytes_, in_bytes, CL_MEM_READ_ONLY);
    ensure(out_, out_bytes_, out_bytes, CL_MEM_READ_WRITE);
    if (use_mid) ensure(mid_, mid_bytes_, mid_bytes, CL_MEM_READ_WRITE);
    q.enqueueWriteBuffer(in_, CL_FALSE, 0, in_bytes, low.pixels.data());
    const cl::NDRange global(round_up(static_cast<std::size_t>(out_w), 64), static_cast<std::size_t>(out_h));
    const cl::NDRange local(64, 1);
    switch (u) {
      case Upscaler::Nearest:
        set_args(nearest_, in_, c.in_w, c.in_h, c.out_w, c.out_h, out_);
        q.enqueueNDRangeKernel(nearest_, cl::NullRange, global, local);
        break;
      case Upscaler::Bilinear:
        set_args(bilinear_, in_, c.in_w, c.in_h, c.out_w, c.out_h, c.bx, c.by, out_);
        q.enqueueNDRangeKernel(bilinear_, cl::NullRange, global, local);
        break;
      case Upscaler::Fsr:
        // The buffer not written (mid when RCAS follows, else out) may be any buffer.
        set_args(easu_, in_, c.in_w, c.in_h, c.out_w, c.out_h, c.ex, c.ey, c.eox, c.eoy, cl_int(use_mid ? 0 : 1), out_,
                 use_mid ? mid_ : out_);
        q.enqueueNDRangeKernel(easu_, cl::NullRange, global, local);
        if (use_mid) {
          set_args(rcas_, mid_, c.out_w, c.out_h, c.sharp, out_);
          q.enqueueNDRangeKernel(rcas_, cl::NullRange, global, local);
        }
        break;
    }
    q.enqueueReadBuffer(out_, CL_TRUE, 0, out_bytes, out.pixels.data());
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, std::string("upscaling ") + size_text(low.width, low.height) + " to " +
                            size_text(out_w, out_h) + " (" + upscaler_name(u) + ") on " + rt_.device_label());
  }
  return out;
}

}  // namespace amortile
