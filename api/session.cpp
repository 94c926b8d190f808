#include "api/session.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <map>
#include <sstream>

#include "amort/amortizer.h"
#include "amort/camera_path.h"
#include "amort/controller.h"
#include "api/summary.h"
#include "host/error.h"
#include "host/image_io.h"
#include "host/parts.h"
#include "raster/axes.h"
#include "raster/shade.h"

namespace amortile {

namespace {

struct StageTimer {
  bool enabled;
  std::ostream& err;
  std::chrono::steady_clock::time_point t = std::chrono::steady_clock::now();
  void mark(const char* stage) {
    auto now = std::chrono::steady_clock::now();
    if (enabled)
      err << "amortile: " << stage << " " << std::chrono::duration<double, std::milli>(now - t).count() << " ms\n";
    t = now;
  }
};

// An amortized (or native, level 1) sequence of frames through the Amortizer; returns how the last
// frame was drawn.
DrawnLevel run_sequence(const RenderJob& j, const PreparedJob& prepared, const DeviceTable& dt, RasterPass& pass,
                        Runtime& rt, ProgressLine& progress, std::ostream& err, const SharedFrames* shared) {
  const SceneBuilder& scenes = *prepared.scenes;
  const int W = j.spec.width, H = j.spec.height;
  // Per category (--color-by) or one entry: shaded as the native render shades its aggregate.
  auto image_of = [&](const std::vector<std::vector<float>>& coverage, const Camera& camera) {
    ShadeScale scale;
    RgbaImage img = prepared.cat_column < 0
                        ? shade(coverage.at(0), W, H, j.shade, j.axes ? &scale : nullptr)
                        : shade_categorical(coverage, W, H, category_colors(prepared.ncat), j.shade,
                                            j.axes ? &scale : nullptr);
    return j.axes ? decorated(j, prepared, camera, std::move(img), &scale) : img;
  };
  int level = j.level > 0 ? j.level : 1;
  std::unique_ptr<LevelController> controller;
  if (j.auto_level) {
    controller = make_controller(j.controller, j.control);
    level = controller->level();
  }
  const std::vector<CameraStep> steps = j.camera_path.empty() ? std::vector<CameraStep>{}
                                                               : load_camera_path(j.camera_path, W, H);
  std::vector<Camera> cameras = camera_frames(steps);
  const std::vector<bool> refreshes = refresh_frames(steps);   // ("refresh": true steps)
  long frames = j.frames;
  if (frames == 0 && j.auto_level && cameras.empty()) frames = 100;
  if (frames == 0) frames = cameras.empty() ? (j.mode == Mode::Isotropic ? (long)level * level : level) : (long)cameras.size();
  while ((long)cameras.size() < frames) cameras.push_back(cameras.empty() ? Camera{} : cameras.back());
  for (long f = 0; f < frames; ++f) scenes.build(cameras[f]);   // a camera that goes too far fails now
  CategoryAmortizer amortizer(rt, pass, dt, scenes, prepared.cat_column, prepared.ncat, j.color_by, j.anchor);
  amortizer.set_rule(j.rule);
  // Level 1 (auto's, or every frame of --amort 1): the native render, no reconstruction, whose output
  // would be the same (every pixel on the lattice takes its own sample).
  amortizer.set_native_level_one(j.auto_level || level == 1);
  std::map<int, std::pair<double, long>> level_ms;   // per level: summed frame time, frames (auto's note)
  const bool writes = !shared || shared->writes;
  if (shared) amortizer.set_lattice_hook(shared->hook);
  if (!j.frame_out.empty() && writes) make_output_folder("frame-out", frame_path(j.frame_out, 0));
  FrameInfo last_frame;   // (the loop's `last` says whether a frame is the last)
  std::ostringstream log;
  log << "frame,level,mode,phase_x,phase_y,render_ms,reconstruct_ms,total_ms,controller_ms,next_level\n";
  std::vector<std::vector<std::uint64_t>> acc;   // per category, or one
  auto coverages = [&] {
    std::vector<std::vector<float>> c;
    for (const auto& a : acc) c.push_back(to_coverage(a));
    return c;
  };
  for (long f = 0; f < frames; ++f) {
    if (f < (long)refreshes.size() && refreshes[f]) amortizer.refresh();
    FrameInfo info = amortizer.render(cameras[f], level, j.mode);
    last_frame = info;
    // The controller is fed the whole frame (raster + reconstruction) and picks the next level.
    if (controller) level = controller->feed(info.total_ms);
    if (f > 0) {
      level_ms[info.level].first += info.total_ms;
      ++level_ms[info.level].second;
    }
    log << info.frame << "," << info.level << "," << mode_name(info.mode) << "," << info.phase_x << ","
        << info.phase_y << "," << info.render_ms << "," << info.reconstruct_ms << "," << info.total_ms << ","
        << std::setprecision(17) << info.total_ms << std::setprecision(6) << "," << level << "\n";   // exact: replayable
    const bool last = f + 1 == frames;
    if (!writes) continue;
    if (!j.frame_out.empty() || last) acc = amortizer.accumulation();
    if (!j.frame_out.empty()) write_image(frame_path(j.frame_out, f), image_of(coverages(), cameras[f]));
    progress.show("frame " + std::to_string(f + 1) + "/" + std::to_string(frames));
  }
  if (controller && !controller->amortization_pays() && !j.quiet) {
    std::ostringstream note;
    note << std::fixed << std::setprecision(1) << "amortile: --amort auto: amortizing did not pay here (";
    for (const auto& [a, t] : level_ms) note << (a == level_ms.begin()->first ? "" : ", ") << "level " << a << " " << t.first / t.second << " ms";
    note << " per frame): it drew the native render at level " << controller->params().min_level << "\n";
    err << note.str();
  }
  std::vector<std::uint64_t> sum(acc.empty() ? 0 : acc[0].size(), 0);
  for (const auto& a : acc)
    for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += a[i];
  std::vector<float> total = to_coverage(sum);
  if (!writes) total.clear();
  else if (!j.out.empty()) write_image(j.out, image_of(coverages(), cameras[frames - 1]));
  if (writes && !j.aggregate.empty()) write_npy_f32(j.aggregate, total.data(), H, W);
  if (writes && !j.log.empty()) write_file_atomic(j.log, log.str());
  return {true, j.auto_level, last_frame.level, last_frame.mode, frames,
          j.camera_path.empty() ? std::nullopt : std::optional<Camera>(cameras[frames - 1])};
}

}  // namespace

RgbaImage decorated(const RenderJob& j, const PreparedJob& p, const Camera& camera, RgbaImage plot,
                    const ShadeScale* scale) {
  if (!j.axes) return plot;
  const Scene scene = p.scenes->build(camera);
  const int font = axes_font_px(plot.width, plot.height);
  Decorations deco;
  deco.background = j.shade.background;
  deco.cmap = j.shade.cmap;
  deco.scale = scale;
  if (p.cat_column >= 0) {
    const Column& c = p.table->columns[(std::size_t)p.cat_column];
    const std::vector<Rgba> colors = category_colors(p.ncat);
    for (std::size_t k = 0; k < p.ncat; ++k) deco.legend.emplace_back(c.categories[k], colors[k]);
  }
  return draw_axes(plot, scene, scene_ticks(scene, *p.scenes, *p.table, font), deco).image;
}

std::string table_key(const RenderJob& j) {
  std::string key = j.data + (j.load.bad_rows == BadRows::Skip ? "#skip" : "#error");
  for (const std::string& v : j.load.na_values) key += "#na=" + v;
  if (j.load.delimiter) key += std::string("#sep=") + j.load.delimiter;
  return key;
}

PreparedJob prepare_render(const RenderJob& j, Session& session, ProgressLine& progress, std::ostream& err) {
  PreparedJob p;
  p.key = table_key(j);
  std::shared_ptr<Table>& table = session.tables[p.key];
  if (!table) {
    progress.show("loading " + j.data + " ...");
    table = std::make_shared<Table>(load_data(j.data, j.load));
    pack_columns(*table);   // a device that shares the host's memory reads them in place
    progress.done();
    if (table->skipped_rows && !j.quiet)
      err << "amortile: skipped " << table->skipped_rows << " malformed rows of " << j.data << "\n";
    for (const std::string& w : table->warnings) err << "amortile: warning: " << w << "\n";
  }
  p.table = table;
  p.scenes = std::make_unique<SceneBuilder>(*table, j.spec);
  for (const std::string& w : j.warnings) err << "amortile: warning: " << w << "\n";
  for (const std::string& w : p.scenes->warnings()) err << "amortile: warning: " << w << "\n";
  if (!j.color_by.empty()) {
    p.cat_column = (int)table->column_index(j.color_by);
    const Column& c = table->columns[p.cat_column];
    if (!c.categorical()) {
      bool empty = true;
      for (std::size_t r = 0; empty && r < table->rows; ++r) empty = std::isnan(c.data()[r]);
      if (empty)
        throw InputError("--color-by '" + j.color_by + "' has no values (every row of it is empty); colour by a column of strings");
      throw InputError("--color-by '" + j.color_by + "' is a numeric column; colour by a string (categorical) column");
    }
    p.ncat = c.categories.size();
    if (p.ncat > 64)
      throw InputError("--color-by '" + j.color_by + "' has " + std::to_string(p.ncat) +
                       " categories; at most 64 can be told apart by colour");
  }
  return p;
}

const DeviceTable& Session::device_table(const RenderJob& j, const std::string& key, const Table& table,
                                         ProgressLine& progress) {
  const std::string dkey = key + "#" + std::to_string(j.limits.max_buffer) + "#" + std::to_string(j.limits.max_resident);
  std::shared_ptr<DeviceTable>& dt = device_tables[dkey];
  if (!dt) {
    progress.show("uploading " + j.data + " ...");
    // The Session keeps `table` alive as long as `dt` (a streamed table reads it every frame).
    dt = std::make_shared<DeviceTable>(upload_table(rt(), table, j.limits));
    progress.done();
  }
  return *dt;
}

RasterPass& Session::pass(const RenderJob& j) {
  const std::string key = j.owner_name + "/" + std::to_string(j.raster.workers) + "/" +
                          std::to_string(j.raster.local_size) + "/" + std::to_string(j.raster.chunk_rows);
  auto& p = passes[key];
  if (!p) p = std::make_unique<RasterPass>(rt(), j.raster);
  return *p;
}

bool render_category_counts(const RenderJob& j, Session& session, const PreparedJob& p, ProgressLine& progress,
                            Aggregate& out, bool bottom_up, bool totals) {
  if (p.cat_column < 0 || j.spec.point_size != 1.0f) return false;   // (before the counts' memory)
  const Scene scene = p.scenes->build({});
  if (scene.primitive != Scene::Primitive::Points) return false;
  const DeviceTable& dt = session.device_table(j, p.key, *p.table, progress);
  const std::size_t n = (std::size_t)j.spec.width * j.spec.height, K = p.ncat;
  LargeArray<std::uint32_t> counts(n * K);
  progress.show("rendering the categories ...");
  if (!session.pass(j).render_category_counts(dt, scene, j.spec.width, j.spec.height, p.cat_column, K, counts.data,
                                              bottom_up, counts.zeroed))
    return false;
  out = Aggregate{};
  out.width = j.spec.width;
  out.height = j.spec.height;
  if (!totals) {
    out.category_counts = std::move(counts);
    return true;
  }
  out.total_raw.resize(n);
  const std::size_t W = (std::size_t)j.spec.width, H = (std::size_t)j.spec.height;
  for (std::size_t y = 0; y < H; ++y)
    for (std::size_t x = 0; x < W; ++x) {
      const std::uint32_t* c = counts.data + ((bottom_up ? H - 1 - y : y) * W + x) * K;
      std::uint64_t s = 0;
      for (std::size_t k = 0; k < K; ++k) s += c[k];
      out.total_raw[y * W + x] = s * AT_WEIGHT_ONE;
    }
  out.total = to_coverage(out.total_raw);
  out.category_counts = std::move(counts);
  return true;
}

Aggregate render_aggregate(const RenderJob& j, Session& session, const PreparedJob& p, ProgressLine& progress,
                           const CategorySink& sink, bool coverage, bool counts, bool counts_bottom_up) {
  const Scene scene = p.scenes->build({});
  const DeviceTable& dt = session.device_table(j, p.key, *p.table, progress);
  RasterPass& pass = session.pass(j);
  const Lattice lat = native_lattice(j.spec.width, j.spec.height);
  const std::size_t n = (std::size_t)j.spec.width * j.spec.height;
  Aggregate out;
  out.width = j.spec.width;
  out.height = j.spec.height;
  if (p.cat_column < 0) {
    const Progress show = [&](double f) { progress.show("rendering " + std::to_string(int(f * 100)) + "%"); };
    if (counts) {
      pass.render_counts(out.total_counts, out.total_raw, dt, scene, lat, show, counts_bottom_up);
      if (!out.total_counts.empty()) return out;
    } else {
      out.total_raw = pass.render(dt, scene, lat, -1, 0.0f, show);
    }
    if (coverage) out.total = to_coverage(out.total_raw);
    return out;
  }
  std::vector<std::uint64_t> sum(n, 0), acc;   // acc: one category's, reused with a sink
  for (std::size_t k = 0; k < p.ncat; ++k) {
    acc.resize(n);
    pass.render_into(acc.data(), dt, scene, lat, p.cat_column, (float)k, [&](double f) {
      progress.show("rendering category " + std::to_string(k + 1) + "/" + std::to_string(p.ncat) + " " +
                    std::to_string(int(f * 100)) + "%");
    });
    for (std::size_t i = 0; i < n; ++i) sum[i] += acc[i];
    if (sink) {
      sink(k, acc.data());
    } else {
      out.per_category.push_back(to_coverage(acc));
      out.per_category_raw.push_back(std::move(acc));
    }
  }
  if (coverage) out.total = to_coverage(sum);
  out.total_raw = std::move(sum);
  return out;
}

void Session::forget(const std::string& key) {
  tables.erase(key);
  for (auto it = device_tables.begin(); it != device_tables.end();)
    it = it->first.rfind(key + "#", 0) == 0 ? device_tables.erase(it) : std::next(it);
}

void run_render(const RenderJob& j, Session& session, std::ostream& err, PreparedJob* prepared,
                const SharedFrames* shared) {
  ProgressLine progress{!j.quiet && isatty(fileno(stderr)) != 0, err, {}};
  StageTimer timer{j.timings, err};
  PreparedJob own;
  if (!prepared) {
    own = prepare_render(j, session, progress, err);
    prepared = &own;
  }
  timer.mark("load");
  const std::string& key = prepared->key;
  const Table* table = prepared->table.get();
  timer.mark("layout");
  Runtime& rt = session.rt();
  timer.mark("device");
  const DeviceTable* dt = &session.device_table(j, key, *table, progress);
  timer.mark("upload");
  RasterPass* pass = &session.pass(j);
  timer.mark("kernels");
  if (j.sequence()) {
    const DrawnLevel drawn = run_sequence(j, *prepared, *dt, *pass, rt, progress, err, shared);
    timer.mark("sequence");
    progress.done();
    if (!shared || shared->writes) report_summary(j, *prepared, drawn, err, shared ? shared->rows : nullptr);
    return;
  }
  // The command line shades the categories' floats only: of 1-pixel points, from the counts of one
  // pass over the rows (whole counts: the float is the coverage), else as each category renders.
  std::vector<std::vector<float>> per_category;
  const std::size_t n = (std::size_t)j.spec.width * j.spec.height;
  Aggregate agg;
  if (prepared->cat_column >= 0 && render_category_counts(j, session, *prepared, progress, agg)) {
    const std::size_t K = prepared->ncat;
    per_category.assign(K, std::vector<float>(n));
    constexpr std::size_t block = 2048;   // pixels at a time: each category's floats stay in cache
    for (std::size_t i0 = 0; i0 < n; i0 += block)
      for (std::size_t k = 0; k < K; ++k) {
        const std::uint32_t* c = agg.category_counts.data + i0 * K + k;
        float* o = per_category[k].data();
        for (std::size_t i = i0, e = std::min(n, i0 + block); i < e; ++i, c += K) o[i] = (float)*c;
      }
    agg.category_counts = {};
  } else {
    agg = render_aggregate(j, session, *prepared, progress, [&](std::size_t, const std::uint64_t* acc) {
      per_category.emplace_back(n);
      to_coverage(acc, n, per_category.back().data());
    });
  }
  agg.per_category = std::move(per_category);
  timer.mark("render");
  write_render(j, *prepared, agg, err);
  timer.mark("shade+write+summary");
}

void write_render(const RenderJob& j, const PreparedJob& prepared, const Aggregate& agg, std::ostream& err,
                  const RowCounts* rows) {
  ProgressLine progress{!j.quiet && isatty(fileno(stderr)) != 0, err, {}};
  RgbaImage image;
  ShadeScale scale;
  if (!j.out.empty()) {
    image = prepared.cat_column < 0
                ? shade(agg.total, j.spec.width, j.spec.height, j.shade, &scale)
                : shade_categorical(agg.per_category, j.spec.width, j.spec.height, category_colors(prepared.ncat),
                                    j.shade, &scale);
    image = decorated(j, prepared, {}, std::move(image), &scale);
  }
  progress.show("writing ...");
  if (!j.out.empty()) write_image(j.out, image);
  if (!j.aggregate.empty()) write_npy_f32(j.aggregate, agg.total.data(), j.spec.height, j.spec.width);
  progress.done();
  report_summary(j, prepared, DrawnLevel{}, err, rows);
}

}  // namespace amortile
