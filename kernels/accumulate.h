// Accumulation into the frame's images: prepended (after shared_types.h) to the raster kernels.
// Images are 32-bit; the host bounds the rows of one launch so that no pixel can pass 2^32 - 1 (each
// row adds at most AT_WEIGHT_ONE per panel or segment to a pixel), and after each launch
// reduce_images adds them into the 64-bit accumulation U and zeroes them. 32-bit images halve the
// memory traffic of the raster loops.
// AT_OWNER_ATOMIC = 0 (default): work-item g owns private image g and adds without atomics; the
//   images are summed afterwards (integer sums, so the order does not matter: deterministic).
// AT_OWNER_ATOMIC = 1: every work-item adds into one image with global atomics: the naive
//   one-work-item-per-row baseline kept for the benchmarks.
#ifndef AT_OWNER_ATOMIC
#define AT_OWNER_ATOMIC 0
#endif
#if AT_OWNER_ATOMIC
#define AT_ADD(img, i, w) atomic_add(&(img)[i], (uint)(w))
#define AT_IMAGE(images, n) (images)
#else
#define AT_ADD(img, i, w) ((img)[i] += (uint)(w))
#define AT_IMAGE(images, n) ((images) + (ulong)get_global_id(0) * (ulong)(n))
#endif

// This work-item's share of rows [begin, end): contiguous slices (row order is locality).
// 32-bit arithmetic only: llvmpipe (Rusticl) mis-executes the 64-bit form.
#define AT_SLICE(begin, end, first, last)                                         \
  uint at_n_ = (end) - (begin);                                                   \
  uint at_G_ = (uint)get_global_size(0), at_g_ = (uint)get_global_id(0);          \
  uint at_c_ = at_n_ / at_G_ + (at_n_ % at_G_ != 0);                              \
  uint first = min((uint)(end), (uint)(begin) + at_g_ * at_c_);                   \
  uint last = min((uint)(end), first + at_c_)
#define AT_ROW_SLICE(p, first, last) AT_SLICE((p).row_begin, (p).row_end, first, last)

// at_lattice_index without a division: a lattice coordinate is an exact quotient, found by a
// multiply and a shift and checked by multiplying back, exact while the image's coordinates times
// the stride stay below 2^21 (AtLatticeMag.fast; else at_lattice_index itself).
typedef struct {
  uint xmag, ymag;
  int fast;
} AtLatticeMag;

static inline AtLatticeMag at_lattice_mag(const Lattice lat) {
  AtLatticeMag m;
  m.xmag = ((1u << 21) + (uint)lat.stride_x - 1) / (uint)lat.stride_x;
  m.ymag = ((1u << 21) + (uint)lat.stride_y - 1) / (uint)lat.stride_y;
  m.fast = (long)lat.native_w * lat.stride_x < (1 << 21) && (long)lat.native_h * lat.stride_y < (1 << 21);
  return m;
}

static inline int at_lattice_index_mag(const Lattice lat, const AtLatticeMag m, int x, int y) {
  if (!m.fast) return at_lattice_index(lat, x, y);
  const int rx = x - lat.phase_x, ry = y - lat.phase_y;
  if (x >= lat.native_w || y >= lat.native_h || rx < 0 || ry < 0) return -1;
  const int s = (int)(((ulong)rx * m.xmag) >> 21), t = (int)(((ulong)ry * m.ymag) >> 21);
  return s * lat.stride_x == rx && t * lat.stride_y == ry && s < lat.low_w && t < lat.low_h ? t * lat.low_w + s : -1;
}

// A native lattice: every pixel, no division to find one.
static inline int at_full_lattice(const Lattice lat) {
  return lat.stride_x == 1 && lat.stride_y == 1 && lat.phase_x == 0 && lat.phase_y == 0;
}

// First coordinate >= lo (lo >= 0) on the lattice phase + k * stride.
static inline int at_first_on_lattice(int lo, int phase, int stride) {
  if (lo <= phase) return phase;
  if (stride == 1) return lo;   // a native axis: no division (one costs tens of cycles here)
  return phase + ((lo - phase + stride - 1) / stride) * stride;
}

// at_fixed(at_clamp01(c)) of 8 lanes: c is never NaN, and -0 and 0 give the same weight; a
// value in [0.5, 256.5] converts to int as to uint, in a single instruction.
static inline uint8 at_fixed_clamped8(const float8 c) {
  return as_uint8(convert_int8(fmin(fmax(c, 0.0f), 1.0f) * (float)AT_WEIGHT_ONE + 0.5f));
}

// The first lattice index k >= 0 with stride * k >= n (n > -stride), without a division or a branch
// (for loops the compiler vectorizes): the float quotient errs by far less than 1 for the image's
// coordinates, and one step either way corrects it.
static inline int at_lattice_ceil(int n, int stride, float inv_stride) {
  int k = max((int)ceil((float)n * inv_stride), 0);
  k -= (k - 1) * stride >= n && k > 0;
  k += k * stride < n;
  return k;
}

// The lattice index of a lattice pixel x (x = phase + stride * index).
static inline int at_lattice_of(int x, int phase, int stride) {
  return stride == 1 ? x : (x - phase) / stride;
}
