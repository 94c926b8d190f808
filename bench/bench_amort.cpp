// Amortization benchmark: acceleration alpha = t_native / t_amortized, the mean amortized frame time
// over full cycles (the paper's protocol uses 4 cycles: --cycles 4), against the median of three native
// frames timed in the same run (before, half-way through and after the amortized frames), and the
// reconstruction time on its own.
// --pan DX,DY moves the camera by whole pixels every amortized frame (a pan; 0,0: a static view).
// Each plot first warms up (kernel builds and PoCL's first launch per work-group size are one-time
// costs of a process), untimed. Also reported: the one-time sort of a zoom level (segment buckets
// for width-0 lines, point buckets per level shape for points), which a zoom pays again. Native is
// the fastest of the paths the project has for the view: from the rows, for width-0 lines from the
// sorted segments, for 1-pixel points from the points counted per native pixel once per zoom.
// --zoom F instead times a continuous zoom: per plot and level, a cycle still, 30 frames zoomed by F
// per frame about the centre, then a cycle still again, frame by frame interleaved between the
// amortizer (its sorts wait for a settled zoom) and one that sorts at every zoom (the behaviour
// before), beside native frames from the rows at the zoomed views; medians per phase.
//   bench_amort [--data PATH] [--plots pcp,splom] [--sizes 1920x1080] [--levels 2,4,8]
//               [--modes isotropic,horizontal,vertical] [--cycles N] [--pan 0,0] [--zoom 1.02]
//               [--out bench_amort.json]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bench/bench_util.h"

#include "amort/amortizer.h"
#include "amort/segment_buckets.h"
#include "host/table.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

using bench::split;

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", out = "bench_amort.json";
  std::string plots = "pcp,splom", sizes = "1920x1080", levels = "2,4,8", modes = "isotropic";
  std::string cycles_s = "4", pan_s = "0,0", zoom_s = "";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--plots", &plots}, {"--sizes", &sizes}, {"--levels", &levels},
                                         {"--modes", &modes}, {"--cycles", &cycles_s}, {"--pan", &pan_s},
                                         {"--zoom", &zoom_s}, {"--out", &out}}))
    return 1;
  const int cycles = std::stoi(cycles_s);
  const auto pan_v = split(pan_s);
  if (pan_v.size() != 2) {
    std::cerr << "--pan wants DX,DY (whole pixels per frame)\n";
    return 1;
  }
  const int pan_x = std::stoi(pan_v[0]), pan_y = std::stoi(pan_v[1]);
  Table table = load_table(data);
  Runtime rt;
  DeviceTable dt = upload_table(rt, table);
  RasterPass pass(rt);
  std::cerr << "device: " << rt.device_label() << "\n";
  nlohmann::json results = nlohmann::json::array();
  for (auto& sz : split(sizes)) {
    auto [W, H] = bench::size_of(sz);
    for (auto& plot : split(plots)) {
      SceneBuilder scenes(table, bench::flights_spec(parse_plot(plot), W, H));
      const Scene scene = scenes.build({});
      {   // warm-up: every kernel and work-group size the timed frames use, untimed
        pass.render(dt, scene, native_lattice(W, H));
        Amortizer warm(rt, pass, dt, scenes);
        Camera c;
        for (int f = 0; f < 6; ++f) warm.render(c, 2, Mode::Isotropic);
        c.pan(1, 1);
        warm.render(c, 2, Mode::Isotropic);
      }
      if (!zoom_s.empty()) {
        const double zf = std::stod(zoom_s);
        for (auto& ls : split(levels)) {
          const int a = std::stoi(ls);
          Amortizer lazy(rt, pass, dt, scenes), eager(rt, pass, dt, scenes);
          eager.set_eager_sort(true);
          std::map<std::string, std::vector<double>> t;   // phase/variant -> frame ms
          Camera cam;
          auto frame = [&](const std::string& phase) {
            t[phase + "/lazy"].push_back(lazy.render(cam, a, Mode::Isotropic).total_ms);
            t[phase + "/eager"].push_back(eager.render(cam, a, Mode::Isotropic).total_ms);
          };
          for (int f = 0; f < 2 * a * a; ++f) frame(f < a * a ? "warm" : "still");
          for (int f = 0; f < 30; ++f) {
            cam.zoom_about(zf, W / 2.0, H / 2.0);
            frame("zooming");
            if (f % 10 == 5) {
              const auto t0 = Clock::now();
              pass.render(dt, scenes.build(cam), native_lattice(W, H));
              t["zooming/native"].push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
            }
          }
          for (int f = 0; f < a * a; ++f) frame("after");
          nlohmann::json j = {{"device", rt.device_label()}, {"plot", plot}, {"width", W}, {"height", H},
                              {"level", a}, {"zoom_per_frame", zf}, {"sorts", lazy.sorts()},
                              {"eager_sorts", eager.sorts()}};
          for (auto& [k, v] : t) j[k + "_median_ms"] = bench::median(v);
          results.push_back(j);
          std::printf("%-6s %-10s a=%d zoom %.3f/frame: still %.1f | zooming %.1f (sorting every zoom %.1f; native "
                      "from rows %.1f) | after %.1f (sorting every zoom %.1f) ms; sorts %ld (every zoom %ld)\n",
                      plot.c_str(), sz.c_str(), a, zf, bench::median(t["still/lazy"]), bench::median(t["zooming/lazy"]),
                      bench::median(t["zooming/eager"]), bench::median(t["zooming/native"]),
                      bench::median(t["after/lazy"]), bench::median(t["after/eager"]), lazy.sorts(), eager.sorts());
          std::fflush(stdout);
        }
        continue;
      }
      for (auto& ls : split(levels))
        for (auto& ms : split(modes)) {
          const int a = std::stoi(ls);
          const Mode mode = parse_mode(ms);
          // Native frames interleaved with the amortized ones: before, half-way and after; their median.
          // Native is the faster of two paths: the table's rows (render), and for width-0 lines the
          // segments sorted once per zoom (SegmentBuckets, built outside the timing, as a native
          // renderer of an interactive view could keep them); both are timed each time.
          SegmentBuckets segs(rt);
          auto tb = Clock::now();
          const bool have_segs = segs.build(dt, scene, Camera{});
          const double sort_ms = std::chrono::duration<double, std::milli>(Clock::now() - tb).count();
          // For 1-pixel points, the native frame from the points counted per pixel once per zoom
          // (PointBuckets of the native lattice: its one class's bins), a pan's frame without the rows.
          PointBuckets native_bins(rt);
          tb = Clock::now();
          const bool have_bins = native_bins.build(dt, scene, Camera{}, LevelShape{1, 1}) && native_bins.binned() > 0;
          const double bin_ms = std::chrono::duration<double, std::milli>(Clock::now() - tb).count();
          std::vector<double> rows_ms, segs_ms, bins_ms;
          auto native_frame = [&] {
            auto t0 = Clock::now();
            pass.render(dt, scene, native_lattice(W, H));
            const double t_rows = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
            rows_ms.push_back(t_rows);
            if (have_bins) {
              t0 = Clock::now();
              native_bins.render(pass, Camera{}, native_lattice(W, H));
              rt.queue().finish();
              bins_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
              return std::min(t_rows, bins_ms.back());
            }
            if (!have_segs) return t_rows;
            t0 = Clock::now();
            segs.render(pass, scene, Camera{}, native_lattice(W, H));
            rt.queue().finish();
            const double t_segs = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
            segs_ms.push_back(t_segs);
            return std::min(t_rows, t_segs);
          };
          std::vector<double> natives = {native_frame()};
          double point_sort_ms = 0;
          if (scene.primitive == Scene::Primitive::Points) {
            PointBuckets pb(rt);
            const auto t0 = Clock::now();
            if (pb.build(dt, scene, Camera{}, level_shape(a, mode)))
              point_sort_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          }
          Amortizer am(rt, pass, dt, scenes);
          const int per_cycle = mode == Mode::Isotropic ? a * a : a;
          double total = 0, recon = 0;
          const int frames = cycles * per_cycle;
          for (int f = 0; f < frames; ++f) {
            if (f == frames / 2) natives.push_back(native_frame());
            Camera cam;
            cam.pan((double)pan_x * f, (double)pan_y * f);
            FrameInfo info = am.render(cam, a, mode);
            total += info.total_ms;
            recon += info.reconstruct_ms;
          }
          natives.push_back(native_frame());
          const double native_ms = bench::median(natives);
          const double mean = total / frames;
          nlohmann::json j = {{"device", rt.device_label()}, {"plot", plot}, {"width", W}, {"height", H},
                              {"level", a}, {"mode", ms}, {"frames", frames}, {"native_ms", native_ms},
                              {"native_rows_ms", bench::median(rows_ms)},
                              {"native_sorted_segments_ms", segs_ms.empty() ? 0.0 : bench::median(segs_ms)},
                              {"segment_sort_ms", have_segs ? sort_ms : 0.0}, {"point_sort_ms", point_sort_ms},
                              {"native_binned_ms", bins_ms.empty() ? 0.0 : bench::median(bins_ms)},
                              {"native_bin_ms", have_bins ? bin_ms : 0.0},
                              {"alpha_vs_rows", bench::median(rows_ms) / mean},
                              {"pan_px", {pan_x, pan_y}},
                              {"amortized_mean_ms", mean}, {"reconstruct_mean_ms", recon / frames},
                              {"alpha", native_ms / mean}};
          results.push_back(j);
          if (!segs_ms.empty())
            std::printf("       native from rows %8.1f ms, from sorted segments %8.1f ms (medians); sorting them %.1f ms\n",
                        bench::median(rows_ms), bench::median(segs_ms), sort_ms);
          if (point_sort_ms > 0) std::printf("       sorting the points by class once: %.1f ms\n", point_sort_ms);
          if (!bins_ms.empty())
            std::printf("       native from rows %8.1f ms, from the points counted per pixel %8.1f ms (medians); "
                        "counting them %.1f ms; alpha against the rows %.2f\n",
                        bench::median(rows_ms), bench::median(bins_ms), bin_ms, bench::median(rows_ms) / mean);
          std::printf("%-6s %-10s a=%d %-10s native %8.1f ms  amortized %8.1f ms  alpha %5.2f  reconstruct %6.2f ms (%.1f%% of native)\n",
                      plot.c_str(), sz.c_str(), a, ms.c_str(), native_ms, mean, native_ms / mean, recon / frames,
                      100.0 * recon / frames / native_ms);
          std::fflush(stdout);
        }
    }
  }
  std::ofstream(out) << nlohmann::json({{"device", rt.device_label()}, {"data", data}, {"cycles", cycles},
                                        {"results", results}}).dump(2)
                     << "\n";
  return 0;
}
