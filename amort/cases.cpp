#include "amort/cases.h"

#include <map>
#include <memory>

#include <chrono>
#include <algorithm>
#include <cmath>

#include "amort/baselines.h"
#include "amort/metrics.h"
#include "host/error.h"

namespace amortile {

using Clock = std::chrono::steady_clock;

static double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

const std::vector<std::string>& case_names() {
  static const std::vector<std::string> names = {
      "still",        "zoom-in-1",     "zoom-in-3",     "zoom-in-5-offcentre", "zoom-out-5-offcentre",
      "zoom-in-out-2", "fast-pan",     "pan-2-1",       "subpixel-pan",        "rows-filtered",
      "rows-filtered-announced",       "rows-filtered-moving", "rows-appended", "size-changed",
      "level-change-moving"};
  return names;
}

int case_scenes(const std::string& name) {
  if (name == "size-changed") return 3;
  return name.rfind("rows-", 0) == 0 ? 2 : 1;
}

std::vector<CaseFrame> case_path(const std::string& name, int W, int H, int a) {
  std::vector<CaseFrame> path;
  Camera cam;
  const int cycle = a * a;
  int level = 0;   // of the frames pushed next (0: the case's)
  auto hold = [&](int frames, int scene = 0) {
    for (int i = 0; i < frames; ++i) path.push_back({cam, scene, false, level});
  };
  auto zoom = [&](int frames, double f, double px, double py) {
    for (int i = 0; i < frames; ++i) {
      cam.zoom_about(f, px, py);
      path.push_back({cam, 0, false, level});
    }
  };
  auto pan = [&](int frames, double dx, double dy, int scene = 0) {
    for (int i = 0; i < frames; ++i) {
      cam.pan(dx, dy);
      path.push_back({cam, scene, false, level});
    }
  };
  const double cx = 0.5 * W, cy = 0.5 * H;
  if (name == "still") {
    hold(2 * cycle);
  } else if (name == "zoom-in-1") {
    zoom(40, 1.01, cx, cy);
    hold(cycle);
  } else if (name == "zoom-in-3") {
    zoom(30, 1.03, cx, cy);
    hold(cycle);
  } else if (name == "zoom-in-5-offcentre") {
    zoom(30, 1.05, 0.3 * W, 0.7 * H);
    hold(cycle);
  } else if (name == "zoom-out-5-offcentre") {
    cam.zoom_about(4.0, 0.7 * W, 0.3 * H);   // start zoomed in, so that zooming out stays in the data
    zoom(28, 1 / 1.05, 0.7 * W, 0.3 * H);
    hold(cycle);
  } else if (name == "zoom-in-out-2") {
    zoom(20, 1.02, cx, cy);
    zoom(20, 1 / 1.02, cx, cy);
    hold(cycle);
  } else if (name == "fast-pan") {
    // More than a whole image width per cycle: every frame brings in a band wider than a lattice cell.
    pan(2 * cycle, std::round(1.5 * W / cycle), 0);
    hold(cycle);
  } else if (name == "pan-2-1") {
    pan(2 * cycle, 2, 1);
    hold(cycle);
  } else if (name == "subpixel-pan") {
    pan(2 * cycle, 0.37, -0.21);
    hold(cycle);
  } else if (name == "rows-filtered" || name == "rows-filtered-announced") {
    hold(cycle + 4);
    const std::size_t change = path.size();
    hold(2 * cycle, 1);
    path[change].announce = name == "rows-filtered-announced";
  } else if (name == "rows-filtered-moving") {
    pan(cycle + 4, 2, 0);
    pan(2 * cycle, 2, 0, 1);
  } else if (name == "rows-appended") {   // the filtered rows first, then every row (unannounced)
    hold(cycle + 4, 1);
    hold(2 * cycle, 0);
  } else if (name == "size-changed") {    // point size 1 -> 2, line width 0 -> 1 (unannounced)
    hold(cycle + 4);
    hold(2 * cycle, 2);
  } else if (name == "level-change-moving") {
    // Panning (2, 1) a frame at level a; one frame at rest; level a / 2 at rest for its cycle, then
    // panning; level a again panning; at rest.
    const int b = std::max(1, a / 2);
    pan(cycle + 4, 2, 1);
    hold(1);
    level = b;
    hold(b * b);
    pan(2 * b * b + 3, 2, 1);
    level = 0;
    pan(cycle, 2, 1);
    hold(cycle);
  } else {
    std::string all;
    for (const auto& n : case_names()) all += (all.empty() ? "" : ", ") + n;
    throw InputError("unknown case '" + name + "'; use one of " + all);
  }
  return path;
}

PlotSpec case_spec(const Table& table, PlotSpec spec) {
  spec.margin = 0;
  const SceneBuilder full(table, spec);
  if (spec.kind == PlotKind::Scatter) {
    spec.x_range = full.ranges()[0];
    spec.y_range = full.ranges()[1];
  } else {
    spec.column_ranges = full.ranges();
  }
  return spec;
}

Table rows_at_or_below_median(const Table& t, const std::string& column) {
  int c = -1;
  for (std::size_t k = 0; k < t.columns.size(); ++k)
    if (t.columns[k].name == column) c = (int)k;
  if (c < 0) throw InputError("no column '" + column + "' to filter on");
  const float* col_c = t.columns[c].data();
  std::vector<float> v(col_c, col_c + t.rows);
  if (v.empty()) return t;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  const float median = v[v.size() / 2];
  std::vector<std::size_t> keep;
  for (std::size_t r = 0; r < t.rows; ++r)
    if (col_c[r] <= median) keep.push_back(r);
  Table out = t;
  for (auto& col : out.columns) {
    std::vector<float> nv(keep.size());
    for (std::size_t i = 0; i < keep.size(); ++i) nv[i] = col.data()[keep[i]];
    col.values = std::move(nv);
    col.external = nullptr;
    col.external_rows = 0;
    col.keep.reset();
  }
  out.rows = keep.size();
  return out;
}

const char* case_method_name(int m) {
  static const char* names[] = {"paper", "robust", "bilinear", "fsr"};
  return m >= 0 && m < kCaseMethods ? names[m] : "?";
}

std::vector<CaseFrameScore> run_case(Runtime& rt, RasterPass& pass, const std::vector<CaseScene>& scenes,
                                     const std::vector<CaseScene>& low_scenes, const std::vector<CaseFrame>& path,
                                     int a, const ShadeOptions& shading, float scale_tol,
                                     bool bilinear_fill, bool scale_clamp) {
  const PlotSpec& spec = scenes.at(0).scenes->spec();
  const int W = spec.width, H = spec.height, lw = W / a, lh = H / a;
  if (lw * a != W || lh * a != H) throw InputError("run_case: the size must be divisible by the level");
  Amortizer paper(rt, pass, *scenes[0].table, *scenes[0].scenes), robust(rt, pass, *scenes[0].table, *scenes[0].scenes);
  paper.set_rule(ReconRule::Paper);
  robust.set_rule(ReconRule::Robust);
  robust.set_scale_tolerance(scale_tol);
  robust.set_bilinear_fill(bilinear_fill);
  robust.set_scale_clamp(scale_clamp);
  UpscalePass upscale(rt);
  std::vector<CaseFrameScore> out;
  int shown = 0;
  std::map<std::pair<int, int>, std::unique_ptr<SceneBuilder>> other_lows;   // (scene, level) -> its layout
  for (std::size_t f = 0; f < path.size(); ++f) {
    const CaseFrame& cf = path[f];
    const int fa = cf.level > 0 ? cf.level : a;
    if (W % fa || H % fa) throw InputError("run_case: the size must be divisible by every frame's level");
    if (cf.scene != shown) {
      for (Amortizer* am : {&paper, &robust}) am->set_scene(*scenes.at(cf.scene).table, *scenes.at(cf.scene).scenes);
      shown = cf.scene;
    }
    if (cf.announce)
      for (Amortizer* am : {&paper, &robust}) am->refresh();
    const CaseScene& sc = scenes.at(cf.scene);
    const ReferenceImage ref(shade(to_coverage(pass.render(*sc.table, sc.scenes->build(cf.camera), native_lattice(W, H))),
                                   W, H, shading));
    CaseFrameScore s;
    s.frame = (int)f;
    auto score = [&](int m, const RgbaImage& img, double ms) {
      const ImageComparison q = ref.compare(img);
      s.ssim[m] = q.ssim;
      s.de76[m] = q.delta_e76_mean;
      s.ms[m] = ms;
    };
    for (int m : {kPaper, kRobust}) {
      Amortizer& am = m == kPaper ? paper : robust;
      const FrameInfo info = am.render(cf.camera, fa, Mode::Isotropic);
      score(m, shade(am.coverage(), W, H, shading), info.total_ms);
    }
    // The baselines: this frame's camera on the low-resolution layout (pixel p / a), shaded, upscaled.
    CaseScene low = low_scenes.at(cf.scene);
    if (fa != a) {
      std::unique_ptr<SceneBuilder>& b = other_lows[{cf.scene, fa}];
      if (!b) {
        PlotSpec ls = sc.scenes->spec();
        ls.width = W / fa;
        ls.height = H / fa;
        b = std::make_unique<SceneBuilder>(sc.scenes->table(), ls);
      }
      low.scenes = b.get();
    }
    const int fw = W / fa, fh = H / fa;
    const Camera low_cam{cf.camera.zoom, cf.camera.off_x / fa, cf.camera.off_y / fa};
    const auto t0 = Clock::now();
    const RgbaImage low_img =
        shade(to_coverage(pass.render(*low.table, low.scenes->build(low_cam), native_lattice(fw, fh))), fw, fh, shading);
    const double low_ms = ms_since(t0);
    for (int m : {kBilinear, kFsr}) {
      const auto t1 = Clock::now();
      const RgbaImage up = upscale.run(low_img, W, H, m == kBilinear ? Upscaler::Bilinear : Upscaler::Fsr);
      score(m, up, low_ms + ms_since(t1));
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace amortile
