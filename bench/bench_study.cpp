// The parameter study (paper §4): speed against accuracy for every renderer, data set, resolution,
// amortization mode and level, and the image-space baselines at the same reduction.
//
// For each (renderer, data, size): 25 native frames (their median is t_native) and the native image,
// shaded, as the reference. For each (mode, level): an amortizer on a still camera runs 4 full cycles
// (4 a^2 frames isotropic, 4 a for the 1-D modes); every frame is timed (raster + reconstruction),
// and its shaded image is compared with the native one (SSIM and Delta E, amort/metrics.h) on the
// first cycle's frames and the last frame. The baselines render the same scene at the frame's low
// resolution, shade it and upscale it (nearest, bilinear, FSR 1); they are timed the same number of
// times and compared the same way. Native and amortized frames are interleaved: a native frame
// before each configuration, its median reported beside t_native.
//
//   bench_study --preset quick|full [--out DIR] [--renderers pcp,splom] [--data iris,flights-100k,...]
//               [--sizes 853x480,...] [--modes off,isotropic,horizontal,vertical] [--levels 2,3,...]
//               [--cycles 4] [--native-frames 25] [--compare cycle|ends] [--baselines yes|no]
// --compare ends compares only the first frame, the first converged one (a^2 - 1) and the last:
// for timing sweeps at large sizes, where comparing every frame of a cycle costs more than the frames.
// The full preset compares every frame of the first cycle at 1920x1080 only, the ends elsewhere
// (--compare given: that rule for every size).
// Writes DIR/study.json (everything, with the device, the commit and the settings), DIR/study.csv
// (one row per configuration) and DIR/frames.csv (one row per timed or compared frame).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/bench_util.h"
#include "bench/synthetic.h"

#include "amort/amortizer.h"
#include "amort/baselines.h"
#include "amort/metrics.h"
#include "host/error.h"
#include "host/image_io.h"
#include "host/table.h"
#include "raster/shade.h"

using namespace amortile;
using Clock = std::chrono::steady_clock;
using bench::split;

namespace {

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

std::string commit() {
  std::string out;
  if (FILE* p = popen("git -C " AMORTILE_SOURCE_DIR " describe --always --dirty 2>/dev/null", "r")) {
    char buf[128];
    while (fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out.empty() ? "unknown" : out;
}

struct DataSet {
  std::string name;
  std::unique_ptr<Table> table;
  std::vector<std::string> columns;
};

DataSet load_data(const std::string& name) {
  DataSet d;
  d.name = name;
  const std::string dir = AMORTILE_SOURCE_DIR "/data/";
  if (name == "iris") {
    d.table = std::make_unique<Table>(load_table(dir + "iris.csv"));
    d.columns = {"sepal_length", "sepal_width", "petal_length", "petal_width"};
  } else if (name == "flights-100k" || name == "flights-3m") {
    d.table = std::make_unique<Table>(load_table(dir + (name == "flights-3m" ? "flights-3m.csv.gz" : "flights-100k.csv")));
    d.columns = {"day", "hour", "delay", "distance"};
  } else if (name.rfind("synthetic-", 0) == 0) {
    // synthetic-10m: 10,485,760 rows (10 * 2^20); synthetic-N: N rows.
    std::string n = name.substr(10);
    std::size_t rows = n.back() == 'm' ? std::stoull(n.substr(0, n.size() - 1)) << 20 : std::stoull(n);
    d.table = std::make_unique<Table>(bench::synthetic_table(rows));
    d.columns = {"c0", "c1", "c2", "c3"};
  } else {
    throw InputError("unknown data set '" + name + "'; use iris, flights-100k, flights-3m or synthetic-10m");
  }
  return d;
}

struct Preset {
  std::string renderers, data, sizes, modes, levels;
  int cycles = 4, native_frames = 25;
  // Heavy data sets run a subset (full preset, under an hour on a 2-core CPU).
  std::map<std::string, std::string> levels_for, modes_for, sizes_for;
  // Sizes compared at the ends of the cycle only (their per-frame SSIM curves are not charted).
  std::string ends_only_sizes;
};

Preset preset(const std::string& name) {
  Preset p;
  if (name == "quick") {
    p.renderers = "pcp,splom";
    p.data = "iris,flights-100k";
    p.sizes = "853x480";
    p.modes = "off,isotropic,horizontal,vertical";
    p.levels = "2,4";
    return p;
  }
  if (name == "full") {
    p.renderers = "pcp,splom";
    p.data = "iris,flights-100k,flights-3m,synthetic-10m";
    p.sizes = "853x480,1280x720,1920x1080,2560x1440,3840x2160";
    p.modes = "off,isotropic,horizontal,vertical";
    p.levels = "2,3,4,5,6,7,8";
    for (const char* heavy : {"flights-3m", "synthetic-10m"}) {
      p.sizes_for[heavy] = "1920x1080";
      p.levels_for[heavy] = "2,4,8";
      p.modes_for[heavy] = "off,isotropic,horizontal";
    }
    p.sizes_for["iris"] = "1920x1080";
    // Per-frame quality (chart b) at 1920x1080; the other sizes serve the timing charts and the
    // first and converged frames. Comparing every frame of a cycle at 3840x2160 costs more than the frames.
    p.ends_only_sizes = "853x480,1280x720,2560x1440,3840x2160";
    return p;
  }
  throw InputError("--preset '" + name + "': use quick or full");
}

PlotSpec spec_for(const DataSet& d, const std::string& renderer, int W, int H) {
  PlotSpec s;
  s.kind = parse_plot(renderer);
  s.columns = d.columns;
  s.width = W;
  s.height = H;
  s.margin = 0;
  return s;
}

ShadeOptions shading() {
  ShadeOptions o;
  o.how = How::EqHist;
  o.cmap = "fire";
  o.background = {0, 0, 0, 255};   // opaque black: what a viewer shows, nothing to composite
  return o;
}

RgbaImage shade_acc(const std::vector<std::uint64_t>& acc, int W, int H) { return shade(to_coverage(acc), W, H, shading()); }

// Frames compared with the native image: the whole first cycle (up to 64 frames, then every
// other, then every fourth ...), and the last frame.
std::vector<int> compared_frames(int per_cycle, int frames, bool ends_only) {
  std::vector<int> f;
  if (ends_only) {
    f = {0};
    if (per_cycle - 1 > 0) f.push_back(per_cycle - 1);
    if (f.back() != frames - 1) f.push_back(frames - 1);
    return f;
  }
  int step = 1;
  for (int i = 0; i <= per_cycle && i < frames; i += step) {
    f.push_back(i);
    if (i >= 64 * step) step *= 2;
  }
  if (f.back() != frames - 1) f.push_back(frames - 1);
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  std::string preset_name = "quick", out_dir = ".", renderers, data, sizes, modes, levels, cycles_s, native_s;
  std::string compare = "cycle", baselines = "yes";
  if (!bench::parse_options(argc, argv,
                            {{"--preset", &preset_name}, {"--out", &out_dir}, {"--renderers", &renderers}, {"--data", &data},
                             {"--sizes", &sizes}, {"--modes", &modes}, {"--levels", &levels}, {"--cycles", &cycles_s},
                             {"--native-frames", &native_s}, {"--compare", &compare}, {"--baselines", &baselines}}))
    return 1;
  const bool compare_given = compare != "cycle";
  try {
    Preset p = preset(preset_name);
    // An option given on the command line replaces the preset's value and its per-data exceptions.
    auto override = [](std::string& field, const std::string& given, std::map<std::string, std::string>* per_data) {
      if (given.empty()) return;
      field = given;
      if (per_data) per_data->clear();
    };
    override(p.renderers, renderers, nullptr);
    override(p.sizes, sizes, &p.sizes_for);
    override(p.modes, modes, &p.modes_for);
    override(p.levels, levels, &p.levels_for);
    if (compare_given) p.ends_only_sizes.clear();   // --compare decides for every size
    if (!data.empty()) {   // other data sets: the preset's per-data exceptions no longer apply
      p.data = data;
      p.sizes_for.clear();
      p.modes_for.clear();
      p.levels_for.clear();
    }
    if (!cycles_s.empty()) p.cycles = std::stoi(cycles_s);
    if (!native_s.empty()) p.native_frames = std::stoi(native_s);

    Runtime rt;
    RasterPass pass(rt);
    UpscalePass upscale(rt);
    const std::string device = rt.device_label();
    std::cerr << "device: " << device << "\n";
    nlohmann::json doc;
    doc["device"] = device;
    doc["commit"] = commit();
    doc["preset"] = preset_name;
    doc["settings"] = {{"renderers", p.renderers}, {"data", p.data}, {"sizes", p.sizes}, {"modes", p.modes},
                       {"levels", p.levels}, {"cycles", p.cycles}, {"native_frames", p.native_frames},
                       {"shading", "eq_hist, fire, on black"}, {"compare", compare}, {"compare_ends_only_sizes", p.ends_only_sizes},
                       {"baselines", baselines}, {"ssim", "11x11 Gaussian sigma 1.5, valid windows, RGB mean"}};
    nlohmann::json configs = nlohmann::json::array();
    std::error_code ec;
    std::filesystem::create_directories(out_dir, ec);
    std::ofstream csv(out_dir + "/study.csv"), frames_csv(out_dir + "/frames.csv");
    if (!csv || !frames_csv) throw InputError("--out " + out_dir + ": cannot write study.csv and frames.csv there");
    csv << "renderer,data,rows,width,height,method,mode,level,frames,native_ms,frame_ms,alpha,first_ssim,"
           "first_de76,converged_ssim,converged_de76,converged_frame\n";
    frames_csv << "renderer,data,width,height,method,mode,level,frame,frame_ms,ssim,de76,de00\n";
    const auto t_start = Clock::now();

    for (const std::string& dname : split(p.data)) {
      DataSet d = load_data(dname);
      DeviceTable dt = upload_table(rt, *d.table);
      std::cerr << dname << ": " << d.table->rows << " rows\n";
      const std::string dsizes = p.sizes_for.count(dname) ? p.sizes_for[dname] : p.sizes;
      const std::string dlevels = p.levels_for.count(dname) ? p.levels_for[dname] : p.levels;
      const std::string dmodes = p.modes_for.count(dname) ? p.modes_for[dname] : p.modes;
      for (const std::string& renderer : split(p.renderers))
        for (const std::string& sz : split(dsizes)) {
          auto [W, H] = bench::size_of(sz);
          SceneBuilder scenes(*d.table, spec_for(d, renderer, W, H));
          const Scene scene = scenes.build({});
          const Lattice nat = native_lattice(W, H);
          auto native_frame = [&] {
            auto t0 = Clock::now();
            pass.render_device(dt, scene, nat);
            rt.queue().finish();
            return ms_since(t0);
          };
          native_frame();   // warm-up (kernels, buffers)
          std::vector<double> natives;
          for (int i = 0; i < p.native_frames; ++i) natives.push_back(native_frame());
          const double t_native = bench::median(natives);
          const RgbaImage native_img = shade_acc(pass.render(dt, scene, nat), W, H);
          const ReferenceImage ref(native_img);
          auto base = [&](const std::string& method, const std::string& mode, int level) {
            return nlohmann::json{{"renderer", renderer}, {"data", dname}, {"rows", d.table->rows}, {"width", W},
                                  {"height", H}, {"method", method}, {"mode", mode}, {"level", level}};
          };
          {
            nlohmann::json c = base("native", "off", 1);
            c["frame_ms"] = natives;
            c["native_ms"] = t_native;
            c["frame_ms_median"] = t_native;
            configs.push_back(c);
            csv << renderer << "," << dname << "," << d.table->rows << "," << W << "," << H << ",native,off,1,"
                << natives.size() << "," << t_native << "," << t_native << ",1,1,0,1,0,0\n";
          }
          std::cerr << "  " << renderer << " " << sz << ": native " << t_native << " ms\n";
          int classes_level = std::stoi(split(dlevels).front());
          for (const std::string& ls : split(dlevels))
            if (ls == "4") classes_level = 4;
          for (const std::string& ms : split(dmodes)) {
            if (ms == "off") continue;
            const Mode mode = parse_mode(ms);
            for (const std::string& ls : split(dlevels)) {
              const int a = std::stoi(ls);
              const LevelShape shape = level_shape(a, mode);
              const int per_cycle = shape.ax * shape.ay;
              const int frames = p.cycles * per_cycle;
              const std::vector<std::string> ends_sizes = split(p.ends_only_sizes);
              const bool ends = compare == "ends" || std::find(ends_sizes.begin(), ends_sizes.end(), sz) != ends_sizes.end();
              const std::vector<int> compare_at = compared_frames(per_cycle, frames, ends);
              const auto t_config = Clock::now();
              // The native frame interleaved before this configuration.
              const double native_now = native_frame();
              Amortizer am(rt, pass, dt, scenes);
              nlohmann::json c = base("amortized", ms, a);
              std::vector<double> times;
              nlohmann::json quality = nlohmann::json::array();
              std::size_t next = 0;
              int converged = -1;
              for (int f = 0; f < frames; ++f) {
                FrameInfo info = am.render({}, a, mode);
                times.push_back(info.total_ms);
                double ssim = -2, de76 = -1, de00 = -1;
                if (next < compare_at.size() && compare_at[next] == f) {
                  ++next;
                  const RgbaImage img = shade_acc(am.accumulation(), W, H);
                  ImageComparison q = ref.compare(img);
                  // (f) The Delta E classes of an a = 4 (else the first level's) first frame.
                  if (f == 0 && mode == Mode::Isotropic && a == classes_level) {
                    const std::string stem = out_dir + "/" + renderer + "-" + dname + "-" + sz;
                    write_image(stem + "-native.png", native_img);
                    write_image(stem + "-a" + ls + "-frame0.png", img);
                    write_image(stem + "-a" + ls + "-frame0-classes.png", delta_e_classes(q.delta_e76, W, H));
                  }
                  ssim = q.ssim;
                  de76 = q.delta_e76_mean;
                  de00 = q.delta_e00_mean;
                  if (converged < 0 && q.ssim == 1.0) converged = f;
                  quality.push_back({{"frame", f}, {"ssim", ssim}, {"de76", de76}, {"de00", de00}});
                }
                frames_csv << renderer << "," << dname << "," << W << "," << H << ",amortized," << ms << "," << a << ","
                           << f << "," << info.total_ms << ",";
                if (ssim > -2) frames_csv << ssim << "," << de76 << "," << de00 << "\n";
                else frames_csv << ",,\n";
              }
              // Mean over full cycles (every phase equally often), as the paper's alpha.
              double sum = 0;
              for (double t : times) sum += t;
              const double t_amort = sum / times.size();
              c["frame_ms"] = times;
              c["frame_ms_mean"] = t_amort;
              c["native_ms"] = t_native;
              c["native_ms_interleaved"] = native_now;
              c["alpha"] = t_native / t_amort;
              c["quality"] = quality;
              c["converged_frame"] = converged;
              c["converged_ms"] = converged < 0 ? -1.0 : [&] {
                double s = 0;
                for (int i = 0; i <= converged; ++i) s += times[i];
                return s;
              }();
              const std::size_t amortized_index = configs.size();
              configs.push_back(c);
              const auto& q0 = quality.front();
              const auto& ql = quality.back();
              csv << renderer << "," << dname << "," << d.table->rows << "," << W << "," << H << ",amortized," << ms << ","
                  << a << "," << frames << "," << t_native << "," << t_amort << "," << t_native / t_amort << ","
                  << q0["ssim"].get<double>() << "," << q0["de76"].get<double>() << "," << ql["ssim"].get<double>() << ","
                  << ql["de76"].get<double>() << "," << converged << "\n";
              std::cerr << "    " << ms << " a=" << a << ": " << t_amort << " ms/frame (alpha " << t_native / t_amort
                        << "), SSIM first " << q0["ssim"].get<double>() << ", converged at frame " << converged << "\n";

              // The baselines at the same low resolution: render low, shade, upscale.
              const int lw = (W + shape.ax - 1) / shape.ax, lh = (H + shape.ay - 1) / shape.ay;
              SceneBuilder low_scenes(*d.table, spec_for(d, renderer, lw, lh));
              const Scene low_scene = low_scenes.build({});
              // A baseline frame is the low frame (render + shade, shared by the three upscalers: one
              // render per repetition) plus its upscaling.
              const std::vector<Upscaler> upscalers = {Upscaler::Nearest, Upscaler::Bilinear, Upscaler::Fsr};
              std::vector<std::vector<double>> times_of(upscalers.size());
              std::vector<RgbaImage> ups(upscalers.size());
              const int reps = std::max(3, std::min(per_cycle, 9));
              for (int i = 0; i < reps && baselines == "yes"; ++i) {
                auto t0 = Clock::now();
                const RgbaImage low = shade_acc(pass.render(dt, low_scene, native_lattice(lw, lh)), lw, lh);
                const double t_low = ms_since(t0);
                for (std::size_t k = 0; k < upscalers.size(); ++k) {
                  auto t1 = Clock::now();
                  ups[k] = upscale.run(low, W, H, upscalers[k]);
                  times_of[k].push_back(t_low + ms_since(t1));
                }
              }
              for (std::size_t k = 0; k < upscalers.size() && baselines == "yes"; ++k) {
                const Upscaler u = upscalers[k];
                const std::vector<double>& bt = times_of[k];
                ImageComparison q = ref.compare(ups[k]);
                nlohmann::json b = base(upscaler_name(u), ms, a);
                b["frame_ms"] = bt;
                b["frame_ms_median"] = bench::median(bt);
                b["native_ms"] = t_native;
                b["alpha"] = t_native / bench::median(bt);
                b["quality"] = nlohmann::json::array({{{"frame", 0}, {"ssim", q.ssim}, {"de76", q.delta_e76_mean}, {"de00", q.delta_e00_mean}}});
                configs.push_back(b);
                csv << renderer << "," << dname << "," << d.table->rows << "," << W << "," << H << "," << upscaler_name(u)
                    << "," << ms << "," << a << "," << reps << "," << t_native << "," << bench::median(bt) << ","
                    << t_native / bench::median(bt) << "," << q.ssim << "," << q.delta_e76_mean << "," << q.ssim << ","
                    << q.delta_e76_mean << ",-1\n";
              }
              configs[amortized_index]["wall_s"] = ms_since(t_config) / 1000;   // with its baselines
            }
          }
        }
    }
    doc["configs"] = configs;
    doc["elapsed_s"] = ms_since(t_start) / 1000;
    std::ofstream(out_dir + "/study.json") << doc.dump(1) << "\n";
    std::cerr << "study: " << configs.size() << " configurations in " << ms_since(t_start) / 1000 << " s -> " << out_dir
              << "/study.{json,csv}, frames.csv\n";
  } catch (const std::exception& e) {
    std::cerr << "bench_study: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
