#include "raster/raster_pass.h"

#include <atomic>

#include <algorithm>
#include <climits>
#include <cstring>
#include <cstdlib>
#include <tuple>

#include "host/error.h"
#include "host/parse.h"
#include "raster/line_walk.h"

namespace amortile {

Lattice native_lattice(int width, int height) {
  Lattice l{};
  l.stride_x = l.stride_y = 1;
  l.low_w = l.native_w = width;
  l.low_h = l.native_h = height;
  return l;
}

namespace {
// Writes rows [row0, row0 + rows) of every column into `buf` (column-major within the chunk).
void write_rows(Runtime& rt, const cl::Buffer& buf, const Table& table, std::size_t row0, std::size_t rows) {
  for (std::size_t c = 0; c < table.columns.size(); ++c)
    if (rows)
      rt.queue().enqueueWriteBuffer(buf, CL_FALSE, c * rows * sizeof(float), rows * sizeof(float),
                                    table.columns[c].data() + row0);
}

bool out_of_memory(cl_int code) {
  return code == CL_MEM_OBJECT_ALLOCATION_FAILURE || code == CL_OUT_OF_RESOURCES || code == CL_OUT_OF_HOST_MEMORY ||
         code == CL_INVALID_BUFFER_SIZE;
}
}  // namespace

TableChunk DeviceTable::chunk(Runtime& rt, std::size_t i) const {
  if (!streamed) return chunks.at(i);
  TableChunk c = chunks.at(0);
  c.row0 = i * chunk_rows;
  c.rows = std::min(chunk_rows, rows - c.row0);
  write_rows(rt, c.data, *host, c.row0, c.rows);
  return c;
}

DeviceTable upload_table(Runtime& rt, const Table& table, const TableLimits& limits) {
  static std::atomic<std::uint64_t> next_id{1};
  DeviceTable t;
  t.id = next_id++;
  t.rows = table.rows;
  t.columns = table.columns.size();
  t.host = &table;
  t.limits = limits;
  const std::size_t row_bytes = std::max<std::size_t>(1, t.columns) * sizeof(float);
  const std::size_t max_buffer = limits.max_buffer ? std::min(limits.max_buffer, rt.max_alloc()) : rt.max_alloc();
  if (max_buffer < row_bytes)
    throw InputError("--max-buffer: a table buffer of " + std::to_string(max_buffer) + " bytes cannot hold one row of " +
                     std::to_string(t.columns) + " columns (" + std::to_string(row_bytes) + " bytes)");
  t.chunk_rows = std::max<std::size_t>(1, std::min(t.rows, max_buffer / row_bytes));
  const std::size_t total = std::max<std::size_t>(1, t.rows) * row_bytes;
  const std::size_t resident = limits.max_resident == SIZE_MAX ? rt.global_mem() / 2 : limits.max_resident;
  // A streamed table's one buffer leaves the device room for the frame's images: by default an
  // eighth of its memory (or what --max-buffer says).
  auto stream_rows = [&] {
    const std::size_t bytes = limits.max_buffer ? max_buffer : std::min(max_buffer, rt.global_mem() / 8);
    return std::max<std::size_t>(1, std::min(t.rows, bytes / row_bytes));
  };
  auto make_chunk = [&](std::size_t row0, std::size_t rows) {
    TableChunk c;
    c.row0 = row0;
    c.rows = rows;
    c.data = rt.buffer(CL_MEM_READ_ONLY, std::max<std::size_t>(1, rows) * row_bytes);
    return c;
  };
  // The host's packed columns (column c at base + c * rows), in place, as the one chunk.
  const float* base = table.columns.empty() ? nullptr : table.columns[0].data();
  // AMORTILE_SHARE_HOST=0: a copy as on any other device (to compare, bench/memory.sh).
  const char* share_env = std::getenv("AMORTILE_SHARE_HOST");
  const bool share = limits.share_host && !(share_env && std::string(share_env) == "0");
  bool packed = base && share && rt.host_unified() && t.chunk_rows >= t.rows && t.rows > 0 && total <= resident &&
                reinterpret_cast<std::uintptr_t>(base) % rt.base_align() == 0;
  for (std::size_t c = 0; packed && c < t.columns; ++c)
    packed = table.columns[c].size() == t.rows && table.columns[c].data() == base + c * t.rows;
  try {
    if (packed) {
      TableChunk c;
      c.rows = t.rows;
      c.data = rt.buffer(CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, total, base);
      t.chunks.push_back(c);
      t.shared = true;
      return t;
    }
    if (total <= resident) {
      try {
        for (std::size_t i = 0; i < t.chunk_count(); ++i) {
          const std::size_t row0 = i * t.chunk_rows;
          t.chunks.push_back(make_chunk(row0, std::min(t.chunk_rows, t.rows - std::min(t.rows, row0))));
          write_rows(rt, t.chunks.back().data, table, row0, t.chunks.back().rows);
        }
        rt.queue().finish();
        return t;
      } catch (const cl::Error& e) {
        if (!out_of_memory(e.err())) throw;
        // The device cannot hold the whole table after all: stream it.
        t.chunks.clear();
        rt.queue().finish();
      }
    }
    t.streamed = true;
    t.chunk_rows = stream_rows();
    t.chunks.push_back(make_chunk(0, t.chunk_rows));
    rt.queue().finish();
  } catch (const cl::Error& e) {
    if (out_of_memory(e.err()))
      throw DeviceError(rt.device_label() + " is out of memory for even one table chunk of " +
                        format_bytes(t.chunk_rows * row_bytes) + "; give a smaller --max-buffer or use another --device");
    rethrow_cl_error(e, "uploading the table to " + rt.device_label());
  }
  return t;
}

RasterPass::RasterPass(Runtime& rt, RasterConfig config) : rt_(rt), config_(config) {
  owner_ = config.owner;
  // A private-image worker loops over a slice of rows, which llvmpipe would end early (short_loops);
  // one row per work-item stays far below its limit.
  if (owner_ == Owner::Auto) owner_ = (rt.is_gpu() || rt.short_loops()) ? Owner::Atomic : Owner::Private;
  workers_ = config.workers ? config.workers : std::max<std::size_t>(1, rt.compute_units());
  if (config_.local_size == 0) config_.local_size = 1;
  if (owner_ == Owner::Private && workers_ % config_.local_size != 0)
    throw InputError("--workers " + std::to_string(workers_) + " is not a multiple of the work-group size " +
                     std::to_string(config_.local_size));
  std::string defines = owner_ == Owner::Atomic ? "-DAT_OWNER_ATOMIC=1" : "-DAT_OWNER_ATOMIC=0";
  if (!config_.defines.empty()) defines += " " + config_.defines;
  points_ = rt.kernel("raster_points.cl", "raster_points", defines);
  lines_ = rt.kernel("raster_lines.cl", "raster_lines", defines);
  bucket_ = rt.kernel("point_buckets.cl", "raster_bucket", defines);
  bucket_u_ = rt.kernel("point_buckets.cl", "raster_bucket_u", defines);
  window_ = rt.kernel("point_buckets.cl", "bucket_window", defines);
  segs_ = rt.kernel("raster_lines.cl", "raster_seg_buckets", defines);
  cells_ = rt.kernel("raster_points.cl", "point_cells", defines);
  cells_near_ = rt.kernel("raster_points.cl", "point_cells_near", defines);
  raster_cells_ = rt.kernel("raster_points.cl", "raster_cells", defines);
  raster_owned_ = rt.kernel("raster_points.cl", "raster_cells_owned", defines);
  raster_counts_ = rt.kernel("raster_points.cl", "raster_cells_counts", defines);
  cells_categories_ = rt.kernel("raster_points.cl", "raster_cells_categories", defines);
  clear_ = rt.kernel("reduce.cl", "clear_images");
  reduce_ = rt.kernel("reduce.cl", "reduce_images");
}

template <class T>
static void upload(Runtime& rt, cl::Buffer& buf, const std::vector<T>& v) {
  std::size_t bytes = std::max<std::size_t>(1, v.size()) * sizeof(T);
  buf = rt.buffer(CL_MEM_READ_ONLY, bytes);
  if (!v.empty()) rt.queue().enqueueWriteBuffer(buf, CL_TRUE, 0, v.size() * sizeof(T), v.data());
}

std::size_t RasterPass::u_bytes_for(std::size_t n) const {
  return (n + AT_SPARE_STRIDE / 2 * workers_) * sizeof(std::uint64_t);   // raster_cells_owned's spares
}

bool RasterPass::exchange_u(const cl::Buffer& u, cl::Buffer& other, std::size_t other_bytes) {
  if (&u != &u_ || other_bytes != u_bytes_) return false;
  std::swap(u_, other);
  return true;
}

void RasterPass::ensure_images(std::size_t n, bool with_images) {
  const std::size_t images = image_count();
  // Images live as long as this pass and are reused frame to frame.
  // raster_cells' spare slots past the images (AT_SPARE_STRIDE words per image).
  std::size_t need = with_images ? (n * images + AT_SPARE_STRIDE * images) * sizeof(std::uint32_t) : 0;
  if (need > rt_.max_alloc())
    throw DeviceError("the frame's " + std::to_string(images) + " accumulation images need " +
                      format_bytes(need) + " in one buffer, more than " + rt_.device_label() +
                      " allows (" + format_bytes(rt_.max_alloc()) + "); use a smaller --size");
  if (images_bytes_ < need) {
    rt_.queue().finish();
    images_ = rt_.scratch_buffer(need);
    images_bytes_ = need;
    // Zeroed once; reduce_images zeroes them after every launch.
    clear_.setArg(0, images_);
    clear_.setArg(1, (cl_ulong)(need / sizeof(std::uint32_t)));
    rt_.queue().enqueueNDRangeKernel(clear_, cl::NullRange, cl::NDRange(round_up(need / 4, 256)), cl::NDRange(256));
  }
  const std::size_t u_need = u_bytes_for(n);
  if (u_bytes_ < u_need) {
    rt_.queue().finish();
    u_ = rt_.scratch_buffer(u_need);
    u_bytes_ = u_need;
  }
}

template <class T>
static std::string bytes_of(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(v[0]));
}

std::vector<at_int> axis_classes(const Scene& scene) {
  std::vector<at_int> out(1, 0);
  if (scene.primitive != Scene::Primitive::Points) return out;
  std::vector<std::string> keys;
  std::vector<at_int> rep, of(scene.maps.size());
  for (std::size_t m = 0; m < scene.maps.size(); ++m) {
    const AxisMap& a = scene.maps[m];
    AxisMap k = a;
    k.pix0 = k.flip = 0;
    k.edge_offset = 0;
    std::string key(reinterpret_cast<const char*>(&k), sizeof k);
    key.append(reinterpret_cast<const char*>(scene.edges.data() + a.edge_offset), ((std::size_t)(a.win1 - a.win0) + 1) * sizeof(float));
    auto it = std::find(keys.begin(), keys.end(), key);
    if (it == keys.end()) {
      keys.push_back(std::move(key));
      rep.push_back((at_int)m);
      of[m] = (at_int)rep.size() - 1;
    } else {
      of[m] = (at_int)(it - keys.begin());
    }
  }
  if (rep.size() > 16 || scene.panels.size() > 64) return out;   // AT_MAX_CLASSES, AT_MAX_PANELS: panel by panel
  out[0] = (at_int)rep.size();
  out.insert(out.end(), rep.begin(), rep.end());
  out.insert(out.end(), rep.size(), 0);   // the cell offsets (classes_cell_window)
  out.insert(out.end(), of.begin(), of.end());
  return out;
}

bool classes_cell_window(const Scene& scene, std::vector<at_int>& classes, int width, int height) {
  const int nc = classes[0];
  std::vector<int> lo(nc, INT_MAX), hi(nc, -1);
  // The cells [c0, c1] of map m whose pixels (base + step * cell) lie in [0, side).
  auto in_view = [&](int m, int side, long long& c0, long long& c1) {
    const AxisMap& a = scene.maps[m];
    const long long b = at_cell_base(a), first = at_cell_step(a) > 0 ? -b : b - side + 1;
    c0 = std::max(0LL, first);
    c1 = std::min((long long)a.ncells - 1, first + side - 1);
    return c0 <= c1;
  };
  // A panel with cells in view on both axes needs them stored; another draws nothing.
  for (const PanelDesc& p : scene.panels) {
    long long x0, x1, y0, y1;
    if (!in_view(p.xmap, width, x0, x1) || !in_view(p.ymap, height, y0, y1)) continue;
    for (auto [m, c0, c1] : {std::tuple{p.xmap, x0, x1}, std::tuple{p.ymap, y0, y1}}) {
      const int c = AT_CLASS_OF(classes, m);
      lo[c] = std::min(lo[c], (int)c0);
      hi[c] = std::max(hi[c], (int)c1);
    }
  }
  bool fits = true;
  for (int c = 0; c < nc; ++c) {
    at_int& off = AT_CLASS_OFFSET(classes, c);
    off = 0;
    if (scene.maps[classes[1 + c]].ncells <= AT_CELLS_SPAN || hi[c] < 0) continue;   // all fit, or none in view
    if (hi[c] - lo[c] + 1 > AT_CELLS_SPAN) fits = false;
    else off = lo[c];
  }
  return fits;
}

int classes_max_cells(const Scene& scene, const std::vector<at_int>& classes) {
  int n = 0;
  for (int c = 0; c < classes[0]; ++c) n = std::max(n, scene.maps[classes[1 + c]].ncells);
  return n;
}

bool classes_one_step(const Scene& scene, const std::vector<at_int>& classes) {
  for (int c = 0; c < classes[0]; ++c)
    if (!one_step_exact(scene.maps[classes[1 + c]], scene.edges)) return false;
  return true;
}

std::vector<float> classes_margins(const Scene& scene, const std::vector<at_int>& classes) {
  std::vector<float> out;
  for (int c = 0; c < classes[0]; ++c) out.push_back(sure_margin(scene.maps[classes[1 + c]], scene.edges));
  return out;
}

void enqueue_point_cells(Runtime& rt, cl::Kernel& k, const cl::Buffer& chunk, const cl::Buffer& maps,
                         const cl::Buffer& edges, const cl::Buffer& classes, const cl::Buffer& params,
                         cl_uint launch, std::size_t b0, std::size_t b1, const std::vector<float>& margins,
                         const cl::Buffer& cells) {
  int a = 0;
  for (const cl::Buffer* b : {&chunk, &maps, &edges, &classes, &params}) k.setArg(a++, *b);
  k.setArg(a++, launch);
  k.setArg(a++, (cl_uint)b0);
  k.setArg(a++, (cl_uint)b1);
  const int cls_arg = a++;
  const int margin_arg = a++;
  k.setArg(a++, cells);
  // A GPU (and llvmpipe): one work-item per row. A CPU: eight slices per core, each a vectorized loop.
  const bool per_row = rt.is_gpu() || rt.short_loops();
  const cl::NDRange global(per_row ? round_up(b1 - b0, 256) : std::max<std::size_t>(1, rt.compute_units()) * 8);
  const cl::NDRange local(per_row ? 256 : 1);
  for (std::size_t c = 0; c < margins.size(); ++c) {
    k.setArg(cls_arg, (cl_int)c);
    k.setArg(margin_arg, (cl_float)margins[c]);
    rt.queue().enqueueNDRangeKernel(k, cl::NullRange, global, local);
  }
}

void RasterPass::upload_scene(const Scene& scene, int width, int height) {
  // The scene's small arrays go up only when they change (a static or panned view re-renders the
  // same arrays frame after frame, up to pix0).
  const bool points = scene.primitive == Scene::Primitive::Points;
  std::string key = bytes_of(scene.maps) + '|' + bytes_of(scene.edges) + '|' +
                    (points ? bytes_of(scene.panels) : bytes_of(scene.axes)) + '|' + std::to_string(width) + 'x' +
                    std::to_string(height);
  if (key != scene_key_) {
    rt_.queue().finish();   // the old buffers may still be in use by the last frame
    upload(rt_, maps_, scene.maps);
    upload(rt_, edges_, scene.edges);
    if (points) upload(rt_, items_, scene.panels);
    else upload(rt_, items_, scene.axes);
    std::vector<at_int> classes = axis_classes(scene);
    nclasses_ = classes[0];
    cells_fit_ = nclasses_ > 0 && width > 0 && height > 0 && classes_cell_window(scene, classes, width, height);
    classes_near_ = classes_one_step(scene, classes);
    margins_ = classes_margins(scene, classes);
    upload(rt_, classes_, classes);
    scene_key_ = std::move(key);
  }
}

void RasterPass::ensure_cells(std::size_t bytes) {
  if (cell_bytes_ >= bytes) return;
  rt_.queue().finish();
  cell_buf_ = rt_.scratch_buffer(bytes);
  cell_bytes_ = bytes;
}

bool RasterPass::render_category_counts(const DeviceTable& base, const Scene& scene, int width, int height,
                                        int cat_column, std::size_t ncat, std::uint32_t* out, bool bottom_up,
                                        bool out_zeroed) {
  if (scene.primitive != Scene::Primitive::Points || scene.size != 1.0f || ncat == 0 || cat_column < 0 ||
      width <= 0 || height <= 0)
    return false;
  const DeviceTable& table = table_for(base, scene);
  if ((std::size_t)cat_column >= table.columns) return false;
  const std::size_t n = (std::size_t)width * height, bytes = n * ncat * sizeof(cl_uint);
  if (n > (std::size_t)INT_MAX || bytes / ncat / sizeof(cl_uint) != n ||   // (the kernel's pixel index is an int)
      bytes > std::min(rt_.max_alloc(), rt_.global_mem() / 4))
    return false;
  if ((double)table.rows * (double)std::max<std::size_t>(1, scene.panels.size()) > 4294967295.0) return false;
  try {
    upload_scene(scene, width, height);
    if (!cells_fit_) return false;
    const std::size_t block = std::max<std::size_t>(1, std::min(config_.cell_block_rows, std::max<std::size_t>(1, table.chunk_rows)));
    ensure_cells(block * nclasses_ * sizeof(cl_short));
    RasterParams p{};
    p.lat = native_lattice(width, height);
    p.nitems = (at_int)scene.panels.size();
    p.size = 1.0f;
    p.cat_column = -1;   // point_cells keeps every row; the kernel reads the codes
    std::vector<RasterParams> launches;
    for (std::size_t ci = 0; ci < table.chunk_count(); ++ci) {
      p.nrows = (at_uint)std::min(table.chunk_rows, table.rows - std::min(table.rows, ci * table.chunk_rows));
      launches.push_back(p);
    }
    rt_.queue().finish();   // params_ may still be read by the last frame's launches
    upload(rt_, params_, launches);
    // A device that shares the host's memory counts in `out` itself (when it is aligned as it needs);
    // another into a buffer of its own for this call (not kept: it may be a quarter of the device),
    // then read back.
    const bool in_place = rt_.host_unified() && reinterpret_cast<std::uintptr_t>(out) % rt_.base_align() == 0;
    const cl::Buffer counts = in_place ? rt_.buffer(CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, bytes, out)
                                       : rt_.buffer(CL_MEM_READ_WRITE, bytes);
    if (!(in_place && out_zeroed)) {
      clear_.setArg(0, counts);
      clear_.setArg(1, (cl_ulong)(n * ncat));
      rt_.queue().enqueueNDRangeKernel(clear_, cl::NullRange, cl::NDRange(round_up(n * ncat, 256)), cl::NDRange(256));
    }
    cl::Kernel& cells_k = classes_near_ ? cells_near_ : cells_;
    cl::Kernel& k = cells_categories_;
    k.setArg(0, cell_buf_);
    k.setArg(1, maps_);
    k.setArg(2, items_);
    k.setArg(3, classes_);
    k.setArg(4, params_);
    k.setArg(9, (cl_int)cat_column);
    k.setArg(10, (cl_uint)ncat);
    k.setArg(11, (cl_int)(bottom_up ? 1 : 0));
    k.setArg(12, counts);
    const bool per_row = rt_.is_gpu() || rt_.short_loops();
    for (std::size_t li = 0; li < launches.size(); ++li) {
      const TableChunk chunk = table.chunk(rt_, li);
      k.setArg(5, (cl_uint)li);
      k.setArg(8, chunk.data);
      for (std::size_t b0 = 0; b0 < launches[li].nrows; b0 += block) {
        const std::size_t b1 = std::min<std::size_t>(launches[li].nrows, b0 + block);
        enqueue_point_cells(rt_, cells_k, chunk.data, maps_, edges_, classes_, params_, (cl_uint)li, b0, b1, margins_,
                            cell_buf_);
        k.setArg(6, (cl_uint)b0);
        k.setArg(7, (cl_uint)b1);
        const std::size_t global = per_row ? round_up(b1 - b0, 256) : std::max<std::size_t>(1, rt_.compute_units()) * 8;
        rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(global), cl::NDRange(per_row ? 256 : 1));
      }
    }
    if (in_place) {   // the map makes the device's writes visible in `out` (PoCL: nothing to copy)
      void* mapped = rt_.queue().enqueueMapBuffer(counts, CL_TRUE, CL_MAP_READ, 0, bytes);
      if (mapped != out) std::memcpy(out, mapped, bytes);
      rt_.queue().enqueueUnmapMemObject(counts, mapped);
      rt_.queue().finish();
    } else {
      rt_.queue().enqueueReadBuffer(counts, CL_TRUE, 0, bytes, out);
    }
  } catch (const cl::Error& e) {
    // Nothing may still be writing into `out` once this returns or throws.
    try {
      rt_.queue().finish();
    } catch (const cl::Error&) {
    }
    if (out_of_memory(e.err())) return false;   // the caller renders each category instead
    rethrow_cl_error(e, "rendering the categories on " + rt_.device_label());
  }
  return true;
}

void RasterPass::upload_line_tables(const Scene& scene, const Lattice& lat, RasterParams& p) {
  // The frame's walk table and hit lists (width-0 lines): built when the lattice or the axes'
  // columns change, which a still camera never does between frames of one phase.
  std::string wkey = std::string(reinterpret_cast<const char*>(&lat), sizeof lat) + bytes_of(scene.axes) +
                     std::to_string(scene.size);
  if (wkey != walk_key_) {
    LineWalkOptions wo;
    wo.min_stride = config_.jump_min_stride;
    wo.max_hits = std::min(config_.hit_list_max, rt_.max_alloc() / 4 / sizeof(at_int));
    wo.full_rate = config_.hit_lists_native;
    LineWalkTable wt = build_line_walks(scene, lat, wo);
    walk_span_ = wt.span;
    hit_lists_ = !wt.heads.empty();
    rt_.queue().finish();
    upload(rt_, walks_, wt.walks);
    upload(rt_, walk_entries_, wt.entries);
    upload(rt_, hit_heads_, wt.heads);
    upload(rt_, hits_, wt.hits);
    walk_key_ = std::move(wkey);
  }
  p.walk_span = walk_span_;
  p.hit_lists = hit_lists_ ? 1 : 0;
}

// Launches `k` once per entry range of `launches` (argument launch_arg: its index), each followed by
// the sum of the private images into U.
void RasterPass::launch_entries(cl::Kernel& k, int launch_arg, const std::vector<RasterParams>& launches,
                                std::size_t n, bool onto_u) {
  reduce_.setArg(0, images_);
  reduce_.setArg(1, (cl_uint)image_count());
  reduce_.setArg(2, (cl_ulong)n);
  reduce_.setArg(4, u_);
  for (std::size_t li = 0; li < launches.size(); ++li) {
    const std::size_t count = launches[li].row_end - launches[li].row_begin;
    k.setArg(launch_arg, (cl_uint)li);
    if (count > 0) {
      std::size_t local = owner_ == Owner::Atomic ? 64 : config_.local_size;
      std::size_t global = owner_ == Owner::Atomic ? round_up(count, 64) : workers_;
      rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(global), cl::NDRange(local));
    }
    reduce_.setArg(3, (cl_uint)(li == 0 && !onto_u ? 0 : 1));
    rt_.queue().enqueueNDRangeKernel(reduce_, cl::NullRange, cl::NDRange(round_up(n, 256)), cl::NDRange(256));
  }
}

const cl::Buffer& RasterPass::render_segments(const cl::Buffer& entries, const cl::Buffer& groups, int ngroups,
                                              std::size_t total, int pan_dy, int bias, const Scene& scene,
                                              const Lattice& lat) {
  const std::size_t n = (std::size_t)lat.low_w * lat.low_h;
  try {
    ensure_images(n);
    upload_scene(scene);
    RasterParams p{};
    p.lat = lat;
    p.nitems = (at_int)scene.axes.size();
    upload_line_tables(scene, lat, p);
    // Each entry adds at most AT_WEIGHT_ONE to a pixel: bound a launch so no 32-bit pixel overflows.
    const std::size_t chunk = std::min<std::size_t>(0xFFFFFFFFull / AT_WEIGHT_ONE, std::max<std::size_t>(1, config_.chunk_rows));
    std::vector<RasterParams> launches;
    for (std::size_t e0 = 0; e0 < total || launches.empty(); e0 += chunk) {
      p.row_begin = (at_uint)e0;
      p.row_end = (at_uint)std::min(total, e0 + chunk);
      launches.push_back(p);
    }
    rt_.queue().finish();
    upload(rt_, params_, launches);
    int a = 0;
    segs_.setArg(a++, entries);
    segs_.setArg(a++, groups);
    segs_.setArg(a++, (cl_int)ngroups);
    segs_.setArg(a++, items_);
    segs_.setArg(a++, params_);
    const int launch_arg = a++;
    segs_.setArg(a++, (cl_int)pan_dy);
    segs_.setArg(a++, (cl_int)bias);
    segs_.setArg(a++, hit_heads_);
    segs_.setArg(a++, hits_);
    segs_.setArg(a++, images_);
    launch_entries(segs_, launch_arg, launches, n);
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "rendering bucketed segments on " + rt_.device_label());
  }
  return u_;
}

const cl::Buffer& RasterPass::render_entries(const cl::Buffer& entries, std::size_t begin, std::size_t end, int dx,
                                             int dy, int bias, const Lattice& lat) {
  try {
    draw_entries(entries, begin, end, dx, dy, bias, lat, false);
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "rendering bucketed points on " + rt_.device_label());
  }
  return u_;
}

const cl::Buffer& RasterPass::render_binned(const cl::Buffer& bins, int bw, int bh, int ox, int oy,
                                            const cl::Buffer& entries, std::size_t begin, std::size_t end, int dx,
                                            int dy, int bias, const Lattice& lat) {
  try {
    ensure_images((std::size_t)lat.low_w * lat.low_h);
    // The lattice's columns and rows in the native image (its last ones can lie beyond).
    const int cols = std::max(0, (lat.native_w - lat.phase_x + lat.stride_x - 1) / lat.stride_x);
    const int rows = std::max(0, (lat.native_h - lat.phase_y + lat.stride_y - 1) / lat.stride_y);
    int a = 0;
    window_.setArg(a++, bins);
    // Lattice pixel (s, t) is native (phase_x + s * stride_x, ...): bin (ox + phase_x + s * stride_x, ...).
    for (int v : {bw, bh, ox + lat.phase_x, oy + lat.phase_y, lat.stride_x, lat.stride_y, lat.low_w, lat.low_h, cols, rows})
      window_.setArg(a++, (cl_int)v);
    window_.setArg(a++, u_);
    rt_.queue().enqueueNDRangeKernel(window_, cl::NullRange, cl::NDRange((std::size_t)lat.low_h), cl::NullRange);
    if (end > begin) draw_entries(entries, begin, end, dx, dy, bias, lat, true);
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "rendering binned points on " + rt_.device_label());
  }
  return u_;
}

void RasterPass::draw_entries(const cl::Buffer& entries, std::size_t begin, std::size_t end, int dx, int dy, int bias,
                              const Lattice& lat, bool onto_u) {
  const std::size_t n = (std::size_t)lat.low_w * lat.low_h;
  ensure_images(n);
  // Each entry adds AT_WEIGHT_ONE to one pixel: bound a launch so no 32-bit pixel overflows.
  const std::size_t chunk = std::min<std::size_t>(0xFFFFFFFFull / AT_WEIGHT_ONE, std::max<std::size_t>(1, config_.chunk_rows));
  std::vector<RasterParams> launches;
  for (std::size_t e0 = begin; e0 < end || launches.empty(); e0 += chunk) {
    RasterParams p{};
    p.lat = lat;
    p.row_begin = (at_uint)e0;
    p.row_end = (at_uint)std::min(end, e0 + chunk);
    launches.push_back(p);
  }
  rt_.queue().finish();
  upload(rt_, params_, launches);
  // Fewer entries than an eighth of the pixels: one work-item adds them into U (raster_bucket_u),
  // where the private images would cost a clear and a sum of every pixel each.
  const bool direct = owner_ == Owner::Private && (end - begin) * 8 <= n;
  cl::Kernel& k = direct ? bucket_u_ : bucket_;
  k.setArg(0, entries);
  k.setArg(1, params_);
  k.setArg(3, (cl_int)dx);
  k.setArg(4, (cl_int)dy);
  k.setArg(5, (cl_int)bias);
  k.setArg(6, direct ? u_ : images_);
  if (!direct) return launch_entries(bucket_, 2, launches, n, onto_u);
  if (!onto_u) {
    clear_.setArg(0, u_);
    clear_.setArg(1, (cl_ulong)(2 * n));   // U's 64-bit words as 32-bit ones
    rt_.queue().enqueueNDRangeKernel(clear_, cl::NullRange, cl::NDRange(round_up(2 * n, 256)), cl::NDRange(256));
  }
  for (std::size_t li = 0; li < launches.size(); ++li) {
    k.setArg(2, (cl_uint)li);
    rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(1), cl::NDRange(1));
  }
}

const DeviceTable& RasterPass::table_for(const DeviceTable& table, const Scene& scene) {
  if (!scene.view_table) return table;
  if (view_host_ != scene.view_table) {
    view_device_ = DeviceTable{};   // the last one's buffers go first
    view_host_.reset();
    view_device_ = upload_table(rt_, *scene.view_table, table.limits);
    view_host_ = scene.view_table;
  }
  return view_device_;
}

const DeviceTable* RasterPass::category_range(const DeviceTable& base, const Scene& scene, int cat_column,
                                              float cat_code, std::size_t& lo, std::size_t& hi) {
  const CategoryRows* cr = cat_column >= 0 ? category_rows(table_for(base, scene), cat_column) : nullptr;
  if (!cr) return nullptr;
  const std::size_t ncat = cr->begin.size() - 1;
  const bool valid = cat_code >= 0 && cat_code < (float)ncat && cat_code == std::floor(cat_code);
  lo = valid ? cr->begin[(std::size_t)cat_code] : 0;
  hi = valid ? cr->begin[(std::size_t)cat_code + 1] : 0;
  return &cr->device;
}

const RasterPass::CategoryRows* RasterPass::category_rows(const DeviceTable& table, int column) {
  if (table.streamed || table.chunk_count() != 1 || !table.host || table.rows == 0 || column < 0 ||
      (std::size_t)column >= table.columns || !table.host->columns[(std::size_t)column].categorical())
    return nullptr;
  if (by_category_.table == table.id && by_category_.column == column) return &by_category_;
  const Table& t = *table.host;
  const Column& cat = t.columns[(std::size_t)column];
  const std::size_t ncat = cat.categories.size(), ncols = t.columns.size();
  // A stable counting sort of the rows by code.
  std::vector<std::size_t> begin(ncat + 1, 0);
  const float* code = cat.data();
  auto index = [&](std::size_t r) -> std::size_t {
    const float c = code[r];
    return c >= 0 && c < (float)ncat && c == std::floor(c) ? (std::size_t)c : ncat;
  };
  for (std::size_t r = 0; r < t.rows; ++r) {
    const std::size_t k = index(r);
    if (k < ncat) ++begin[k + 1];
  }
  for (std::size_t k = 0; k < ncat; ++k) begin[k + 1] += begin[k];
  const std::size_t rows = begin[ncat];
  std::vector<std::size_t> order(rows), next(begin.begin(), begin.end() - 1);
  for (std::size_t r = 0; r < t.rows; ++r) {
    const std::size_t k = index(r);
    if (k < ncat) order[next[k]++] = r;
  }
  by_category_ = CategoryRows{};   // the last one's buffers go first
  auto host = std::make_shared<Table>();
  host->rows = rows;
  host->source = t.source;
  for (const Column& c : t.columns) {
    Column v;
    v.name = c.name;
    v.categories = c.categories;
    v.values.resize(rows);
    const float* src = c.data();
    for (std::size_t i = 0; i < rows; ++i) v.values[i] = src[order[i]];
    host->columns.push_back(std::move(v));
  }
  if (ncols > 0 && rows > 0) pack_columns(*host);
  by_category_.device = upload_table(rt_, *host, table.limits);
  by_category_.host = std::move(host);
  by_category_.begin = std::move(begin);
  by_category_.table = table.id;
  by_category_.column = column;
  ++category_sorts_;
  return &by_category_;
}

const cl::Buffer& RasterPass::render_device(const DeviceTable& base, const Scene& scene, const Lattice& lat,
                                            int cat_column, float cat_code, const Progress& progress) {
  bool counted = false;
  return render_frame(base, scene, lat, cat_column, cat_code, progress, false, counted);
}

const cl::Buffer& RasterPass::render_frame(const DeviceTable& base, const Scene& scene, const Lattice& lat,
                                           int cat_column, float cat_code, const Progress& progress, bool counts,
                                           bool& counted) {
  const DeviceTable* use = &table_for(base, scene);
  // The rows [lo, hi) of the table drawn (a category's, in category order).
  std::size_t lo = 0, hi = SIZE_MAX;
  if (const DeviceTable* sorted = category_range(base, scene, cat_column, cat_code, lo, hi)) {
    use = sorted;
    cat_column = -1;   // every row drawn is of the category
  }
  const DeviceTable& table = *use;
  const std::size_t n = (std::size_t)lat.low_w * lat.low_h;
  const std::size_t images = image_count();
  if (n == 0) throw InputError("internal: an empty lattice");
  try {
    const bool points = scene.primitive == Scene::Primitive::Points;
    upload_scene(scene, lat.native_w, lat.native_h);
    // Size-1 SPLOM points on private images go cells first, then panel by panel (raster_cells). One
    // panel on a native lattice: image rows as owners (raster_cells_owned), where y / workers is
    // mul_hi(y, divm). Every owner reads every row's cells (G times the reads) where private images
    // clear and sum G images: owners where (G - 1) rows < 1.5 G pixels (bench_native --owners
    // private,private-images, flights-3m on PoCL with 2 cores, 3M rows: even at 1280x720, owners
    // 15% faster at 1920x1080 and 6% at 3840x2160, private images 18% faster at 960x540; `owners-by-
    // size.json`). A SPLOM keeps private images: 6 panels with owners took 24 against 21.5 ms.
    const bool by_cells = points && owner_ == Owner::Private && config_.point_cells && scene.size == 1.0f &&
                          cells_fit_;
    const cl_uint divm = workers_ > 1 ? (cl_uint)(((std::uint64_t(1) << 32) + workers_ - 1) / workers_) : 0;
    const std::size_t drawn = std::min(hi, table.rows) - std::min(lo, std::min(hi, table.rows));
    bool owned = by_cells && config_.owned_rows && workers_ > 1 && scene.panels.size() == 1 && lat.stride_x == 1 &&
                 lat.stride_y == 1 && lat.phase_x == 0 && lat.phase_y == 0 && 2 * (workers_ - 1) * drawn < 3 * workers_ * n;
    for (std::uint64_t y = 0; owned && y < (std::uint64_t)lat.native_h; ++y)
      owned = ((y * divm) >> 32) == y / workers_;
    last_owned_ = owned;
    last_by_cells_ = by_cells;
    // A row adds 1 to one pixel at most: 32-bit counts hold any table of up to 2^32 - 1 rows.
    counted = owned && counts && drawn <= 0xFFFFFFFFull;
    ensure_images(n, !owned);
    if (counted && counts_bytes_ < (n + AT_SPARE_STRIDE * workers_) * sizeof(cl_uint)) {
      rt_.queue().finish();
      counts_bytes_ = (n + AT_SPARE_STRIDE * workers_) * sizeof(cl_uint);
      counts_ = rt_.scratch_buffer(counts_bytes_);
    }
    cl::Kernel& owned_k = counted ? raster_counts_ : raster_owned_;
    const cl::Buffer& acc = counted ? counts_ : u_;
    RasterParams p{};
    p.lat = lat;
    p.nitems = points ? (at_int)scene.panels.size() : (at_int)scene.axes.size();
    p.size = scene.size;
    p.anchor_x = scene.anchor_x;
    p.anchor_y = scene.anchor_y;
    p.cat_column = cat_column;
    p.cat_code = cat_code;
    cl::Kernel& k = points ? points_ : lines_;
    int a = 1;   // 0: the table chunk, set per launch below
    if (points) {
      k.setArg(a++, maps_);
      k.setArg(a++, edges_);
      k.setArg(a++, items_);
      k.setArg(a++, classes_);
    } else {
      k.setArg(a++, items_);
      k.setArg(a++, edges_);
    }
    const int params_arg = a++;
    const int launch_arg = a++;
    if (!points) {
      upload_line_tables(scene, lat, p);
      k.setArg(a++, walks_);
      k.setArg(a++, walk_entries_);
      k.setArg(a++, hit_heads_);
      k.setArg(a++, hits_);
    }
    if (!owned) k.setArg(a, images_);
    ++a;
    const std::size_t block = by_cells ? std::max<std::size_t>(1, config_.cell_block_rows) : SIZE_MAX;
    // A row adds at most AT_WEIGHT_ONE per panel / segment to one pixel: bound the rows of a launch
    // so that no 32-bit image pixel can overflow before reduce_images empties it. A private image
    // takes a slice of each block (one row more than its share at most).
    const std::size_t per_row = (std::size_t)AT_WEIGHT_ONE * std::max(1, p.nitems);
    const std::size_t safe = std::max<std::size_t>(1, 0xFFFFFFFFull / per_row);
    const std::size_t max_rows = std::max<std::size_t>(1, config_.chunk_rows);
    const std::size_t blocks = by_cells ? max_rows / block + 2 : 1;
    const std::size_t spread = owner_ == Owner::Private && safe > blocks ? workers_ * (safe - blocks) : 0;
    const std::size_t chunk = owned ? max_rows : std::min(std::max(safe, spread), max_rows);   // owned: 64-bit adds
    cl::Kernel& cells_k = classes_near_ ? cells_near_ : cells_;
    if (by_cells) {
      ensure_cells(std::min(block, std::min(chunk, table.chunk_rows)) * nclasses_ * sizeof(cl_short));
      for (cl::Kernel* kc : {&raster_cells_, &owned_k}) {
        int arg = 0;
        for (const cl::Buffer* b : {&cell_buf_, &maps_, &items_, &classes_}) kc->setArg(arg++, *b);
      }
      if (!owned) raster_cells_.setArg(8, images_);
      owned_k.setArg(8, divm);
      owned_k.setArg(9, acc);
    }
    if (owned) {   // U (or the counts) from zero: the owners add into it over every launch
      const std::size_t words = counted ? n : n * 2;
      clear_.setArg(0, acc);
      clear_.setArg(1, (cl_ulong)words);
      rt_.queue().enqueueNDRangeKernel(clear_, cl::NullRange, cl::NDRange(round_up(words, 256)), cl::NDRange(256));
    }
    reduce_.setArg(0, images_);
    reduce_.setArg(1, (cl_uint)images);
    reduce_.setArg(2, (cl_ulong)n);
    reduce_.setArg(4, u_);
    // Launches never straddle a table chunk; row_begin / row_end / nrows are the chunk's.
    std::vector<RasterParams> launches;
    std::vector<std::size_t> launch_chunk;
    for (std::size_t ci = 0; ci < table.chunk_count(); ++ci) {
      const std::size_t c0 = ci * table.chunk_rows, crows = std::min(table.chunk_rows, table.rows - std::min(table.rows, c0));
      const std::size_t l0 = std::min(crows, lo > c0 ? lo - c0 : 0), l1 = std::min(crows, hi > c0 ? hi - c0 : 0);
      p.nrows = (at_uint)crows;
      for (std::size_t r0 = l0; r0 < l1; r0 += chunk) {
        p.row_begin = (at_uint)r0;
        p.row_end = (at_uint)std::min(l1, r0 + chunk);
        launches.push_back(p);
        launch_chunk.push_back(ci);
      }
    }
    if (launches.empty()) {   // no rows: one empty launch, whose sum clears U
      p.nrows = (at_uint)std::min(table.chunk_rows, table.rows);
      p.row_begin = p.row_end = 0;
      launches.push_back(p);
      launch_chunk.push_back(0);
    }
    rt_.queue().finish();   // params_ may still be read by the last frame's launches
    upload(rt_, params_, launches);
    k.setArg(params_arg, params_);
    if (by_cells) raster_cells_.setArg(4, params_);
    if (by_cells) owned_k.setArg(4, params_);
    TableChunk current;
    for (std::size_t li = 0; li < launches.size(); ++li) {
      const std::size_t r0 = launches[li].row_begin, r1 = launches[li].row_end;
      if (li == 0 || launch_chunk[li] != launch_chunk[li - 1]) {
        current = table.chunk(rt_, launch_chunk[li]);
        k.setArg(0, current.data);
      }
      k.setArg(launch_arg, (cl_uint)li);
      if (by_cells) {
        cl::Kernel& kc = owned ? owned_k : raster_cells_;
        kc.setArg(5, (cl_uint)li);
        for (std::size_t b0 = r0; b0 < r1; b0 += block) {
          const std::size_t b1 = std::min(r1, b0 + block);
          enqueue_point_cells(rt_, cells_k, current.data, maps_, edges_, classes_, params_, (cl_uint)li, b0, b1,
                              margins_, cell_buf_);
          kc.setArg(6, (cl_uint)b0);
          kc.setArg(7, (cl_uint)b1);
          rt_.queue().enqueueNDRangeKernel(kc, cl::NullRange, cl::NDRange(workers_), cl::NDRange(config_.local_size));
        }
      }
      std::size_t global, local;
      if (owner_ == Owner::Atomic) {
        local = 64;
        global = round_up(r1 - r0, local);   // one work-item per row
      } else {
        local = config_.local_size;
        global = workers_;
      }
      if (r1 > r0 && !by_cells) rt_.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(global), cl::NDRange(local));
      if (!owned) {
        reduce_.setArg(3, (cl_uint)(li == 0 ? 0 : 1));
        rt_.queue().enqueueNDRangeKernel(reduce_, cl::NullRange, cl::NDRange(round_up(n, 256)), cl::NDRange(256));
      }
      if (progress && table.rows) {
        rt_.queue().finish();
        progress(double(current.row0 + r1) / double(table.rows));
      }
    }
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "rendering on " + rt_.device_label());
  }
  return counted ? counts_ : u_;
}

void RasterPass::render_into(std::uint64_t* out, const DeviceTable& table, const Scene& scene, const Lattice& lat,
                             int cat_column, float cat_code, const Progress& progress) {
  bool counted = false;
  const cl::Buffer& u = render_frame(table, scene, lat, cat_column, cat_code, progress, true, counted);
  last_counted_ = counted;
  const std::size_t n = (std::size_t)lat.low_w * lat.low_h;
  if (counted) {   // counts of points, widened to U's units
    with_counts(n, [&](const std::uint32_t* c) {
      for (std::size_t i = 0; i < n; ++i) out[i] = (std::uint64_t)c[i] * AT_WEIGHT_ONE;
    });
    return;
  }
  try {
    rt_.queue().enqueueReadBuffer(u, CL_TRUE, 0, n * sizeof(std::uint64_t), out);
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reading the frame back from " + rt_.device_label());
  }
}

void RasterPass::with_counts(std::size_t n, const std::function<void(const std::uint32_t*)>& use) {
  const MappedBuffer<const std::uint32_t> c(rt_.queue(), counts_, n, rt_.device_label());
  use(c.data());
}

void RasterPass::render_counts(std::vector<std::uint32_t>& counts, std::vector<std::uint64_t>& raw,
                               const DeviceTable& table, const Scene& scene, const Lattice& lat,
                               const Progress& progress, bool bottom_up) {
  const std::size_t n = (std::size_t)lat.low_w * lat.low_h;
  bool counted = false;
  const cl::Buffer& u = render_frame(table, scene, lat, -1, 0.0f, progress, true, counted);
  last_counted_ = counted;
  counts.clear();
  raw.clear();
  if (counted) {
    with_counts(n, [&](const std::uint32_t* c) {
      if (!bottom_up) return counts.assign(c, c + n);
      counts.resize(n);
      const std::size_t w = (std::size_t)lat.low_w, h = (std::size_t)lat.low_h;
      for (std::size_t y = 0; y < h; ++y) std::copy(c + y * w, c + (y + 1) * w, counts.data() + (h - 1 - y) * w);
    });
    return;
  }
  raw.resize(n);
  try {
    rt_.queue().enqueueReadBuffer(u, CL_TRUE, 0, n * sizeof(std::uint64_t), raw.data());
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "reading the frame back from " + rt_.device_label());
  }
}

std::vector<std::uint64_t> RasterPass::render(const DeviceTable& table, const Scene& scene, const Lattice& lat,
                                              int cat_column, float cat_code, const Progress& progress) {
  std::vector<std::uint64_t> out((std::size_t)lat.low_w * lat.low_h);
  render_into(out.data(), table, scene, lat, cat_column, cat_code, progress);
  return out;
}

void to_coverage(const std::uint64_t* acc, std::size_t n, float* out) {
  // Dividing by a power of two is multiplying by its exact inverse: the same bits, and it vectorizes.
  constexpr double kInv = 1.0 / AT_WEIGHT_ONE;
  static_assert((AT_WEIGHT_ONE & (AT_WEIGHT_ONE - 1)) == 0, "AT_WEIGHT_ONE must be a power of two");
  for (std::size_t i = 0; i < n; ++i) out[i] = (float)((double)(std::int64_t)acc[i] * kInv);   // < 2^56
}

std::vector<float> to_coverage(const std::vector<std::uint64_t>& acc) {
  std::vector<float> out(acc.size());
  to_coverage(acc.data(), acc.size(), out.data());
  return out;
}

}  // namespace amortile
