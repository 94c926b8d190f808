// Reconstruction stage (paper §3.2, eq. 6), on accumulations, before shading: the native frame B from
// this frame's lattice samples U and the previous native frame A, with world positions Ap -> Bp.
// A pixel that is a sample this frame takes U. Any other pixel takes whichever is nearer in world
// space: the nearest current sample (separable per-axis search) or its reprojected history sample;
// ties go to the new sample, and invalid history (first frame, reprojected outside the image,
// never written) is infinitely far. Values are copied, never blended: a static view converges to the
// native render bit for bit. Host prepends shared_types.h.

// near_x[x] = (the nearest lattice column to x, its lattice index), near_y likewise for rows: the
// separable search, tabulated on the host by at_nearest_sample (-1: none).
__kernel void reconstruct(__global const ulong* u, __global const ulong* a, __global const float2* ap,
                          __global const ReconParams* params, __global const int2* near_x,
                          __global const int2* near_y, __global ulong* b, __global float2* bp) {
  const ReconParams p = params[0];
  const Lattice lat = p.lat;
  const int W = lat.native_w, H = lat.native_h;
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= W || y >= H) return;
  const int i = y * W + x;
  const float2 w = (float2)(((float)x + 0.5f) * p.world_sx + p.world_ox, ((float)y + 0.5f) * p.world_sy + p.world_oy);
  const int2 nx = near_x[x], ny = near_y[y];
  const int cx = nx.x, cy = ny.x;
  float dc = INFINITY;
  ulong uc = 0;
  float2 wc = (float2)(INFINITY, INFINITY);
  if (cx >= 0 && cy >= 0) {
    uc = u[ny.y * lat.low_w + nx.y];
    if (cx == x && cy == y) {
      b[i] = uc;
      bp[i] = w;
      return;
    }
    wc = (float2)(((float)cx + 0.5f) * p.world_sx + p.world_ox, ((float)cy + 0.5f) * p.world_sy + p.world_oy);
    const float ex = wc.x - w.x, ey = wc.y - w.y;
    dc = ex * ex + ey * ey;
  }
  float dh = INFINITY;
  int h = -1;
  if (p.history) {
    const float qx = ((float)x + 0.5f) * p.prev_sx + p.prev_ox;
    const float qy = ((float)y + 0.5f) * p.prev_sy + p.prev_oy;
    if (qx >= 0.0f && qy >= 0.0f && qx < (float)W && qy < (float)H) {
      h = (int)qy * W + (int)qx;
      const float2 wh = ap[h];
      const float ex = wh.x - w.x, ey = wh.y - w.y;
      dh = ex * ex + ey * ey;   // infinite for a pixel never written
      if (!(dh < INFINITY)) dh = INFINITY;
    }
  }
  if (dc <= dh) {
    b[i] = uc;
    bp[i] = wc;
  } else {
    b[i] = a[h];
    bp[i] = ap[h];
  }
}

// The same rule for a camera that did not move (M_t is the identity): pixel i's history is pixel i,
// so B can overwrite A in place, and a pixel that keeps its history is not written at all. After the
// first cycle that is most pixels: the frame costs a read of the positions, not a copy of everything.
__kernel void reconstruct_still(__global const ulong* u, __global ulong* acc, __global float2* pos,
                                __global const ReconParams* params, __global const int2* near_x,
                                __global const int2* near_y) {
  const ReconParams p = params[0];
  const Lattice lat = p.lat;
  const int W = lat.native_w, H = lat.native_h;
  const int x = (int)get_global_id(0), y = (int)get_global_id(1);
  if (x >= W || y >= H) return;
  const int i = y * W + x;
  const float2 w = (float2)(((float)x + 0.5f) * p.world_sx + p.world_ox, ((float)y + 0.5f) * p.world_sy + p.world_oy);
  const int2 nx = near_x[x], ny = near_y[y];
  const int cx = nx.x, cy = ny.x;
  if (cx < 0 || cy < 0) return;   // no current sample: the history (or nothing) stays
  const ulong uc = u[ny.y * lat.low_w + nx.y];
  if (cx == x && cy == y) {
    acc[i] = uc;
    pos[i] = w;
    return;
  }
  const float2 wc = (float2)(((float)cx + 0.5f) * p.world_sx + p.world_ox, ((float)cy + 0.5f) * p.world_sy + p.world_oy);
  const float ex = wc.x - w.x, ey = wc.y - w.y;
  const float dc = ex * ex + ey * ey;
  const float2 wh = pos[i];
  const float hx = wh.x - w.x, hy = wh.y - w.y;
  float dh = hx * hx + hy * hy;
  if (!(dh < INFINITY)) dh = INFINITY;
  if (dc <= dh) {
    acc[i] = uc;
    pos[i] = wc;
  }
}
