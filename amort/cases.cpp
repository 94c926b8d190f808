#include "amort/cases.h"

#include <map>
#include <tuple>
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
      "level-change-moving", "level-change-early", "mode-change-moving", "level-16", "resize", "color-by-changed",
      "color-by-changed-moving"};
  return names;
}

int case_scenes(const std::string& name) {
  if (name.rfind("color-by-", 0) == 0) return 5;
  if (name == "size-changed") return 3;
  return name.rfind("rows-", 0) == 0 ? 2 : 1;
}

std::vector<CaseFrame> case_path(const std::string& name, int W, int H, int a) {
  std::vector<CaseFrame> path;
  Camera cam;
  const int cycle = a * a;
  int level = 0;              // of the frames pushed next (0: the case's)
  int width = 0, height = 0;  // likewise their size
  Mode mode = Mode::Isotropic;
  auto hold = [&](int frames, int scene = 0) {
    for (int i = 0; i < frames; ++i) path.push_back({cam, scene, false, level, width, height, mode});
  };
  auto zoom = [&](int frames, double f, double px, double py) {
    for (int i = 0; i < frames; ++i) {
      cam.zoom_about(f, px, py);
      path.push_back({cam, 0, false, level, width, height, mode});
    }
  };
  auto pan = [&](int frames, double dx, double dy, int scene = 0) {
    for (int i = 0; i < frames; ++i) {
      cam.pan(dx, dy);
      path.push_back({cam, scene, false, level, width, height, mode});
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
  } else if (name == "level-change-early") {
    // Level changes before a cycle completes, panning (2, 1) a frame: 5 frames at level a, 2 at
    // a / 2, 3 at a again; at rest.
    const int b = std::max(1, a / 2);
    pan(5, 2, 1);
    level = b;
    pan(2, 2, 1);
    level = 0;
    pan(3, 2, 1);
    hold(cycle);
  } else if (name == "mode-change-moving") {
    // Panning (2, 1) a frame: isotropic a x a, then vertical (1 x a: a cycle of a frames) and at
    // rest, horizontal (a x 1), isotropic again; at rest.
    pan(cycle + 4, 2, 1);
    mode = Mode::Vertical;
    pan(a + 3, 2, 1);
    hold(a);
    mode = Mode::Horizontal;
    pan(a + 1, 2, 1);
    mode = Mode::Isotropic;
    pan(cycle, 2, 1);
    hold(cycle);
  } else if (name == "level-16") {   // a = 16 (W and H divisible by 16): panning (3, -2), at rest
    level = 16;
    pan(64, 3, -2);
    hold(256);
  } else if (name == "resize") {
    // A window resize while panning (2, -1): W x H, then about 3/4 x 2/3 of it (multiples of a),
    // then W x H again; at rest.
    // (Up, not down: panning down moved flights' dense band of small delays out of a 136-pixel view
    // within 20 frames, leaving a few scattered outliers.)
    pan(cycle + 4, 2, -1);
    width = std::max(a, W * 3 / 4 / a * a);
    height = std::max(a, H * 2 / 3 / a * a);
    pan(cycle, 2, -1);
    width = height = 0;
    pan(4, 2, -1);
    hold(cycle);
  } else if (name == "color-by-changed") {   // coloured by one column, then another (camera still)
    hold(cycle + 4, 3);
    hold(2 * cycle, 4);
  } else if (name == "color-by-changed-moving") {   // the same while panning (2, 0)
    pan(cycle + 4, 2, 0, 3);
    pan(2 * cycle, 2, 0, 4);
    hold(cycle, 4);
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

Table with_first_letters(const Table& t, const std::string& column, const std::string& name) {
  const std::size_t c = t.column_index(column);
  const Column& src = t.columns[c];
  if (!src.categorical()) throw InputError("column '" + column + "' holds numbers; its first letters are no categories");
  std::map<std::string, int> letters;
  for (const auto& s : src.categories) letters[s.substr(0, 1)] = 0;
  Column out;
  out.name = name;
  for (auto& [l, code] : letters) {
    code = (int)out.categories.size();
    out.categories.push_back(l);
  }
  std::vector<float> of(src.categories.size());
  for (std::size_t k = 0; k < of.size(); ++k) of[k] = (float)letters[src.categories[k].substr(0, 1)];
  out.values.resize(t.rows);
  const float* v = src.data();
  for (std::size_t r = 0; r < t.rows; ++r) out.values[r] = v[r] == v[r] ? of[(std::size_t)v[r]] : v[r];
  Table res = t;
  res.columns.push_back(std::move(out));
  return res;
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
  // The layout of scene k at w x h: the given ones, else made once.
  std::map<std::tuple<int, int, int>, std::unique_ptr<SceneBuilder>> made;
  auto layout = [&](int k, int w, int h) -> const SceneBuilder& {
    if (w == W && h == H) return *scenes.at(k).scenes;
    if (w == lw && h == lh) return *low_scenes.at(k).scenes;
    std::unique_ptr<SceneBuilder>& b = made[{k, w, h}];
    if (!b) {
      PlotSpec ls = scenes.at(k).scenes->spec();
      ls.width = w;
      ls.height = h;
      b = std::make_unique<SceneBuilder>(scenes.at(k).scenes->table(), ls);
    }
    return *b;
  };
  // A scene's native image at w x h through `cam`: its coverage shaded, or per category mixed.
  auto render_shaded = [&](const CaseScene& sc, const SceneBuilder& b, const Camera& cam, int w, int h) {
    const Scene s = b.build(cam);
    if (sc.cat_column < 0) return shade(to_coverage(pass.render(*sc.table, s, native_lattice(w, h))), w, h, shading);
    std::vector<std::vector<float>> parts;
    for (std::size_t k = 0; k < sc.ncat; ++k)
      parts.push_back(to_coverage(pass.render(*sc.table, s, native_lattice(w, h), sc.cat_column, (float)k)));
    return shade_categorical(parts, w, h, category_colors(sc.ncat), shading);
  };
  std::unique_ptr<CategoryAmortizer> paper, robust;
  int shown = -1, shown_w = 0, shown_h = 0;
  UpscalePass upscale(rt);
  std::vector<CaseFrameScore> out;
  for (std::size_t f = 0; f < path.size(); ++f) {
    const CaseFrame& cf = path[f];
    const int fa = cf.level > 0 ? cf.level : a;
    const LevelShape shape = level_shape(fa, cf.mode);
    const int w = cf.width > 0 ? cf.width : W, h = cf.height > 0 ? cf.height : H;
    if (w % fa || h % fa) throw InputError("run_case: the size must be divisible by every frame's level");
    const CaseScene& sc = scenes.at(cf.scene);
    const SceneBuilder& native = layout(cf.scene, w, h);
    const bool fresh = !paper || w != shown_w || h != shown_h || sc.cat_column != scenes.at(shown).cat_column;
    if (fresh) {   // a new view: its size or its colour-by column changed
      paper.reset();
      robust.reset();
      for (auto* am : {&paper, &robust}) {
        *am = std::make_unique<CategoryAmortizer>(rt, pass, *sc.table, native, sc.cat_column, sc.ncat, "case");
        for (std::size_t k = 0; k < (*am)->size(); ++k) {
          Amortizer& part = (*am)->part(k);
          part.set_rule(am == &paper ? ReconRule::Paper : ReconRule::Robust);
          part.set_scale_tolerance(scale_tol);
          part.set_bilinear_fill(bilinear_fill);
          part.set_scale_clamp(scale_clamp);
        }
      }
    } else if (cf.scene != shown) {
      for (auto* am : {&paper, &robust}) (*am)->set_scene(*sc.table, native);
    }
    shown = cf.scene;
    shown_w = w;
    shown_h = h;
    if (cf.announce)
      for (auto* am : {&paper, &robust}) (*am)->refresh();
    const ReferenceImage ref(render_shaded(sc, native, cf.camera, w, h));
    CaseFrameScore s;
    s.frame = (int)f;
    auto score = [&](int m, const RgbaImage& img, double ms) {
      const ImageComparison q = ref.compare(img);
      s.ssim[m] = q.ssim;
      s.de76[m] = q.delta_e76_mean;
      s.ms[m] = ms;
    };
    for (int m : {kPaper, kRobust}) {
      CategoryAmortizer& am = m == kPaper ? *paper : *robust;
      const FrameInfo info = am.render(cf.camera, fa, cf.mode);
      const auto parts = am.coverage();
      score(m, sc.cat_column < 0 ? shade(parts[0], w, h, shading)
                                 : shade_categorical(parts, w, h, category_colors(sc.ncat), shading),
            info.total_ms);
    }
    // The baselines: this frame's camera on the low-resolution layout (pixel p / (ax, ay)), shaded,
    // upscaled.
    const int fw = w / shape.ax, fh = h / shape.ay;
    const Camera low_cam{cf.camera.zoom, cf.camera.off_x / shape.ax, cf.camera.off_y / shape.ay};
    const auto t0 = Clock::now();
    const RgbaImage low_img = render_shaded(sc, layout(cf.scene, fw, fh), low_cam, fw, fh);
    const double low_ms = ms_since(t0);
    for (int m : {kBilinear, kFsr}) {
      const auto t1 = Clock::now();
      const RgbaImage up = upscale.run(low_img, w, h, m == kBilinear ? Upscaler::Bilinear : Upscaler::Fsr);
      score(m, up, low_ms + ms_since(t1));
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace amortile
