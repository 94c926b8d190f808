#include "amort/segment_buckets.h"

#include <climits>
#include <cmath>
#include <stdexcept>

namespace amortile {

namespace {
constexpr int kBias = 32768;
constexpr int kDmax = 65535, kKspan = 2 * kDmax + 1;   // kernels/raster_lines.cl AT_SEG_DMAX, AT_SEG_KSPAN

bool whole(double v) { return v == std::floor(v); }
}  // namespace

SegmentBuckets::SegmentBuckets(Runtime& rt)
    : rt_(rt), count_(rt.kernel("raster_lines.cl", "seg_count")), fill_(rt.kernel("raster_lines.cl", "seg_fill")) {}

bool SegmentBuckets::serves(const Camera& c) const {
  return valid_ && c.zoom == camera_.zoom && whole(c.off_x - camera_.off_x) && whole(c.off_y - camera_.off_y) &&
         std::abs(c.off_y - camera_.off_y) < kBias / 2;
}

bool SegmentBuckets::build(const DeviceTable& table, const Scene& scene, const Camera& camera) {
  valid_ = false;
  if (scene.primitive != Scene::Primitive::Lines || scene.size != 0.0f || scene.axes.size() < 2 || table.rows == 0)
    return false;
  if (scene.view_table && table.columns != scene.view_table->columns.size())
    throw std::logic_error("SegmentBuckets::build: the scene reads a view table; pass RasterPass::table_for");
  const std::size_t pairs = scene.axes.size() - 1;
  const std::size_t keys = pairs * kKspan;
  if (table.rows * pairs * 4 > std::min(rt_.max_alloc(), rt_.global_mem() / 4)) return false;
  // The last build failed at this zoom, and the pan since leaves a vertex it found beyond the range.
  if (failed_ && camera.zoom == failed_camera_.zoom && whole(camera.off_y - failed_camera_.off_y)) {
    const double dy = camera.off_y - failed_camera_.off_y;
    if (failed_hi_ + dy >= kBias || failed_lo_ + dy < -kBias) return false;
  }
  failed_ = false;
  try {
    rt_.queue().finish();
    auto up = [&](const void* data, std::size_t bytes) {
      return rt_.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, std::max<std::size_t>(bytes, 4), data);
    };
    cl::Buffer axes = up(scene.axes.data(), scene.axes.size() * sizeof(PcpAxis));
    cl::Buffer edges = up(scene.edges.data(), scene.edges.size() * sizeof(float));
    std::vector<cl::Buffer> params(table.chunk_count());
    for (std::size_t ci = 0; ci < params.size(); ++ci) {
      RasterParams p{};
      p.nrows = (at_uint)std::min(table.chunk_rows, table.rows - ci * table.chunk_rows);
      p.nitems = (at_int)scene.axes.size();
      p.row_begin = 0;
      p.row_end = p.nrows;
      params[ci] = up(&p, sizeof p);
    }
    auto over_rows = [&](cl::Kernel& k, const cl::Buffer& a5, const cl::Buffer& a6) {
      for (std::size_t ci = 0; ci < params.size(); ++ci) {
        TableChunk c = table.chunk(rt_, ci);
        k.setArg(0, c.data);
        k.setArg(1, axes);
        k.setArg(2, edges);
        k.setArg(3, params[ci]);
        k.setArg(4, (cl_int)kBias);
        k.setArg(5, a5);
        k.setArg(6, a6);
        if (c.rows) rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(round_up(c.rows, 64)), cl::NDRange(64));
      }
    };
    std::vector<std::uint32_t> counts(keys, 0);
    std::vector<cl_int> beyond{0, INT_MIN, INT_MAX};   // kernels/raster_lines.cl seg_count
    cl::Buffer cbuf = rt_.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, counts.size() * 4, counts.data());
    cl::Buffer obuf = rt_.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, beyond.size() * 4, beyond.data());
    over_rows(count_, cbuf, obuf);
    ++count_passes_;
    rt_.queue().enqueueReadBuffer(cbuf, CL_TRUE, 0, counts.size() * 4, counts.data());
    rt_.queue().enqueueReadBuffer(obuf, CL_TRUE, 0, beyond.size() * 4, beyond.data());
    if (beyond[0] != 0) {   // a vertex beyond the 16-bit entry range
      // Remembered: a view zoomed in far has vertices beyond it at every pan, and trying again each
      // frame read every row to fail again (flights-100k's PCP at 100x on 800x600, panning: 149-162
      // -> 144-146 ms a frame, the rest being the frame drawn from the rows).
      failed_ = true;
      failed_camera_ = camera;
      failed_hi_ = beyond[1];
      failed_lo_ = beyond[2];
      return false;
    }
    // Cursors (each bucket's first entry) and the non-empty buckets with a sentinel.
    std::vector<std::uint32_t> cursors(keys);
    std::vector<cl_int2> groups;
    std::uint32_t total = 0;
    for (std::size_t key = 0; key < keys; ++key) {
      cursors[key] = total;
      if (counts[key]) groups.push_back(cl_int2{{(cl_int)key, (cl_int)total}});
      total += counts[key];
    }
    ngroups_ = groups.size();
    groups.push_back(cl_int2{{0, (cl_int)total}});
    cl::Buffer cur = rt_.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, cursors.size() * 4, cursors.data());
    entries_ = rt_.scratch_buffer(std::max<std::size_t>(4, (std::size_t)total * 4));
    groups_ = up(groups.data(), groups.size() * sizeof(cl_int2));
    over_rows(fill_, cur, entries_);
    rt_.queue().finish();
    total_ = total;
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "bucketing segments on " + rt_.device_label());
  }
  camera_ = camera;
  valid_ = true;
  return true;
}

const cl::Buffer& SegmentBuckets::render(RasterPass& raster, const Scene& scene, const Camera& camera,
                                         const Lattice& lat) {
  const int pan_dy = (int)(camera.off_y - camera_.off_y);
  return raster.render_segments(entries_, groups_, (int)ngroups_, total_, pan_dy, kBias, scene, lat);
}

}  // namespace amortile
