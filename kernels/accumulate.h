// Accumulation into the frame's images: prepended (after shared_types.h) to the raster kernels.
// AT_OWNER_ATOMIC = 0 (default): work-item g owns private image g and adds without atomics; the host
//   sums the images afterwards (integer sums, so the order does not matter: deterministic).
// AT_OWNER_ATOMIC = 1: every work-item adds into one image with 64-bit global atomics: the naive
//   one-work-item-per-slice baseline kept for the benchmarks.
#ifndef AT_OWNER_ATOMIC
#define AT_OWNER_ATOMIC 0
#endif
#if AT_OWNER_ATOMIC
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable
#define AT_ADD(img, i, w) atom_add(&(img)[i], (ulong)(w))
#define AT_IMAGE(images, n) (images)
#else
#define AT_ADD(img, i, w) ((img)[i] += (ulong)(w))
#define AT_IMAGE(images, n) ((images) + (ulong)get_global_id(0) * (ulong)(n))
#endif

// This work-item's share of rows [p.row_begin, p.row_end).
#define AT_ROW_SLICE(p, first, last)                                              \
  ulong at_n_ = (ulong)((p).row_end - (p).row_begin);                             \
  ulong at_g_ = get_global_id(0), at_G_ = get_global_size(0);                     \
  uint first = (p).row_begin + (uint)(at_n_ * at_g_ / at_G_);                     \
  uint last = (p).row_begin + (uint)(at_n_ * (at_g_ + 1) / at_G_)

// First coordinate >= lo (lo >= 0) on the lattice phase + k * stride.
static inline int at_first_on_lattice(int lo, int phase, int stride) {
  if (lo <= phase) return phase;
  return phase + ((lo - phase + stride - 1) / stride) * stride;
}
