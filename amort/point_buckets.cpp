#include "amort/point_buckets.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace amortile {

namespace {
constexpr int kBias = 32768;

// Host copy of kernels/point_buckets.cl's BucketParams.
struct BucketParams {
  RasterParams raster;
  at_int bias, bands;
  at_uint band_mag;
  at_int bin_x0, bin_y0, bin_w, bin_h, pad0;
};
static_assert(sizeof(BucketParams) == 108, "BucketParams layout");

bool whole(double v) { return v == std::floor(v); }

int floor_mod(long long v, int m) {
  long long r = v % m;
  return (int)(r < 0 ? r + m : r);
}
}  // namespace

PointBuckets::PointBuckets(Runtime& rt)
    : rt_(rt),
      count_(rt.kernel("point_buckets.cl", "bucket_count")),
      fill_(rt.kernel("point_buckets.cl", "bucket_fill")),
      count_cells_(rt.kernel("point_buckets.cl", "bucket_count_cells")),
      fill_cells_(rt.kernel("point_buckets.cl", "bucket_fill_cells")),
      cells_(rt.kernel("raster_points.cl", "point_cells")),
      cells_near_(rt.kernel("raster_points.cl", "point_cells_near")),
      bin_(rt.kernel("point_buckets.cl", "bucket_bin")) {}

PointBuckets::BinRegion PointBuckets::bin_region(const Scene& scene) const {
  BinRegion r;
  const int mx = (int)std::ceil(bin_margin_ * scene.width), my = (int)std::ceil(bin_margin_ * scene.height);
  r.x0 = -mx;
  r.y0 = -my;
  r.w = scene.width + 2 * mx;
  r.h = scene.height + 2 * my;
  return r;
}

bool PointBuckets::bins_apply(const Scene& scene) const {
  // On a CPU, where a few bands keep the cores busy (a GPU would want thousands of work-items, or
  // atomics), within the entries' range, and at most 1/16 of the device's memory in one buffer.
  if (rt_.is_gpu() || bin_margin_ <= 0 || bin_margin_ > 4 || scene.width <= 0 || scene.height <= 0) return false;
  const BinRegion r = bin_region(scene);
  const std::size_t bytes = (std::size_t)r.w * (std::size_t)r.h * sizeof(std::uint32_t);
  return -r.x0 < kBias / 2 && -r.y0 < kBias / 2 && r.w < kBias && r.h < kBias && bytes <= rt_.max_alloc() &&
         bytes <= rt_.global_mem() / 16;
}

bool PointBuckets::serves(const Camera& c, LevelShape shape, const std::shared_ptr<const Table>& view) const {
  return valid_ && view == view_ && (binned_mode() || (shape.ax == shape_.ax && shape.ay == shape_.ay)) && c.zoom == camera_.zoom &&
         whole(c.off_x - camera_.off_x) && whole(c.off_y - camera_.off_y) &&
         std::abs(c.off_x - camera_.off_x) < kBias / 2 && std::abs(c.off_y - camera_.off_y) < kBias / 2;
}

bool PointBuckets::build(const DeviceTable& table, const Scene& scene, const Camera& camera, LevelShape shape,
                         std::size_t row_lo, std::size_t row_hi) {
  valid_ = false;
  bands_ = 0;
  binned_ = 0;
  entries_base_ = 0;
  entries_ = cl::Buffer();   // the last build's, freed before this one's are made
  bins_ = cl::Buffer();
  view_ = scene.view_table;
  if (scene.view_table && table.columns != scene.view_table->columns.size())
    throw std::logic_error("PointBuckets::build: the scene reads a view table; pass RasterPass::table_for");
  row_hi = std::min(row_hi, table.rows);
  if ((row_lo > 0 || row_hi < table.rows) && table.chunk_count() != 1)
    throw std::logic_error("PointBuckets::build: a row range of a table in chunks");
  if (scene.primitive != Scene::Primitive::Points || scene.size != 1.0f || row_lo >= row_hi) return false;
  // With bins, one class: the bins serve every lattice, and the entries are the points beyond them.
  const bool with_bins = bins_apply(scene);
  if (with_bins) shape = LevelShape{1, 1};
  // With bins, the classes are bands of the bins' rows (about 4 a core, band b the rows r with
  // r * band_mag >> 21 = b) and, last, the points beyond the bins.
  const BinRegion region = with_bins ? bin_region(scene) : BinRegion{};
  const int want_bands = with_bins ? (int)std::min<std::size_t>((std::size_t)region.h, 4 * std::max<std::size_t>(1, rt_.compute_units())) : 0;
  const std::uint32_t band_mag = with_bins ? (std::uint32_t)(((std::uint64_t)want_bands << 21) / (std::uint64_t)region.h) : 0;
  const int bands = with_bins ? (int)(((std::uint32_t)(region.h - 1) * band_mag) >> 21) + 1 : 0;
  const int classes = with_bins ? bands + 1 : shape.ax * shape.ay;
  try {
    rt_.queue().finish();
    auto up = [&](cl::Buffer& b, const void* data, std::size_t bytes) {
      b = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, std::max<std::size_t>(bytes, 4), data);
    };
    up(maps_, scene.maps.data(), scene.maps.size() * sizeof(AxisMap));
    up(edges_, scene.edges.data(), scene.edges.size() * sizeof(float));
    up(panels_, scene.panels.data(), scene.panels.size() * sizeof(PanelDesc));
    // One params buffer per table chunk (rows are the chunk's).
    std::vector<cl::Buffer> params(table.chunk_count());
    for (std::size_t ci = 0; ci < params.size(); ++ci) {
      const std::size_t c0 = ci * table.chunk_rows;
      BucketParams bp{};
      bp.raster.nrows = (at_uint)std::min(table.chunk_rows, table.rows - c0);
      bp.raster.nitems = (at_int)scene.panels.size();
      bp.raster.lat.stride_x = shape.ax;
      bp.raster.lat.stride_y = shape.ay;
      bp.raster.row_begin = (at_uint)std::min<std::size_t>(row_lo, bp.raster.nrows);
      bp.raster.row_end = (at_uint)std::min<std::size_t>(row_hi - c0, bp.raster.nrows);
      bp.raster.cat_column = -1;   // point_cells reads it
      bp.bias = kBias;
      bp.bands = bands;
      bp.band_mag = band_mag;
      bp.bin_x0 = region.x0;
      bp.bin_y0 = region.y0;
      bp.bin_w = region.w;
      bp.bin_h = region.h;
      up(params[ci], &bp, sizeof bp);
    }
    // Slices of rows, one per work-item: enough of them to keep a GPU busy, a few per core on a CPU.
    const std::size_t slices = rt_.is_gpu() ? 4096 : 4 * std::max<std::size_t>(1, rt_.compute_units());
    // SPLOM panels sharing axis classes: each class's cells found once per block of rows by the
    // vectorized point_cells (raster_pass.h), then both passes read them panel by panel (on a CPU;
    // a GPU's one work-item per slice finds its cells itself).
    const std::vector<at_int> axis = axis_classes(scene);
    const bool by_cells = !rt_.is_gpu() && axis[0] > 0 && classes_max_cells(scene, axis) <= 32767;
    const std::size_t block = std::size_t(1) << 20;
    cl::Kernel& cells_k = classes_one_step(scene, axis) ? cells_near_ : cells_;
    const std::vector<float> margins = classes_margins(scene, axis);
    // The count pass's cells are kept for the fill pass where they take at most 1/16 of the device's
    // memory (flights-3m's SPLOM: 24 MB; finding them again took 20-30 ms of a 200 ms sort on PoCL).
    const std::size_t cell_bytes = (row_hi - std::min(row_lo, row_hi)) * (std::size_t)std::max(axis[0], 0) * sizeof(cl_short);
    const bool keep_cells = by_cells && cell_bytes <= rt_.global_mem() / 16;
    std::vector<cl::Buffer> kept;
    if (by_cells) {
      up(classes_, axis.data(), axis.size() * sizeof(at_int));
      if (!keep_cells)
        cells_buf_ = rt_.buffer(CL_MEM_READ_WRITE, std::min(block, table.chunk_rows) * axis[0] * sizeof(cl_short));
    }
    // Runs `k` over every row, chunk by chunk (by_cells: block by block, after the block's cells, which
    // the second pass takes from `kept` where the first kept them).
    auto over_rows = [&](cl::Kernel& k, cl::Kernel& kc, bool second) {
      std::size_t block_index = 0;
      for (std::size_t ci = 0; ci < params.size(); ++ci) {
        // The second pass over kept cells reads no table: a streamed chunk is not sent again.
        TableChunk c;
        if (keep_cells && second)
          c.rows = std::min(table.chunk_rows, table.rows - ci * table.chunk_rows);
        else
          c = table.chunk(rt_, ci);
        if (!by_cells) {
          k.setArg(0, c.data);
          k.setArg(1, maps_);
          k.setArg(2, edges_);
          k.setArg(3, panels_);
          k.setArg(4, params[ci]);
          if (c.rows) rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(slices), cl::NDRange(1));
          continue;
        }
        const std::size_t end = std::min(c.rows, row_hi - ci * table.chunk_rows);
        for (std::size_t b0 = std::min(row_lo, end); b0 < end; b0 += block) {
          const std::size_t b1 = std::min(end, b0 + block);
          cl::Buffer* cells = &cells_buf_;
          if (keep_cells && second) {
            cells = &kept[block_index++];
          } else {
            if (keep_cells) {
              kept.push_back(rt_.scratch_buffer((b1 - b0) * axis[0] * sizeof(cl_short)));
              cells = &kept.back();
            }
            enqueue_point_cells(rt_, cells_k, c.data, maps_, edges_, classes_, params[ci], 0, b0, b1, margins, *cells);
          }
          int a = 0;
          for (cl::Buffer* b : {cells, &maps_, &panels_, &classes_, &params[ci]}) kc.setArg(a++, *b);
          kc.setArg(a++, (cl_uint)b0);
          kc.setArg(a++, (cl_uint)b1);
          rt_.queue().enqueueNDRangeKernel(kc, cl::NullRange, cl::NDRange(slices), cl::NDRange(1));
        }
      }
    };
    // counts[g][c]: slice g's points of class c (c = classes: beyond the entry range), summed over chunks.
    std::vector<std::uint32_t> counts(slices * (classes + 1), 0);
    cl::Buffer cbuf = rt_.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, counts.size() * 4, counts.data());
    count_.setArg(5, cbuf);
    count_cells_.setArg(7, cbuf);
    over_rows(count_, count_cells_, false);
    rt_.queue().enqueueReadBuffer(cbuf, CL_TRUE, 0, counts.size() * 4, counts.data());
    // A point beyond the 16-bit entry range (|x| or |y| >= kBias at bucketing) is left out where the
    // image's sides are at most kBias / 2: the buckets serve pans of less than kBias / 2 (serves), after
    // which it still lies outside the image. A view zoomed far in has most of its points there (flights-
    // 100k at 100x on 800x600 spans 80000 x 60000 pixels), and failing made every frame of it count
    // every row again to fail again.
    const bool leave_beyond = scene.width > 0 && scene.height > 0 && scene.width <= kBias / 2 && scene.height <= kBias / 2;
    for (std::size_t g = 0; g < slices && !leave_beyond; ++g)
      if (counts[g * (classes + 1) + classes] != 0) return false;
    // Class by class, slice by slice: slice g's points of class c go to cursors[g][c] onwards.
    offsets_.assign(classes + 1, 0);
    std::vector<std::uint32_t> cursors(slices * classes);
    std::uint32_t total = 0;
    for (int c = 0; c < classes; ++c) {
      offsets_[c] = total;
      for (std::size_t g = 0; g < slices; ++g) {
        cursors[g * classes + c] = total;
        total += counts[g * (classes + 1) + c];
      }
    }
    offsets_[classes] = total;
    cl::Buffer cur = rt_.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, cursors.size() * 4, cursors.data());
    entries_ = rt_.scratch_buffer(std::max<std::size_t>(4, (std::size_t)total * 4));
    fill_.setArg(5, cur);
    fill_.setArg(6, entries_);
    fill_cells_.setArg(7, cur);
    fill_cells_.setArg(8, entries_);
    over_rows(fill_, fill_cells_, true);
    if (with_bins) {
      bins_ = rt_.scratch_buffer((std::size_t)region.w * (std::size_t)region.h * sizeof(std::uint32_t));
      cl::Buffer off = rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, offsets_.size() * 4, offsets_.data());
      bin_x0_ = region.x0;
      bin_y0_ = region.y0;
      bin_w_ = region.w;
      bin_h_ = region.h;
      bands_ = bands;
      int a = 0;
      bin_.setArg(a++, entries_);
      bin_.setArg(a++, off);
      bin_.setArg(a++, (cl_uint)band_mag);
      for (int v : {bin_x0_ + kBias, bin_y0_ + kBias, bin_w_, bin_h_}) bin_.setArg(a++, (cl_int)v);
      bin_.setArg(a++, bins_);
      rt_.queue().enqueueNDRangeKernel(bin_, cl::NullRange, cl::NDRange((std::size_t)bands), cl::NDRange(1));
      binned_ = offsets_[(std::size_t)bands];
      // Frames read only the entries beyond the bins: where those are under half of them, they move
      // to a buffer of their own and the rest is freed (flights-3m's SPLOM kept 72 MB of entries).
      const std::size_t beyond = total - binned_;
      if (beyond * 2 < total) {
        cl::Buffer kept_entries = rt_.scratch_buffer(std::max<std::size_t>(4, beyond * 4));
        if (beyond)
          rt_.queue().enqueueCopyBuffer(entries_, kept_entries, binned_ * 4, 0, beyond * 4);
        rt_.queue().finish();
        entries_ = kept_entries;
        entries_base_ = binned_;
      }
    } else {
      bins_ = cl::Buffer();
    }
    rt_.queue().finish();
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "bucketing points on " + rt_.device_label());
  }
  camera_ = camera;
  shape_ = shape;
  valid_ = true;
  return true;
}

const cl::Buffer& PointBuckets::render(RasterPass& raster, const Camera& camera, const Lattice& lat) {
  // A pan by whole pixels moves every bucketed pixel by (dx, dy): the frame's class in bucket terms.
  const int dx = (int)(camera.off_x - camera_.off_x), dy = (int)(camera.off_y - camera_.off_y);
  const int cx = floor_mod((long long)lat.phase_x - dx, shape_.ax), cy = floor_mod((long long)lat.phase_y - dy, shape_.ay);
  if (binned_mode())   // native pixel x is x - dx at bucketing: bin x - dx - bin_x0_
    return raster.render_binned(bins_, bin_w_, bin_h_, -dx - bin_x0_, -dy - bin_y0_, entries_,
                                offsets_[(std::size_t)bands_] - entries_base_,
                                offsets_[(std::size_t)bands_ + 1] - entries_base_, dx, dy, kBias, lat);
  const int c = cx + shape_.ax * cy;
  return raster.render_entries(entries_, offsets_[c], offsets_[c + 1], dx, dy, kBias, lat);
}

}  // namespace amortile
