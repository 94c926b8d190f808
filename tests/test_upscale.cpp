// Upscaling baselines (amort/baselines.h): nearest and bilinear against cases worked out by hand,
// the kernels against their CPU twins bit for bit, FSR 1 against an independent double-precision
// EASU + RCAS written from the published description, and FSR's properties (constant images stay
// constant, EASU stays within its inner 2x2, step edges stay monotonic and end up sharper than
// bilinear, RCAS weakens with its sharpness in stops), and the argument checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "amort/baselines.h"
#include "tests/live_buffers.h"
#include "host/error.h"

namespace amortile {
namespace {

Runtime& rt() { return Runtime::shared(); }
UpscalePass& pass() {
  static UpscalePass p(rt());
  return p;
}

using Px = std::array<int, 4>;

void set(RgbaImage& im, int x, int y, Px p) {
  for (int c = 0; c < 4; ++c) im.pixels[(static_cast<std::size_t>(y) * im.width + x) * 4 + c] = (std::uint8_t)p[c];
}
int at(const RgbaImage& im, int x, int y, int c) {
  return im.pixels[(static_cast<std::size_t>(y) * im.width + x) * 4 + c];
}
Px px(const RgbaImage& im, int x, int y) { return {at(im, x, y, 0), at(im, x, y, 1), at(im, x, y, 2), at(im, x, y, 3)}; }

// A grey ramp of the given values, one row, opaque.
RgbaImage row(const std::vector<int>& v) {
  RgbaImage im = blank_image((int)v.size(), 1);
  for (int x = 0; x < (int)v.size(); ++x) set(im, x, 0, {v[x], v[x], v[x], 255});
  return im;
}

// Smooth waves, hard-edged blocks and some noise: every kind of structure EASU and RCAS react to.
RgbaImage random_image(int w, int h, unsigned seed, bool random_alpha) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double fx = 0.2 + 0.8 * u01(gen), fy = 0.2 + 0.8 * u01(gen);
  RgbaImage im = blank_image(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      Px p;
      for (int c = 0; c < 3; ++c) {
        double v = 128 + 110 * std::sin(fx * x * (c + 1) * 0.5 + fy * y + c);
        if (((x / 5 + y / 3 + c) % 4) == 0) v = 255 - v;   // blocks with hard edges
        if (u01(gen) < 0.15) v = 255 * u01(gen);           // noise
        p[c] = std::clamp((int)std::lround(v), 0, 255);
      }
      p[3] = random_alpha ? (int)(u01(gen) * 256) % 256 : 255;
      set(im, x, y, p);
    }
  return im;
}

int max_diff(const RgbaImage& a, const RgbaImage& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  int m = 0;
  for (std::size_t i = 0; i < std::min(a.pixels.size(), b.pixels.size()); ++i)
    m = std::max(m, std::abs((int)a.pixels[i] - (int)b.pixels[i]));
  return m;
}

// ---- Nearest and bilinear, by hand ----

TEST(UpscaleHand, Bilinear2x2To4x4) {
  // s = 2/4 = 0.5 on both axes; u = (ip + 0.5) * 0.5 - 0.5 = -0.25, 0.25, 0.75, 1.25, so the weights
  // of texels (0, 1) are (1, 0) [clamped: both taps are texel 0], (0.75, 0.25), (0.25, 0.75),
  // (0, 1) [clamped]. With R = 0, 160 (top row), 64, 240 (bottom row):
  //   top row out:    0, 40, 120, 160          (0.75*0 + 0.25*160 = 40, ...)
  //   bottom row out: 64, 108, 196, 240        (64 + 0.25*176 = 108, ...)
  //   out row 1 = 0.75 top + 0.25 bottom: 16, 57, 139, 180
  //   out row 2 = 0.25 top + 0.75 bottom: 48, 91, 177, 220
  // All exact in binary (multiples of 1/16, no ties). G = 7 everywhere, B = 240 - R, A = 255 - R
  // (the weights sum to 1, so those channels come out as 240 - R', 255 - R').
  RgbaImage in = blank_image(2, 2);
  const int r[2][2] = {{0, 160}, {64, 240}};
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) set(in, x, y, {r[y][x], 7, 240 - r[y][x], 255 - r[y][x]});
  const int want[4][4] = {{0, 40, 120, 160}, {16, 57, 139, 180}, {48, 91, 177, 220}, {64, 108, 196, 240}};
  for (const RgbaImage& out : {upscale_cpu(in, 4, 4, Upscaler::Bilinear), pass().run(in, 4, 4, Upscaler::Bilinear)}) {
    ASSERT_EQ(out.width, 4);
    ASSERT_EQ(out.height, 4);
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x)
        EXPECT_EQ(px(out, x, y), (Px{want[y][x], 7, 240 - want[y][x], 255 - want[y][x]})) << x << "," << y;
  }
}

TEST(UpscaleHand, Nearest2x2To4x4) {
  // floor((ip + 0.5) * 2 / 4) = 0, 0, 1, 1: every texel becomes a 2x2 block, alpha included.
  RgbaImage in = blank_image(2, 2);
  const Px t[2][2] = {{Px{1, 2, 3, 4}, Px{50, 60, 70, 80}}, {Px{200, 0, 9, 255}, Px{13, 14, 15, 16}}};
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) set(in, x, y, t[y][x]);
  for (const RgbaImage& out : {upscale_cpu(in, 4, 4, Upscaler::Nearest), pass().run(in, 4, 4, Upscaler::Nearest)})
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x) EXPECT_EQ(px(out, x, y), t[y / 2][x / 2]) << x << "," << y;
}

TEST(UpscaleHand, Row3To7) {
  // s = 3/7. u = (ip + 0.5) * 3/7 - 0.5 = (3 ip - 2) / 7 = -2/7, 1/7, 4/7, 1, 10/7, 13/7, 16/7.
  // Bilinear on (0, 70, 140): 0 [clamped], 70/7 = 10, 40, 70, 70 + 3/7*70 = 100, 70 + 6/7*70 = 130,
  // 140 [clamped]. Nearest: floor((ip + 0.5) * 3/7) = floor(3/14, 9/14, 15/14, 21/14 = 1.5, 27/14,
  // 33/14, 39/14) = 0, 0, 1, 1, 1, 2, 2.
  const RgbaImage in = row({0, 70, 140});
  const std::vector<int> bil = {0, 10, 40, 70, 100, 130, 140};
  const std::vector<int> near = {0, 0, 70, 70, 70, 140, 140};
  for (bool device : {false, true}) {
    const RgbaImage b = device ? pass().run(in, 7, 1, Upscaler::Bilinear) : upscale_cpu(in, 7, 1, Upscaler::Bilinear);
    const RgbaImage n = device ? pass().run(in, 7, 1, Upscaler::Nearest) : upscale_cpu(in, 7, 1, Upscaler::Nearest);
    for (int x = 0; x < 7; ++x) {
      EXPECT_EQ(px(b, x, 0), (Px{bil[x], bil[x], bil[x], 255})) << "bilinear x=" << x << " device=" << device;
      EXPECT_EQ(px(n, x, 0), (Px{near[x], near[x], near[x], 255})) << "nearest x=" << x << " device=" << device;
    }
  }
}

TEST(UpscaleHand, DownscaleAndRounding) {
  // 4 -> 2: s = 2, u = 2 ip + 0.5: the mean of texels (0, 1) and (2, 3): (10 + 30) / 2 = 20 and
  // (50 + 91) / 2 = 70.5, rounded half up to 71. Nearest: floor((ip + 0.5) * 2) = 1, 3.
  const RgbaImage in = row({10, 30, 50, 91});
  for (bool device : {false, true}) {
    const RgbaImage b = device ? pass().run(in, 2, 1, Upscaler::Bilinear) : upscale_cpu(in, 2, 1, Upscaler::Bilinear);
    const RgbaImage n = device ? pass().run(in, 2, 1, Upscaler::Nearest) : upscale_cpu(in, 2, 1, Upscaler::Nearest);
    EXPECT_EQ(at(b, 0, 0, 0), 20);
    EXPECT_EQ(at(b, 1, 0, 0), 71);
    EXPECT_EQ(at(n, 0, 0, 0), 30);
    EXPECT_EQ(at(n, 1, 0, 0), 91);
  }
}

// Bilinear against a plain double-precision formula at many sizes: equal, except that a value
// that is exactly a tie (x.5) may round either way in float.
TEST(UpscaleHand, BilinearMatchesDoubleFormula) {
  const RgbaImage in = random_image(19, 11, 7, true);
  for (auto [ow, oh] : std::vector<std::pair<int, int>>{{38, 22}, {29, 17}, {33, 14}, {76, 44}, {12, 7}}) {
    const RgbaImage out = upscale_cpu(in, ow, oh, Upscaler::Bilinear);
    for (int y = 0; y < oh; ++y)
      for (int x = 0; x < ow; ++x) {
        const double u = (x + 0.5) * in.width / ow - 0.5, v = (y + 0.5) * in.height / oh - 0.5;
        const int x0 = (int)std::floor(u), y0 = (int)std::floor(v);
        const double tx = u - x0, ty = v - y0;
        auto tex = [&](int xx, int yy, int c) {
          return (double)at(in, std::clamp(xx, 0, in.width - 1), std::clamp(yy, 0, in.height - 1), c);
        };
        for (int c = 0; c < 4; ++c) {
          const double want = (1 - ty) * ((1 - tx) * tex(x0, y0, c) + tx * tex(x0 + 1, y0, c)) +
                              ty * ((1 - tx) * tex(x0, y0 + 1, c) + tx * tex(x0 + 1, y0 + 1, c));
          // Exact unless the value is (within rounding) a tie, x.5, which float may round either way.
          const bool tie = std::abs(want - std::floor(want) - 0.5) < 1e-4;
          const int got = at(out, x, y, c);
          if (tie)
            EXPECT_TRUE(got == (int)std::floor(want) || got == (int)std::floor(want) + 1) << x << "," << y;
          else
            EXPECT_EQ(got, (int)std::floor(want + 0.5)) << ow << "x" << oh << " at " << x << "," << y << " c" << c;
        }
      }
  }
}

// ---- Device against CPU twin ----

struct Case {
  int in_w, in_h, out_w, out_h;
};
std::vector<Case> twin_cases() {
  std::vector<Case> cs;
  const std::pair<double, double> factors[] = {{2.0, 2.0}, {1.5, 1.5}, {1.7, 1.7}, {1.3, 1.3}, {4.0, 4.0},
                                               {1.7, 1.3}, {2.0, 1.5}, {1.0, 1.0}, {3.1, 1.05}};
  const std::pair<int, int> inputs[] = {{37, 23}, {16, 9}};
  for (auto [iw, ih] : inputs)
    for (auto [fx, fy] : factors) cs.push_back({iw, ih, (int)std::lround(iw * fx), (int)std::lround(ih * fy)});
  cs.push_back({1, 1, 3, 2});   // every tap clamped
  cs.push_back({1, 5, 4, 9});
  cs.push_back({70, 2, 131, 5});
  return cs;
}

TEST(UpscaleTwin, DeviceEqualsCpuBitForBit) {
  const auto cases = twin_cases();
  unsigned seed = 1;
  for (const Case& k : cases) {
    const RgbaImage in = random_image(k.in_w, k.in_h, seed, seed % 2 == 0);
    ++seed;
    for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr})
      for (int variant = 0; variant < (u == Upscaler::Fsr ? 3 : 1); ++variant) {
        FsrOptions o;
        if (variant == 1) o.sharpness = 0.0f;
        if (variant == 2) o.rcas = false;
        const RgbaImage cpu = upscale_cpu(in, k.out_w, k.out_h, u, o);
        const RgbaImage dev = pass().run(in, k.out_w, k.out_h, u, o);
        ASSERT_EQ(dev.width, k.out_w);
        ASSERT_EQ(dev.height, k.out_h);
        EXPECT_TRUE(cpu.pixels == dev.pixels)
            << upscaler_name(u) << " variant " << variant << " " << k.in_w << "x" << k.in_h << " -> " << k.out_w << "x"
            << k.out_h << ": max difference " << max_diff(cpu, dev);
      }
  }
  // Downscaling, nearest and bilinear only.
  const RgbaImage in = random_image(41, 29, 99, true);
  for (auto [ow, oh] : std::vector<std::pair<int, int>>{{20, 14}, {29, 13}, {7, 29}})
    for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear})
      EXPECT_TRUE(upscale_cpu(in, ow, oh, u).pixels == pass().run(in, ow, oh, u).pixels) << upscaler_name(u) << ow << "x" << oh;
}

TEST(UpscaleTwin, BuffersReusedForTheSameSizes) {
  UpscalePass p(rt());
  const RgbaImage in = random_image(30, 20, 5, false);
  p.run(in, 60, 40, Upscaler::Fsr);
  rt().queue().finish();
  const long live = rt().live_buffers();
  for (int i = 0; i < 5; ++i)
    for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr}) p.run(in, 60, 40, u);
  EXPECT_EQ(settled_live_buffers(rt(), live), live);
  // A new size replaces the buffers rather than adding to them. (Each kernel is run once more:
  // some OpenCL implementations, Rusticl for one, keep a buffer alive while a kernel still has it
  // as an argument.)
  for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr}) p.run(in, 45, 30, u);
  EXPECT_EQ(settled_live_buffers(rt(), live), live);
}

// ---- FSR against an independent double-precision implementation ----

// EASU and RCAS straight from the published description, in double, taps from a table. The
// sample position uses FSR's float constants (in * (1 / out), 0.5 * in * (1 / out) - 0.5), so that
// floor() picks the same texels; everything after it is double.
struct RefFsr {
  int W, H;
  std::vector<std::array<double, 3>> easu;   // 0..1
  std::vector<int> alpha;
};

RefFsr ref_easu(const RgbaImage& in, int W, int H) {
  RefFsr r{W, H, std::vector<std::array<double, 3>>((std::size_t)W * H), std::vector<int>((std::size_t)W * H)};
  const float rx = 1.0f / (float)W, ry = 1.0f / (float)H;
  const float sx = (float)in.width * rx, sy = (float)in.height * ry;
  const float ox = 0.5f * (float)in.width * rx - 0.5f, oy = 0.5f * (float)in.height * ry - 0.5f;
  auto rgb = [&](int x, int y, int c) {
    return at(in, std::clamp(x, 0, in.width - 1), std::clamp(y, 0, in.height - 1), c) / 255.0;
  };
  // 0.5 R + G + 0.5 B, from the integers so that equal lumas are equal (see kernels/upscale.cl).
  auto luma = [&](int x, int y) {
    auto b = [&](int c) { return at(in, std::clamp(x, 0, in.width - 1), std::clamp(y, 0, in.height - 1), c); };
    return (b(0) + 2 * b(1) + b(2)) / 510.0;
  };
  // The 12 taps relative to f: rows -1..2 of the 4x4 without its corners.
  std::vector<std::pair<int, int>> taps;
  for (int dy = -1; dy <= 2; ++dy)
    for (int dx = -1; dx <= 2; ++dx)
      if (!((dx == -1 || dx == 2) && (dy == -1 || dy == 2))) taps.push_back({dx, dy});
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float pxf = (float)x * sx + ox, pyf = (float)y * sy + oy;
      const int fx = (int)std::floor(pxf), fy = (int)std::floor(pyf);
      const double tx = (double)pxf - fx, ty = (double)pyf - fy;
      // Direction and length: the '+' gradients at f, g, j, k, weighted bilinearly.
      double dirx = 0, diry = 0, len = 0;
      for (int q = 0; q < 4; ++q) {
        const int cx = fx + (q & 1), cy = fy + (q >> 1);
        const double w = ((q & 1) ? tx : 1 - tx) * ((q >> 1) ? ty : 1 - ty);
        const double C = luma(cx, cy);
        for (int axis = 0; axis < 2; ++axis) {
          const double before = axis ? luma(cx, cy - 1) : luma(cx - 1, cy);
          const double after = axis ? luma(cx, cy + 1) : luma(cx + 1, cy);
          const double m = std::max(std::abs(after - C), std::abs(C - before));
          const double d = after - before;
          const double l = m > 0 ? std::min(std::abs(d) / m, 1.0) : 0.0;
          (axis ? diry : dirx) += d * w;
          len += l * l * w;
        }
      }
      const double n2 = dirx * dirx + diry * diry;
      if (n2 < 1.0 / 32768.0) {
        dirx = 1;   // FSR's near-zero fallback: (1, dir.y), not renormalised
      } else {
        dirx /= std::sqrt(n2);
        diry /= std::sqrt(n2);
      }
      len = (len / 2) * (len / 2);
      const double stretch = (dirx * dirx + diry * diry) / std::max(std::abs(dirx), std::abs(diry));
      const double lx = 1 + (stretch - 1) * len, ly = 1 - 0.5 * len;
      const double lob = 0.5 - 0.29 * len, clip = 1 / lob;
      std::array<double, 3> acc{0, 0, 0};
      double wsum = 0;
      for (auto [dx, dy] : taps) {
        const double ox2 = dx - tx, oy2 = dy - ty;
        const double vx = (ox2 * dirx + oy2 * diry) * lx, vy = (-ox2 * diry + oy2 * dirx) * ly;
        const double d2 = std::min(vx * vx + vy * vy, clip);
        const double w = (25.0 / 16 * (0.4 * d2 - 1) * (0.4 * d2 - 1) - 9.0 / 16) * (lob * d2 - 1) * (lob * d2 - 1);
        for (int c = 0; c < 3; ++c) acc[c] += w * rgb(fx + dx, fy + dy, c);
        wsum += w;
      }
      auto& o = r.easu[(std::size_t)y * W + x];
      for (int c = 0; c < 3; ++c) {
        double lo = 1, hi = 0;
        for (int q = 0; q < 4; ++q) {
          lo = std::min(lo, rgb(fx + (q & 1), fy + (q >> 1), c));
          hi = std::max(hi, rgb(fx + (q & 1), fy + (q >> 1), c));
        }
        o[c] = std::clamp(acc[c] / wsum, lo, hi);
      }
      auto A = [&](int dx, int dy) { return (double)at(in, std::clamp(fx + dx, 0, in.width - 1), std::clamp(fy + dy, 0, in.height - 1), 3); };
      const double a = (1 - ty) * ((1 - tx) * A(0, 0) + tx * A(1, 0)) + ty * ((1 - tx) * A(0, 1) + tx * A(1, 1));
      r.alpha[(std::size_t)y * W + x] = (int)std::floor(a + 0.5);
    }
  return r;
}

int unorm8(double v) { return (int)std::floor(std::clamp(v, 0.0, 1.0) * 255 + 0.5); }

RgbaImage ref_fsr(const RgbaImage& in, int W, int H, const FsrOptions& o) {
  const RefFsr e = ref_easu(in, W, H);
  RgbaImage out = blank_image(W, H);
  auto E = [&](int x, int y) { return e.easu[(std::size_t)std::clamp(y, 0, H - 1) * W + std::clamp(x, 0, W - 1)]; };
  const double sharp = std::exp2(-(double)o.sharpness);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      Px p{0, 0, 0, e.alpha[(std::size_t)y * W + x]};
      if (!o.rcas) {
        for (int c = 0; c < 3; ++c) p[c] = unorm8(E(x, y)[c]);
      } else {
        const std::array<double, 3> ring[4] = {E(x, y - 1), E(x - 1, y), E(x + 1, y), E(x, y + 1)};
        double lobe = -std::numeric_limits<double>::infinity();
        for (int c = 0; c < 3; ++c) {
          double mn = 1, mx = 0;
          for (auto& t : ring) mn = std::min(mn, t[c]), mx = std::max(mx, t[c]);
          // The most negative weight that does not push the cross below 0 or above 1; a 0/0 bound
          // does not constrain.
          double l = -std::numeric_limits<double>::infinity();
          if (mx > 0) l = std::max(l, -mn / (4 * mx));
          if (mn < 1) l = std::max(l, (1 - mx) / (4 * mn - 4));
          lobe = std::max(lobe, l);
        }
        lobe = std::clamp(lobe, -0.1875, 0.0) * sharp;
        for (int c = 0; c < 3; ++c) {
          double s = 0;
          for (auto& t : ring) s += t[c];
          p[c] = unorm8((lobe * s + E(x, y)[c]) / (4 * lobe + 1));
        }
      }
      set(out, x, y, p);
    }
  return out;
}

TEST(UpscaleFsr, MatchesDoublePrecisionReference) {
  unsigned seed = 100;
  for (const Case& k : twin_cases()) {
    const RgbaImage in = random_image(k.in_w, k.in_h, seed++, true);
    for (FsrOptions o : {FsrOptions{}, FsrOptions{0.0f, true}, FsrOptions{1.0f, true}, FsrOptions{0.25f, false}}) {
      const RgbaImage got = upscale_cpu(in, k.out_w, k.out_h, Upscaler::Fsr, o);
      const RgbaImage want = ref_fsr(in, k.out_w, k.out_h, o);
      EXPECT_LE(max_diff(got, want), 1) << k.in_w << "x" << k.in_h << " -> " << k.out_w << "x" << k.out_h
                                        << " sharpness " << o.sharpness << " rcas " << o.rcas;
      int off = 0;
      for (std::size_t i = 0; i < got.pixels.size(); ++i) off += got.pixels[i] != want.pixels[i];
      EXPECT_LE(off, (int)got.pixels.size() / 400 + 4) << k.in_w << "x" << k.in_h << " -> " << k.out_w << "x" << k.out_h;
    }
  }
}

// ---- FSR properties ----

TEST(UpscaleFsr, ConstantImageStaysConstant) {
  const Px colours[] = {{0, 0, 0, 255}, {255, 255, 255, 255}, {1, 128, 254, 255}, {77, 3, 200, 90}, {128, 128, 128, 0}};
  for (const Px& c : colours) {
    RgbaImage in = blank_image(13, 7);
    for (int y = 0; y < 7; ++y)
      for (int x = 0; x < 13; ++x) set(in, x, y, c);
    for (auto [ow, oh] : std::vector<std::pair<int, int>>{{26, 14}, {17, 9}, {22, 12}, {13, 7}, {52, 28}})
      for (FsrOptions o : {FsrOptions{}, FsrOptions{0.0f, true}, FsrOptions{0.25f, false}}) {
        for (const RgbaImage& out : {upscale_cpu(in, ow, oh, Upscaler::Fsr, o), pass().run(in, ow, oh, Upscaler::Fsr, o)})
          for (int y = 0; y < oh; ++y)
            for (int x = 0; x < ow; ++x) ASSERT_EQ(px(out, x, y), c) << ow << "x" << oh << " at " << x << "," << y;
      }
  }
}

TEST(UpscaleFsr, EasuWithinInner2x2) {
  unsigned seed = 300;
  for (const Case& k : twin_cases()) {
    const RgbaImage in = random_image(k.in_w, k.in_h, seed++, false);
    const RgbaImage out = upscale_cpu(in, k.out_w, k.out_h, Upscaler::Fsr, FsrOptions{0.25f, false});
    int checked = 0;
    for (int y = 0; y < k.out_h; ++y)
      for (int x = 0; x < k.out_w; ++x) {
        // The sample position in texel-centre coordinates, (2 ip + 1) in / (2 out) - 1/2, exactly:
        // an integer n may come out of float as n or just below it, so either 2x2 square (from
        // n - 1 or from n) is allowed there; within a hair of an integer the pixel is skipped.
        auto firsts = [](int ip, int in_n, int out_n, std::vector<int>& f) {
          const long long num = (2LL * ip + 1) * in_n - out_n, den = 2LL * out_n;
          const double p = (double)num / (double)den;
          f.clear();
          if (num % den == 0) {
            f = {(int)(num / den) - 1, (int)(num / den)};
            return true;
          }
          if (std::abs(p - std::round(p)) < 1e-4) return false;
          f = {(int)std::floor(p)};
          return true;
        };
        std::vector<int> fxs, fys;
        if (!firsts(x, k.in_w, k.out_w, fxs) || !firsts(y, k.in_h, k.out_h, fys)) continue;
        for (int c = 0; c < 3; ++c) {
          const int v = at(out, x, y, c);
          bool inside = false;
          for (int fx : fxs)
            for (int fy : fys) {
              int lo = 255, hi = 0;
              for (int q = 0; q < 4; ++q) {
                const int t = at(in, std::clamp(fx + (q & 1), 0, k.in_w - 1), std::clamp(fy + (q >> 1), 0, k.in_h - 1), c);
                lo = std::min(lo, t);
                hi = std::max(hi, t);
              }
              inside = inside || (v >= lo && v <= hi);
            }
          ASSERT_TRUE(inside) << k.out_w << "x" << k.out_h << " at " << x << "," << y << " c" << c << " value " << v;
        }
        ++checked;
      }
    EXPECT_GT(checked, k.out_w * k.out_h / 2);
  }
}

// A step between columns 7 and 8 of a 16x8 image (or rows 3 and 4 when vertical), upscaled 2x.
RgbaImage step_image(bool vertical, int lo, int hi) {
  RgbaImage in = blank_image(16, 8);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 16; ++x) {
      const int v = (vertical ? y >= 4 : x >= 8) ? hi : lo;
      set(in, x, y, {v, v, v, 255});
    }
  return in;
}

// Along every line across the edge: non-decreasing? the blur, the sum of each pixel's distance to
// the nearer plateau, min(|v - lo|, |v - hi|); the pixels strictly between lo and hi; and the
// steepest step between neighbours. (Bilinear on this step: 40 .. 40 80 160 200 .. 200; EASU:
// 62 178; FSR: 33 57 185 208, the central step steeper with a slight halo either side.)
struct EdgeStats {
  bool monotonic = true;
  long blur = 0;
  int intermediate = 0;
  int steepest = 0;
};
EdgeStats edge_stats(const RgbaImage& out, bool vertical, int lo, int hi) {
  EdgeStats s;
  const int lines = vertical ? out.width : out.height, n = vertical ? out.height : out.width;
  for (int l = 0; l < lines; ++l)
    for (int i = 0; i < n; ++i) {
      const int v = vertical ? at(out, l, i, 1) : at(out, i, l, 1);
      const int prev = i > 0 ? (vertical ? at(out, l, i - 1, 1) : at(out, i - 1, l, 1)) : v;
      if (v < prev) s.monotonic = false;
      s.steepest = std::max(s.steepest, std::abs(v - prev));
      s.blur += std::min(std::abs(v - lo), std::abs(hi - v));
      s.intermediate += v > lo && v < hi;
    }
  return s;
}

TEST(UpscaleFsr, StepEdgeStaysMonotonicAndSharperThanBilinear) {
  for (bool vertical : {false, true}) {
    // Mid-grey step. EASU alone stays monotonic (deringing) and is sharper than bilinear; RCAS
    // sharpens it further, with a slight under- and overshoot beside the edge (its limiter only
    // keeps the output within 0..1, by design), so it is not monotonic there.
    {
      const int lo = 40, hi = 200;
      const RgbaImage in = step_image(vertical, lo, hi);
      const EdgeStats bil = edge_stats(upscale_cpu(in, 32, 16, Upscaler::Bilinear), vertical, lo, hi);
      const EdgeStats easu = edge_stats(upscale_cpu(in, 32, 16, Upscaler::Fsr, FsrOptions{0.25f, false}), vertical, lo, hi);
      const EdgeStats fsr = edge_stats(upscale_cpu(in, 32, 16, Upscaler::Fsr), vertical, lo, hi);
      EXPECT_TRUE(bil.monotonic);
      EXPECT_TRUE(easu.monotonic) << "vertical " << vertical;
      EXPECT_LE(easu.intermediate, bil.intermediate);
      EXPECT_LT(easu.blur, bil.blur) << "vertical " << vertical;
      EXPECT_GT(easu.blur, 0);   // still interpolates: not a nearest copy
      EXPECT_GT(easu.steepest, bil.steepest);
      EXPECT_GT(fsr.steepest, easu.steepest) << "vertical " << vertical;
      EXPECT_LE(fsr.intermediate, bil.intermediate);
    }
    // Black-to-white step: RCAS's limiter leaves a ring touching 0 or 1 unsharpened, so full FSR
    // stays monotonic here.
    {
      const int lo = 0, hi = 255;
      const RgbaImage in = step_image(vertical, lo, hi);
      const EdgeStats bil = edge_stats(upscale_cpu(in, 32, 16, Upscaler::Bilinear), vertical, lo, hi);
      const EdgeStats fsr = edge_stats(upscale_cpu(in, 32, 16, Upscaler::Fsr, FsrOptions{0.0f, true}), vertical, lo, hi);
      EXPECT_TRUE(fsr.monotonic) << "vertical " << vertical;
      EXPECT_LT(fsr.blur, bil.blur);
      EXPECT_GT(fsr.steepest, bil.steepest);
      EXPECT_LE(fsr.intermediate, bil.intermediate);
    }
  }
}

TEST(UpscaleFsr, RcasWeakensWithSharpness) {
  const RgbaImage in = random_image(40, 30, 11, false);
  const RgbaImage easu = upscale_cpu(in, 60, 45, Upscaler::Fsr, FsrOptions{0.25f, false});
  auto change = [&](float sharpness) {
    const RgbaImage out = upscale_cpu(in, 60, 45, Upscaler::Fsr, FsrOptions{sharpness, true});
    long s = 0;
    for (std::size_t i = 0; i < out.pixels.size(); ++i) s += std::abs((int)out.pixels[i] - (int)easu.pixels[i]);
    return s;
  };
  const long c0 = change(0.0f), c1 = change(1.0f), c3 = change(3.0f), c30 = change(30.0f);
  EXPECT_GT(c0, c1);
  EXPECT_GT(c1, c3);
  EXPECT_GT(c3, c30);
  EXPECT_GT(c0, 1000);                      // sharpening at full strength does something
  EXPECT_LE(c30, (long)easu.pixels.size() / 1000);   // 2^-30 of it: (almost) nothing
  // Sharpening adds contrast: the sum of |Laplacian| of G grows.
  auto lap = [](const RgbaImage& im) {
    long s = 0;
    for (int y = 1; y + 1 < im.height; ++y)
      for (int x = 1; x + 1 < im.width; ++x)
        s += std::abs(4 * at(im, x, y, 1) - at(im, x - 1, y, 1) - at(im, x + 1, y, 1) - at(im, x, y - 1, 1) - at(im, x, y + 1, 1));
    return s;
  };
  EXPECT_GT(lap(upscale_cpu(in, 60, 45, Upscaler::Fsr, FsrOptions{0.0f, true})), lap(easu));
}

// ---- Arguments ----

TEST(UpscaleArgs, Names) {
  for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr}) EXPECT_EQ(parse_upscaler(upscaler_name(u)), u);
  EXPECT_STREQ(upscaler_name(Upscaler::Nearest), "nearest");
  EXPECT_STREQ(upscaler_name(Upscaler::Bilinear), "bilinear");
  EXPECT_STREQ(upscaler_name(Upscaler::Fsr), "fsr");
  for (std::string bad : {"lanczos", "", "FSR", "bilinear "}) {
    try {
      parse_upscaler(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("'" + bad + "'"), std::string::npos) << m;
      EXPECT_NE(m.find("nearest, bilinear, fsr"), std::string::npos) << m;
    }
  }
}

TEST(UpscaleArgs, BadArgumentsThrowInputError) {
  const RgbaImage in = random_image(8, 6, 3, false);
  RgbaImage empty;
  RgbaImage short_pixels = in;
  short_pixels.pixels.pop_back();
  RgbaImage negative = in;
  negative.width = -8;
  for (bool device : {false, true}) {
    auto run = [&](const RgbaImage& im, int w, int h, Upscaler u, FsrOptions o = {}) {
      return device ? pass().run(im, w, h, u, o) : upscale_cpu(im, w, h, u, o);
    };
    for (Upscaler u : {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr}) {
      EXPECT_THROW(run(in, 0, 12, u), InputError);
      EXPECT_THROW(run(in, 16, 0, u), InputError);
      EXPECT_THROW(run(in, -16, 12, u), InputError);
      EXPECT_THROW(run(in, 40000, 12, u), InputError);
      EXPECT_THROW(run(empty, 16, 12, u), InputError);
      EXPECT_THROW(run(short_pixels, 16, 12, u), InputError);
      EXPECT_THROW(run(negative, 16, 12, u), InputError);
    }
    EXPECT_THROW(run(in, 16, 12, static_cast<Upscaler>(7)), InputError);
    // FSR upscales only; nearest and bilinear may shrink.
    EXPECT_THROW(run(in, 7, 12, Upscaler::Fsr), InputError);
    EXPECT_THROW(run(in, 16, 5, Upscaler::Fsr), InputError);
    EXPECT_NO_THROW(run(in, 7, 5, Upscaler::Bilinear));
    EXPECT_NO_THROW(run(in, 8, 6, Upscaler::Fsr));
    // Sharpness: finite stops >= 0, checked only when RCAS runs.
    EXPECT_THROW(run(in, 16, 12, Upscaler::Fsr, FsrOptions{-0.5f, true}), InputError);
    EXPECT_THROW(run(in, 16, 12, Upscaler::Fsr, FsrOptions{std::nanf(""), true}), InputError);
    EXPECT_THROW(run(in, 16, 12, Upscaler::Fsr, FsrOptions{std::numeric_limits<float>::infinity(), true}), InputError);
    EXPECT_NO_THROW(run(in, 16, 12, Upscaler::Fsr, FsrOptions{std::nanf(""), false}));
  }
  try {
    upscale_cpu(in, 7, 12, Upscaler::Fsr);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("7x12"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace amortile
