#pragma OPENCL FP_CONTRACT OFF
// Image-space upscaling baselines (docs/METRICS.md, "Baselines to chart against"): nearest, bilinear
// and AMD FidelityFX Super Resolution 1 (EASU, then RCAS). One work-item per output pixel. The CPU
// twins in amort/baselines.cpp repeat every float operation below in the same order (tested bit
// for bit); only +, -, *, /, sqrt (correctly rounded: the runtime builds with
// -cl-fp32-correctly-rounded-divide-sqrt), fmin/fmax, fabs and floor are used. 2^-sharpness is
// computed on the host.
//
// Images: __global uchar4 buffers, RGBA8 in memory order R, G, B, A (RgbaImage's layout), row 0 at
// the top, pixel (x, y) at y * width + x. Every read clamps to the edge.
//
// nearest:  output pixel ip takes input texel floor((ip + 0.5) * in / out), computed exactly in
//           integers (a float product could land one ulp below an integer); alpha comes with it.
// bilinear: u = (ip + 0.5) * s - 0.5 with s = in / out (one correctly rounded float division per
//           axis, on the host), texels floor(u) and floor(u) + 1 clamped to the edge, weights from
//           u - floor(u); lerp a + (b - a) * t along x, then along y, on 0..255 floats, all four
//           channels (alpha too), rounded half up: floor(v + 0.5).
// fsr:      fsr_easu, then (FsrOptions::rcas) fsr_rcas on EASU's float output (no 8-bit rounding in
//           between). Colour in float 0..1 = byte / 255, the sRGB-encoded values as they are (FSR
//           runs on display-encoded input). Alpha is not touched by FSR: EASU interpolates it
//           bilinearly between the inner 2x2 texels at its own sample position pp (as bilinear
//           does, on 0..255, rounded half up), RCAS passes it through (FSR_RCAS_PASSTHROUGH_ALPHA).
//           An opaque input therefore stays opaque in all three upscalers.
//
// FSR 1 as implemented here, and where it departs from AMD's ffx_fsr1.h (the FidelityFX SDK's
// FsrEasuF / FsrRcasF, the 32-bit paths):
//  - EASU constants exactly as FsrEasuCon computes them on the host: s = in * (1 / out),
//    o = 0.5 * in * (1 / out) - 0.5; pp = ip * s + o, fp = floor(pp), 12 taps b c / e f g h /
//    i j k l / n o around fp, luma 0.5 R + G + 0.5 B, the direction and length of the four
//    bilinearly weighted '+' gradients around f, g, j, k, the |dir|^2 < 1/32768 fallback, stretch,
//    len2, lob = 0.5 - 0.29 len, clp = 1 / lob, the tap weight
//    (25/16 (2/5 d2 - 1)^2 - 9/16) (lob d2 - 1)^2 with d2 = min(d2, clp), the same tap order, and
//    the result clamped to min/max of f, g, j, k: all as published.
//  - Full fp32 everywhere: no fp16 / packed (FsrEasuH, FsrRcasH, Hx2) paths.
//  - EASU's luma is computed from the bytes as (R + 2 G + B) / 510, one rounding, instead of
//    0.5 B + (0.5 R + G) on the 0..1 floats: texels of equal luma then compare exactly equal. With
//    AMD's three roundings two equal lumas can differ in the last bit, and the length term
//    |dirX| / max(|dc|, |cb|), a ratio of two such rounding errors, jumps between 0 and 1.
//  - AMD's approximations are replaced by exact, correctly rounded operations: APrxLoRcpF1(x) by
//    division (|dirX| / max(|dc|, |cb|), and 1 / max(|dir.x|, |dir.y|), 1 / lob), APrxLoRsqF1 by
//    1 / sqrt(x), ARcpF1 and APrxMedRcpF1 by divisions. So results differ from a GPU run of
//    ffx_fsr1.h in the last bits of the floats, and sometimes by 1 in the 8-bit output.
//  - A zero gradient ring (max(|dc|, |cb|) == 0) gives length 0 explicitly; AMD gets the same 0 from
//    0 * APrxLoRcpF1(0), a huge finite number.
//  - Texel fetches are integer loads clamped to the edge. AMD's EASU gathers through a sampler the
//    application binds (clamp-to-edge gives what this does). RCAS's FsrRcasLoadF is an
//    application-supplied unfiltered load; an out-of-bounds load returns 0 in D3D (and in Vulkan
//    with robust access), and a 0 in the ring turns sharpening off along the border. Here RCAS
//    clamps to the edge, so border pixels are sharpened like the others.
//  - RCAS limiters as in the SDK: hitMin = mn4 / (4 mx4), hitMax = (1 - mx4) / (4 mn4 - 4) over the
//    4-tap ring (some ports use min(mn4, e) and max(mx4, e); the SDK does not). When one of them
//    is 0 / 0 (mx4 == 0, or mn4 == 1) AMD gets NaN and relies on the GPU's max() dropping it; here
//    that term is left out explicitly, which gives the same lobe. lobe = max(-0.1875,
//    min(max(lobeR, lobeG, lobeB), 0)) * 2^-sharpness; out = (lobe (b + d + h + f) + e) /
//    (4 lobe + 1), summed as lobe*b + lobe*d + lobe*h + lobe*f + e.
//  - RCAS noise detection (FSR_RCAS_DENOISE) and the SDK's FSR_RCAS_LOWER_LIMITER_COMPENSATION are
//    not implemented; both are off by default in AMD's code too.
//  - The intermediate between EASU and RCAS is float32 (AMD: whatever texture format the
//    application binds, often RGBA8 or FP16).
//  - Outputs: clamp to [0, 1], then floor(v * 255 + 0.5) (a UNORM store rounds to nearest too).

static inline int at_clampi(int v, int n) { return min(max(v, 0), n - 1); }

static inline uchar at_byte(float v) { return (uchar)floor(fmin(fmax(v, 0.0f), 255.0f) + 0.5f); }
static inline uchar at_unorm8(float v) { return (uchar)floor(fmin(fmax(v, 0.0f), 1.0f) * 255.0f + 0.5f); }

static inline float at_lerp(float a, float b, float t) { return a + (b - a) * t; }

__kernel void upscale_nearest(__global const uchar4* in, int in_w, int in_h, int out_w, int out_h,
                              __global uchar4* out) {
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= out_w || y >= out_h) return;
  const int sx = (int)(((long)(2 * x + 1) * (long)in_w) / (2L * (long)out_w));
  const int sy = (int)(((long)(2 * y + 1) * (long)in_h) / (2L * (long)out_h));
  out[y * out_w + x] = in[at_clampi(sy, in_h) * in_w + at_clampi(sx, in_w)];
}

__kernel void upscale_bilinear(__global const uchar4* in, int in_w, int in_h, int out_w, int out_h, float sx,
                               float sy, __global uchar4* out) {
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= out_w || y >= out_h) return;
  const float u = ((float)x + 0.5f) * sx - 0.5f;
  const float v = ((float)y + 0.5f) * sy - 0.5f;
  const float fu = floor(u), fv = floor(v);
  const float tx = u - fu, ty = v - fv;
  const int x0 = at_clampi((int)fu, in_w), x1 = at_clampi((int)fu + 1, in_w);
  const int y0 = at_clampi((int)fv, in_h), y1 = at_clampi((int)fv + 1, in_h);
  const float4 p00 = convert_float4(in[y0 * in_w + x0]), p10 = convert_float4(in[y0 * in_w + x1]);
  const float4 p01 = convert_float4(in[y1 * in_w + x0]), p11 = convert_float4(in[y1 * in_w + x1]);
  const float4 top = p00 + (p10 - p00) * tx;
  const float4 bot = p01 + (p11 - p01) * tx;
  const float4 c = top + (bot - top) * ty;
  out[y * out_w + x] = (uchar4)(at_byte(c.x), at_byte(c.y), at_byte(c.z), at_byte(c.w));
}

// ---- FSR 1: EASU ----

static inline float3 at_rgb01(uchar4 c) {
  return (float3)((float)c.x / 255.0f, (float)c.y / 255.0f, (float)c.z / 255.0f);
}
// Luma times 2, 0.5 R + G + 0.5 B on 0..1, rounded once: (R + 2 G + B) / 510 from the bytes.
static inline float at_luma2(uchar4 c) { return (float)((int)c.x + 2 * (int)c.y + (int)c.z) / 510.0f; }

// One of the four '+' gradients around the inner 2x2 (a above c, b left, d right, e below), added
// to the direction and length with bilinear weight w.
// One axis of a gradient: lo, mid, hi are the lumas before, at and after the centre texel.
static inline void at_easu_axis(float* dir, float* len, float w, float lo, float mid, float hi) {
  const float m = fmax(fabs(hi - mid), fabs(mid - lo));
  const float d = hi - lo;
  *dir += d * w;
  float l = m > 0.0f ? fmin(fabs(d) / m, 1.0f) : 0.0f;
  l *= l;
  *len += l * w;
}
static inline void at_easu_set(float* dir_x, float* dir_y, float* len, float w, float lA, float lB, float lC,
                               float lD, float lE) {
  at_easu_axis(dir_x, len, w, lB, lC, lD);
  at_easu_axis(dir_y, len, w, lA, lC, lE);
}

// One tap at offset (ox, oy) from the sample position: the rotated, stretched Lanczos-2-like weight.
static inline void at_easu_tap(float3* acc, float* acc_w, float ox, float oy, float dir_x, float dir_y,
                               float len_x, float len_y, float lob, float clp, float3 c) {
  float vx = (ox * dir_x) + (oy * dir_y);
  float vy = (ox * (-dir_y)) + (oy * dir_x);
  vx *= len_x;
  vy *= len_y;
  float d2 = vx * vx + vy * vy;
  d2 = fmin(d2, clp);
  float wB = 0.4f * d2 + -1.0f;
  float wA = lob * d2 + -1.0f;
  wB *= wB;
  wA *= wA;
  wB = 1.5625f * wB + -0.5625f;
  const float w = wB * wA;
  *acc += c * w;
  *acc_w += w;
}

// (sx, sy, ox, oy): FsrEasuCon's con0. write_final != 0: write RGBA8 to out; else float RGB 0..1 and the
// final alpha byte (as a float) to mid, for fsr_rcas. The buffer not written may be any buffer.
__kernel void fsr_easu(__global const uchar4* in, int in_w, int in_h, int out_w, int out_h, float sx, float sy,
                       float ox, float oy, int write_final, __global uchar4* out, __global float4* mid) {
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= out_w || y >= out_h) return;
  float ppx = (float)x * sx + ox;
  float ppy = (float)y * sy + oy;
  const float fpx = floor(ppx), fpy = floor(ppy);
  ppx -= fpx;
  ppy -= fpy;
  const int fx = (int)fpx, fy = (int)fpy;
  const int c0 = at_clampi(fx - 1, in_w), c1 = at_clampi(fx, in_w), c2 = at_clampi(fx + 1, in_w),
            c3 = at_clampi(fx + 2, in_w);
  const int r0 = at_clampi(fy - 1, in_h) * in_w, r1 = at_clampi(fy, in_h) * in_w,
            r2 = at_clampi(fy + 1, in_h) * in_w, r3 = at_clampi(fy + 2, in_h) * in_w;
  //    b c
  //  e f g h
  //  i j k l
  //    n o
  const uchar4 bb = in[r0 + c1], cb = in[r0 + c2];
  const uchar4 eb = in[r1 + c0], fb = in[r1 + c1], gb = in[r1 + c2], hb = in[r1 + c3];
  const uchar4 ib = in[r2 + c0], jb = in[r2 + c1], kb = in[r2 + c2], lb = in[r2 + c3];
  const uchar4 nb = in[r3 + c1], ob = in[r3 + c2];
  const float3 b = at_rgb01(bb), c = at_rgb01(cb), e = at_rgb01(eb), f = at_rgb01(fb), g = at_rgb01(gb),
               h = at_rgb01(hb), i = at_rgb01(ib), j = at_rgb01(jb), k = at_rgb01(kb), l = at_rgb01(lb),
               n = at_rgb01(nb), o = at_rgb01(ob);
  const float bL = at_luma2(bb), cL = at_luma2(cb), eL = at_luma2(eb), fL = at_luma2(fb), gL = at_luma2(gb),
              hL = at_luma2(hb), iL = at_luma2(ib), jL = at_luma2(jb), kL = at_luma2(kb), lL = at_luma2(lb),
              nL = at_luma2(nb), oL = at_luma2(ob);
  float dir_x = 0.0f, dir_y = 0.0f, len = 0.0f;
  at_easu_set(&dir_x, &dir_y, &len, (1.0f - ppx) * (1.0f - ppy), bL, eL, fL, gL, jL);
  at_easu_set(&dir_x, &dir_y, &len, ppx * (1.0f - ppy), cL, fL, gL, hL, kL);
  at_easu_set(&dir_x, &dir_y, &len, (1.0f - ppx) * ppy, fL, iL, jL, kL, nL);
  at_easu_set(&dir_x, &dir_y, &len, ppx * ppy, gL, jL, kL, lL, oL);
  // Normalize, with the near-zero fallback.
  float dirR = dir_x * dir_x + dir_y * dir_y;
  const int zro = dirR < (1.0f / 32768.0f);
  dirR = zro ? 1.0f : 1.0f / sqrt(dirR);
  dir_x = zro ? 1.0f : dir_x;
  dir_x *= dirR;
  dir_y *= dirR;
  // Length from {0..2} to {0..1}, squared.
  len = len * 0.5f;
  len *= len;
  const float stretch = (dir_x * dir_x + dir_y * dir_y) / fmax(fabs(dir_x), fabs(dir_y));
  const float len_x = 1.0f + (stretch - 1.0f) * len;
  const float len_y = 1.0f + -0.5f * len;
  const float lob = 0.5f + -0.29f * len;
  const float clp = 1.0f / lob;
  const float3 min4 = fmin(fmin(f, fmin(g, j)), k);
  const float3 max4 = fmax(fmax(f, fmax(g, j)), k);
  float3 acc = (float3)(0.0f, 0.0f, 0.0f);
  float acc_w = 0.0f;
  at_easu_tap(&acc, &acc_w, 0.0f - ppx, -1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, b);
  at_easu_tap(&acc, &acc_w, 1.0f - ppx, -1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, c);
  at_easu_tap(&acc, &acc_w, -1.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, i);
  at_easu_tap(&acc, &acc_w, 0.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, j);
  at_easu_tap(&acc, &acc_w, 0.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, f);
  at_easu_tap(&acc, &acc_w, -1.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, e);
  at_easu_tap(&acc, &acc_w, 1.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, k);
  at_easu_tap(&acc, &acc_w, 2.0f - ppx, 1.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, l);
  at_easu_tap(&acc, &acc_w, 2.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, h);
  at_easu_tap(&acc, &acc_w, 1.0f - ppx, 0.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, g);
  at_easu_tap(&acc, &acc_w, 1.0f - ppx, 2.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, o);
  at_easu_tap(&acc, &acc_w, 0.0f - ppx, 2.0f - ppy, dir_x, dir_y, len_x, len_y, lob, clp, n);
  // Normalize and dering.
  const float3 pix = fmin(max4, fmax(min4, acc * (1.0f / acc_w)));
  // Alpha: bilinear between the inner 2x2 at pp.
  const float a_top = at_lerp((float)fb.w, (float)gb.w, ppx);
  const float a_bot = at_lerp((float)jb.w, (float)kb.w, ppx);
  const uchar alpha = at_byte(at_lerp(a_top, a_bot, ppy));
  const int idx = y * out_w + x;
  if (write_final)
    out[idx] = (uchar4)(at_unorm8(pix.x), at_unorm8(pix.y), at_unorm8(pix.z), alpha);
  else
    mid[idx] = (float4)(pix, (float)alpha);
}

// ---- FSR 1: RCAS ----

// One channel's lobe: the most negative weight that keeps the cross from clipping 0 or 1 (a term
// that is 0 / 0 is left out; the other one is then finite).
static inline float at_rcas_lobe(float mn4, float mx4) {
  float lobe = -INFINITY;
  if (mx4 != 0.0f) lobe = -(mn4 / (4.0f * mx4));
  if (mn4 != 1.0f) lobe = fmax(lobe, (1.0f - mx4) / (4.0f * mn4 + -4.0f));
  return lobe;
}

static inline float at_rcas_out(float lobe, float b, float d, float e, float f, float h) {
  return (lobe * b + lobe * d + lobe * h + lobe * f + e) / (4.0f * lobe + 1.0f);
}

// mid: fsr_easu's float output (w x h); sharp = 2^-sharpness (from the host).
__kernel void fsr_rcas(__global const float4* mid, int w, int h, float sharp, __global uchar4* out) {
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= w || y >= h) return;
  //    b
  //  d e f
  //    h
  const float4 b = mid[at_clampi(y - 1, h) * w + x];
  const float4 d = mid[y * w + at_clampi(x - 1, w)];
  const float4 e = mid[y * w + x];
  const float4 f = mid[y * w + at_clampi(x + 1, w)];
  const float4 hh = mid[at_clampi(y + 1, h) * w + x];
  const float4 mn4 = fmin(fmin(b, fmin(d, f)), hh);
  const float4 mx4 = fmax(fmax(b, fmax(d, f)), hh);
  const float lR = at_rcas_lobe(mn4.x, mx4.x), lG = at_rcas_lobe(mn4.y, mx4.y), lB = at_rcas_lobe(mn4.z, mx4.z);
  const float lobe = fmax(-0.1875f, fmin(fmax(lR, fmax(lG, lB)), 0.0f)) * sharp;
  out[y * w + x] = (uchar4)(at_unorm8(at_rcas_out(lobe, b.x, d.x, e.x, f.x, hh.x)),
                            at_unorm8(at_rcas_out(lobe, b.y, d.y, e.y, f.y, hh.y)),
                            at_unorm8(at_rcas_out(lobe, b.z, d.z, e.z, f.z, hh.z)), (uchar)e.w);
}
