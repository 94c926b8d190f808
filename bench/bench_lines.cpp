// Lattice frames of width-0 PCP lines: which way of finding a segment's samples pays at each level.
// Variants, interleaved round by round in one process on the same frames:
//   step  - walk every lattice column of the major axis (L / sa steps) and test the minor axis;
//   jump  - from hit to hit with the three-distance return map (L / (sa sb) hits), the map and the
//           first hit found per segment (Euclid's algorithm and a short walk);
//   table - the same hits, the map and first hit looked up in the frame's walk table, two segments'
//           walks interleaved;
//   lists - no walk: the frame lists each (pair, dy, y0 mod stride) class's hits once, and a segment
//           reads its list (the default).
// Level 1 (the native lattice) compares the native walk (four interleaved chains, "step") with hit
// lists ("lists"); the other variants equal "step" there.
// Each round renders every variant on the same isotropic phases; medians per variant and level.
//   bench_lines [--data PATH] [--size 1920x1080] [--levels 2,3,4,6,8] [--rounds 3] [--phases 4]
//               [--mode isotropic|vertical|horizontal] [--out bench_lines.json]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "bench/bench_util.h"

#include "amort/sampling.h"
#include "host/table.h"
#include "raster/raster_pass.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  std::string data = AMORTILE_SOURCE_DIR "/data/flights-3m.csv.gz", size = "1920x1080", levels = "2,3,4,6,8";
  std::string out = "bench_lines.json";
  std::string rounds_s = "3", phases_s = "4", mode_s = "isotropic";
  if (!bench::parse_options(argc, argv, {{"--data", &data}, {"--size", &size}, {"--levels", &levels},
                                         {"--rounds", &rounds_s}, {"--phases", &phases_s}, {"--mode", &mode_s},
                                         {"--out", &out}}))
    return 1;
  const int rounds = std::stoi(rounds_s), phases = std::stoi(phases_s);
  const Mode mode = parse_mode(mode_s);
  Table table = load_table(data);
  Runtime rt;
  DeviceTable dt = upload_table(rt, table);
  auto [W, H] = bench::size_of(size);
  SceneBuilder scenes(table, bench::flights_spec(PlotKind::Pcp, W, H));
  const Scene scene = scenes.build({});
  struct Variant { const char* name; int min_stride; bool lists; const char* defines; };   // defines: kernel variants
  const std::vector<Variant> variants = {
      {"step", 0, false, "-DAT_LINES_STEP"}, {"jump", 0, false, ""}, {"table", 2, false, ""}, {"lists", 2, true, ""}};
  std::vector<std::unique_ptr<RasterPass>> passes;
  for (auto& v : variants) {
    RasterConfig c;
    c.jump_min_stride = v.min_stride;
    c.defines = v.defines;
    c.hit_list_max = v.lists ? c.hit_list_max : 0;
    c.hit_lists_native = v.lists;
    passes.push_back(std::make_unique<RasterPass>(rt, c));
  }
  std::cerr << "device: " << rt.device_label() << "\n";
  nlohmann::json results = nlohmann::json::array();
  for (auto& ls : bench::split(levels)) {
    const int a = std::stoi(ls);
    const LevelShape shape = level_shape(a, mode);
    auto seq = sampling_sequence(shape.ax, shape.ay);
    seq.resize(std::min<std::size_t>(seq.size(), (std::size_t)phases));
    std::vector<std::vector<double>> ms(variants.size());
    std::vector<std::vector<std::uint64_t>> first(variants.size());
    for (int r = 0; r <= rounds; ++r)   // round 0 warms up (kernel builds, tables)
      for (std::size_t v = 0; v < variants.size(); ++v)
        for (auto [px, py] : seq) {
          Lattice lat = frame_lattice(W, H, shape, px, py);
          auto t0 = Clock::now();
          auto u = passes[v]->render(dt, scene, lat);
          double t = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          if (r > 0) ms[v].push_back(t);
          if (r == 0 && px == seq[0].first && py == seq[0].second) first[v] = std::move(u);
        }
    nlohmann::json row = {{"level", a}, {"mode", mode_s}, {"device", rt.device_label()}, {"frames_per_variant", ms[0].size()}};
    std::printf("a=%d", a);
    const double step_med = bench::median(ms[0]);
    for (std::size_t v = 0; v < variants.size(); ++v) {
      const double med = bench::median(ms[v]);
      row[variants[v].name] = {{"median_ms", med}, {"ratio_to_step", med / step_med},
                               {"same_bits_as_step", first[v] == first[0]}};
      std::printf("  %s %8.1f ms (%.2fx)%s", variants[v].name, med, step_med / med, first[v] == first[0] ? "" : " DIFFERS");
    }
    std::printf("\n");
    std::fflush(stdout);
    results.push_back(row);
  }
  std::ofstream(out) << nlohmann::json({{"device", rt.device_label()}, {"data", data}, {"size", size},
                                        {"rounds", rounds}, {"results", results}}).dump(2)
                     << "\n";
  return 0;
}
