#pragma once
// The device raster pass: table columns on the device, a scene and a lattice in, the lattice
// accumulation U (low_w x low_h, 64-bit fixed point) out.
#include <cstdint>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "host/cl_runtime.h"
#include "host/table.h"
#include "kernels/shared_types.h"
#include "raster/layout.h"

namespace amortile {

// How much of a table may live on the device at once. A table goes up in chunks of whole rows, each
// chunk one buffer no larger than max_buffer; when the whole table is larger than max_resident (or
// the device refuses to hold it), only one chunk's buffer exists and every render streams the
// chunks through it. Accumulation is integer and additive, so the result is the same bits either way.
struct TableLimits {
  std::size_t max_buffer = 0;                // bytes per chunk; 0 = the device's largest allocation
  std::size_t max_resident = SIZE_MAX;       // bytes kept on the device; SIZE_MAX = half its memory
  // Where the device shares the host's memory and the table's columns are packed (pack_columns):
  // the device reads the host's columns in place (CL_MEM_USE_HOST_PTR) instead of a copy.
  bool share_host = true;
};

// One chunk: rows [row0, row0 + rows) of every column, column c at offset c * rows (float32).
struct TableChunk {
  cl::Buffer data;
  std::size_t row0 = 0, rows = 0;
};

struct DeviceTable {
  std::uint64_t id = 0;              // one per upload (what RasterPass's caches key on)
  std::size_t rows = 0, columns = 0;
  std::size_t chunk_rows = 0;        // rows per chunk (the last may hold fewer)
  bool streamed = false;             // one staging buffer, refilled by each render
  bool shared = false;               // the one chunk is the host's packed columns (TableLimits::share_host)
  const Table* host = nullptr;       // streamed tables read their chunks from here (must outlive this)
  TableLimits limits{};              // what it was uploaded under
  std::vector<TableChunk> chunks;    // resident: every chunk; streamed: the staging buffer
  std::size_t chunk_count() const { return rows == 0 ? 1 : (rows + chunk_rows - 1) / chunk_rows; }
  // Chunk i on the device. Streamed, its rows are written into the staging buffer first, on rt's
  // in-order queue: the kernels enqueued before have read the last chunk, those after read this one.
  TableChunk chunk(Runtime& rt, std::size_t i) const;
};
DeviceTable upload_table(Runtime& rt, const Table& table, const TableLimits& limits = {});

enum class Owner {
  Auto,      // per device type: private images on a CPU, atomics on a GPU with 64-bit atomics
  Private,   // each work-item owns a private image; the images are summed (the fast path on CPUs)
  Atomic,    // one image, 64-bit global atomics, one work-item per row (the naive baseline)
};

struct RasterConfig {
  Owner owner = Owner::Auto;
  std::size_t workers = 0;        // private images; 0 = the device's compute units
  std::size_t local_size = 1;     // work-group size (must divide workers for Owner::Private)
  std::size_t chunk_rows = 1u << 22;   // rows per launch (progress, and bounded launches; each launch
                                       // ends with a sum of the private images, so not too few rows)
  // Width-0 lines on a strided lattice jump from hit to hit. Unclipped PCP segments look their steps
  // up in the frame's walk table where the minor stride is at least this; 0: no table (each segment
  // finds its return map itself, as clipped segments always do).
  int jump_min_stride = 2;
  // Hit lists (raster/line_walk.h) for unclipped width-0 PCP segments when they hold at most this many
  // entries (and a quarter of the device's largest buffer); 0: none. hit_lists_native: on a native
  // lattice too (1.6x the four-chain walk for flights-3m at 1920x1080 on PoCL: bench_lines).
  std::size_t hit_list_max = std::size_t(1) << 24;
  bool hit_lists_native = true;
  // Size-1 SPLOM points on private images: each row's axis cells once per block of this many rows
  // (kernels/raster_points.cl point_cells, 2 bytes per class and row), then the block drawn panel by
  // panel (raster_cells). false: row by row in raster_points (the GPU path; kept for comparisons).
  bool point_cells = true;
  std::size_t cell_block_rows = std::size_t(1) << 20;
  // One panel's cells on a native lattice with image rows as owners (raster_cells_owned): every
  // worker reads every row's cells and adds the points of its own image rows straight into the
  // 64-bit accumulation, with no private images to zero and sum. false: private images.
  bool owned_rows = true;
  std::string defines;                 // extra kernel build options (benchmarks of kernel variants)
};

// The lattice of a native render (stride 1, phase 0).
Lattice native_lattice(int width, int height);

// kernels/raster_points.cl's axis classes of a points scene: maps of one column with identical cells
// (the same range, cell count and edges), which SPLOM panels of one grid column or row share.
// {nc, a representative map per class (nc), each class's cell offset (nc, 0 here), the class of each
// map} (kernels/shared_types.h AT_CLASS_OF); {0} for lines, or over 16 classes or 64 panels (then
// points go panel by panel).
std::vector<at_int> axis_classes(const Scene& scene);
// Sets the cell offsets of classes of more than AT_CELLS_SPAN cells (a zoomed axis) to the first of
// their cells whose pixels lie in a width x height image, so that point_cells stores the cells in view
// as shorts; whether every class's cells in view fit (at most AT_CELLS_SPAN of them). Offsets of
// classes that fit whole stay 0.
bool classes_cell_window(const Scene& scene, std::vector<at_int>& classes, int width, int height);
// The classes' largest cell count, and whether every class passes one_step_exact (raster/layout.h).
int classes_max_cells(const Scene& scene, const std::vector<at_int>& classes);
bool classes_one_step(const Scene& scene, const std::vector<at_int>& classes);
// Each class's sure_margin (raster/layout.h), for point_cells.
std::vector<float> classes_margins(const Scene& scene, const std::vector<at_int>& classes);
// Enqueues kernels/raster_points.cl's point_cells or point_cells_near `k` for rows [b0, b1) of a
// table chunk, one launch per axis class: the cells of every class into `cells`.
void enqueue_point_cells(Runtime& rt, cl::Kernel& k, const cl::Buffer& chunk, const cl::Buffer& maps,
                         const cl::Buffer& edges, const cl::Buffer& classes, const cl::Buffer& params,
                         cl_uint launch, std::size_t b0, std::size_t b1, const std::vector<float>& margins,
                         const cl::Buffer& cells);

using Progress = std::function<void(double fraction)>;

class RasterPass {
 public:
  RasterPass(Runtime& rt, RasterConfig config = {});

  // Renders into the device buffer `u` (resized as needed) and returns it. cat_column >= 0 keeps only
  // the rows whose value there equals cat_code. On a categorical column of a resident one-chunk
  // table, from a copy of its rows in category order (category_rows), so that each category's render
  // reads its own rows only (the same bits: accumulation is integer and additive).
  const cl::Buffer& render_device(const DeviceTable& table, const Scene& scene, const Lattice& lat,
                                  int cat_column = -1, float cat_code = 0.0f, const Progress& progress = {});
  // The table a scene reads on the device: `table`, or the upload of the scene's view table
  // (Scene::view_table, under table's limits; kept until another view table replaces it).
  const DeviceTable& table_for(const DeviceTable& table, const Scene& scene);
  // Where render_device reads category cat_code of cat_column from: the table in category order and
  // its rows [lo, hi) (for the scene's view table, if it reads one); nullptr where it filters the
  // rows instead (a streamed or chunked table, or not a categorical column).
  const DeviceTable* category_range(const DeviceTable& table, const Scene& scene, int cat_column, float cat_code,
                                    std::size_t& lo, std::size_t& hi);
  // The same, read back to the host: into `out` (low_w * low_h values), or a new vector.
  void render_into(std::uint64_t* out, const DeviceTable& table, const Scene& scene, const Lattice& lat,
                   int cat_column = -1, float cat_code = 0.0f, const Progress& progress = {});
  std::vector<std::uint64_t> render(const DeviceTable& table, const Scene& scene, const Lattice& lat,
                                    int cat_column = -1, float cat_code = 0.0f, const Progress& progress = {});
  // The same as counts of points where the frame is drawn as counts (one panel of 1-pixel points by
  // image-row owners, last_counted()): into `counts` (resized; rows bottom-up with bottom_up), `raw`
  // left empty; else into `raw` (row 0 = the top).
  void render_counts(std::vector<std::uint32_t>& counts, std::vector<std::uint64_t>& raw, const DeviceTable& table,
                     const Scene& scene, const Lattice& lat, const Progress& progress = {}, bool bottom_up = false);

  // Colour-by counts of a scene of 1-pixel points on a native width x height lattice, in one pass over
  // the rows: out[(y * width + x) * ncat + code] = the rows of category `code` of the categorical
  // column cat_column in pixel (x, y) (row 0 = the top, or with bottom_up the bottom; rows without a
  // category are not counted), summed over the panels. out_zeroed: out reads zero already (counted
  // in place where it can be, without clearing). false where this pass does not apply (another
  // primitive or size, over 2^31 - 1 pixels or 2^32 - 1 rows times panels, counts larger than a
  // quarter of the device's memory or its largest buffer, the device out of memory; out's values
  // then undefined): render each category instead (render_device).
  bool render_category_counts(const DeviceTable& table, const Scene& scene, int width, int height, int cat_column,
                              std::size_t ncat, std::uint32_t* out, bool bottom_up = false, bool out_zeroed = false);

  // Draws pre-binned 1-pixel points (kernels/point_buckets.cl entries [begin, end), shifted by whole
  // pixels) onto `lat`; returns U on the device like render_device.
  const cl::Buffer& render_entries(const cl::Buffer& entries, std::size_t begin, std::size_t end, int dx, int dy,
                                   int bias, const Lattice& lat);
  // The same with most points counted per native pixel beforehand (kernels/point_buckets.cl
  // bucket_bin): U is `lat`'s pixels of the bw x bh counts `bins`, native pixel (x, y) being bin
  // (x + ox, y + oy) (0 beyond them), then entries [begin, end) are added as render_entries adds them.
  const cl::Buffer& render_binned(const cl::Buffer& bins, int bw, int bh, int ox, int oy, const cl::Buffer& entries,
                                  std::size_t begin, std::size_t end, int dx, int dy, int bias, const Lattice& lat);

  // Draws width-0 PCP segments sorted by (axis pair, dy) (amort/segment_buckets.h: entries, the
  // non-empty buckets' (key, first entry) with a sentinel, moved down by pan_dy whole pixels) onto
  // `lat`, with the scene's axes; returns U on the device like render_device.
  const cl::Buffer& render_segments(const cl::Buffer& entries, const cl::Buffer& groups, int ngroups,
                                    std::size_t total, int pan_dy, int bias, const Scene& scene, const Lattice& lat);

  // How many times a table's rows were put in category order (once per table upload and column).
  long category_sorts() const { return category_sorts_; }

  Owner owner() const { return owner_; }
  // Whether the last render_device drew with image rows as owners (RasterConfig::owned_rows), and
  // whether the last render_into drew them as 32-bit counts, widened on the host.
  bool last_owned() const { return last_owned_; }
  // Whether the last render_device found its points' cells first (RasterConfig::point_cells).
  bool last_by_cells() const { return last_by_cells_; }
  bool last_counted() const { return last_counted_; }
  std::size_t image_count() const { return owner_ == Owner::Atomic ? 1 : workers_; }
  // Bytes of U for a lattice of n pixels (its spare slots past them included).
  std::size_t u_bytes_for(std::size_t n) const;
  // Exchanges U with `other` (a buffer of other_bytes) where `u` is U and U has exactly that size:
  // for a caller that keeps the frame just drawn (a native frame as the amortizer's history) instead
  // of copying it; the next frame is drawn into other's old buffer (every frame sets U's pixels
  // before it adds, and its spare slots are never read). Returns false, exchanging nothing, else.
  bool exchange_u(const cl::Buffer& u, cl::Buffer& other, std::size_t other_bytes);
  // Device bytes this pass holds for images (private images + U + the point cells' block).
  std::size_t image_bytes() const { return images_bytes_ + u_bytes_ + cell_bytes_ + counts_bytes_; }

 private:
  Runtime& rt_;
  RasterConfig config_;
  Owner owner_;
  std::size_t workers_;
  cl::Kernel points_, lines_, clear_, reduce_, bucket_, bucket_u_, window_, segs_, cells_, cells_near_, raster_cells_, cells_categories_,
      raster_owned_, raster_counts_;
  // render_device; where `counts` and the frame is one panel drawn by image-row owners, into 32-bit
  // counts of points instead of U (raster_cells_counts): then `counted` and the counts' buffer.
  const cl::Buffer& render_frame(const DeviceTable& table, const Scene& scene, const Lattice& lat, int cat_column,
                                 float cat_code, const Progress& progress, bool counts, bool& counted);
  // Calls `use` with the n counts of the frame just drawn as counts (mapped), then unmaps them.
  void with_counts(std::size_t n, const std::function<void(const std::uint32_t*)>& use);
  // The scene's arrays, and for a points scene drawn on a native width x height image its axis classes
  // (cells_fit_: whether point_cells can take it).
  void upload_scene(const Scene& scene, int width = 0, int height = 0);
  // render_entries' launches (onto_u: adding onto U as it is).
  void draw_entries(const cl::Buffer& entries, std::size_t begin, std::size_t end, int dx, int dy, int bias,
                    const Lattice& lat, bool onto_u);
  // onto_u: the first launch adds onto U too (else it sets U).
  void launch_entries(cl::Kernel& k, int launch_arg, const std::vector<RasterParams>& launches, std::size_t n,
                      bool onto_u = false);
  void upload_line_tables(const Scene& scene, const Lattice& lat, RasterParams& p);
  // U of n pixels (and 8 spare slots per worker past them), and the private images unless !images.
  void ensure_images(std::size_t n, bool images = true);
  cl::Buffer images_, u_, counts_;
  std::size_t images_bytes_ = 0, u_bytes_ = 0, counts_bytes_ = 0;
  cl::Buffer maps_, edges_, items_, classes_, params_;
  int nclasses_ = 0;        // the scene's axis classes
  bool cells_fit_ = false;  // their cells in view fit point_cells' shorts (classes_cell_window)
  bool classes_near_ = false;                // every class passes one_step_exact
  std::vector<float> margins_;               // each class's sure_margin
  bool last_owned_ = false, last_counted_ = false, last_by_cells_ = false;
  cl::Buffer cell_buf_;
  std::size_t cell_bytes_ = 0;
  void ensure_cells(std::size_t bytes);
  std::string scene_key_;
  cl::Buffer walks_, walk_entries_, hit_heads_, hits_;
  bool hit_lists_ = false;
  int walk_span_ = 0;
  std::string walk_key_;
  std::shared_ptr<const Table> view_host_;   // the view table uploaded as view_device_
  DeviceTable view_device_;
  // The last table and categorical column put in category order: its rows (packed, in place on a
  // device that shares the host's memory), uploaded, and where each category's rows begin
  // (ncat + 1 entries); rows without a category are left out.
  struct CategoryRows {
    std::uint64_t table = 0;
    int column = -1;
    std::shared_ptr<Table> host;
    DeviceTable device;
    std::vector<std::size_t> begin;
  };
  CategoryRows by_category_;
  long category_sorts_ = 0;
  const CategoryRows* category_rows(const DeviceTable& table, int column);
};

// Accumulation -> float units of full coverage (1.0 = one 1-pixel point).
std::vector<float> to_coverage(const std::vector<std::uint64_t>& acc);
void to_coverage(const std::uint64_t* acc, std::size_t n, float* out);

}  // namespace amortile
