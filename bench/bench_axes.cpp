// The cost of `--axes` per image against the render and the shading of the same image: flights-3m
// scatter (distance x delay), SPLOM and PCP of day, hour, delay, distance at --size. Per round, the
// render (the native raster pass, read back), the shading (to_coverage + eq_hist) and the axes
// (scene_ticks + draw_axes: ticks, frame, labels, colour bar) run one after the other, interleaved
// over the plots; medians of --rounds. The first draw_axes of the process (glyphs not yet cached)
// is reported apart.
//   bench_axes [--data PATH] [--size 1920x1080] [--rounds 9]
#include <chrono>
#include <cstdio>
#include <iostream>

#include "bench/bench_util.h"

#include "host/table.h"
#include "raster/axes.h"
#include "raster/raster_pass.h"
#include "raster/shade.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

namespace {
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }
}  // namespace

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", size = "1920x1080", rounds_s = "9";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--size", &size}, {"--rounds", &rounds_s}})) return 1;
  Table table = load_table(data);
  Runtime rt;
  DeviceTable dt = upload_table(rt, table);
  RasterPass pass(rt);
  auto [W, H] = bench::size_of(size);
  struct Plot {
    const char* name;
    std::unique_ptr<SceneBuilder> scenes;
    std::vector<double> render_ms, shade_ms, axes_ms;
    double first_axes_ms = 0;
  };
  std::vector<Plot> plots;
  for (const char* name : {"scatter", "splom", "pcp"}) {
    PlotSpec spec = bench::flights_spec(parse_plot(name), W, H);
    spec.margin = -1;   // the layout's default, as `render` uses it
    if (spec.kind == PlotKind::Scatter) {
      spec.y_range = {{-60.0, 180.0}};
    }
    plots.push_back({name, std::make_unique<SceneBuilder>(table, spec), {}, {}, {}, 0});
  }
  ShadeOptions o;
  o.how = How::EqHist;
  o.cmap = "fire";
  const int rounds = std::stoi(rounds_s);
  for (int r = -1; r < rounds; ++r) {   // round -1: warm-up (kernels, first glyphs)
    for (Plot& p : plots) {
      const Scene scene = p.scenes->build({});
      auto t0 = Clock::now();
      const auto acc = pass.render(dt, scene, native_lattice(W, H));
      const double render_ms = ms_since(t0);
      t0 = Clock::now();
      ShadeScale scale;
      const RgbaImage img = shade(to_coverage(acc), W, H, o, &scale);
      const double shade_ms = ms_since(t0);
      t0 = Clock::now();
      Decorations deco;
      deco.scale = &scale;
      deco.cmap = o.cmap;
      const AxesImage out = draw_axes(img, scene, scene_ticks(scene, *p.scenes, table, axes_font_px(W, H)), deco);
      const double axes_ms = ms_since(t0);
      if (out.image.width <= W) return 2;
      if (r < 0) {
        p.first_axes_ms = axes_ms;
        continue;
      }
      p.render_ms.push_back(render_ms);
      p.shade_ms.push_back(shade_ms);
      p.axes_ms.push_back(axes_ms);
    }
  }
  std::printf("device %s, flights-3m at %s, medians of %d rounds\n", rt.device_label().c_str(), size.c_str(), rounds);
  std::printf("plot,render_ms,shade_ms,axes_ms,axes_vs_render_and_shade,first_axes_ms\n");
  for (const Plot& p : plots) {
    const double rm = bench::median(p.render_ms), sm = bench::median(p.shade_ms), am = bench::median(p.axes_ms);
    std::printf("%s,%.2f,%.2f,%.3f,%.4f,%.2f\n", p.name, rm, sm, am, am / (rm + sm), p.first_axes_ms);
  }
  return 0;
}
