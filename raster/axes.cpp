#include "raster/axes.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <tuple>
#include <utility>

#include "host/text.h"

namespace amortile {
namespace {

namespace ch = std::chrono;

constexpr double kDay = 86400.0;

// A round step of 1, 2 or 5 times a power of ten, the smallest >= raw.
double nice_step(double raw) {
  if (!(raw > 0) || !std::isfinite(raw)) return 0;
  double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0, 20.0})
    if (m * p >= raw * (1 - 1e-12)) return m * p;
  return 20 * p;
}

// The next larger round step after `step`.
double next_nice(double step) { return nice_step(step * 1.0000001); }

std::string shortest(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

struct Civil {
  int year;
  unsigned month, day;
  long long second_of_day;
  double frac;
};

Civil civil(double t) {
  const double whole = std::floor(t);
  const long long s = (long long)whole;
  long long days = s / 86400, sod = s % 86400;
  if (sod < 0) {
    sod += 86400;
    days -= 1;
  }
  const ch::year_month_day ymd{ch::sys_days{ch::days{days}}};
  return {(int)ymd.year(), (unsigned)ymd.month(), (unsigned)ymd.day(), sod, t - whole};
}

double seconds_of(int year, unsigned month, unsigned day) {
  const ch::year_month_day ymd{ch::year{year}, ch::month{month}, ch::day{day}};
  return (double)ch::sys_days(ymd).time_since_epoch().count() * kDay;
}

std::string date_text(const Civil& c) {
  char b[32];
  std::snprintf(b, sizeof b, "%04d-%02u-%02u", c.year, c.month, c.day);
  return b;
}

std::string clock_text(const Civil& c, bool seconds, int decimals) {
  char b[64];
  const long long h = c.second_of_day / 3600, m = c.second_of_day / 60 % 60, sec = c.second_of_day % 60;
  if (!seconds) {
    std::snprintf(b, sizeof b, "%02lld:%02lld", h, m);
  } else if (decimals <= 0) {
    std::snprintf(b, sizeof b, "%02lld:%02lld:%02lld", h, m, sec);
  } else {
    // The fraction's digits, rounded down so that 59.9996 never reads as 60.
    const double scale = std::pow(10.0, std::min(decimals, 9));
    std::snprintf(b, sizeof b, "%02lld:%02lld:%02lld.%0*lld", h, m, sec, std::min(decimals, 9),
                  (long long)std::floor(c.frac * scale + 1e-6));
  }
  return b;
}

// Calendar steps in seconds (below a day they divide a day, so ticks fall on UTC midnight).
constexpr double kTimeSteps[] = {1,    2,    5,     10,    15,    30,    60,    120,   300,   600,
                                 900,  1800, 3600,  7200,  10800, 21600, 43200, 86400, 172800, 604800};
constexpr double kMonth = 30.436875 * kDay, kYear = 365.2425 * kDay;

// Time steps are encoded as seconds below a month, then months as -m (1, 2, 3, 6) and years as
// -12 * y.
double time_step(double raw) {
  if (raw < 1) return nice_step(raw);
  for (double s : kTimeSteps)
    if (s >= raw) return s;
  for (double m : {1.0, 2.0, 3.0, 6.0})
    if (m * kMonth >= raw) return -m;
  return -12 * std::max(1.0, nice_step(raw / kYear));
}
double time_step_seconds(double step) { return step > 0 ? step : -step * kMonth; }
double next_time_step(double step) {
  if (step > 0 && step < 1) return step * 2 < 1 ? next_nice(step) : 1;
  return time_step(time_step_seconds(step) * 1.0001 + (step > 0 ? 0 : 1));
}

std::vector<double> time_ticks(double v0, double v1, double step) {
  std::vector<double> out;
  if (step > 0 && step < 604800) {
    const double k0 = std::ceil(v0 / step - 1e-9), k1 = std::floor(v1 / step + 1e-9);
    for (double k = k0; k <= k1 && out.size() < 2000; ++k) out.push_back(k * step);
  } else if (step == 604800) {   // weeks start on Mondays (1970-01-05 was one)
    const double monday = 4 * kDay;
    const double k0 = std::ceil((v0 - monday) / step - 1e-9), k1 = std::floor((v1 - monday) / step + 1e-9);
    for (double k = k0; k <= k1 && out.size() < 2000; ++k) out.push_back(monday + k * step);
  } else {
    const int months = (int)-step;
    Civil c = civil(v0);
    long long m = (long long)c.year * 12 + (c.month - 1);
    m = (m / months) * months;
    for (; out.size() < 2000; m += months) {
      const double t = seconds_of((int)(m / 12), (unsigned)(m % 12 + 1), 1);
      if (t > v1) break;
      if (t >= v0) out.push_back(t);
    }
  }
  return out;
}

std::string time_label(double v, double step, bool first) {
  const Civil c = civil(v);
  if (step < 0) {
    char b[16];
    if (-step >= 12) std::snprintf(b, sizeof b, "%04d", c.year);
    else std::snprintf(b, sizeof b, "%04d-%02u", c.year, c.month);
    return b;
  }
  if (step >= kDay) return date_text(c);
  const int decimals = step < 1 ? std::max(0, (int)-std::floor(std::log10(step) + 1e-9)) : 0;
  std::string clock = clock_text(c, step < 60, decimals);
  if (first) return date_text(c) + " " + clock;
  if (c.second_of_day == 0 && c.frac == 0) return date_text(c);
  return clock;
}

std::string number_label(double v, double step) {
  if (std::abs(v) < step * 1e-9) v = 0;   // 0, not 1e-17 or -0.0
  const double a = std::abs(v);
  char b[64];
  if (a >= 1e6 || (a < 1e-4 && a > 0)) {
    const int sig = (int)std::floor(std::log10(a)) - (int)std::floor(std::log10(step) + 1e-9) + 1;
    std::snprintf(b, sizeof b, "%.*e", std::clamp(sig - 1, 0, 15), v);
    // 1.50e+06 -> 1.5e6
    std::string s = b;
    const auto e = s.find('e');
    std::string mant = s.substr(0, e), ex = s.substr(e + 1);
    if (mant.find('.') != std::string::npos) {
      while (mant.back() == '0') mant.pop_back();
      if (mant.back() == '.') mant.pop_back();
    }
    const bool neg = ex[0] == '-';
    ex = ex.substr(1);
    while (ex.size() > 1 && ex[0] == '0') ex.erase(0, 1);
    return mant + "e" + (neg ? "-" : "") + ex;
  }
  if (step < 1e-4 && v == 0) return "0";
  const int dec = std::max(0, (int)-std::floor(std::log10(step) + 1e-9));
  std::snprintf(b, sizeof b, "%.*f", std::min(dec, 15), v);
  return b;
}

// A range's ends, as precisely as they matter: times to the second; numbers to at least 6
// significant digits and as many more as it takes for both labels to lie within 1/1000 of the
// range of their values (1e12 + [0, 1000) reads 1000000000000 to 1000000000999, not "1e+12" twice).
std::pair<std::string, std::string> end_labels(double lo, double hi, bool time) {
  if (time) {
    auto text = [](double v) {
      const Civil c = civil(v);
      if (c.second_of_day == 0 && c.frac == 0) return date_text(c);
      return date_text(c) + " " + clock_text(c, c.second_of_day % 60 != 0 || c.frac != 0, c.frac != 0 ? 3 : 0);
    };
    return {text(lo), text(hi)};
  }
  const double span = hi - lo, tol = std::isfinite(span) && span > 0 ? span * 1e-3 : 0;
  char a[40], b[40];
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(a, sizeof a, "%.*g", digits, lo);
    std::snprintf(b, sizeof b, "%.*g", digits, hi);
    if (!(std::abs(std::strtod(a, nullptr) - lo) > tol) && !(std::abs(std::strtod(b, nullptr) - hi) > tol)) break;
  }
  return {a, b};
}

double estimate_width(const std::string& s, int font_px) { return 0.64 * font_px * (double)s.size(); }

// Ticks of one axis whose value lo lies at screen pixel `p_lo` and hi at `p_hi`, within the screen
// extent [0, extent].
void fill_ticks(AxisTicks& a, double p_lo, double p_hi, double extent, int font_px, double spacing,
                const std::vector<std::string>& categories) {
  const double span = a.hi - a.lo;
  if (!(span > 0) || p_lo == p_hi) return;
  const double px_per_unit = std::abs(p_hi - p_lo) / span;
  auto pos_of = [&](double v) { return p_lo + (v - a.lo) / span * (p_hi - p_lo); };
  auto value_at = [&](double p) { return a.lo + (p - p_lo) / (p_hi - p_lo) * span; };
  const double q0 = std::max(0.0, std::min(p_lo, p_hi)), q1 = std::min(extent, std::max(p_lo, p_hi));
  if (!(q1 > q0)) return;
  const double va = value_at(q0), vb = value_at(q1);
  const double v0 = std::max(a.lo, std::min(va, vb)), v1 = std::min(a.hi, std::max(va, vb));
  double step = a.time ? time_step(spacing / px_per_unit) : nice_step(spacing / px_per_unit);
  if (!categories.empty()) step = std::max(1.0, step);   // a string column: its codes, named
  // A step rounded up to 1, 2 or 5 can leave a short axis with one tick (0.03..999.97 on 384 px:
  // 208 -> 500, one tick at 500): under 3 ticks, start a step finer, if its labels fit (below).
  if (!a.time && categories.empty() && step > 0 && std::floor(v1 / step) - std::ceil(v0 / step) + 1 < 3)
    step = nice_step(step / 2.6);
  for (int attempt = 0; attempt < 24 && step != 0; ++attempt) {
    const double step_s = a.time ? time_step_seconds(step) : step;
    std::vector<double> values;
    if (a.time) {
      values = time_ticks(v0, v1, step);
    } else {
      const double k0 = std::ceil(v0 / step - 1e-9), k1 = std::floor(v1 / step + 1e-9);
      if (k1 - k0 > 2000) {
        step = next_nice(step);
        continue;
      }
      for (double k = k0; k <= k1; ++k) values.push_back(k * step);
    }
    // Too many digits for the step (values near 1e15 spread over 1): labels relative to an offset.
    std::string offset;
    double base = 0;
    if (!a.time && !values.empty()) {
      const double big = std::max(std::abs(v0), std::abs(v1));
      const int digits = (int)std::floor(std::log10(big)) - (int)std::floor(std::log10(step) + 1e-9) + 1;
      if (digits > 7) {
        base = values.front();
        offset = shortest(base);
      }
    }
    a.ticks.clear();
    double widest = 0;
    for (std::size_t k = 0; k < values.size(); ++k) {
      // With an offset, a tick is base + d: its position from (base - lo) + d, exact where base + d
      // is not a double (steps finer than the values' resolution).
      const double d = offset.empty() ? 0.0 : (double)k * step;
      const double v = offset.empty() ? values[k] : base + d;
      const double p = offset.empty() ? pos_of(v) : p_lo + ((base - a.lo) + d) / span * (p_hi - p_lo);
      if (p < q0 - 0.5 || p > q1 + 0.5) continue;
      Tick t;
      t.pos = p;
      t.value = v;
      if (!categories.empty()) {
        const double code = std::round(v);
        if (code < 0 || code >= (double)categories.size()) continue;
        t.label = categories[(std::size_t)code];
      } else if (a.time) {
        t.label = time_label(v, step, a.ticks.empty());
      } else if (offset.empty()) {
        t.label = number_label(v, step);
      } else {
        t.label = number_label(d, step);
        t.label.insert(t.label.begin(), '+');
      }
      widest = std::max(widest, estimate_width(t.label, font_px));
      a.ticks.push_back(std::move(t));
    }
    const double room = step_s * px_per_unit;
    const double need = a.dir == AxisTicks::Dir::X ? widest + font_px : 1.8 * font_px;
    if (room >= need || a.ticks.size() <= 1) {
      a.step = step_s;
      a.offset = offset;
      if (a.dir != AxisTicks::Dir::X) std::reverse(a.ticks.begin(), a.ticks.end());   // increasing position
      return;
    }
    step = a.time ? next_time_step(step) : next_nice(step);
  }
  a.ticks.clear();
}

}  // namespace

std::string tick_label(double v, double step, bool time, bool first) {
  return time ? time_label(v, step, first) : number_label(v, step);
}

int axes_font_px(int width, int height) { return std::clamp(std::min(width, height) / 70, 11, 18); }

std::vector<AxisTicks> scene_ticks(const Scene& scene, const SceneBuilder& scenes, const Table& table, int font_px,
                                   double spacing_px) {
  const PlotSpec& spec = scenes.spec();
  std::vector<AxisTicks> out;
  auto axis = [&](AxisTicks::Dir dir, std::size_t k) {
    AxisTicks a;
    a.dir = dir;
    a.column = k;
    a.name = spec.columns[k];
    a.time = table.column(spec.columns[k]).time;
    a.lo = scenes.ranges()[k].first;
    a.hi = scenes.ranges()[k].second;
    std::tie(a.lo_label, a.hi_label) = end_labels(a.lo, a.hi, a.time);
    const std::vector<std::string>& cats = table.column(spec.columns[k]).categories;
    auto name_of = [&](double v, std::string& label) {
      if (v == std::round(v) && v >= 0 && v < (double)cats.size()) label = cats[(std::size_t)v];
    };
    name_of(a.lo, a.lo_label);
    name_of(a.hi, a.hi_label);
    return a;
  };
  auto x_axis = [&](std::size_t k, const AxisMap& xm, const AxisMap& ym) {
    AxisTicks a = axis(AxisTicks::Dir::X, k);
    a.start = xm.pix0;
    a.end = xm.pix0 + xm.ncells;
    a.at = ym.pix0 + ym.ncells;
    fill_ticks(a, a.start, a.end, scene.width, font_px, spacing_px, table.column(a.name).categories);
    out.push_back(std::move(a));
  };
  auto y_axis = [&](std::size_t k, const AxisMap& ym, const AxisMap& xm) {
    AxisTicks a = axis(AxisTicks::Dir::Y, k);
    a.start = ym.pix0;
    a.end = ym.pix0 + ym.ncells;
    a.at = xm.pix0;
    fill_ticks(a, a.end, a.start, scene.height, font_px, spacing_px * 0.6, table.column(a.name).categories);
    out.push_back(std::move(a));
  };
  if (spec.kind == PlotKind::Scatter) {
    const PanelDesc& p = scene.panels.at(0);
    x_axis(0, scene.maps[p.xmap], scene.maps[p.ymap]);
    y_axis(1, scene.maps[p.ymap], scene.maps[p.xmap]);
  } else if (spec.kind == PlotKind::Splom) {
    // Panels in the layout's order: pair (i, j), i < j, at grid column i, row j - 1.
    const std::size_t d = spec.columns.size();
    std::size_t n = 0;
    for (std::size_t i = 0; i < d; ++i)
      for (std::size_t j = i + 1; j < d; ++j, ++n) {
        const PanelDesc& p = scene.panels.at(n);
        if (j == d - 1) x_axis(i, scene.maps[p.xmap], scene.maps[p.ymap]);
        if (i == 0) y_axis(j, scene.maps[p.ymap], scene.maps[p.xmap]);
      }
  } else {
    for (std::size_t k = 0; k < scene.axes.size(); ++k) {
      const PcpAxis& pa = scene.axes[k];
      AxisTicks a = axis(AxisTicks::Dir::Pcp, k);
      a.start = pa.y.pix0;
      a.end = pa.y.pix0 + pa.y.ncells;
      a.at = pa.x_pix + 0.5;
      // Zoomed in, an end off the screen: label the value at the screen's edge there (the column's
      // max at the top, min at the bottom otherwise), which is what the label's place says.
      const double top = std::max(0.0, a.start), bottom = std::min<double>(scene.height, a.end);
      if ((a.start < 0 || a.end > scene.height) && bottom > top) {
        auto value_at = [&](double p) {
          const double v = a.hi - (p - a.start) / (a.end - a.start) * (a.hi - a.lo);
          return a.time && (a.hi - a.lo) * (bottom - top) / (a.end - a.start) >= 10 ? std::round(v) : v;   // to the second
        };
        const auto [lo_text, hi_text] = end_labels(a.end > scene.height ? value_at(bottom) : a.lo,
                                                   a.start < 0 ? value_at(top) : a.hi, a.time);
        if (a.end > scene.height) a.lo_label = lo_text;
        if (a.start < 0) a.hi_label = hi_text;
      }
      out.push_back(std::move(a));
    }
  }
  return out;
}

namespace {

struct Canvas {
  RgbaImage& img;
  int plot_x, plot_y, plot_w, plot_h;
  const RgbaImage& plot;
  std::vector<std::array<int, 4>> cells;   // SPLOM: panel cell rectangles, canvas coordinates
  bool splom = false;
  Rgba background;

  // Whether (x, y) may be drawn on: outside the plot, or (SPLOM) in its blank gaps between panels.
  bool free(int x, int y) const {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return false;
    const bool inside = x >= plot_x && x < plot_x + plot_w && y >= plot_y && y < plot_y + plot_h;
    if (!inside) return true;
    if (!splom) return false;
    for (const auto& r : cells)
      if (x >= r[0] && x < r[2] && y >= r[1] && y < r[3]) return false;
    const std::uint8_t* p = &plot.pixels[((std::size_t)(y - plot_y) * plot.width + (x - plot_x)) * 4];
    return p[0] == background.r && p[1] == background.g && p[2] == background.b && p[3] == background.a;
  }
  void set(int x, int y, TextColor c) {
    if (!free(x, y)) return;
    std::uint8_t* p = &img.pixels[((std::size_t)y * img.width + x) * 4];
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
    p[3] = 255;
  }
  void hline(int x0, int x1, int y, TextColor c) {
    for (int x = std::min(x0, x1); x <= std::max(x0, x1); ++x) set(x, y, c);
  }
  void vline(int x, int y0, int y1, TextColor c) {
    for (int y = std::min(y0, y1); y <= std::max(y0, y1); ++y) set(x, y, c);
  }
  void rect(int x0, int y0, int x1, int y1, TextColor c) {   // the outline of [x0, x1] x [y0, y1]
    hline(x0, x1, y0, c);
    hline(x0, x1, y1, c);
    vline(x0, y0, y1, c);
    vline(x1, y0, y1, c);
  }
};

// Text is drawn straight onto the canvas; the boxes of those that reach into the plot are kept, so
// that the plot's pixels there can be restored at the end.
struct TextLayer {
  RgbaImage& layer;
  int px;
  TextColor color;
  std::array<int, 4> plot;                  // x0, y0, x1, y1 (exclusive)
  std::vector<std::array<int, 4>> touched;  // text boxes that meet the plot
  void text(int x, int baseline, const std::string& s, bool bold = false) {
    const TextMetrics m = text_metrics(s, px, bold);
    // Glyphs may reach a few pixels past their advance and the font's extents.
    const std::array<int, 4> box{x - px, baseline - m.ascent - 2, x + m.width + px, baseline + m.descent + 2};
    if (box[0] < plot[2] && box[2] > plot[0] && box[1] < plot[3] && box[3] > plot[1]) touched.push_back(box);
    draw_text(layer, x, baseline, s, px, color, bold);
  }
};

// A count as a colour bar shows it: whole below a million when at least 100, else 3 significant digits.
std::string count_label(double v) {
  char b[32];
  if (std::abs(v) >= 100 && std::abs(v) < 1e6) std::snprintf(b, sizeof b, "%.0f", v);
  else if (std::abs(v) >= 1e6) return number_label(v, std::pow(10.0, std::floor(std::log10(std::abs(v))) - 2));
  else std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

// The colour bar's labelled counts and their t.
std::vector<std::pair<double, double>> bar_stops(const ShadeScale& s) {
  std::vector<std::pair<double, double>> out;
  if (s.empty) return out;
  if (s.vmin == s.vmax) return {{s.vmax, 1.0}};
  auto add = [&](double v) {
    const double t = s.t_of(v);
    for (auto& [ov, ot] : out)
      if (ov == v || std::abs(ot - t) < 0.06) return;
    out.emplace_back(v, t);
  };
  if (s.how == How::EqHist) {
    for (double q : {0.0, 0.25, 0.5, 0.75, 1.0})
      for (const auto& [v, t] : s.ranks)
        if (t >= q - 1e-9) {
          add(v);
          break;
        }
    add(s.vmax);
  } else if (s.how == How::Log) {
    add(s.vmin);
    add(s.vmax);
    for (double p = std::pow(10.0, std::ceil(std::log10(std::max(s.vmin, 1e-300)))); p < s.vmax; p *= 10) add(p);
  } else {
    add(s.vmin);
    add(s.vmax);
    const double step = nice_step((s.vmax - s.vmin) / 4);
    for (double k = std::ceil(s.vmin / step); k * step < s.vmax && step > 0; ++k) add(k * step);
  }
  std::sort(out.begin(), out.end(), [](auto& a, auto& b) { return a.second < b.second; });
  return out;
}

}  // namespace

AxesImage draw_axes(const RgbaImage& plot, const Scene& scene, const std::vector<AxisTicks>& axes,
                    const Decorations& deco) {
  const int F = axes_font_px(plot.width, plot.height);
  const TextMetrics fm = text_metrics("", F), bm = text_metrics("", F, true);
  const int asc = std::max(fm.ascent, bm.ascent), line = asc + std::max(fm.descent, bm.descent);
  const int tick = std::max(4, F / 3), gap = std::max(3, F / 4);
  auto width = [&](const std::string& s, bool bold = false) { return text_metrics(s, F, bold).width; };
  const bool pcp = scene.primitive == Scene::Primitive::Lines;
  const bool splom = !pcp && scene.panels.size() > 1;
  auto name_of = [](const AxisTicks& a) { return a.offset.empty() ? a.name : a.name + " (+" + a.offset + ")"; };

  // Margins.
  int left = gap, right = gap, top = gap, bottom = gap;
  bool any_x = false, any_y = false;
  int y_label_w = 0, y_name_w = 0, last_x_half = 0;
  for (const AxisTicks& a : axes) {
    if (a.dir == AxisTicks::Dir::X) {
      any_x = true;
      if (!a.ticks.empty()) last_x_half = std::max(last_x_half, width(a.ticks.back().label) / 2 - (int)(plot.width - a.ticks.back().pos));
    }
    if (a.dir == AxisTicks::Dir::Y) {
      any_y = true;
      for (const Tick& t : a.ticks) y_label_w = std::max(y_label_w, width(t.label));
      y_name_w = std::max(y_name_w, width(name_of(a), true));
    }
  }
  if (any_x) bottom = tick + gap + line + gap + line + gap;
  if (any_y) left = gap + y_label_w + gap + tick + (splom ? y_name_w + gap : 0);
  top = splom ? gap + line / 2 : any_y ? gap + line + gap : gap;
  right = std::max(gap, last_x_half + gap);
  if (pcp) {
    top = gap + 2 * line + gap;
    bottom = gap + line + gap;
    int lw = 0, rw = 0;
    for (const AxisTicks& a : axes) {
      const int w = std::max({width(a.name, true), width(a.lo_label), width(a.hi_label)});
      lw = std::max(lw, w / 2 - (int)a.at);
      rw = std::max(rw, w / 2 - (plot.width - (int)a.at));
    }
    left = std::max(gap, lw + gap);
    right = std::max(gap, rw + gap);
  }
  // Colour bar or legend on the right.
  const int base_right = right;
  const bool legend = !deco.legend.empty();
  const std::vector<std::pair<double, double>> stops = deco.scale ? bar_stops(*deco.scale) : std::vector<std::pair<double, double>>{};
  const bool bar = !legend && deco.scale && !deco.scale->empty;
  std::string bar_title = deco.scale ? std::string("count (") + how_name(deco.scale->how) + ")" : "";
  int extra_h = 0;
  if (bar) {
    int lw = 0;
    for (auto& [v, t] : stops) lw = std::max(lw, width(count_label(v)));
    right += 3 * gap + F + gap + std::max(lw, width(bar_title) - F - gap) + gap;
  } else if (legend) {
    int nw = 0;
    for (auto& [name, c] : deco.legend) nw = std::max(nw, width(name));
    right += 3 * gap + F + gap + nw + gap;
    extra_h = (int)deco.legend.size() * (line + 2) + 2 * gap;
  }
  left = std::max(left, 1);
  right = std::max(right, 1);
  top = std::max(top, 1);

  AxesImage out;
  const int W = left + plot.width + right, H = std::max(top + plot.height + bottom, top + extra_h);
  out.image = blank_image(W, H);
  out.plot_x = left;
  out.plot_y = top;
  {
    const std::uint8_t b4[4] = {deco.background.r, deco.background.g, deco.background.b, deco.background.a};
    std::vector<std::uint8_t> line((std::size_t)W * 4);
    for (int x = 0; x < W; ++x) std::memcpy(&line[(std::size_t)x * 4], b4, 4);
    for (int y = 0; y < H; ++y) {
      std::uint8_t* row = &out.image.pixels[(std::size_t)y * W * 4];
      if (y < top || y >= top + plot.height) {
        std::memcpy(row, line.data(), line.size());
      } else {
        std::memcpy(row, line.data(), (std::size_t)left * 4);
        std::memcpy(row + (std::size_t)(left + plot.width) * 4, line.data(), (std::size_t)right * 4);
      }
    }
  }
  for (int y = 0; y < plot.height; ++y)
    std::memcpy(&out.image.pixels[((std::size_t)(top + y) * W + left) * 4], &plot.pixels[(std::size_t)y * plot.width * 4],
                (std::size_t)plot.width * 4);

  const Rgba bg = deco.background;
  const bool dark = bg.a > 127 && 0.299 * bg.r + 0.587 * bg.g + 0.114 * bg.b < 128;
  const TextColor ink = dark ? TextColor{235, 235, 235} : TextColor{25, 25, 25};
  Canvas cv{out.image, left, top, plot.width, plot.height, plot, {}, splom, bg};
  if (splom)
    for (const PanelDesc& p : scene.panels) {
      const AxisMap &xm = scene.maps[p.xmap], &ym = scene.maps[p.ymap];
      cv.cells.push_back({left + xm.pix0, top + ym.pix0, left + xm.pix0 + xm.ncells, top + ym.pix0 + ym.ncells});
    }
  TextLayer tl{out.image, F, ink, {left, top, left + plot.width, top + plot.height}, {}};

  // Frames.
  if (!pcp && !splom) cv.rect(left - 1, top - 1, left + plot.width, top + plot.height, ink);
  for (const auto& r : cv.cells) cv.rect(r[0] - 1, r[1] - 1, r[2], r[3], ink);

  for (const AxisTicks& a : axes) {
    if (a.dir == AxisTicks::Dir::X) {
      const int y0 = top + plot.height;
      for (const Tick& t : a.ticks) {
        const int x = left + std::clamp((int)std::floor(t.pos), 0, plot.width - 1);
        cv.vline(x, y0, y0 + tick - 1, ink);
        const int w = width(t.label);
        tl.text(std::clamp(left + (int)std::lround(t.pos) - w / 2, 0, W - w), y0 + tick + gap + asc, t.label);
      }
      const std::string name = name_of(a);
      const int w = width(name, true);
      const int mid = left + (int)std::lround((std::max(0.0, a.start) + std::min<double>(plot.width, a.end)) / 2);
      tl.text(std::clamp(mid - w / 2, 0, std::max(0, W - w)), y0 + tick + gap + line + gap + asc, name, true);
    } else if (a.dir == AxisTicks::Dir::Y) {
      const int x0 = left - 1;
      for (const Tick& t : a.ticks) {
        const int y = top + std::clamp((int)std::floor(t.pos), 0, plot.height - 1);
        cv.hline(x0 - tick + 1, x0, y, ink);
        const int w = width(t.label);
        const int base = top + (int)std::lround(t.pos) + asc / 2 - 1;
        if (base - asc < 0 || base > H) continue;
        tl.text(x0 - tick - gap - w, base, t.label);
      }
      const std::string name = name_of(a);
      if (splom) {
        const int mid = top + (int)std::lround((std::max(0.0, a.start) + std::min<double>(plot.height, a.end)) / 2);
        tl.text(gap, mid + asc / 2 - 1, name, true);
      } else {
        tl.text(gap, gap + asc, name, true);
      }
    } else {
      const int x = left + (int)std::floor(a.at);
      if (x < left || x >= left + plot.width) continue;
      const int w = width(a.name, true), wh = width(a.hi_label), wl = width(a.lo_label);
      tl.text(std::clamp(x - w / 2, 0, std::max(0, W - w)), gap + asc, a.name, true);
      tl.text(std::clamp(x - wh / 2, 0, std::max(0, W - wh)), gap + line + asc, a.hi_label);
      tl.text(std::clamp(x - wl / 2, 0, std::max(0, W - wl)), top + plot.height + gap + asc, a.lo_label);
      cv.vline(x, gap + 2 * line + 1, top - 1, ink);   // the axis's ends, outside the plot
      cv.vline(x, top + plot.height, top + plot.height + gap - 1, ink);
    }
  }

  const int rx = left + plot.width + base_right + 2 * gap;
  if (bar) {
    const int by0 = top + F + gap + line, by1 = top + plot.height - line / 2;
    if (by1 - by0 > 8) {
      tl.text(rx, top + asc, bar_title);
      const int h = by1 - by0;
      std::vector<float> ts((std::size_t)h);
      for (int r = 0; r < h; ++r) ts[(std::size_t)r] = 1.0f - ((float)r + 0.5f) / (float)h;
      const auto colors = colormap_at(deco.cmap, ts);
      for (int r = 0; r < h; ++r) {
        const auto& c = colors[(std::size_t)r];
        cv.hline(rx, rx + F - 1, by0 + r, TextColor{c[0], c[1], c[2]});
      }
      cv.rect(rx - 1, by0 - 1, rx + F, by1, ink);
      for (auto& [v, t] : stops) {
        const int y = by1 - 1 - (int)std::lround(t * (h - 1));
        cv.hline(rx + F - 3, rx + F - 1, y, ink);   // inside the bar: outside it reads as a minus sign
        tl.text(rx + F + gap, y + asc / 2 - 1, count_label(v));
      }
    }
  } else if (legend) {
    int y = top + gap;
    for (auto& [name, c] : deco.legend) {
      for (int r = 0; r < line - 2; ++r) cv.hline(rx, rx + F - 1, y + 1 + r, TextColor{c.r, c.g, c.b});
      tl.text(rx + F + gap, y + asc, name);
      y += line + 2;
    }
  }
  // The plot as it was where text reached into it and drawing is not free: everywhere in it, or
  // (SPLOM) in its panels' cells and wherever it is not the background.
  for (const auto& b : tl.touched)
    for (int y = std::max(b[1], top); y < std::min(b[3], top + plot.height); ++y)
      for (int x = std::max(b[0], left); x < std::min(b[2], left + plot.width); ++x)
        if (!cv.free(x, y))
          std::memcpy(&out.image.pixels[((std::size_t)y * W + x) * 4],
                      &plot.pixels[((std::size_t)(y - top) * plot.width + (x - left)) * 4], 4);
  return out;
}

}  // namespace amortile
