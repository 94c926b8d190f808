// Native raster benchmark: frame time, fragments per second and device memory of the raster kernel
// shapes (private images against the naive global-atomic baseline), interleaved in one process.
//   bench_native [--data PATH] [--sizes 1920x1080,3840x2160] [--reps N] [--owners private,atomic]
//                [--plots pcp,splom] [--variant-defines "-DNAME ..."] [--point-size 1] [--line-width 0]
//                [--out results.json]
// --owners private-rows: private images, SPLOM points row by row (RasterConfig::point_cells off);
// private-images: 1-pixel points' cells into private images, not image rows as owners (owned_rows off).
// --variant-defines adds a variant "private+defines": the private kernels built with those defines
// (kernel A/B comparisons in one process).
// --point-size S,...: the scatter's and SPLOM's points as discs of diameter S, each in turn (default 1).
// --line-width W,...: the PCP's lines at each width in turn (default 0, aliased; W > 0 anti-aliased).
// --plots none: no frame times (with --memory on: only the memory, of any table).
// --memory on: resident memory (VmRSS) once the table is loaded and packed (pack_columns), and what
// a device table adds to it, shared (the host's columns in place, where the device shares host
// memory) and copied, interleaved, with a frame rendered from each; bytes per row; the peak.
// --split on: each scene also from a table of no rows (the same scene: its per-image cost, i.e. the
// images' clear and sum and the read-back) and through render_device alone (no read-back), so that
// per-image and per-row costs are reported apart ("split" in the JSON). Plots: pcp, splom, scatter
// (distance x delay).
// Writes JSON (and CSV next to it) with the device named; prints medians and ratios.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include <sys/resource.h>

#include "bench/bench_util.h"

#include "host/cl_runtime.h"
#include "host/table.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

using bench::split;

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", out = "bench_native.json";
  std::string sizes = "1920x1080,3840x2160", owners = "private,atomic", plots = "pcp,splom";
  std::string reps_s = "3", variant_defines, memory = "off", split_s = "off", point_size = "1", line_width = "0";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--sizes", &sizes}, {"--reps", &reps_s}, {"--owners", &owners},
                                         {"--plots", &plots}, {"--variant-defines", &variant_defines}, {"--out", &out},
                                         {"--memory", &memory}, {"--split", &split_s},
                                         {"--point-size", &point_size}, {"--line-width", &line_width}}))
    return 1;
  const int reps = std::stoi(reps_s);
  auto t0 = Clock::now();
  Table table = load_table(data);
  pack_columns(table);   // as the command line holds a table
  double load_s = std::chrono::duration<double>(Clock::now() - t0).count();
  Runtime rt;
  std::cerr << "device: " << rt.device_label() << "\nloaded " << table.rows << " rows in " << load_s << " s\n";
  nlohmann::json mem;
  if (memory == "on") {
    auto rss = [] {   // VmRSS in bytes
      std::ifstream f("/proc/self/status");
      std::string line;
      while (std::getline(f, line))
        if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) * 1024.0;
      return 0.0;
    };
    RasterPass pass(rt);
    PlotSpec spec;   // a scatter of the first two columns
    spec.columns = {table.columns.at(0).name, table.columns.at(1).name};
    spec.width = 1920;
    spec.height = 1080;
    const Scene scene = build_scene(table, spec);
    pass.render(upload_table(rt, table, {0, SIZE_MAX, false}), scene, native_lattice(1920, 1080));   // images, kernels
    rt.queue().finish();
    const double loaded = rss();
    std::map<std::string, std::vector<double>> added;
    for (int r = 0; r < reps; ++r)
      for (bool share : {true, false}) {
        const double before = rss();
        {
          DeviceTable d = upload_table(rt, table, {0, SIZE_MAX, share});
          pass.render(d, scene, native_lattice(1920, 1080));
          rt.queue().finish();
          if (share != d.shared) std::cerr << "note: the table was not shared (the device does not share host memory)\n";
          added[share ? "shared" : "copied"].push_back(rss() - before);
        }
        rt.queue().finish();
      }
    struct rusage ru {};
    getrusage(RUSAGE_SELF, &ru);
    const double table_bytes = (double)table.rows * (double)table.columns.size() * sizeof(float);
    mem = {{"rows", table.rows}, {"columns", table.columns.size()}, {"table_bytes", table_bytes},
           {"rss_loaded_bytes", loaded}, {"peak_rss_bytes", (double)ru.ru_maxrss * 1024.0},
           {"host_unified", rt.host_unified()}};
    for (auto& [k, v] : added) {
      std::sort(v.begin(), v.end());
      const double med = v[v.size() / 2];
      mem["added_bytes_" + k] = med;
      mem["bytes_per_row_" + k] = (loaded + med) / (double)std::max<std::size_t>(1, table.rows);
      std::printf("memory: %zu rows x %zu columns (%.1f MiB): resident once loaded %.1f MiB, a device table adds %.1f MiB "
                  "%s (%.1f bytes per row in all)\n",
                  table.rows, table.columns.size(), table_bytes / 1048576.0, loaded / 1048576.0, med / 1048576.0,
                  k.c_str(), (loaded + med) / (double)std::max<std::size_t>(1, table.rows));
    }
    std::printf("memory: peak resident %.1f MiB\n", (double)ru.ru_maxrss / 1024.0);
  }
  DeviceTable dt = upload_table(rt, table);
  nlohmann::json results = nlohmann::json::array();
  std::map<std::string, std::unique_ptr<RasterPass>> passes;
  for (auto& o : split(owners)) {
    RasterConfig c;
    c.owner = o == "atomic" ? Owner::Atomic : Owner::Private;
    c.point_cells = o != "private-rows";   // private-rows: SPLOM row by row (raster_points), not cells first
    c.owned_rows = o != "private-images";   // private-images: the cells into private images, not by image row
    c.chunk_rows = table.rows;
    passes[o] = std::make_unique<RasterPass>(rt, c);
  }
  if (!variant_defines.empty()) {
    RasterConfig c;
    c.owner = Owner::Private;
    c.chunk_rows = table.rows;
    c.defines = variant_defines;
    passes["private+defines"] = std::make_unique<RasterPass>(rt, c);
  }
  for (auto& sz : split(sizes)) {
    auto [W, H] = bench::size_of(sz);
    // Each plot, and each point plot at each --point-size.
    std::vector<std::pair<std::string, float>> runs;
    for (auto& plot : plots == "none" ? std::vector<std::string>{} : split(plots))
      for (auto& v : split(parse_plot(plot) == PlotKind::Pcp ? line_width : point_size)) runs.emplace_back(plot, std::stof(v));
    for (auto& [plot, psize] : runs) {
      PlotSpec spec = bench::flights_spec(parse_plot(plot), W, H);
      if (spec.kind != PlotKind::Pcp) spec.point_size = psize;
      else spec.line_width = psize;
      char size_note[32] = "";
      if (spec.kind != PlotKind::Pcp) std::snprintf(size_note, sizeof size_note, "/size %g", psize);
      else if (psize > 0) std::snprintf(size_note, sizeof size_note, "/width %g", psize);
      const std::string label = plot + size_note;
      Scene scene = build_scene(table, spec);
      std::map<std::string, std::vector<double>> times;
      std::map<std::string, double> fragments;
      std::map<std::string, std::size_t> bytes;
      for (int r = 0; r < reps; ++r)
        for (auto& [o, pass] : passes) {   // interleaved: one rep of each variant in turn
          auto a = Clock::now();
          auto u = pass->render(dt, scene, native_lattice(W, H));
          double ms = std::chrono::duration<double, std::milli>(Clock::now() - a).count();
          times[o].push_back(ms);
          double f = 0;
          for (auto v : u) f += double(v) / AT_WEIGHT_ONE;
          fragments[o] = f;
          bytes[o] = pass->image_bytes();
          std::cerr << label << " " << sz << " " << o << " rep " << r << ": " << ms << " ms\n";
        }
      if (split_s == "on") {
        // The same scene over no rows: what an image costs whatever its data; and without the
        // read-back. Interleaved with each other, with the private pass.
        Table none = table;
        none.rows = 0;
        for (auto& c : none.columns) c.values.clear();
        const DeviceTable empty = upload_table(rt, none);
        RasterPass& pass = *passes.begin()->second;
        std::vector<double> t_empty, t_device, t_full;
        for (int r = 0; r < reps; ++r) {
          auto a = Clock::now();
          pass.render(empty, scene, native_lattice(W, H));
          t_empty.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
          a = Clock::now();
          pass.render_device(dt, scene, native_lattice(W, H));
          rt.queue().finish();
          t_device.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
          a = Clock::now();
          pass.render(dt, scene, native_lattice(W, H));
          t_full.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
        }
        const double e = bench::median(t_empty), d = bench::median(t_device), f = bench::median(t_full);
        const double per_row_ns = table.rows ? (f - e) * 1e6 / (double)table.rows : 0.0;
        const int cores = (int)rt.compute_units();
        nlohmann::json j = {{"device", rt.device_label()}, {"plot", plot}, {"point_size", spec.point_size}, {"line_width", spec.line_width}, {"width", W}, {"height", H},
                            {"owner", passes.begin()->first}, {"rows", table.rows}, {"split", true},
                            {"image_ms", e}, {"readback_ms", f - d}, {"full_ms", f},
                            {"per_row_ns", per_row_ns}, {"per_row_core_ns", per_row_ns * cores},
                            {"empty_ms", t_empty}, {"device_ms", t_device}, {"full_times_ms", t_full}};
        results.push_back(j);
        std::printf("%-7s %-10s split: image %.1f ms (of it read-back %.1f ms), full %.1f ms, per row %.2f ns "
                    "(%.2f ns of core time, %d cores)\n",
                    label.c_str(), sz.c_str(), e, f - d, f, per_row_ns, per_row_ns * cores, cores);
      }
      double best_private = 0;
      for (auto& [o, ts] : times) {
        std::sort(ts.begin(), ts.end());
        double med = ts[ts.size() / 2];
        if (o == "private") best_private = med;
        nlohmann::json j = {{"device", rt.device_label()}, {"plot", plot}, {"point_size", spec.point_size}, {"line_width", spec.line_width}, {"width", W}, {"height", H},
                            {"owner", o}, {"rows", table.rows}, {"reps", reps}, {"median_ms", med},
                            {"times_ms", ts}, {"fragments", fragments[o]},
                            {"gfragments_per_s", fragments[o] / (med * 1e-3) / 1e9},
                            {"device_bytes_table", table.rows * table.columns.size() * 4},
                            {"device_bytes_images", bytes[o]}};
        results.push_back(j);
      }
      for (auto& [o, ts] : times)
        std::printf("%-6s %-10s %-8s median %9.1f ms  %.3f G frag/s  ratio to private %.2f\n", label.c_str(),
                    sz.c_str(), o.c_str(), ts[ts.size() / 2], fragments[o] / (ts[ts.size() / 2] * 1e-3) / 1e9,
                    best_private > 0 ? ts[ts.size() / 2] / best_private : 0.0);
    }
  }
  nlohmann::json doc = {{"device", rt.device_label()}, {"data", data}, {"load_s", load_s}, {"results", results}};
  if (!mem.is_null()) doc["memory"] = mem;
  std::ofstream(out) << doc.dump(2) << "\n";
  std::ofstream csv(out.substr(0, out.rfind('.')) + ".csv");
  csv << "device,plot,width,height,owner,median_ms,gfragments_per_s,device_bytes_table,device_bytes_images\n";
  for (auto& j : results) {
    if (j.contains("split")) continue;   // in the JSON only
    csv << '"' << j["device"].get<std::string>() << "\"," << j["plot"].get<std::string>() << "," << j["width"] << ","
        << j["height"] << "," << j["owner"].get<std::string>() << "," << j["median_ms"] << "," << j["gfragments_per_s"]
        << "," << j["device_bytes_table"] << "," << j["device_bytes_images"] << "\n";
  }
  return 0;
}
