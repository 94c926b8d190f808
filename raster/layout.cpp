#include "raster/layout.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>

#include "host/error.h"

namespace amortile {

PlotKind parse_plot(const std::string& name) {
  if (name == "scatter") return PlotKind::Scatter;
  if (name == "splom") return PlotKind::Splom;
  if (name == "pcp") return PlotKind::Pcp;
  throw InputError("--plot '" + name + "' is not a plot type; use scatter, splom or pcp");
}

int default_margin(PlotKind kind) { return kind == PlotKind::Scatter ? 0 : 8; }

// An axis of more cells than this many screens holds the edges of a window around the view only.
constexpr long long kWindowScreens = 16;

std::pair<double, double> data_range(const Column& column) {
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  const float* values = column.data();
  for (std::size_t r = 0; r < column.size(); ++r) {
    const float v = values[r];
    if (std::isnan(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (!(lo <= hi)) return {-1.0, 1.0};   // no values: Datashader's range then
  if (!std::isfinite(lo) || !std::isfinite(hi))
    throw InputError("column '" + column.name + "' holds infinite values; give an explicit range");
  const double dlo = column.origin + lo, dhi = column.origin + hi;
  if (dlo == dhi) return {dlo - 1.0, dhi + 1.0};
  return {dlo, dhi};
}

// Datashader's cell of x in [lo, hi] (Canvas.points; glyphs/points.py, core.py), its arithmetic
// exactly: in double, s = n / (hi - lo), t = -lo * s, cell = int(x * s + t), and a cell past the
// last (x == hi) is the last. The device holds float32 offsets v from the column's origin, x being
// origin + v in double (exact for the values read when the column is exact). Monotone in v (each
// step rounds monotonically and s > 0), so per-cell float edges reproduce it bit for bit.
namespace {
struct CellRule {
  double origin, s, t;
  int n;
  bool at_or_past(float v, int c) const {
    const double x = (origin + (double)v) * s + t;
    if (!(x < (double)n)) return c <= n - 1 || x != x;   // past the last (or infinite): the last
    const long long cell = x < 0 ? 0 : (long long)x;      // int() truncates; -0.x is cell 0
    return cell >= c;
  }
};

// Floats in ascending order as unsigned integers (-0 and +0 adjacent), and back.
std::uint32_t float_order(float f) {
  const std::uint32_t u = std::bit_cast<std::uint32_t>(f);
  return (u & 0x80000000u) ? ~u : u | 0x80000000u;
}
float order_float(std::uint32_t k) {
  const float f = std::bit_cast<float>((k & 0x80000000u) ? k & 0x7fffffffu : ~k);
  return f == 0.0f ? 0.0f : f;   // -0 as +0
}

// The smallest finite float v for which pred(v) holds, pred being monotone (false, then true) over
// the finite floats; +inf when it holds for none. From a guess, a few float steps (the usual case:
// the guess is within a float or two), else a bisection of the float order between the last two
// floats tried: at most 2 * 16 + 32 evaluations for any range, where stepping float by float could
// walk 10^9 floats (an edge on 0 whose guess lands at -1e-14, say).
template <class Pred>
float first_float(Pred pred, float guess = 0.0f) {
  constexpr int kSteps = 16;
  const std::uint32_t kmin = float_order(-std::numeric_limits<float>::max());
  const std::uint32_t kmax = float_order(std::numeric_limits<float>::max());
  if (!std::isfinite(guess)) guess = 0.0f;
  std::uint32_t a = kmin, b = kmax;   // every key below a is false; pred(b) once known true
  std::uint32_t k = float_order(guess);
  if (pred(order_float(k))) {
    b = k;
    for (int i = 0; i < kSteps && b > kmin; ++i) {
      if (!pred(order_float(b - 1))) return order_float(b);
      --b;
    }
  } else {
    a = k + 1;
    for (int i = 0; i < kSteps && a <= kmax; ++i, ++a)
      if (pred(order_float(a))) return order_float(a);
    if (a > kmax || !pred(order_float(kmax))) return std::numeric_limits<float>::infinity();
  }
  while (a < b) {   // invariant: pred(b); every key below a is false
    const std::uint32_t m = a + (b - a) / 2;
    if (pred(order_float(m)))
      b = m;
    else
      a = m + 1;
  }
  return order_float(a);
}
}  // namespace

float axis_edge(double lo, double hi, double origin, int ncells, int c) {
  const double s = ncells / (hi - lo);
  const CellRule rule{origin, s, -lo * s, ncells};
  return first_float([&](float v) { return rule.at_or_past(v, c); }, (float)(lo - origin + (hi - lo) * c / ncells));
}

AxisMap make_axis(double lo, double hi, int pix0, int ncells, bool flip, int column, std::vector<float>& edges,
                  double origin, int win0, int win1) {
  if (!(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi))
    throw InputError("range " + std::to_string(lo) + "," + std::to_string(hi) +
                     " is empty or not finite; give MIN,MAX with MIN < MAX");
  if (ncells <= 0) throw InputError("internal: an axis with no cells");
  AxisMap m{};
  // The float offsets that keep exactly the values inside [lo, hi].
  const float flo = first_float([&](float v) { return origin + (double)v >= lo; }, (float)(lo - origin));
  const float above = first_float([&](float v) { return origin + (double)v > hi; }, (float)(hi - origin));
  const float fhi = std::nextafter(above, -std::numeric_limits<float>::infinity());
  m.lo = flo;
  m.hi = fhi;
  m.scale = (float)(ncells / (hi - lo));
  m.pix0 = pix0;
  m.ncells = ncells;
  m.flip = flip ? 1 : 0;
  m.edge_offset = (at_uint)edges.size();
  m.column = column;
  if (win1 < 0) win1 = ncells;
  if (!(0 <= win0 && win0 < win1 && win1 <= ncells)) throw InputError("internal: a cell window outside the axis");
  m.win0 = win0;
  m.win1 = win1;
  const double S = ncells / (hi - lo);
  const CellRule rule{origin, S, -lo * S, ncells};
  for (int c = win0; c <= win1; ++c) {
    if (c == 0 || c == ncells) {
      edges.push_back(c == 0 ? flo : fhi);
      continue;
    }
    const float guess = (float)(lo - origin + (hi - lo) * c / ncells);
    edges.push_back(first_float([&](float v) { return rule.at_or_past(v, c); }, guess));
  }
  return m;
}

void snap_to_axis(Column& column, const double* x, std::size_t n, std::ptrdiff_t stride, double lo, double hi,
                  int ncells, float* dst) {
  std::vector<float> edges;
  const AxisMap m = make_axis(lo, hi, 0, ncells, false, 0, edges, column.origin);
  const double S = ncells / (hi - lo), T = -lo * S;   // Datashader's arithmetic (CellRule)
  const float inf = std::numeric_limits<float>::infinity();
  float* out = dst;
  if (!out) {
    column.external = nullptr;
    column.keep.reset();
    column.values.resize(n);
    out = column.values.data();
  }
  bool exact = true;
  for (std::size_t r = 0; r < n; ++r) {
    const double v = x[(std::ptrdiff_t)r * stride];
    const double d = v - column.origin;
    float f = (float)d;
    if (v == v && v >= lo && v <= hi) {
      const double xs = v * S + T;
      const int c = !(xs < (double)ncells) ? ncells - 1 : xs < 0 ? 0 : (int)xs;
      const float first = edges[(std::size_t)c], next = c + 1 < ncells ? edges[(std::size_t)c + 1] : std::nextafter(m.hi, inf);
      if (f < first) f = first;
      if (f >= next && next > first) f = std::nextafter(next, -inf);
      if (f < m.lo) f = m.lo;
      if (f > m.hi) f = m.hi;
    } else if (v == v) {
      // Outside [lo, hi]: outside the kept floats too.
      if (v < lo && f >= m.lo) f = std::nextafter(m.lo, -inf);
      if (v > hi && f <= m.hi) f = std::nextafter(m.hi, inf);
    }
    out[r] = f;
    exact &= (double)f == d || d != d;
  }
  column.exact = exact;
}

void clamp_to_range(Column& column, const double* x, std::size_t n, std::ptrdiff_t stride, double lo, double hi,
                    float* dst) {
  std::vector<float> edges;
  const AxisMap m = make_axis(lo, hi, 0, 1, false, 0, edges, column.origin);   // the ends need no cells
  const float inf = std::numeric_limits<float>::infinity();
  bool exact = true;
  for (std::size_t r = 0; r < n; ++r) {
    const double v = x[(std::ptrdiff_t)r * stride];
    const double d = v - column.origin;
    float f = dst[r];
    if (v >= lo && v <= hi) {
      f = std::min(std::max(f, m.lo), m.hi);
    } else if (v == v) {
      if (v < lo && f >= m.lo) f = std::nextafter(m.lo, -inf);
      if (v > hi && f <= m.hi) f = std::nextafter(m.hi, inf);
    }
    dst[r] = f;
    exact &= (double)f == d || d != d;
  }
  column.exact = exact;
}

double view_origin(double lo, double hi) {
  int e = 0;
  std::frexp(std::max(hi - lo, std::numeric_limits<double>::min()), &e);   // hi - lo <= 2^e
  const double q = std::ldexp(1.0, e);
  return std::round((lo + 0.5 * (hi - lo)) / q) * q;
}

Column view_column(const Column& column, double origin, double lo, double hi, int ncells) {
  Column out;
  out.name = column.name;
  out.origin = origin;
  out.time = column.time;
  out.values.resize(column.size());
  const double S = ncells / (hi - lo), T = -lo * S;   // Datashader's arithmetic (CellRule)
  const float inf = std::numeric_limits<float>::infinity();
  auto cell = [&](double x) {
    const double xs = x * S + T;
    return !(xs < (double)ncells) ? (long long)ncells - 1 : xs < 0 ? 0LL : (long long)xs;
  };
  constexpr int kSteps = 4, kBoundSteps = 64;
  bool exact = true;
  for (std::size_t r = 0; r < column.size(); ++r) {
    const double v = column.read_value(r);
    const double d = v - origin;
    float f = (float)d;
    if (v == v && v >= lo && v <= hi) {
      const long long c = cell(v);
      for (int i = 0; i < kBoundSteps; ++i) {   // into [lo, hi], then (a few steps at most) into cell c
        const double x = origin + (double)f;
        const long long cx = i < kSteps ? cell(x) : c;
        const int dir = x < lo ? 1 : x > hi ? -1 : cx < c ? 1 : cx > c ? -1 : 0;
        if (dir == 0) break;
        f = std::nextafter(f, dir > 0 ? inf : -inf);
      }
    } else if (v == v) {   // outside [lo, hi]: outside the kept floats too
      for (int i = 0; i < kBoundSteps && v < lo && origin + (double)f >= lo; ++i) f = std::nextafter(f, -inf);
      for (int i = 0; i < kBoundSteps && v > hi && origin + (double)f <= hi; ++i) f = std::nextafter(f, inf);
    }
    out.values[r] = f;
    exact &= (double)f == d || d != d;
  }
  out.exact = exact;
  return out;
}

bool one_step_exact(const AxisMap& m, const std::vector<float>& edges) {
  if (m.win0 != 0 || m.win1 != m.ncells) return false;   // at_cell_near knows no window
  const float* ed = edges.data() + m.edge_offset;
  auto flush = [](float x) { return std::fabs(x) < std::numeric_limits<float>::min() ? 0.0f : x; };
  auto estimates = [&](float v, int& lo, int& hi) {
    const int a = at_cell_estimate(m, v);
    const float d = flush(flush(v) - flush(m.lo));
    int b = (int)std::min(flush(d * m.scale), (float)m.ncells);   // at_cell_estimate, flushed
    b = std::max(0, std::min(b, m.ncells - 1));
    lo = std::min(a, b);
    hi = std::max(a, b);
  };
  for (int c = 0; c < m.ncells; ++c) {
    const float first = ed[c];
    const float last = c == m.ncells - 1 ? m.hi : std::nextafter(ed[c + 1], -std::numeric_limits<float>::infinity());
    if (first > last) continue;   // a cell that holds no float
    int lo0, hi0, lo1, hi1;
    estimates(first, lo0, hi0);
    estimates(last, lo1, hi1);
    if (lo0 < c - 1 || hi1 > c + 1) return false;
  }
  return true;
}

float sure_margin(const AxisMap& m, const std::vector<float>& edges) {
  const float* ed = edges.data() + m.edge_offset;
  auto flush = [](float x) { return std::fabs(x) < std::numeric_limits<float>::min() ? 0.0f : x; };
  // t as point_cells forms it, (v - lo) * scale, with and without subnormals flushed.
  auto t_of = [&](float v, bool flushed) -> double {
    return flushed ? flush(flush(flush(v) - flush(m.lo)) * m.scale) : (v - m.lo) * m.scale;
  };
  constexpr float kMargins[] = {1.0f / 4096, 1.0f / 1024, 1.0f / 256, 1.0f / 64, 1.0f / 16};
  for (const float eps : kMargins) {
    bool ok = true;
    // A value v sure of cell c (t in [c + eps, c + 1 - eps]) whose cell is c* < c lies below edge c,
    // so t(v) <= t(prev(edge c)) (t is monotone in v); one whose cell is c* > c lies at or past
    // edge c + 1, so t(v) >= t(edge c + 1). Both are ruled out for every c where, at every inner
    // edge c, t(prev(edge c)) < c + eps and t(edge c) > c - eps.
    for (int c = std::max(1, m.win0); c < m.ncells && c <= m.win1 && ok; ++c) {   // the edges held
      const float e = ed[c - m.win0], below = std::nextafter(e, -std::numeric_limits<float>::infinity());
      for (const bool flushed : {false, true}) {   // in double: c +- eps is exact there
        if (below >= m.lo && !(t_of(below, flushed) < c + (double)eps)) ok = false;
        if (e <= m.hi && !(t_of(e, flushed) > c - (double)eps)) ok = false;
      }
    }
    if (ok) return eps;
  }
  return 1.0f;
}

static std::vector<int> resolve_columns(const Table& table, const std::vector<std::string>& names) {
  std::vector<int> out;
  for (auto& n : names) out.push_back((int)table.column_index(n));
  return out;
}

SceneBuilder::SceneBuilder(const Table& table, PlotSpec spec) : table_(table), spec_(std::move(spec)) {
  if (spec_.width <= 0 || spec_.height <= 0)
    throw InputError("--size " + std::to_string(spec_.width) + "x" + std::to_string(spec_.height) +
                     " is not a size; give WIDTHxHEIGHT with both at least 1");
  margin_ = spec_.margin < 0 ? default_margin(spec_.kind) : spec_.margin;
  cols_ = resolve_columns(table_, spec_.columns);
  const char* kind = spec_.kind == PlotKind::Scatter ? "scatter" : spec_.kind == PlotKind::Splom ? "splom" : "pcp";
  if (spec_.kind == PlotKind::Scatter && cols_.size() != 2) throw InputError("--plot scatter needs --x COL and --y COL");
  if (spec_.kind != PlotKind::Scatter && cols_.size() < 2)
    throw InputError(std::string("--plot ") + kind + " needs at least two --columns");
  bool from_data = false;
  for (std::size_t k = 0; k < cols_.size(); ++k) {
    std::optional<std::pair<double, double>> given;
    if (spec_.kind == PlotKind::Scatter) given = k == 0 ? spec_.x_range : spec_.y_range;
    if (spec_.kind == PlotKind::Pcp) given = spec_.y_range;   // one range for every axis, as Datashader's line(axis=1)
    if (spec_.kind != PlotKind::Scatter && !spec_.column_ranges.empty()) given = spec_.column_ranges.at(k);
    from_data |= !given;
    ranges_.push_back(given ? *given : spec_.whole ? spec_.whole->ranges.at(k) : data_range(table_.columns[cols_[k]]));
    origins_.push_back(table_.columns[cols_[k]].origin);
  }
  const std::size_t rows = spec_.whole ? spec_.whole->rows : table_.rows;
  if (rows == 0) {
    const std::string why =
        table_.skipped_rows ? " (every data row, " + std::to_string(table_.skipped_rows) + " in all, was skipped as malformed)"
                            : " (a header and no data rows)";
    if (from_data)
      throw InputError(table_.source + ": no rows" + why + "; there is nothing to draw and no range to draw it on");
    if (!spec_.whole) warnings_.push_back(table_.source + ": no rows" + why + "; the image is empty");
  }
  const char* axis_names[2] = {"--x-range", "--y-range"};
  for (std::size_t k = 0; k < cols_.size() && table_.rows > 0; ++k) {
    const Column& c = table_.columns[cols_[k]];
    if (c.categorical())
      warnings_.push_back("column '" + c.name + "' holds strings (" + std::to_string(c.categories.size()) +
                          " distinct); its axis draws their codes 0.." + std::to_string(c.categories.size() - 1) +
                          " in sorted order");
    if (spec_.kind != PlotKind::Scatter || spec_.whole) continue;
    const auto [lo, hi] = ranges_[k];
    bool any = false, some = false;
    double vlo = 0, vhi = 0;
    for (std::size_t r = 0; r < table_.rows && !any; ++r) {
      const double v = c.value(r);
      if (v != v) continue;
      if (!some) vlo = vhi = v;
      some = true;
      vlo = std::min(vlo, v);
      vhi = std::max(vhi, v);
      any = v >= lo && v <= hi;
    }
    if (!some) {   // whether or not a range was given: no range can hold it
      warnings_.push_back("column '" + c.name + "' has no values (every row is missing); the image is empty");
    } else if (!any) {
      std::ostringstream o;
      o.precision(10);
      o << axis_names[k] << " " << lo << "," << hi << " holds none of column '" << c.name << "'";
      o.precision(c.exact ? 15 : 7);   // float32 offsets: their own digits, not the rounding's
      o << " (its values span " << vlo << ".." << vhi << "); the image is empty";
      warnings_.push_back(o.str());
    }
  }
  build({});   // reports an image too small for the layout now, not at the first frame
}

// A view column is used where a cell holds fewer float offsets than this. A whole column's range on
// 1920 pixels holds about 8700 a cell: there rounding puts a value next to an edge (about 1 in
// 2 x 8700) in the neighbouring cell, as it did before view columns, at no cost per frame; from a
// zoom of about 8 on, every value is in its double's cell.
constexpr double kViewCell = 1024;

// The cells [pix0, pix0 + n) at rest, through the camera along one axis: whole pixels again.
static std::pair<int, int> through(double zoom, double off, int pix0, int n) {
  double a = std::round(zoom * pix0 + off), b = std::round(zoom * (pix0 + n) + off);
  if (!(std::abs(a) < 1e9 && std::abs(b) < 1e9) || b - a > double(1 << 24))
    throw InputError("the camera zooms or pans too far (a plot axis would span " + std::to_string(b - a) +
                     " pixels); use a smaller zoom");
  return {(int)a, std::max(1, (int)(b - a))};
}

Scene SceneBuilder::build(const Camera& cam) const {
  const PlotSpec& spec = spec_;
  const int margin = margin_;
  Scene s;
  s.width = spec.width;
  s.height = spec.height;
  auto anchor = [](double off) { return std::abs(off) < 1e9 ? (int)std::floor(off) : 0; };   // else through() refuses
  s.anchor_x = anchor(cam.off_x);
  s.anchor_y = anchor(cam.off_y);
  auto too_small = [&](const std::string& what) {
    return InputError("--size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                      " leaves no room for " + what + " with --margin " + std::to_string(margin) +
                      "; use a larger --size or a smaller --margin");
  };
  // Points and lines on a column whose offsets are inexact, in a view whose cells hold fewer than kViewCell of
  // its float offsets, read a view column (view_column) from an origin near the cells in view: each
  // value in the cell its double belongs to, however deep the zoom (the offsets from the column's
  // origin step by 2^-24 of its spread: a zoom of 10^6 would put many values in a neighbour's cell,
  // or leave cells that no offset reaches). Built when the axis's range, cell count or view origin
  // changes, not at every pan.
  std::vector<ViewKey> want;
  auto axis = [&](std::size_t k, int pix0, int n, bool flip) {
    const bool along_x = !flip;
    auto [p, m] = through(cam.zoom, along_x ? cam.off_x : cam.off_y, pix0, n);
    const Column& col = table_.columns[(std::size_t)cols_[k]];
    const auto [lo, hi] = ranges_[k];
    double origin = origins_[k];
    int column = cols_[k];
    // The cells in view: pixel p + c (x), p + m - 1 - c (y, flipped) within [0, screen), from view0.
    const long long screen = along_x ? spec.width : spec.height;
    const long long view0 = flip ? (long long)p + m - screen : -(long long)p;
    if (!col.exact) {
      long long c0 = view0, c1 = view0 + screen;
      c0 = std::max(0LL, c0);
      c1 = std::min((long long)m, c1);
      if (c0 < c1) {
        const double S = m / (hi - lo), vlo = lo + c0 / S, vhi = lo + c1 / S;
        const double mag = std::max(std::fabs(vlo - origin), std::fabs(vhi - origin));
        const double step = mag > 0 ? std::ldexp(1.0, std::ilogb(mag) - 23) : 0.0;   // the offsets' float step there
        if ((hi - lo) / m < kViewCell * step) {
          const ViewKey key{cols_[k], view_origin(vlo, vhi), lo, hi, m};
          std::size_t j = 0;
          while (j < want.size() && !(want[j] == key)) ++j;
          if (j == want.size()) want.push_back(key);
          column = (int)(table_.columns.size() + j);
          origin = key.origin;
        }
      }
    }
    // Zoomed far in, the axis has many screens of cells (1920 x 10^4): edges only for the cells
    // within a screen of the view, the window snapped to whole screens so that a pan keeps it (and
    // the scene's edges) for a screen's length. Cells further out are the float estimate, which
    // draws nothing there.
    int w0 = 0, w1 = m;
    if ((long long)m > kWindowScreens * screen) {
      auto floor_to = [&](long long v) { return (v >= 0 ? v / screen : -((-v + screen - 1) / screen)) * screen; };
      const long long a = std::clamp(floor_to(view0 - screen), 0LL, (long long)m - 1);
      const long long b = std::clamp(floor_to(view0 + 2 * screen) + screen, a + 1, (long long)m);
      w0 = (int)a;
      w1 = (int)b;
    }
    return make_axis(lo, hi, p, m, flip, column, s.edges, origin, w0, w1);
  };
  auto xaxis = [&](std::size_t k, int pix0, int n) { return axis(k, pix0, n, false); };
  auto yaxis = [&](std::size_t k, int pix0, int n) { return axis(k, pix0, n, true); };
  if (spec.kind == PlotKind::Scatter || spec.kind == PlotKind::Splom) {
    s.primitive = Scene::Primitive::Points;
    s.size = spec.point_size;
    if (spec.kind == PlotKind::Scatter) {
      int w = spec.width - 2 * margin, h = spec.height - 2 * margin;
      if (w <= 0 || h <= 0) throw too_small("the plot");
      s.maps.push_back(xaxis(0, margin, w));
      s.maps.push_back(yaxis(1, margin, h));
      s.panels.push_back({0, 1});
    } else {
      const int d = (int)cols_.size();
      const int g = d - 1;   // grid of g x g cells; pair (i, j), i < j, at grid column i, row j - 1
      const int cw = spec.width / g, ch = spec.height / g;
      const int pw = cw - 2 * margin, ph = ch - 2 * margin;
      if (pw <= 0 || ph <= 0) throw too_small(std::to_string(g) + "x" + std::to_string(g) + " panels");
      for (int i = 0; i < d; ++i)
        for (int j = i + 1; j < d; ++j) {
          int xm = (int)s.maps.size();
          s.maps.push_back(xaxis(i, i * cw + margin, pw));
          s.maps.push_back(yaxis(j, (j - 1) * ch + margin, ph));
          s.panels.push_back({xm, xm + 1});
        }
    }
  } else {
    s.primitive = Scene::Primitive::Lines;
    s.size = spec.line_width;
    const int d = (int)cols_.size();
    const int w = spec.width - 2 * margin, h = spec.height - 2 * margin;
    if (w <= 0 || h <= 0) throw too_small("the axes");
    for (int k = 0; k < d; ++k) {
      PcpAxis a{};
      a.y = yaxis(k, margin, h);
      // Axis k stands at x = k on the x-range [0, d - 1], both ends inclusive (Datashader's rule).
      int x = (int)((long long)k * w / (d - 1));
      if (x > w - 1) x = w - 1;
      a.x_pix = (int)std::floor(cam.zoom * (margin + x + 0.5) + cam.off_x);
      a.x_u = (float)(a.x_pix - s.anchor_x) + 0.5f;
      s.axes.push_back(a);
    }
  }
  if (!want.empty()) {
    if (!(want == view_keys_) || !view_table_) {
      auto t = std::make_shared<Table>();
      t->rows = table_.rows;
      t->source = table_.source;
      for (const Column& c : table_.columns) {   // the builder's columns as they are, not copied
        Column v;
        v.name = c.name;
        v.origin = c.origin;
        v.exact = c.exact;
        v.time = c.time;
        v.external = c.data();
        v.external_rows = c.size();
        t->columns.push_back(std::move(v));
      }
      for (const ViewKey& key : want)
        t->columns.push_back(view_column(table_.columns[(std::size_t)key.column], key.origin, key.lo, key.hi, key.ncells));
      view_keys_ = want;
      view_table_ = std::move(t);
    }
    s.view_table = view_table_;
  }
  return s;
}

Scene build_scene(const Table& table, const PlotSpec& spec) { return SceneBuilder(table, spec).build({}); }

}  // namespace amortile
