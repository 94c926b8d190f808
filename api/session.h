#pragma once
// What a process keeps between renders (the device, compiled kernels, loaded tables) and the render
// of one job, natively or as an amortized sequence: the library under every front end.
#include <functional>
#include <map>
#include <memory>
#include <ostream>
#include <string>

#include "amort/amortizer.h"
#include "api/options.h"
#include "host/cl_runtime.h"
#include "host/large_array.h"

namespace amortile {

// Progress on stderr when it is a terminal: one line rewritten in place.
struct ProgressLine {
  bool enabled;
  std::ostream& err;
  std::string last;
  void show(const std::string& what) {
    if (!enabled) return;
    err << "\r" << what << std::string(last.size() > what.size() ? last.size() - what.size() : 0, ' ') << std::flush;
    last = what;
  }
  void done() {
    if (enabled && !last.empty()) err << "\r" << std::string(last.size(), ' ') << "\r" << std::flush;
    last.clear();
  }
};

// What a process keeps between renders: the device, compiled kernels, loaded tables.
// What a process keeps between renders: the device, compiled kernels, loaded tables.
struct Session {
  std::string device_selector;
  std::unique_ptr<Runtime> runtime;
  std::map<std::string, std::shared_ptr<Table>> tables;
  std::map<std::string, std::shared_ptr<DeviceTable>> device_tables;
  std::map<std::string, std::unique_ptr<RasterPass>> passes;

  Runtime& rt() {
    if (!runtime) runtime = std::make_unique<Runtime>(device_selector);
    return *runtime;
  }
  // The job's table on the device (uploaded once per table and limits; `key`: PreparedJob::key).
  const DeviceTable& device_table(const RenderJob& job, const std::string& key, const Table& table,
                                  ProgressLine& progress);
  // The raster pass of the job's raster settings (built once).
  RasterPass& pass(const RenderJob& job);
  // Drops the table loaded under `key` (table_key) and its uploads.
  void forget(const std::string& key);
};

// A validated render job.
// A job checked against its table: loaded (cached in the session), the layout built once, the
// colour column found. Every job of a batch is prepared before the first one runs.
struct PreparedJob {
  std::string key;
  std::shared_ptr<Table> table;
  std::unique_ptr<SceneBuilder> scenes;
  int cat_column = -1;
  std::size_t ncat = 0;
};

// Which loaded table a job reads: its file and the load options that change what is read.
std::string table_key(const RenderJob& job);

// Loads the job's table (once per session) and checks the job against it; prints the warnings of
// the table, the options and the layout on `err`. Throws InputError.
PreparedJob prepare_render(const RenderJob& job, Session& session, ProgressLine& progress, std::ostream& err);
// The native accumulation of a job's scene at rest, in units of full coverage (1.0 = one 1-pixel
// point), row 0 = the top: one image, and with --color-by one per category (in code order) too.
struct Aggregate {
  int width = 0, height = 0;
  std::vector<float> total;
  std::vector<std::vector<float>> per_category;
  // The same as fixed-point integers (AT_WEIGHT_ONE = one 1-pixel point), exact for any count.
  std::vector<std::uint64_t> total_raw;
  std::vector<std::vector<std::uint64_t>> per_category_raw;
  // render_aggregate with counts: the total as counts of points (row 0 = the top, or the bottom with
  // counts_bottom_up) in place of total_raw and total, where the frame was drawn as counts
  // (RasterPass::render_counts).
  std::vector<std::uint32_t> total_counts;
  // render_category_counts: (height, width, categories) counts, row 0 = the top (or the bottom).
  LargeArray<std::uint32_t> category_counts;
};
// With a sink, each category's accumulation (width * height values) goes to it as it is rendered,
// and per_category and per_category_raw stay empty: no copy of every category is held.
// A colour-by scene of 1-pixel points in one pass over the rows (RasterPass::render_category_counts):
// category_counts (rows bottom-up with bottom_up) and, with totals, the totals (row 0 = the top),
// per_category empty; false where that pass does not apply.
bool render_category_counts(const RenderJob& job, Session& session, const PreparedJob& prepared, ProgressLine& progress,
                            Aggregate& out, bool bottom_up = false, bool totals = true);
using CategorySink = std::function<void(std::size_t code, const std::uint64_t* acc)>;
// coverage false: total (the floats) stays empty, total_raw holds it (a caller that converts itself).
// counts (without a colour-by column): total_counts instead where the frame was drawn as counts.
Aggregate render_aggregate(const RenderJob& job, Session& session, const PreparedJob& prepared, ProgressLine& progress,
                           const CategorySink& sink = {}, bool coverage = true, bool counts = false,
                           bool counts_bottom_up = false);

// The image with --axes' decorations for `camera` (ticks, frame, names, a colour bar of `scale` or
// the --color-by legend), or `plot` as it is without --axes.
RgbaImage decorated(const RenderJob& job, const PreparedJob& prepared, const Camera& camera, RgbaImage plot,
                    const ShadeScale* scale);
struct RowCounts;
// Shades a native aggregate and writes the job's outputs (--out, --aggregate, --summary) and its
// summary line; rows: the rows counted elsewhere (the sums over MPI ranks), null: from the table.
void write_render(const RenderJob& job, const PreparedJob& prepared, const Aggregate& aggregate, std::ostream& err,
                  const RowCounts* rows = nullptr);
// An amortized sequence whose frames several processes render, each from its part of the table
// (MPI ranks): `hook` sums each frame's lattice (Amortizer::set_lattice_hook) into the one process
// that `writes`: it alone reconstructs, writes the outputs and reports, with `rows` (the whole
// table's row counts) in the summary.
struct SharedFrames {
  Amortizer::LatticeHook hook;
  bool writes = true;
  const RowCounts* rows = nullptr;
};
// Renders one job and writes its outputs (prepared: from prepare_render, else prepared here).
void run_render(const RenderJob& job, Session& session, std::ostream& err, PreparedJob* prepared = nullptr,
                const SharedFrames* shared = nullptr);

}  // namespace amortile
