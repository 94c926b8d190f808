// Shading cost per image: an accumulation of flights-3m (scatter distance x delay, SPLOM or PCP) turned into float coverage
// and shaded with eq_hist (the peers' shading), timed apart; medians of --rounds. The shading into a
// fresh image (shade: a one-off render) and into the last round's (shade_into: a view's next frame).
//   bench_shade [--data PATH] [--plot splom] [--size 1920x1080] [--line-width 0] [--rounds 7] [--threads 1,2,0]
// --threads: shade_into also with ShadeOptions::threads at each of these, interleaved (0: automatic).
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>

#include "bench/bench_util.h"

#include "host/table.h"
#include "raster/raster_pass.h"
#include "raster/shade.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", plot = "splom", size = "1920x1080", rounds_s = "7", line_width = "0", threads = "";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--plot", &plot}, {"--size", &size}, {"--rounds", &rounds_s},
                                         {"--line-width", &line_width}, {"--threads", &threads}}))
    return 1;
  Table table = load_table(data);
  Runtime rt;
  DeviceTable dt = upload_table(rt, table);
  RasterPass pass(rt);
  auto [W, H] = bench::size_of(size);
  PlotSpec spec = bench::flights_spec(parse_plot(plot), W, H);
  spec.line_width = std::stof(line_width);
  SceneBuilder scenes(table, spec);
  const auto acc = pass.render(dt, scenes.build({}), native_lattice(W, H));
  ShadeOptions o;
  o.how = How::EqHist;
  o.cmap = "fire";
  std::vector<double> cov_ms, shade_ms, into_ms;
  std::map<std::string, std::vector<double>> by_threads;
  RgbaImage reused;
  for (int r = 0; r < std::stoi(rounds_s); ++r) {
    auto t0 = Clock::now();
    const auto cov = to_coverage(acc);
    auto t1 = Clock::now();
    const RgbaImage img = shade(cov, W, H, o);
    auto t2 = Clock::now();
    shade_into(reused, cov, W, H, o);
    auto t3 = Clock::now();
    if (reused.pixels != img.pixels) throw std::runtime_error("shade_into differs from shade");
    cov_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    shade_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    into_ms.push_back(std::chrono::duration<double, std::milli>(t3 - t2).count());
    for (const std::string& t : bench::split(threads)) {   // interleaved
      ShadeOptions ot = o;
      ot.threads = (unsigned)std::stoul(t);
      const auto a = Clock::now();
      shade_into(reused, cov, W, H, ot);
      by_threads[t].push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
      if (reused.pixels != img.pixels) throw std::runtime_error("shade_into on " + t + " threads differs");
    }
  }
  std::printf("device %s, %s (line width %s) %s: to_coverage %.2f ms, shade (eq_hist) %.2f ms, "
              "shade_into a reused image %.2f ms (medians)\n", rt.device_label().c_str(), plot.c_str(), line_width.c_str(),
              size.c_str(), bench::median(cov_ms), bench::median(shade_ms), bench::median(into_ms));
  for (const auto& [t, ms] : by_threads) std::printf("  shade_into, threads %s: %.2f ms\n", t.c_str(), bench::median(ms));
  return 0;
}
