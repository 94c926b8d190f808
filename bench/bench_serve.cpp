// A render server for side-by-side runs against other tools (bench/peers.py): loads a table once,
// then answers one command per stdin line, so that the caller can interleave its own images with
// ours in one run.
//   bench_serve --data PATH --size WxH [--x distance --y delay] [--columns day,hour,delay,distance]
// Commands:
//   PLOT LEVEL [AGG.npy]   PLOT: scatter, splom or pcp, optionally with a primitive size after a colon
//                          (scatter:3: discs of diameter 3; pcp:1: anti-aliased lines of width 1;
//                          default 1-pixel points and width-0 lines). LEVEL 1: one native image; LEVEL a > 1: one
//                          full cycle (a^2 frames) of the plot's amortizer on a still camera (kept
//                          between commands, as in an interactive session: the first command of a
//                          plot and level also builds its point buckets and fills its history). Each
//                          frame is raster (+ reconstruction) and eq_hist shading to RGBA: an image.
//                          A native raster is the aggregate the Python module returns: counts of
//                          points where the frame is drawn as counts (RasterPass::render_counts: a
//                          1-pixel scatter), else the fixed-point sums.
//                          Replies "ms=<mean per image> raster_ms=<mean raster part>"; AGG.npy gets
//                          the native accumulation (float32, row 0 = top) when given.
//   quit
#include <chrono>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

#include "bench/bench_util.h"

#include "amort/amortizer.h"
#include "host/error.h"
#include "host/image_io.h"
#include "host/table.h"
#include "raster/shade.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", size = "1920x1080", x = "distance", y = "delay",
              columns = "day,hour,delay,distance";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--size", &size}, {"--x", &x}, {"--y", &y}, {"--columns", &columns}}))
    return 1;
  try {
    const auto [W, H] = bench::size_of(size);
    Table table = load_table(data);
    pack_columns(table);   // as the command line and the server hold a table
    Runtime rt;
    DeviceTable dt = upload_table(rt, table);
    RasterPass pass(rt);
    ShadeOptions shading;
    shading.how = How::EqHist;
    shading.cmap = "fire";
    auto spec_of = [&](const std::string& name) {
      const std::size_t colon = name.find(':');
      const std::string plot = name.substr(0, colon);
      PlotSpec s;
      s.kind = parse_plot(plot);
      if (colon != std::string::npos) {
        const float size = std::stof(name.substr(colon + 1));
        if (s.kind == PlotKind::Pcp) s.line_width = size;
        else s.point_size = size;
      }
      s.columns = s.kind == PlotKind::Scatter ? std::vector<std::string>{x, y} : bench::split(columns);
      s.width = W;
      s.height = H;
      s.margin = 0;
      return s;
    };
    std::cout << "ready device=" << rt.device_label() << " rows=" << table.rows << std::endl;
    std::map<std::string, std::pair<std::unique_ptr<SceneBuilder>, std::unique_ptr<Amortizer>>> amortizers;
    std::string line;
    while (std::getline(std::cin, line)) {
      std::istringstream in(line);
      std::string plot, agg;
      int level = 1;
      in >> plot;
      if (plot.empty()) continue;
      if (plot == "quit") break;
      in >> level >> agg;
      SceneBuilder scenes(table, spec_of(plot));
      double total = 0, raster = 0;
      int frames = 1;
      if (level <= 1) {
        const Scene scene = scenes.build({});
        auto t0 = Clock::now();
        std::vector<std::uint32_t> counts;
        std::vector<std::uint64_t> acc;
        pass.render_counts(counts, acc, dt, scene, native_lattice(W, H));
        raster = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        std::vector<float> cov(counts.begin(), counts.end());
        if (counts.empty()) cov = to_coverage(acc);
        RgbaImage img = shade(cov, W, H, shading);
        total = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!agg.empty()) write_npy_f32(agg, cov.data(), H, W);
      } else {
        auto& slot = amortizers[plot + "/" + std::to_string(level)];
        if (!slot.first) {
          slot.first = std::make_unique<SceneBuilder>(table, spec_of(plot));
          slot.second = std::make_unique<Amortizer>(rt, pass, dt, *slot.first);
        }
        Amortizer& am = *slot.second;
        frames = level * level;
        for (int f = 0; f < frames; ++f) {
          auto t0 = Clock::now();
          FrameInfo info = am.render({}, level, Mode::Isotropic);
          RgbaImage img = shade(am.coverage(), W, H, shading);
          total += std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          raster += info.total_ms;
        }
      }
      std::cout << "ms=" << total / frames << " raster_ms=" << raster / frames << std::endl;
    }
  } catch (const std::exception& e) {
    std::cout << "error " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
