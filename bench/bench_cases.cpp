// Where the method fails (amort/cases.h): every frame of every hard case -- zooms, pans faster than
// a cycle, sub-pixel pans, the first frames, scene changes announced or not -- for the paper's and
// the robust reconstruction, beside the bilinear and FSR upscales of the same frame's
// low-resolution native render; SSIM and mean Delta E*ab against the native render of the frame.
//
//   bench_cases [--data flights-100k|flights-3m|iris] [--renderers scatter,pcp,splom]
//               [--size 960x540] [--level 4] [--cases all|name,...] [--out DIR]
//               [--scale-tol 0.15] [--fill nearest|bilinear] [--off-scale clamp|drop]
//               (the robust rule's settings)
// color-by-changed*: coloured by the first letter of origin (22 regions), then of destination.
// Writes DIR/cases.csv (one row per frame and method) and DIR/cases.json (the device, the settings
// and per case and method: the mean and lowest SSIM, the frames below bilinear). Charts:
// bench/tools/plot_cases.py DIR.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/bench_util.h"

#include "amort/cases.h"
#include "host/error.h"
#include "host/table.h"

using namespace amortile;
using bench::split;


int main(int argc, char** argv) {
  std::string data = "flights-100k", renderers = "scatter,pcp", size = "960x540", level = "4", cases = "all", out_dir = ".";
  std::string tol = std::to_string(Amortizer::kScaleTolerance), fill = "nearest", stale = "clamp";
  if (!bench::parse_options(argc, argv,
                            {{"--data", &data}, {"--renderers", &renderers}, {"--size", &size}, {"--level", &level},
                             {"--cases", &cases}, {"--out", &out_dir}, {"--scale-tol", &tol}, {"--fill", &fill},
                             {"--off-scale", &stale}}))
    return 1;
  try {
    const auto [W, H] = bench::size_of(size);
    const int a = std::stoi(level);
    const std::string dir = AMORTILE_SOURCE_DIR "/data/";
    const std::string file = data == "flights-3m" ? "flights-3m.csv.gz" : data == "iris" ? "iris.csv" : "flights-100k.csv";
    if (data != "flights-100k" && data != "flights-3m" && data != "iris")
      throw InputError("--data '" + data + "': use flights-100k, flights-3m or iris");
    const bool iris = data == "iris";
    // color-by-changed*: coloured by the origin's region (first letter), then the destination's
    // (iris: by species, then by species again under another name).
    const std::string cat_src[2] = {iris ? "species" : "origin", iris ? "species" : "destination"};
    const Table table = with_first_letters(with_first_letters(load_table(dir + file), cat_src[0], "region_a"),
                                           cat_src[1], "region_b");
    const std::vector<std::string> cols4 = iris ? std::vector<std::string>{"sepal_length", "sepal_width", "petal_length", "petal_width"}
                                                : std::vector<std::string>{"day", "hour", "delay", "distance"};
    const Table table_f = rows_at_or_below_median(table, cols4[3]);
    const std::vector<std::string> names = cases == "all" ? case_names() : split(cases);

    Runtime rt;
    RasterPass pass(rt);
    const std::string device = rt.device_label();
    std::cerr << "device: " << device << "\n";
    const DeviceTable dt = upload_table(rt, table), dt_f = upload_table(rt, table_f);
    std::filesystem::create_directories(out_dir);
    std::ofstream csv(out_dir + "/cases.csv");
    if (!csv) throw InputError("--out " + out_dir + ": cannot write cases.csv there");
    csv << "case,renderer,frame,method,ssim,de76,frame_ms\n";
    nlohmann::json doc;
    doc["device"] = device;
    doc["settings"] = {{"data", data}, {"size", size}, {"level", a}, {"mode", "isotropic"},
                       {"shading", "eq_hist, fire, on black"}, {"scale_tolerance", std::stof(tol)}, {"robust_fill", fill},
                       {"robust_off_scale", stale}};
    nlohmann::json summary = nlohmann::json::array();
    ShadeOptions shading;
    shading.background = {0, 0, 0, 255};
    for (const std::string& renderer : split(renderers)) {
      PlotSpec spec;
      spec.kind = parse_plot(renderer);
      spec.columns = renderer == "scatter" ? std::vector<std::string>{cols4[3], cols4[2]} : cols4;
      spec.width = W;
      spec.height = H;
      spec = case_spec(table, spec);   // both scenes keep the full table's ranges
      PlotSpec low = spec;
      low.width = W / a;
      low.height = H / a;
      PlotSpec wide = spec, wide_low = low;   // size-changed: points of size 2, lines of width 1
      (spec.kind == PlotKind::Pcp ? wide.line_width : wide.point_size) = spec.kind == PlotKind::Pcp ? 1.0f : 2.0f;
      (spec.kind == PlotKind::Pcp ? wide_low.line_width : wide_low.point_size) = spec.kind == PlotKind::Pcp ? 1.0f : 2.0f;
      const SceneBuilder s0(table, spec), s1(table_f, spec), s2(table, wide), l0(table, low), l1(table_f, low),
          l2(table, wide_low);
      std::vector<CaseScene> scenes = {{&dt, &s0}, {&dt_f, &s1}, {&dt, &s2}},
                             lows = {{&dt, &l0}, {&dt_f, &l1}, {&dt, &l2}};
      for (const char* cat : {"region_a", "region_b"}) {
        const int c = (int)table.column_index(cat);
        const std::size_t ncat = table.columns[(std::size_t)c].categories.size();
        scenes.push_back({&dt, &s0, c, ncat});
        lows.push_back({&dt, &l0, c, ncat});
      }
      for (const std::string& name : names) {
        const auto path = case_path(name, W, H, a);
        // A case whose levels do not divide the size (level-16 at 960x540) is skipped, by name.
        bool fits = true;
        for (const CaseFrame& cf : path) {
          const int fa = cf.level > 0 ? cf.level : a;
          fits = fits && (cf.width > 0 ? cf.width : W) % fa == 0 && (cf.height > 0 ? cf.height : H) % fa == 0;
        }
        if (!fits) {
          std::cerr << renderer << " " << name << ": skipped (--size " << size
                    << " is not divisible by each of its levels; 480x272 is)\n";
          continue;
        }
        const auto scores = run_case(rt, pass, scenes, lows, path, a, shading, std::stof(tol), fill == "bilinear",
                                       stale == "clamp");
        nlohmann::json c{{"case", name}, {"renderer", renderer}, {"frames", scores.size()}};
        for (int m = 0; m < kCaseMethods; ++m) {
          double sum = 0, lo = 2, ms = 0;
          int below = 0;
          for (const auto& s : scores) {
            sum += s.ssim[m];
            lo = std::min(lo, s.ssim[m]);
            ms += s.ms[m];
            below += s.ssim[m] < s.ssim[kBilinear];
            csv << name << "," << renderer << "," << s.frame << "," << case_method_name(m) << "," << s.ssim[m] << ","
                << s.de76[m] << "," << s.ms[m] << "\n";
          }
          c[case_method_name(m)] = {{"mean_ssim", sum / scores.size()}, {"min_ssim", lo},
                                    {"frames_below_bilinear", below}, {"mean_ms", ms / scores.size()}};
        }
        std::cerr << renderer << " " << name << ": mean SSIM paper " << c["paper"]["mean_ssim"].get<double>() << " robust "
                  << c["robust"]["mean_ssim"].get<double>() << " bilinear " << c["bilinear"]["mean_ssim"].get<double>()
                  << " fsr " << c["fsr"]["mean_ssim"].get<double>() << "; frames below bilinear: paper "
                  << c["paper"]["frames_below_bilinear"].get<int>() << ", robust "
                  << c["robust"]["frames_below_bilinear"].get<int>() << " of " << scores.size() << "\n";
        summary.push_back(c);
      }
    }
    doc["cases"] = summary;
    std::ofstream(out_dir + "/cases.json") << doc.dump(1) << "\n";
  } catch (const std::exception& e) {
    std::cerr << "bench_cases: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
