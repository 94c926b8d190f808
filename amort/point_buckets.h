#pragma once
// 1-pixel points sorted by lattice class once per (zoom, level shape), so that an amortized frame
// reads only the points of its own class (1/a² of them) instead of every point.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "amort/sampling.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"

namespace amortile {

class PointBuckets {
 public:
  explicit PointBuckets(Runtime& rt);

  // True when the buckets built for `built_camera` serve `camera` (same zoom and level shape, offsets
  // apart by whole pixels) and a scene of that camera reading `view` (Scene::view_table).
  bool serves(const Camera& camera, LevelShape shape, const std::shared_ptr<const Table>& view = nullptr) const;
  // Sorts the scene's points by class, of the table's rows [row_lo, row_hi) (a one-chunk table's
  // range: a category's rows in category order, RasterPass::category_range). Returns false (and
  // builds nothing) when the scene is not 1-pixel points, the range is empty, or a point lies beyond
  // the 16-bit entry range of an image with a side over 16384 pixels (in smaller ones such points are
  // left out: no pan that the buckets serve brings them into view).
  bool build(const DeviceTable& table, const Scene& scene, const Camera& camera, LevelShape shape,
             std::size_t row_lo = 0, std::size_t row_hi = SIZE_MAX);
  // Draws the class that frame lattice `lat` samples, for `camera`, through `raster`.
  const cl::Buffer& render(RasterPass& raster, const Camera& camera, const Lattice& lat);

  // Forget the buckets (the table or scene changed): the next build sorts again.
  void invalidate() { valid_ = false; }

  std::size_t entries() const { return offsets_.empty() ? 0 : offsets_.back(); }
  // Bytes of entries kept on the device (with bins: those beyond them only, where they are few).
  std::size_t entry_bytes() const { return (entries() - entries_base_) * 4; }
  // Of those, the ones counted in the bins (0 without bins).
  std::size_t binned() const { return binned_; }

  // Bins: the points counted per native pixel over the view at bucketing time and a margin of this
  // fraction of its size on each side (0: no bins; the frames add their class's points one by one).
  // With bins the buckets serve every level shape, level 1 too.
  void set_bin_margin(double fraction) { bin_margin_ = fraction; }
  // True where build makes bins for `scene` (a CPU device, the bins within the device's limits).
  bool bins_apply(const Scene& scene) const;

 private:
  Runtime& rt_;
  struct BinRegion { int x0 = 0, y0 = 0, w = 0, h = 0; };
  BinRegion bin_region(const Scene& scene) const;
  bool binned_mode() const { return bands_ > 0; }

  cl::Kernel count_, fill_, count_cells_, fill_cells_, cells_, cells_near_, bin_;
  cl::Buffer entries_, maps_, edges_, panels_, classes_, cells_buf_, bins_;
  std::vector<std::uint32_t> offsets_;   // class c holds entries [offsets_[c], offsets_[c + 1])
  // With bins (bands_ > 0): classes 0 .. bands_ - 1 are the binned points by band of rows, class
  // bands_ the points beyond the bins; the counts are bin_w_ x bin_h_ native pixels from pixel
  // (bin_x0_, bin_y0_) of the bucketing camera.
  int bands_ = 0;
  int bin_x0_ = 0, bin_y0_ = 0, bin_w_ = 0, bin_h_ = 0;
  std::size_t binned_ = 0;
  std::size_t entries_base_ = 0;   // the first entry entries_ holds (the bins' count once compacted)
  double bin_margin_ = 0.25;
  Camera camera_;
  LevelShape shape_{0, 0};
  std::shared_ptr<const Table> view_;   // the built scene's view table (kept: its address identifies it)
  bool valid_ = false;
};

}  // namespace amortile
