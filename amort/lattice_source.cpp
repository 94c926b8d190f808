#include "amort/lattice_source.h"

namespace amortile {

LatticeSource::LatticeSource(Runtime& rt, RasterPass& raster, const DeviceTable& table, const SceneBuilder& scenes,
                             bool bucket)
    : raster_(raster), table_(&table), scenes_(&scenes), bucket_(bucket), buckets_(rt), segments_(rt) {}

void LatticeSource::set_category(int column, float code) {
  cat_column_ = column;
  cat_code_ = code;
  buckets_.invalidate();
  segments_.invalidate();
}

void LatticeSource::set_scene(const DeviceTable& table, const SceneBuilder& scenes) {
  table_ = &table;
  scenes_ = &scenes;
  have_scene_ = false;
  buckets_.invalidate();
  segments_.invalidate();
}

LatticeSource::Sorted LatticeSource::sorted_for(const Camera& camera, LevelShape shape, bool settled) {
  if (!have_scene_ || !(scene_camera_ == camera)) {
    scene_ = scenes_->build(camera);
    scene_camera_ = camera;
    have_scene_ = true;
  }
  Sorted s;
  // Without bins level 1 reads every point anyway: class buckets pay only from a = 2 on. With bins
  // (PointBuckets::bins_apply) every level reads the counts of its pixels, and one build serves them all.
  // A category's points (--color-by) are bucketed from its rows in category order, where the pass
  // keeps them so (RasterPass::category_range); else its frames filter the table's rows.
  if (bucket_ && scene_.primitive == Scene::Primitive::Points && scene_.size == 1.0f &&
      (shape.ax * shape.ay > 1 || buckets_.bins_apply(scene_))) {
    s.points = buckets_.serves(camera, shape, scene_.view_table);
    if (!s.points && settled) {
      if (cat_column_ < 0) {
        s.points = buckets_.build(raster_.table_for(*table_, scene_), scene_, camera, shape);
        ++sorts_;
      } else {
        std::size_t lo = 0, hi = 0;
        if (const DeviceTable* sorted = raster_.category_range(*table_, scene_, cat_column_, cat_code_, lo, hi)) {
          s.points = buckets_.build(*sorted, scene_, camera, shape, lo, hi);
          sorts_ += s.points;   // (an empty category has nothing to sort)
        }
      }
    }
  }
  // Sorted segments pay at level 1 too (bench_amort: the native frame from them is the faster).
  if (bucket_ && cat_column_ < 0 && scene_.primitive == Scene::Primitive::Lines && scene_.size == 0.0f) {
    s.segments = segments_.serves(camera);
    if (!s.segments && settled) {
      s.segments = segments_.build(raster_.table_for(*table_, scene_), scene_, camera);
      ++sorts_;
    }
  }
  return s;
}

const cl::Buffer& LatticeSource::render(const Camera& camera, const Lattice& lat, bool settled) {
  const Sorted s = sorted_for(camera, LevelShape{lat.stride_x, lat.stride_y}, settled);
  if (s.points) return buckets_.render(raster_, camera, lat);
  if (s.segments) return segments_.render(raster_, scene_, camera, lat);
  return raster_.render_device(*table_, scene_, lat, cat_column_, cat_code_);
}

}  // namespace amortile
