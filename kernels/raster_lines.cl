// Lines stage (parallel coordinates): row r is a polyline through the axes, one segment per axis
// pair; a NaN (or out-of-range) vertex breaks it. Width 0: the aliased Bresenham pixel set, a vertex
// shared by two segments of one polyline counted once (the later segment skips its first pixel).
// Width > 0: anti-aliased coverage (at_segment_weight). Only this frame's lattice samples are visited.
// Host prepends shared_types.h and accumulate.h.

// Bresenham from (a0, b0) along the major axis a to a0 + ia * A, the minor axis b stepping by ib.
// Step n lands on b0 + ib * round(B n / A), ties rounding away from b0 when the major step is
// positive in Datashader's frame (x to the right, y up: ia > 0 for x, ia < 0 for image rows) and
// towards b0 otherwise (the classic error-term loop with Datashader's tie rule, in closed form so that
// a frame can jump straight to its lattice columns). `transposed` says the major axis is y.
static inline void at_bresenham(int a0, int b0, int A, int B, int ia, int ib, int n_first, int transposed,
                                const Lattice lat, __global uint* img) {
  const int Wa = transposed ? lat.native_h : lat.native_w;
  const int Hb = transposed ? lat.native_w : lat.native_h;
  const int sa = transposed ? lat.stride_y : lat.stride_x, pa = transposed ? lat.phase_y : lat.phase_x;
  const int sb = transposed ? lat.stride_x : lat.stride_y, pb = transposed ? lat.phase_x : lat.phase_y;
  // Clip the steps to the image along the major axis.
  int nlo = n_first, nhi = A;
  if (ia >= 0) { nlo = max(nlo, -a0); nhi = min(nhi, Wa - 1 - a0); }
  else { nlo = max(nlo, a0 - (Wa - 1)); nhi = min(nhi, a0); }
  if (nlo > nhi) return;
  const int tie = at_tie_offset(ia, transposed);
  // First step on the lattice: a0 + ia * n == pa (mod sa).
  int a = a0 + ia * nlo;
  int rem = ((a - pa) % sa + sa) % sa;
  int m = ia > 0 ? (sa - rem) % sa : rem;
  int n = nlo + m;
  if (n > nhi) return;
  a += ia * m;
  if (A == 0) {   // a single pixel (n == 0)
    int i = transposed ? at_lattice_index(lat, b0, a) : at_lattice_index(lat, a, b0);
    if (i >= 0) AT_ADD(img, i, AT_WEIGHT_ONE);
    return;
  }
  // Fast path: every lattice column is a sample (minor stride 1: a native frame, or a 1-D mode's
  // segments along its strided axis) and the whole segment lies inside the image. The minor
  // coordinate stays in range, so the walk is pointer arithmetic with a branch-free error term, split
  // into four independent chains (lattice steps m, m+1, m+2, m+3 mod 4): the serial error chain, not
  // memory, limits a single walk on a CPU.
  const int b_end = b0 + ib * B;
  if (sb == 1 && nlo == n_first && nhi == A && b0 >= 0 && b0 < Hb && b_end >= 0 && b_end < Hb && A < 16384 &&
      sa <= 64) {
    const int den1 = 2 * A;
    const int bias = A - tie;
    const int dq_a = transposed ? lat.low_w * ia : ia;     // one lattice step along a
    const int dq_b = transposed ? ib : ib * lat.low_w;
    const int Q4 = (8 * B * sa) / den1, R4 = (8 * B * sa) % den1;
    const int dq4 = 4 * dq_a + Q4 * dq_b;
    const int count = (nhi - n) / sa + 1;
#define AT_CHAIN_START(c, q, r)                                                              \
    int r = 0;                                                                               \
    __global uint* q = img;                                                                  \
    {                                                                                        \
      int nc = n + (c) * sa;                                                                 \
      int num = 2 * B * nc + bias;                                                           \
      int kc = num / den1;                                                                   \
      r = num % den1;                                                                        \
      int lc = (a0 + ia * nc - pa) / sa, bc = b0 + ib * kc;                                  \
      q = img + (transposed ? (lc * lat.low_w + bc) : (bc * lat.low_w + lc));                \
    }
#define AT_CHAIN_STEP(q, r)                                                                  \
    {                                                                                        \
      AT_ADD(q, 0, AT_WEIGHT_ONE);                                                           \
      q += dq4;                                                                              \
      r += R4;                                                                               \
      int wrap = -(r >= den1);                                                               \
      r -= den1 & wrap;                                                                      \
      q += dq_b & wrap;                                                                      \
    }
    AT_CHAIN_START(0, q0, r0)
    AT_CHAIN_START(1, q1, r1)
    AT_CHAIN_START(2, q2, r2)
    AT_CHAIN_START(3, q3, r3)
    for (int i = count / 4; i > 0; --i) {
      AT_CHAIN_STEP(q0, r0)
      AT_CHAIN_STEP(q1, r1)
      AT_CHAIN_STEP(q2, r2)
      AT_CHAIN_STEP(q3, r3)
    }
    const int tail = count % 4;
    if (tail > 0) AT_ADD(q0, 0, AT_WEIGHT_ONE);
    if (tail > 1) AT_ADD(q1, 0, AT_WEIGHT_ONE);
    if (tail > 2) AT_ADD(q2, 0, AT_WEIGHT_ONE);
#undef AT_CHAIN_START
#undef AT_CHAIN_STEP
    return;
  }
  // The error term's start and step. 32-bit divisions when everything fits (images up to 16383 px
  // a side): per-segment divisions are most of a strided frame's cost once its walk is short.
  int k, Q;
  long r, R, den;
  if (A < 16384 && B < 16384 && sa < 16384) {
    const int den32 = 2 * A;
    const int num32 = 2 * B * n + A - tie;
    k = num32 / den32;
    r = num32 - k * den32;
    const int dnum32 = 2 * B * sa;
    Q = dnum32 / den32;
    R = dnum32 - Q * den32;
    den = den32;
  } else {
    den = 2 * (long)A;
    const long num = 2 * (long)B * n + A - tie;
    k = (int)(num / den);
    r = num - (long)k * den;
    const long dnum = 2 * (long)B * sa;
    Q = (int)(dnum / den);
    R = dnum - (long)Q * den;
  }
  const int ls_a = (a - pa) / sa;                         // lattice coordinate along a
  if (sb == 1) {
    int sidx_a = ls_a;
    for (; n <= nhi; n += sa) {
      int b = b0 + ib * k;
      if (b >= 0 && b < Hb) {
        int i = transposed ? (sidx_a * lat.low_w + (b - pb)) : (b - pb) * lat.low_w + sidx_a;
        AT_ADD(img, i, AT_WEIGHT_ONE);
      }
      sidx_a += ia;
      k += Q; r += R;
      if (r >= den) { r -= den; ++k; }
    }
  } else {
    // A strided minor axis: jump from hit to hit with the three-distance return map (at_return_map)
    // where 32 bits suffice, else test every step (always with -DAT_LINES_STEP, for the benchmark).
    const int mb = transposed ? 1 : lat.low_w, ma = transposed ? lat.low_w : 1;
    int b = b0 + ib * k;
    if (ib == 0 && ((b0 - pb) % sb + sb) % sb != 0) return;   // a flat line off the lattice rows
#ifndef AT_LINES_STEP
    if (A < 16384 && B < 16384 && sa <= 64 && sb <= 64) {
      const AtReturnMap rm = at_return_map(A, B, sa, sb);
      const int rho = ib == 0 ? 0 : (((ib * (pb - b0)) % sb) + sb) % sb;
      int num = (int)(r + (long)k * den);               // 2 B n + A - t, k = num / 2A
      int x = at_walk_position(rm, num, rho);
      const int n_hit = at_walk_enter(rm, 2 * B * sa, sa, n, nhi, &x, &num);
      if (n_hit < 0) return;
      int la = ls_a + ia * ((n_hit - n) / sa);
      n = n_hit;
      k = num / rm.w;
      b = b0 + ib * k;
      int idx = ((b - pb) / sb) * mb + la * ma;
      const AtLineWalk L = at_line_walk(rm, A, ia, ib, sa, sb, ma, mb);
      const int b1 = ib * rm.dk1, b2 = ib * rm.dk2;
      for (; n <= nhi;) {
        if (b >= 0 && b < Hb) AT_ADD(img, idx, AT_WEIGHT_ONE);
        b += x < L.w - L.e1 ? b1 : (x < L.e2 ? b1 + b2 : b2);
        AT_WALK_NEXT(L, n, x, idx)
      }
      return;
    }
#endif
    // Every step: track (b - pb) mod sb as k advances by Q or Q + 1, without a division per step.
    int m = ((b - pb) % sb + sb) % sb;
    const int dQ = ((ib * Q) % sb + sb) % sb;
    const int dC = ib > 0 ? 1 % sb : sb - 1;
    const int db = ib * Q;
    int sidx_a = ls_a;
    for (; n <= nhi; n += sa) {
      if (m == 0 && b >= 0 && b < Hb) AT_ADD(img, ((b - pb) / sb) * mb + sidx_a * ma, AT_WEIGHT_ONE);
      sidx_a += ia;
      b += db;
      m += dQ;
      if (m >= sb) m -= sb;
      r += R;
      if (r >= den) {
        r -= den;
        b += ib;
        m += dC;
        if (m >= sb) m -= sb;
      }
    }
  }
}

// ceil((lo - phase) / stride), the index of the first sample at or past lo of a lattice axis (0 for
// lo <= phase): by a multiply with rdiv = ceil(2^21 / stride) and a shift, exact for
// 0 <= x < 2^21 / stride (the error x (rdiv - 2^21 / stride) / 2^21 stays below 1 / stride), which
// `exact` says of every x an axis of (n + stride) pixels gives.
static inline int at_first_index(int lo, int phase, int stride, uint rdiv, int exact) {
  if (lo <= phase) return 0;
  if (stride == 1) return lo - phase;
  const int x = lo - phase + stride - 1;
  return exact ? (int)(((ulong)x * rdiv) >> 21) : x / stride;
}

// t = ct + tr at the four corners of a block (the major axis' parts ct0, ct1 at its first and last
// sample, the minor axis' tr0, tr1 at its band's ends) inside (0.001, 0.999): then t is inside (0, 1)
// at every pixel of the block (t is affine; the margin covers the rounding), and the weight is the
// distance to the line alone. False for NaN. Float sums commute: these are the twin's t.
static inline int at_block_inside(float ct0, float ct1, float tr0, float tr1) {
  const float t00 = ct0 + tr0, t01 = ct0 + tr1, t10 = ct1 + tr0, t11 = ct1 + tr1;
  return (t00 > 0.001f) & (t00 < 0.999f) & (t01 > 0.001f) & (t01 < 0.999f) & (t10 > 0.001f) & (t10 < 0.999f) &
         (t11 > 0.001f) & (t11 < 0.999f);
}

// Anti-aliased segment: visit the lattice samples along the major axis, and on each only the pixels
// of the minor axis inside the band that the segment can reach there (at_segment_halfwidth): about
// 2 reach sqrt(1 + slope^2) + 0.5 of them, against the lattice's stride. The weight of every pixel
// outside the band is 0, so which pixels are visited changes no bit (the twin scans bounding boxes).
// Coordinates relative to the anchor (ax, ay) (at_coord); the loops run over lattice indices.
__attribute__((noinline)) static void at_aa_segment(float ua, float va, float ub, float vb, float w, int has_prev,
                                 int has_next, float nx, float ny, const Lattice lat, int ax, int ay,
                                 __global uint* img) {
  const AtSegment seg = at_segment_make(ua, va, ub, vb, w, has_prev, has_next, nx, ny);
  // The vector paths scale by intensity * AT_WEIGHT_ONE at once: x * i * 2^8 rounds as (x * i) * 2^8
  // (at_fixed) does while x * i is a normal float, and both round to 0 where it is not.
  const float wone = seg.intensity * (float)AT_WEIGHT_ONE;
  const float mag = fmax(fmax(fabs(ua), fabs(ub)), fmax(fabs(va), fabs(vb)));
  const int transposed = fabs(vb - va) > fabs(ub - ua);
  // Major axis coordinates (a), minor (b).
  const float a0 = transposed ? va : ua, a1 = transposed ? vb : ub;
  const float b0 = transposed ? ua : va, b1 = transposed ? ub : vb;
  const int Wa = transposed ? lat.native_h : lat.native_w;
  const int Hb = transposed ? lat.native_w : lat.native_h;
  const int sa = transposed ? lat.stride_y : lat.stride_x, pa = transposed ? lat.phase_y : lat.phase_x;
  const int sb = transposed ? lat.stride_x : lat.stride_y, pb = transposed ? lat.phase_x : lat.phase_y;
  const int oa = transposed ? ay : ax, ob = transposed ? ax : ay;
  const int step_a = transposed ? lat.low_w : 1, step_b = transposed ? 1 : lat.low_w;
  const float da = a1 - a0;
  const float slope = da != 0.0f ? (b1 - b0) / da : 0.0f;
  const float hwid = at_segment_halfwidth(seg.reach, slope, mag);
  const float ahalf = seg.reach + 0.25f + mag * 4e-6f;
  // The segment's start and its projection and normal coefficients in (major, minor) order.
  const float A0 = transposed ? seg.va : seg.ua, B0 = transposed ? seg.ua : seg.va;
  const float ta = transposed ? seg.ty : seg.tx, tb = transposed ? seg.tx : seg.ty;
  const float na = transposed ? seg.ny : seg.nx, nb = transposed ? seg.nx : seg.ny;
  const int alo = max((int)floor(fmin(a0, a1) - ahalf) + oa, 0);
  const int ahi = min((int)floor(fmax(a0, a1) + ahalf) + oa, Wa - 1);
  int a = at_first_on_lattice(alo, pa, sa);
  if (a > ahi) return;
  // The band [bm - hwid, bm + hwid] of pixel centres (b - ob + 0.5) in 32.32 fixed point, stepped
  // from column to column: integer adds, no conversion per column (a float chain there costs more
  // than the pixels). Its drift (2^-32 per step) is far inside the margin of hwid.
  float ca = (float)(a - oa) + 0.5f;                          // the column's centre (exact: |a| < 2^23)
  const float lo0 = clamp(b0 + (ca - a0) * slope - hwid - 0.5f, -16777216.0f, 16777216.0f);
  long lo_fx = (long)(lo0 * 4294967296.0f);
  const long width_fx = (long)(2.0f * hwid * 4294967296.0f);
  const long step_fx = (long)(slope * (float)sa * 4294967296.0f);
  const float dca = (float)sa;
  // The minor axis' first lattice index per column by a multiply and a shift (two divisions a column
  // were most of a strided frame's per-column cost).
  const uint rdiv_b = ((1u << 21) + (uint)sb - 1) / (uint)sb;
  const int rdiv_exact = (Hb + sb) * sb < (1 << 21);
  for (int la = (a - pa) / sa; a <= ahi; a += sa, ++la, lo_fx += step_fx, ca += dca) {
#if !AT_OWNER_ATOMIC
    // A shallow segment: 8 lattice columns at a time, row by row over their joint band: contiguous
    // 8-wide loads and stores and vector arithmetic, elementwise the scalar path's operations (the
    // same bits; pixels of the block outside the band get weight 0). Only where the block lies
    // inside the segment's length (t well inside (0, 1) at its four corners) and inside the image.
    while (!transposed && a + 7 * sa <= ahi) {
      const long lo_end = lo_fx + 7 * step_fx;
      const int blo = max((int)((min(lo_fx, lo_end) + 0xFFFFFFFFL) >> 32) + ob, 0);
      const int bhi = min((int)((max(lo_fx, lo_end) + width_fx) >> 32) + ob, Hb - 1);
      const int lb = at_first_index(min(blo, Hb), pb, sb, rdiv_b, rdiv_exact);   // past Hb: none
      int b = pb + lb * sb;
      const float8 ca8 = ca + dca * (float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f);
      const float8 da8 = ca8 - A0;
      const float8 ct8 = da8 * ta, cn8 = da8 * na;
      if (b <= bhi) {
        const float tlo = ((float)(b - ob) + 0.5f - B0) * tb, thi = ((float)(bhi - ob) + 0.5f - B0) * tb;
        if (!at_block_inside(ct8.s0, ct8.s7, tlo, thi)) break;
        __global uint* q = img + lb * step_b + la;
        float cb = (float)(b - ob) + 0.5f;
        for (; b <= bhi; b += sb, q += step_b, cb += (float)sb) {
          const float8 d8 = fabs(cn8 + (cb - B0) * nb);
          const float8 cov = fmin(fmax(seg.reach - d8, 0.0f), 1.0f) * wone;
          vstore8(vload8(0, q) + convert_uint8(cov + 0.5f), 0, q);
        }
      }
      a += 8 * sa; la += 8; lo_fx += 8 * step_fx; ca += 8.0f * dca;
    }
    // Rows, 8 at a time, each row's run as one 4-wide (runs of up to 4 pixels) or 8-wide vector from
    // its first pixel (the lanes past the run get weight 0): where every lane of the 8 rows lies inside the image and the block
    // inside the segment's length (at_block_inside over the rows' joint band).
    while (transposed && sb == 1 && width_fx < (8L << 32) && a + 7 * sa <= ahi) {
      const long lo_end = lo_fx + 7 * step_fx, lo_min = min(lo_fx, lo_end), lo_max = max(lo_fx, lo_end);
      const int blo = (int)((lo_min + 0xFFFFFFFFL) >> 32) + ob;
      const int bhi = (int)((lo_max + width_fx) >> 32) + ob;
      if (blo < 0 || (int)((lo_max + 0xFFFFFFFFL) >> 32) + ob + 7 >= Hb) break;
      const float tlo = ((float)(blo - ob) + 0.5f - B0) * tb, thi = ((float)(bhi - ob) + 0.5f - B0) * tb;
      if (!at_block_inside((ca - A0) * ta, (ca + 7.0f * dca - A0) * ta, tlo, thi)) break;
      __global uint* row = img + la * step_a;
#define AT_AA_ROWS_BLOCK(N, LANES)                                                                         \
      for (int j = 0; j < 8; ++j, row += step_a, lo_fx += step_fx, ca += dca) {                           \
        const int b = (int)((lo_fx + 0xFFFFFFFFL) >> 32) + ob;                                            \
        const float##N d = fabs((ca - A0) * na + ((((float)(b - ob) + 0.5f) + (float##N)LANES) - B0) * nb); \
        const float##N cov = fmin(fmax(seg.reach - d, 0.0f), 1.0f) * wone;                     \
        vstore##N(vload##N(0, row + b) + convert_uint##N(cov + 0.5f), 0, row + b); \
      }
      if (width_fx < (4L << 32)) { AT_AA_ROWS_BLOCK(4, (0.0f, 1.0f, 2.0f, 3.0f)) }   // runs of up to 4 pixels
      else { AT_AA_ROWS_BLOCK(8, (0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f)) }
#undef AT_AA_ROWS_BLOCK
      a += 8 * sa; la += 8;
    }
    if (a > ahi) break;
#endif
    const int blo = max((int)((lo_fx + 0xFFFFFFFFL) >> 32) + ob, 0);
    const int bhi = min((int)((lo_fx + width_fx) >> 32) + ob, Hb - 1);
    const int lb = at_first_index(min(blo, Hb), pb, sb, rdiv_b, rdiv_exact);   // past Hb: none
    int b = pb + lb * sb;
    if (b > bhi) continue;
    __global uint* q = img + la * step_a + lb * step_b;
    float cb = (float)(b - ob) + 0.5f;
    const float dcb = (float)sb;
    // Inside the segment's length along this column (t well inside (0, 1) at both ends of the span,
    // so at every pixel of it): the weight is the distance to the line alone. at_segment_weight_at
    // sums dx * tx + dy * ty and dx * nx + dy * ny; float sums commute, so the column's part can be
    // formed once and the pixel's added (the same bits).
    const float da_ = ca - A0;
    const float ct = da_ * ta, cn = da_ * na;
    const float t_lo = ct + (cb - B0) * tb;
    const float t_hi = ct + ((float)(bhi - ob) + 0.5f - B0) * tb;
    if ((t_lo > 0.001f) & (t_lo < 0.999f) & (t_hi > 0.001f) & (t_hi < 0.999f)) {   // plain compares: false for NaN
#if !AT_OWNER_ATOMIC
      // A steep segment's row: its pixels are contiguous (step_b = 1); up to 4 of them (widths up
      // to about 1.3) as one 4-wide load, add and store from b (those past bhi get weight 0).
      if (transposed && sb == 1 && bhi - b < 4 && b + 3 < Hb) {
        const float4 d4 = fabs(cn + ((cb + (float4)(0.0f, 1.0f, 2.0f, 3.0f)) - B0) * nb);
        const float4 cov = fmin(fmax(seg.reach - d4, 0.0f), 1.0f) * wone;
        vstore4(vload4(0, q) + convert_uint4(cov + 0.5f), 0, q);
        continue;
      }
      if (transposed && sb == 1 && bhi - b < 8 && b + 7 < Hb) {   // the same, 8 wide (widths to about 3)
        const float8 d8 = fabs(cn + ((cb + (float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f)) - B0) * nb);
        const float8 cov = fmin(fmax(seg.reach - d8, 0.0f), 1.0f) * wone;
        vstore8(vload8(0, q) + convert_uint8(cov + 0.5f), 0, q);
        continue;
      }
#endif
      for (; b <= bhi; b += sb, q += step_b, cb += dcb) {
        const float d = fabs(cn + (cb - B0) * nb);
        AT_ADD(q, 0, at_fixed(fmin(fmax(seg.reach - d, 0.0f), 1.0f) * seg.intensity));
      }
      continue;
    }
    // Every visited pixel is added, zero weights too: a branch on the weight mispredicts.
    for (; b <= bhi; b += sb, q += step_b, cb += dcb)
      AT_ADD(q, 0, at_segment_weight_at(seg, transposed ? cb : ca, transposed ? ca : cb));
  }
}

// Draws a width-0 segment of axis pair k from row y0 to y0 + dy through the frame's hit lists
// (raster/line_walk.h); returns 0 when the pair or dy is not listed and the caller must walk it.
// Listed pairs lie inside the image, so a hit's column is always valid: a segment that crosses the
// top or bottom edge reads its list and keeps the hits whose index lies in a lattice row inside the
// image (U's last row can lie below it).
// ydiv: y0 / stride_y by a multiply and a shift, exact for 0 <= y0 < 2^21 / stride_y (ydiv_exact).
static inline int at_draw_listed(__global const AtHitHead* heads, __global const int* hits, int walk_span,
                                 const Lattice lat, int k, int y0, int dy, int skip, uint ydiv, int ydiv_exact,
                                 __global uint* img) {
  const int H = lat.native_h, y1 = y0 + dy;
  if (dy <= -H || dy >= H) return 0;
  if ((y0 < 0 && y1 < 0) || (y0 >= H && y1 >= H)) return 1;      // entirely above or below
  const int sy = lat.stride_y;
  __global const AtHitHead* hb = heads + (k * walk_span + dy + H - 1) * sy;
  if (y0 >= 0 && y0 < H && y1 >= 0 && y1 < H) {
    const int q = ydiv_exact ? (int)(((ulong)y0 * ydiv) >> 21) : y0 / sy;   // 64-bit: y0 * 2^21 at sy = 1
    const AtHitHead h = hb[y0 - q * sy];
    if (h.info < 0) return 0;
    __global uint* base = img + q * lat.low_w;
    const uint end = h.begin + (uint)(h.info >> 1);
    for (uint j = h.begin + (uint)(skip & h.info); j < end; ++j) AT_ADD(base, hits[j], AT_WEIGHT_ONE);
    return 1;
  }
  const int q = y0 >= 0 ? y0 / sy : -((sy - 1 - y0) / sy);        // floor(y0 / sy)
  const AtHitHead h = hb[y0 - q * sy];
  if (h.info < 0) return 0;
  const int base = q * lat.low_w;
  const uint n = (uint)(lat.low_w * ((H - lat.phase_y + sy - 1) / sy));   // the lattice rows inside the image
  const uint end = h.begin + (uint)(h.info >> 1);
  for (uint j = h.begin + (uint)(skip & h.info); j < end; ++j) {
    const uint i = (uint)(base + hits[j]);
    if (i < n) AT_ADD(img, i, AT_WEIGHT_ONE);
  }
  return 1;
}

__kernel void raster_lines(__global const float* table, __global const PcpAxis* axes,
                           __global const float* edges, __global const RasterParams* params, uint launch,
                           __global const AtLineWalk* walks, __global const AtLineEntry* entries,
                           __global const AtHitHead* heads, __global const int* hits, __global uint* images) {
  // Parameters come from a buffer, one entry per launch: struct kernel arguments are read wrongly
  // inside control flow by some implementations (Mesa's Rusticl warns and does).
  const RasterParams p = params[launch];
  const Lattice lat = p.lat;
  __global uint* img = AT_IMAGE(images, lat.low_w * lat.low_h);
  AT_ROW_SLICE(p, first, last);
  __global const float* cat = p.cat_column >= 0 ? table + (ulong)p.cat_column * p.nrows : table;
  // Tabled segments walk two at a time (this one and a pending one), interleaved: one walk is a
  // serial chain of dependent steps, two fill the pipeline. The survivor stays pending. Axis pair by
  // axis pair (not row by row: a pair's hit lists and image columns stay in cache; measured).
  AtLineWalk PL = walks[0];
  int pn = 0, px = 0, pidx = 0, pending = 0;
  // y0 / stride_y by a multiply and a shift (a division per segment is a tenth of a strided frame).
  const uint ydiv = ((1u << 21) + (uint)lat.stride_y - 1) / (uint)lat.stride_y;
  const int ydiv_exact = lat.native_h * lat.stride_y < (1 << 21);
  for (int k = 0; k + 1 < p.nitems; ++k) {
    const PcpAxis A0 = axes[k], A1 = axes[k + 1];
    __global const float* c0 = table + (ulong)A0.y.column * p.nrows;
    __global const float* c1 = table + (ulong)A1.y.column * p.nrows;
    __global const float* cprev = k > 0 ? table + (ulong)axes[k - 1].y.column * p.nrows : c0;
    const AxisMap yprev = k > 0 ? axes[k - 1].y : A0.y;
    for (uint r = first; r < last; ++r) {
      if (p.cat_column >= 0 && cat[r] != p.cat_code) continue;
      float v0 = c0[r], v1 = c1[r];
      int e0 = at_cell(A0.y, edges, v0);
      if (e0 < 0) continue;
      int e1 = at_cell(A1.y, edges, v1);
      if (e1 < 0) continue;
      // The previous vertex is drawn when it is in range (at_cell's test; its cell is not needed).
      const float vp = cprev[r];
      int skip = k > 0 && vp >= yprev.lo && vp <= yprev.hi;
      if (p.size == 0.0f) {
        int y0 = at_cell_pixel(A0.y, e0), y1 = at_cell_pixel(A1.y, e1);
        int dx = A1.x_pix - A0.x_pix, dy = y1 - y0;
        // The frame's hit list: no walk at all, the U indices of the hits are read (independent adds).
        if (p.hit_lists && at_draw_listed(heads, hits, p.walk_span, lat, k, y0, dy, skip, ydiv, ydiv_exact, img)) continue;
        if (p.walk_span > 0 && !p.hit_lists && y0 >= 0 && y0 < lat.native_h && y1 >= 0 && y1 < lat.native_h) {
          const int li = k * p.walk_span + dy + lat.native_h - 1;
          const AtLineWalk L = walks[li];
          if (L.w > 0) {
            const int q = y0 / lat.stride_y;
            const AtLineEntry E = entries[li * lat.stride_y + (y0 - q * lat.stride_y)];
            int n = E.n, x = E.x, idx = E.t + q * lat.low_w;
            if (n < 0) continue;
            if (skip && n == 0) AT_WALK_NEXT(L, n, x, idx)   // the shared vertex: the previous segment's
            if (n > L.nend) continue;
            if (pending) {
              for (;;) {
                AT_ADD(img, idx, AT_WEIGHT_ONE);
                AT_ADD(img, pidx, AT_WEIGHT_ONE);
                AT_WALK_NEXT(L, n, x, idx)
                AT_WALK_NEXT(PL, pn, px, pidx)
                if (n > L.nend || pn > PL.nend) break;
              }
              if (n <= L.nend) { PL = L; pn = n; px = x; pidx = idx; }
              else pending = pn <= PL.nend;
            } else {
              PL = L; pn = n; px = x; pidx = idx; pending = 1;
            }
            continue;
          }
        }
        int ix = (dx > 0) - (dx < 0), iy = (dy > 0) - (dy < 0);
        int ax = abs(dx), ay = abs(dy);
        if (ax >= ay) at_bresenham(A0.x_pix, y0, ax, ay, ix, iy, skip, 0, lat, img);
        else at_bresenham(y0, A0.x_pix, ay, ax, iy, ix, skip, 1, lat, img);
      } else {
        int has_next = 0;
        float nx = 0.0f, ny = 0.0f;
        if (k + 2 < p.nitems) {
          const AxisMap ynext = axes[k + 2].y;
          float vn = table[(ulong)ynext.column * p.nrows + r];
          if (at_cell(ynext, edges, vn) >= 0) {
            has_next = 1;
            nx = axes[k + 2].x_u;
            ny = at_coord(ynext, vn, p.anchor_y);
          }
        }
        at_aa_segment(A0.x_u, at_coord(A0.y, v0, p.anchor_y), A1.x_u, at_coord(A1.y, v1, p.anchor_y), p.size, skip,
                      has_next, nx, ny, lat, p.anchor_x, p.anchor_y, img);
      }
    }
  }
  for (; pending && pn <= PL.nend;) {
    AT_ADD(img, pidx, AT_WEIGHT_ONE);
    AT_WALK_NEXT(PL, pn, px, pidx)
  }
}

// ---- segment buckets (amort/segment_buckets.h) ----------------------------------------------------
// A width-0 segment's hits depend on its axis pair and dy = y1 - y0 (and y0 mod stride_y), none of
// which a whole-pixel pan changes. seg_count / seg_fill sort the valid segments of a scene by (pair,
// dy) once per zoom (counting sort; integer atomics: the order inside a bucket may vary, the sums do
// not); raster_seg_buckets then draws them bucket by bucket, so a frame reads 4 bytes per segment and
// its hit lists stay in cache. Entry: y0 + bias in bits 0-15, the shared-vertex flag in bit 16. The
// key of (pair k, dy) is k * AT_SEG_KSPAN + dy + AT_SEG_DMAX.
#define AT_SEG_DMAX 65535
#define AT_SEG_KSPAN (2 * AT_SEG_DMAX + 1)

// Calls BODY for each valid segment of this work-item's row, with k, y0, y1 and skip set.
#define AT_FOR_ROW_SEGMENTS(...)                                                           \
  const uint r = p.row_begin + (uint)get_global_id(0);                                     \
  if (r < p.row_end) {                                                                     \
    int em = -1, e0 = at_cell(axes[0].y, edges, table[(ulong)axes[0].y.column * p.nrows + r]); \
    for (int k = 0; k + 1 < p.nitems; ++k) {                                               \
      const AxisMap m0 = axes[k].y, m1 = axes[k + 1].y;                                    \
      const int e1 = at_cell(m1, edges, table[(ulong)m1.column * p.nrows + r]);            \
      if (e0 >= 0 && e1 >= 0) {                                                            \
        const int y0 = at_cell_pixel(m0, e0), y1 = at_cell_pixel(m1, e1), skip = em >= 0;  \
        __VA_ARGS__                                                                        \
      }                                                                                    \
      em = e0;                                                                             \
      e0 = e1;                                                                             \
    }                                                                                      \
  }

// beyond[0]: the segments with a vertex beyond the entry range, beyond[1]: the highest vertex at or
// above `bias`, beyond[2]: the lowest below -bias (SegmentBuckets::build: which pans cannot bring
// them all in range).
__kernel void seg_count(__global const float* table, __global const PcpAxis* axes, __global const float* edges,
                        __global const RasterParams* params, int bias, __global uint* counts,
                        __global int* beyond) {
  const RasterParams p = params[0];
  AT_FOR_ROW_SEGMENTS({
    const int lo = min(y0, y1), hi = max(y0, y1);
    if (lo < -bias || hi >= bias) {
      atomic_inc(beyond);
      if (hi >= bias) atomic_max(beyond + 1, hi);
      if (lo < -bias) atomic_min(beyond + 2, lo);
    } else {
      atomic_inc(&counts[k * AT_SEG_KSPAN + (y1 - y0) + AT_SEG_DMAX]);
    }
  })
}

__kernel void seg_fill(__global const float* table, __global const PcpAxis* axes, __global const float* edges,
                       __global const RasterParams* params, int bias, __global uint* cursors,
                       __global uint* entries) {
  const RasterParams p = params[0];
  AT_FOR_ROW_SEGMENTS({
    if (!(y0 < -bias || y0 >= bias || y1 < -bias || y1 >= bias)) {
      uint slot = atomic_inc(&cursors[k * AT_SEG_KSPAN + (y1 - y0) + AT_SEG_DMAX]);
      entries[slot] = (uint)(y0 + bias) | ((uint)skip << 16);
    }
  })
}

// Draws entries [row_begin, row_end) of the buckets, moved down by pan_dy whole pixels, onto this
// frame's lattice. groups[g] = (key, first entry) of the non-empty buckets, in key order, with a
// sentinel (0, total) at groups[ngroups].
__kernel void raster_seg_buckets(__global const uint* sentries, __global const int2* groups, int ngroups,
                                 __global const PcpAxis* axes, __global const RasterParams* params, uint launch,
                                 int pan_dy, int bias, __global const AtHitHead* heads, __global const int* hits,
                                 __global uint* images) {
  const RasterParams p = params[launch];
  const Lattice lat = p.lat;
  __global uint* img = AT_IMAGE(images, lat.low_w * lat.low_h);
  AT_ROW_SLICE(p, first, last);
  if (first >= last) return;
  int lo = 0, hi = ngroups - 1;                 // the group holding entry `first`
  while (lo < hi) {
    int mid = (lo + hi + 1) / 2;
    if ((uint)groups[mid].y <= first) lo = mid;
    else hi = mid - 1;
  }
  const uint ydiv = ((1u << 21) + (uint)lat.stride_y - 1) / (uint)lat.stride_y;
  const int ydiv_exact = lat.native_h * lat.stride_y < (1 << 21);
  uint e = first;
  for (int g = lo; g < ngroups && e < last; ++g) {
    const int key = groups[g].x;
    const uint gend = min(last, (uint)groups[g + 1].y);
    const int k = key / AT_SEG_KSPAN, dy = key - k * AT_SEG_KSPAN - AT_SEG_DMAX;
    const int x0 = axes[k].x_pix, dx = axes[k + 1].x_pix - x0;
    const int ix = (dx > 0) - (dx < 0), iy = (dy > 0) - (dy < 0), ax = abs(dx), ay = abs(dy);
    for (; e < gend; ++e) {
      const uint v = sentries[e];
      const int y0 = (int)(v & 0xFFFFu) - bias + pan_dy, skip = (int)(v >> 16) & 1;
      if (p.hit_lists && at_draw_listed(heads, hits, p.walk_span, lat, k, y0, dy, skip, ydiv, ydiv_exact, img)) continue;
      if (ax >= ay) at_bresenham(x0, y0, ax, ay, ix, iy, skip, 0, lat, img);
      else at_bresenham(y0, x0, ay, ax, iy, ix, skip, 1, lat, img);
    }
  }
}
