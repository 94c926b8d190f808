#pragma once
// Width-0 PCP segments sorted by (axis pair, dy) once per zoom. A segment's hits on any lattice depend
// only on its pair, dy and y0 mod stride_y (raster/line_walk.h), and a whole-pixel pan changes none of
// them, so the sorted segments serve every level, mode, phase and whole-pixel pan of one zoom: a frame
// reads 4 bytes per segment and, bucket by bucket, the same few hit lists.
#include <cstdint>
#include <vector>

#include "raster/layout.h"
#include "raster/raster_pass.h"

namespace amortile {

class SegmentBuckets {
 public:
  explicit SegmentBuckets(Runtime& rt);

  // True when the buckets built for the last build's camera serve `camera` (same zoom, offsets apart
  // by whole pixels).
  bool serves(const Camera& camera) const;
  // Sorts the scene's segments. Returns false (and builds nothing) when the scene is not width-0
  // lines, a vertex lies beyond the 16-bit entry range (or a failed build's vertex still would: it
  // reads no row then), or the entries would take more than a quarter of the device's memory.
  bool build(const DeviceTable& table, const Scene& scene, const Camera& camera);
  // Draws them onto `lat` for `camera`, whose scene is `scene`, through `raster`.
  const cl::Buffer& render(RasterPass& raster, const Scene& scene, const Camera& camera, const Lattice& lat);

  // Forget the buckets (the table or scene changed): the next build sorts again.
  void invalidate() { valid_ = failed_ = false; }

  std::size_t segments() const { return total_; }
  // The passes over the table's rows that counted segments (a build that tried).
  std::size_t count_passes() const { return count_passes_; }
  std::size_t buckets() const { return ngroups_; }

 private:
  Runtime& rt_;
  cl::Kernel count_, fill_;
  cl::Buffer entries_, groups_;
  std::size_t total_ = 0, ngroups_ = 0, count_passes_ = 0;
  Camera camera_;
  bool valid_ = false;
  // The last build failed for vertices beyond the entry range: its camera and the highest and lowest
  // of them (INT_MIN, INT_MAX: none above, below). A build at the same zoom panned by dy whole pixels
  // fails too while one stays beyond (hi + dy >= bias or lo + dy < -bias): false without reading a row.
  bool failed_ = false;
  Camera failed_camera_;
  long long failed_hi_ = 0, failed_lo_ = 0;
};

}  // namespace amortile
