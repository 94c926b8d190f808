// Reduce stage: U = the sum of the P private images (integer adds: exact in any order), and the
// clear that zeroes images before a frame (faster than clEnqueueFillBuffer on PoCL).

__kernel void clear_images(__global ulong* images, ulong n) {
  ulong i = get_global_id(0);
  if (i < n) images[i] = 0;
}

__kernel void reduce_images(__global const ulong* images, uint nimages, ulong n, __global ulong* out) {
  ulong i = get_global_id(0);
  if (i >= n) return;
  ulong s = 0;
  for (uint k = 0; k < nimages; ++k) s += images[k * n + i];
  out[i] = s;
}
