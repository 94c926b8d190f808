// Reduce stage: U (+)= the sum of the P private 32-bit images, zeroing them for the next launch
// (integer adds: exact in any order), and the clear that zeroes images once when they are made
// (a kernel: faster than clEnqueueFillBuffer on PoCL).

__kernel void clear_images(__global uint* images, ulong n) {
  ulong i = get_global_id(0);
  if (i < n) images[i] = 0;
}

__kernel void reduce_images(__global uint* images, uint nimages, ulong n, uint accumulate, __global ulong* out) {
  ulong i = get_global_id(0);
  // raster_cells' spare slots past the images: zeroed too, as a later frame's larger images may
  // cover them.
  for (ulong j = i; j < (ulong)AT_SPARE_STRIDE * nimages; j += get_global_size(0)) images[nimages * n + j] = 0;
  if (i >= n) return;
  ulong s = accumulate ? out[i] : 0;
  for (uint k = 0; k < nimages; ++k) {
    s += images[k * n + i];
    images[k * n + i] = 0;
  }
  out[i] = s;
}
