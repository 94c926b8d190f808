#pragma once
// A lattice frame's low-resolution accumulation U of one camera: from the 1-pixel points' or the
// width-0 segments' buckets where they serve the camera (sorted when its zoom has settled), else
// from the table's rows. The amortizer draws its frames through one; so does every MPI rank that
// draws its rows of rank 0's frames (frontends/mpi.cpp), so that the ranks sort as rank 0 does.
// Buckets and rows give the same bits.
#include <cstddef>

#include "amort/point_buckets.h"
#include "amort/sampling.h"
#include "amort/segment_buckets.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"

namespace amortile {

class LatticeSource {
 public:
  // bucket: false draws every frame from the rows.
  LatticeSource(Runtime& rt, RasterPass& raster, const DeviceTable& table, const SceneBuilder& scenes, bool bucket = true);

  // What serves `camera` now: its points' or its segments' buckets (neither: the rows).
  struct Sorted {
    bool points = false;
    bool segments = false;
  };
  // The scene of `camera`, and its buckets where they serve it or, `settled`, are sorted for it now.
  Sorted sorted_for(const Camera& camera, LevelShape shape, bool settled);
  // U of lattice `lat` (of level shape stride_x x stride_y) for `camera`, through sorted_for; enqueued
  // on the raster pass's queue, not waited for.
  const cl::Buffer& render(const Camera& camera, const Lattice& lat, bool settled);

  // The scene of the last camera asked for.
  const Scene& scene() const { return scene_; }
  // How many times buckets were sorted.
  long sorts() const { return sorts_; }
  // Only the rows whose column `column` holds `code` (-1: every row); see Amortizer::set_category.
  void set_category(int column, float code);
  // Another table or scene builder (both must outlive this or the next call); the buckets go.
  void set_scene(const DeviceTable& table, const SceneBuilder& scenes);

 private:
  RasterPass& raster_;
  const DeviceTable* table_;
  const SceneBuilder* scenes_;
  bool bucket_;
  Scene scene_;
  Camera scene_camera_;
  bool have_scene_ = false;
  long sorts_ = 0;
  PointBuckets buckets_;
  SegmentBuckets segments_;
  int cat_column_ = -1;
  float cat_code_ = 0.0f;
};

}  // namespace amortile
