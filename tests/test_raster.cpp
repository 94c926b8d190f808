// Raster stages against independent references: a histogram by Datashader's rule computed here,
// hand-checked Bresenham and coverage values, and the CPU twins bit for bit.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "api/summary.h"
#include "host/error.h"
#include "host/cl_runtime.h"
#include "amort/sampling.h"
#include "host/large_array.h"
#include "host/table.h"
#include "raster/layout.h"
#include "raster/raster_cpu.h"
#include "raster/raster_pass.h"
#include "tests/ds_reference.h"

using namespace amortile;

namespace {

const Table& flights100k() {
  static Table t = load_table(AMORTILE_SOURCE_DIR "/data/flights-100k.csv");
  return t;
}
const Table& iris() {
  static Table t = load_table(AMORTILE_SOURCE_DIR "/data/iris.csv");
  return t;
}

// flights-100k with NaN holes punched into every column (every 97th row, shifted per column).
// The first rows of flights_with_nan(): the anti-aliased twin scans whole bounding boxes.
const Table& flights_head();

const Table& flights_with_nan() {
  static Table t = [] {
    Table c = flights100k();
    for (std::size_t k = 0; k < c.columns.size(); ++k)
      for (std::size_t r = k * 13; r < c.rows; r += 97) c.columns[k].values[r] = std::nanf("");
    return c;
  }();
  return t;
}

const Table& flights_head() {
  static Table t = [] {
    Table c = flights_with_nan();
    c.rows = 6000;
    for (auto& col : c.columns) col.values.resize(c.rows);
    return c;
  }();
  return t;
}

Runtime& rt() { return Runtime::shared(); }

// Tables uploaded once per process, looked up by content: tests' local tables reuse stack addresses.
struct Uploaded {
  std::size_t rows;
  std::vector<std::vector<float>> columns;
  DeviceTable dt;
};
const DeviceTable& on_device(const Table& t) {
  static std::vector<std::unique_ptr<Uploaded>> cache;
  auto same = [&](const Uploaded& u) {
    if (u.rows != t.rows || u.columns.size() != t.columns.size()) return false;
    for (std::size_t c = 0; c < t.columns.size(); ++c)
      if (!std::equal(u.columns[c].begin(), u.columns[c].end(), t.columns[c].values.begin(), t.columns[c].values.end(),
                      [](float a, float b) { return a == b || (a != a && b != b); }))
        return false;
    return true;
  };
  for (auto& u : cache) if (same(*u)) return u->dt;
  auto u = std::make_unique<Uploaded>();
  u->rows = t.rows;
  for (auto& c : t.columns) u->columns.push_back(c.values);
  u->dt = upload_table(rt(), t);
  cache.push_back(std::move(u));
  return cache.back()->dt;
}

std::vector<std::uint64_t> device_render(const Table& t, const Scene& s, RasterConfig cfg = {}) {
  RasterPass pass(rt(), cfg);
  return pass.render(on_device(t), s, native_lattice(s.width, s.height));
}

// Datashader's point rule as its source computes it (datashader 0.19, core.py
// compute_scale_and_translate and glyphs/points.py _perform_extend_points), independently of the
// raster code: s = n / (hi - lo), t = -lo * s, xx = int(v * s + t) in double, xx >= n -> n - 1.
int ds_bin(double v, double lo, double hi, int n) {
  if (!(v >= lo && v <= hi)) return -1;
  const double s = n / (hi - lo), t = -lo * s;
  int xx = (int)(v * s + t);
  return xx >= n ? n - 1 : xx;
}

std::vector<std::uint64_t> ds_histogram(const Table& t, const std::string& xc, const std::string& yc,
                                        double x0, double x1, double y0, double y1, int W, int H) {
  std::vector<std::uint64_t> h((std::size_t)W * H, 0);
  const Column& xs = t.column(xc);
  const Column& ys = t.column(yc);
  for (std::size_t r = 0; r < t.rows; ++r) {
    int cx = ds_bin(xs.value(r), x0, x1, W), cy = ds_bin(ys.value(r), y0, y1, H);
    if (cx < 0 || cy < 0) continue;
    h[(std::size_t)(H - 1 - cy) * W + cx] += 1;
  }
  return h;
}

std::size_t count_diff(const std::vector<std::uint64_t>& a, const std::vector<std::uint64_t>& b) {
  if (a.size() != b.size()) return std::numeric_limits<std::size_t>::max();
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += a[i] != b[i];
  return n;
}

}  // namespace

TEST(PointsRaster, MatchesDatashaderHistogramWithNanAndOutOfRange) {
  const Table& t = flights_with_nan();
  struct Case { const char *x, *y; double x0, x1, y0, y1; int W, H; };
  // Ranges narrower than the data (rows outside are dropped), and integer-valued columns whose
  // values fall exactly on cell edges (day 0..180 on 360 cells: every value is an edge).
  for (Case c : {Case{"distance", "delay", 200, 3000, -30, 200, 301, 157},
                 Case{"day", "hour", 0, 180, 0, 24, 360, 96},
                 Case{"day", "delay", 10.5, 170.25, -60, 60, 1000, 7},
                 // flights' own ranges at 960x540: delay 530 is on an edge in exact arithmetic
                 // ((530 + 70) * 540 / 1500 = 216) but Datashader's double arithmetic gives
                 // 530 * 0.36 + 25.2 = 215.99999999999997, cell 215.
                 Case{"distance", "delay", 31, 4962, -70, 1430, 960, 540}}) {
    PlotSpec spec;
    spec.kind = PlotKind::Scatter;
    spec.columns = {c.x, c.y};
    spec.x_range = {{c.x0, c.x1}};
    spec.y_range = {{c.y0, c.y1}};
    spec.width = c.W;
    spec.height = c.H;
    Scene s = build_scene(t, spec);
    auto expect = ds_histogram(t, c.x, c.y, c.x0, c.x1, c.y0, c.y1, c.W, c.H);
    std::uint64_t kept = 0;
    for (auto v : expect) kept += v;
    ASSERT_GT(kept, 1000u);
    ASSERT_LT(kept, t.rows);   // some rows were dropped
    auto dev = device_render(t, s);
    for (auto& v : dev) {
      ASSERT_EQ(v % AT_WEIGHT_ONE, 0u);
      v /= AT_WEIGHT_ONE;
    }
    EXPECT_EQ(count_diff(dev, expect), 0u) << c.x << " x " << c.y;
    auto cpu = raster_cpu(t, s, native_lattice(c.W, c.H));
    for (auto& v : cpu) v /= AT_WEIGHT_ONE;
    EXPECT_EQ(count_diff(cpu, expect), 0u) << c.x << " x " << c.y;
  }
}

TEST(PointsRaster, CellsFollowDatashadersDoubleArithmeticNotExactArithmetic) {
  // One point at y = 530 on the range [-70, 1430] over 540 rows: cell 215 as Datashader computes it
  // (see above), where exact arithmetic would say 216. x = 0 on [0, 1] is cell 0.
  Table t;
  t.rows = 1;
  t.columns = {Column{"x", {0.0f}, {}}, Column{"y", {530.0f}, {}}};
  PlotSpec spec;
  spec.columns = {"x", "y"};
  spec.x_range = {{0.0, 1.0}};
  spec.y_range = {{-70.0, 1430.0}};
  spec.width = 1;
  spec.height = 540;
  Scene s = build_scene(t, spec);
  auto dev = device_render(t, s);
  ASSERT_EQ(dev.size(), 540u);
  EXPECT_EQ(dev[539 - 215], (std::uint64_t)AT_WEIGHT_ONE);
  EXPECT_EQ(ds_bin(530.0, -70, 1430, 540), 215);
}

// Datashader's cell without the range test, clamped as the rule clamps (the edges' definition).
static int ds_cell_clamped(double v, double lo, double hi, int n) {
  const double s = n / (hi - lo), t = -lo * s;
  const double x = v * s + t;
  if (x >= n) return n - 1;
  return x < 1 ? 0 : (int)x;
}

TEST(Layout, EdgesFollowTheRuleOnZeroSubnormalsHugeValuesAndOneUlpRanges) {
  const float fmax = std::numeric_limits<float>::max(), inf = std::numeric_limits<float>::infinity();
  struct Case { double lo, hi; int n; double origin; };
  const std::vector<Case> cases = {
      {-100, 100, 600, 0}, {-1, 1, 600, 0}, {-60, 180, 600, 0}, {-100, 100, 800, 0},   // an edge on 0
      {-1e-40, 1e-40, 7, 0}, {0, 1e-38, 640, 0}, {-1e-45, 1e-45, 3, 0},                // subnormals
      {-(double)fmax, (double)fmax, 640, 0}, {3.0e38, (double)fmax, 100, 0},           // near FLT_MAX
      {1, (double)std::nextafter(1.0f, 2.0f), 10, 0}, {1e8, 1e8 + 8, 640, 0},          // one ulp
      {1.7e9, 1.7e9 + 1000, 640, 1.7e9 + 500}, {1e15, 1e15 + 1, 16, 1e15},             // with an origin
  };
  for (const Case& c : cases) {
    std::vector<float> edges;
    const AxisMap m = make_axis(c.lo, c.hi, 0, c.n, false, 0, edges, c.origin);
    ASSERT_EQ(edges.size(), (std::size_t)c.n + 1);
    auto cell = [&](float v) { return ds_cell_clamped(c.origin + (double)v, c.lo, c.hi, c.n); };
    for (int k = 1; k < c.n; ++k) {
      const float e = edges[k];
      SCOPED_TRACE(std::to_string(c.lo) + "," + std::to_string(c.hi) + " n=" + std::to_string(c.n) + " edge " +
                   std::to_string(k));
      EXPECT_GE(e, edges[k - 1]);
      if (e == inf) {   // no float reaches cell k
        EXPECT_LT(cell(fmax), k);
        continue;
      }
      EXPECT_GE(cell(e), k);
      EXPECT_LT(cell(std::nextafter(e, -inf)), k);
    }
    // The bounds keep exactly the offsets whose value is inside [lo, hi].
    EXPECT_GE(c.origin + (double)m.lo, c.lo);
    EXPECT_LT(c.origin + (double)std::nextafter(m.lo, -inf), c.lo);
    EXPECT_LE(c.origin + (double)m.hi, c.hi);
    EXPECT_GT(c.origin + (double)std::nextafter(m.hi, inf), c.hi);
  }
  // In ranges of few floats, every float's cell through the edges is Datashader's.
  for (const Case& c : {cases[4], cases[6], cases[9], cases[10]}) {
    std::vector<float> edges;
    const AxisMap m = make_axis(c.lo, c.hi, 0, c.n, false, 0, edges, c.origin);
    std::size_t floats = 0;
    for (float v = m.lo; v <= m.hi && floats < 100000; v = std::nextafter(v, inf), ++floats)
      EXPECT_EQ(at_cell(m, edges.data(), v), ds_bin(c.origin + (double)v, c.lo, c.hi, c.n)) << v;
    EXPECT_GT(floats, 0u);
  }
  // The edge on 0 of [-100, 100] over 600 cells: Datashader puts every float of (-2.8e-14, 0) in cell
  // 300 already (v * s + t rounds to 300), so the edge is far below 0 in float steps.
  std::vector<float> edges;
  make_axis(-100, 100, 0, 600, false, 0, edges);
  EXPECT_LT(edges[300], 0.0f);
  EXPECT_GT(edges[300], -1e-13f);
}

// Unix timestamps (1.7e9 s: 128 s apart in float32) and values near 1e15 spread over 1 keep every
// distinct value: columns of float32 offsets from an origin, the cells by Datashader's rule on the
// values in double.
TEST(LargeCoordinates, TimestampsAndValuesNear1e15DrawEveryCell) {
  std::string csv = "t,big,y\n";
  for (int r = 0; r < 2000; ++r) {
    char frac[8];
    std::snprintf(frac, sizeof frac, "%03d", (r % 8) * 125);
    csv += std::to_string(1700000000LL + r / 2) + "," + std::to_string(1000000000000000LL + r % 64 / 8) + "." + frac +
           "," + std::to_string(r % 5) + "\n";
  }
  const Table t = parse_csv(csv.data(), csv.size(), "times.csv");
  const Column& tc = t.column("t");
  EXPECT_NE(tc.origin, 0.0);
  EXPECT_TRUE(tc.exact);
  EXPECT_TRUE(t.column("big").exact);
  EXPECT_EQ(tc.value(1999), 1700000999.0);
  EXPECT_EQ(t.column("big").value(11), 1e15 + 1.375);
  struct View { const char* x; double lo, hi; int w; };
  for (View v : {View{"t", 1700000000, 1700001000, 640}, View{"big", 1e15, 1e15 + 8, 64},
                 View{"t", 1700000100, 1700000110, 33}}) {
    PlotSpec spec;
    spec.columns = {v.x, "y"};
    spec.x_range = {{v.lo, v.hi}};
    spec.y_range = {{0, 4}};
    spec.width = v.w;
    spec.height = 5;
    const Scene s = build_scene(t, spec);
    auto dev = device_render(t, s);
    EXPECT_EQ(count_diff(dev, raster_cpu(t, s, native_lattice(v.w, 5))), 0u) << v.x;
    for (auto& c : dev) c /= AT_WEIGHT_ONE;
    const auto expect = ds_histogram(t, v.x, "y", v.lo, v.hi, 0, 4, v.w, 5);
    EXPECT_EQ(count_diff(dev, expect), 0u) << v.x;
    std::size_t filled = 0;
    for (int x = 0; x < v.w; ++x) {
      std::uint64_t col = 0;
      for (int y = 0; y < 5; ++y) col += dev[(std::size_t)y * v.w + x];
      filled += col > 0;
    }
    // 1000 s on 640 columns: every column holds a second; 1e15..1e15+8 in eighths: 64 of 64.
    if (v.w != 33) {
      EXPECT_EQ(filled, (std::size_t)v.w) << v.x;
    }
  }
  // Parallel coordinates through the time axis: the twin's bits, and each row's vertex cell on the
  // time axis is Datashader's.
  PlotSpec pcp;
  pcp.kind = PlotKind::Pcp;
  pcp.columns = {"y", "t", "big"};
  pcp.width = 300;
  pcp.height = 777;
  pcp.margin = 0;
  const Scene s = build_scene(t, pcp);
  EXPECT_EQ(count_diff(device_render(t, s), raster_cpu(t, s, native_lattice(300, 777))), 0u);
  for (std::size_t r = 0; r < t.rows; r += 37)
    EXPECT_EQ(at_cell(s.axes[1].y, s.edges.data(), tc.values[r]), ds_bin(tc.value(r), 1700000000, 1700000999, 777));
}

// Unix times with fractions of a second over a day (float32 offsets from the column's origin step
// by 1/256 s there) in views of a day, a second and 86.4 ms (a zoom of 10^6): every point in the
// cell Datashader's rule gives its double, counted as such, natively and on discs and SPLOM panels
// the CPU twin's bits.
TEST(LargeCoordinates, FractionalTimesKeepDatashadersCellsAtAZoomOf1e6) {
  const std::size_t n = 60000;
  std::vector<std::vector<double>> vals;
  const Table table = test::fractional_times_table(n, &vals);
  const std::vector<double>&t = vals[0], &y = vals[1];
  ASSERT_FALSE(table.columns[0].exact);
  ASSERT_TRUE(table.columns[0].doubles);
  for (std::size_t r = 0; r < n; ++r) ASSERT_EQ(table.columns[0].read_value(r), t[r]);
  const Table few = test::fractional_times_table(3000);   // the same first 3000 rows
  for (std::size_t r = 0; r < few.rows; ++r) ASSERT_EQ(few.columns[0].read_value(r), t[r]);
  const int W = 640, H = 16;
  struct View { double lo, hi; };
  const double mid = 1700043200.0;
  for (View v : {View{1700000000.0, 1700086400.0}, View{mid - 0.5, mid + 0.5}, View{mid - 0.0432, mid + 0.0432}}) {
    SCOPED_TRACE(std::to_string(v.hi - v.lo) + " s");
    PlotSpec spec;
    spec.columns = {"t", "y"};
    spec.x_range = {{v.lo, v.hi}};
    spec.y_range = {{0, 1}};
    spec.width = W;
    spec.height = H;
    const Scene s = build_scene(table, spec);
    const bool fine = v.hi - v.lo < 10;   // the day's cells hold 34000 offsets each: no view column
    ASSERT_EQ(s.view_table != nullptr, fine);
    if (fine) {
      EXPECT_EQ(s.view_table->columns.size(), 4u);   // t reads a view column
    }
    const auto expect = test::ds_scatter(t, y, v.lo, v.hi, W, 0, 0, 1, H, 0, W, H);
    std::size_t in = 0;
    for (std::uint64_t c : expect) in += c / AT_WEIGHT_ONE;
    EXPECT_GT(in, fine ? 500u : 50000u);
    const auto dev = device_render(table, s);
    if (fine) {
      EXPECT_EQ(count_diff(dev, expect), 0u);
    }
    EXPECT_EQ(count_diff(dev, raster_cpu(table, s, native_lattice(W, H))), 0u);
    EXPECT_EQ(count_rows(table, PlotKind::Scatter, {0, 1}, {{v.lo, v.hi}, {0, 1}}, -1, 0, &s).drawn, in);
    if (!fine) continue;
    // Discs and SPLOM panels of two such columns: the twin's bits.
    PlotSpec discs = spec;
    discs.point_size = 2.5f;
    const Scene ds = build_scene(table, discs);
    EXPECT_EQ(count_diff(device_render(table, ds), raster_cpu(table, ds, native_lattice(W, H))), 0u);
    PlotSpec splom;
    splom.kind = PlotKind::Splom;
    splom.columns = {"t", "y", "t2"};
    splom.column_ranges = {{v.lo, v.hi}, {0, 1}, {v.lo, v.hi}};
    splom.width = 2 * W;
    splom.height = 2 * 64;
    const Scene ss = build_scene(table, splom);
    EXPECT_EQ(count_diff(device_render(table, ss), raster_cpu(table, ss, native_lattice(2 * W, 2 * 64))), 0u);
    // Parallel coordinates through two such axes, 640 px tall (of 3000 rows: the twin scans each
    // anti-aliased segment's box): aliased and anti-aliased lines the twin's bits, and every in-range
    // vertex on the time axis in its double's cell.
    for (float width : {0.0f, 1.5f}) {
      PlotSpec pcp;
      pcp.kind = PlotKind::Pcp;
      pcp.columns = {"y", "t", "t2"};
      pcp.column_ranges = {{0, 1}, {v.lo, v.hi}, {v.lo, v.hi}};
      pcp.width = 200;
      pcp.height = W;
      pcp.margin = 0;
      pcp.line_width = width;
      const Scene ps = build_scene(few, pcp);
      ASSERT_TRUE(ps.view_table);
      EXPECT_EQ(count_diff(device_render(few, ps), raster_cpu(few, ps, native_lattice(200, W))), 0u) << width;
      const AxisMap& ta = ps.axes[1].y;
      const float* tv = ps.view_table->columns[(std::size_t)ta.column].data();
      std::size_t vertices = 0;
      for (std::size_t r = 0; r < few.rows; ++r) {
        const long long c = test::ds_cell(t[r], v.lo, v.hi, W);
        ASSERT_EQ(at_cell(ta, ps.edges.data(), tv[r]), (int)c) << r;
        vertices += c >= 0;
      }
      EXPECT_GT(vertices, 200u);
      std::size_t whole = 0;   // rows with every value in range (y is in [0, 1) always)
      for (std::size_t r = 0; r < few.rows; ++r) whole += t[r] >= v.lo && t[r] <= v.hi && vals[2][r] >= v.lo && vals[2][r] <= v.hi;
      EXPECT_EQ(count_rows(few, PlotKind::Pcp, {1, 0, 2}, pcp.column_ranges, -1, 0, &ps).drawn, whole);
    }
  }
}

TEST(PointsRaster, DefaultRangeIsDataMinMaxBothEndsInclusive) {
  const Table& t = iris();
  PlotSpec spec;
  spec.columns = {"sepal_length", "petal_width"};
  spec.width = 37;
  spec.height = 23;
  Scene s = build_scene(t, spec);
  auto xr = data_range(t.column("sepal_length")), yr = data_range(t.column("petal_width"));
  EXPECT_FLOAT_EQ((float)xr.first, 4.3f);
  EXPECT_FLOAT_EQ((float)xr.second, 7.9f);
  auto expect = ds_histogram(t, "sepal_length", "petal_width", xr.first, xr.second, yr.first, yr.second, 37, 23);
  std::uint64_t total = 0;
  for (auto v : expect) total += v;
  EXPECT_EQ(total, 150u);   // nothing dropped: both ends are inclusive
  auto dev = device_render(t, s);
  for (auto& v : dev) v /= AT_WEIGHT_ONE;
  EXPECT_EQ(count_diff(dev, expect), 0u);
}

TEST(PointsRaster, DiscsMatchTwinAndAnalyticCoverage) {
  const Table& t = flights_with_nan();
  PlotSpec spec;
  spec.kind = PlotKind::Splom;
  spec.columns = {"day", "hour", "delay"};
  spec.width = 211;
  spec.height = 143;
  spec.point_size = 3.0f;
  Scene s = build_scene(t, spec);
  EXPECT_EQ(count_diff(device_render(t, s), raster_cpu(t, s, native_lattice(211, 143))), 0u);

  // One point at the centre of pixel (5, 5), diameter 3: r = 1.5, coverage clamp(r + 0.5 - d).
  Table one;
  one.rows = 1;
  one.columns = {Column{"x", {5.5f}, {}}, Column{"y", {10.0f - 5.5f}, {}}};
  PlotSpec ps;
  ps.columns = {"x", "y"};
  ps.x_range = {{0.0, 10.0}};
  ps.y_range = {{0.0, 10.0}};
  ps.width = ps.height = 10;
  ps.point_size = 3.0f;
  Scene d = build_scene(one, ps);
  auto u = device_render(one, d);
  auto at = [&](int x, int y) { return u[y * 10 + x]; };
  EXPECT_EQ(at(5, 5), 256u);                                   // d = 0
  EXPECT_EQ(at(6, 5), 256u);                                   // d = 1: 2 - 1 = 1
  EXPECT_EQ(at(7, 5), 0u);                                     // d = 2
  EXPECT_EQ(at(6, 6), (std::uint64_t)std::lround((2.0 - std::sqrt(2.0)) * 256));   // d = sqrt 2
  EXPECT_EQ(count_diff(u, raster_cpu(one, d, native_lattice(10, 10))), 0u);
}

namespace {
// A PCP scene built by hand: axes at the given columns, every column mapped from [0, 1] (or
// [lo, hi]) onto the rows with margin 0.
Scene hand_pcp(int W, int H, std::vector<int> xs, double lo = 0, double hi = 1, float width = 0) {
  Scene s;
  s.primitive = Scene::Primitive::Lines;
  s.width = W;
  s.height = H;
  s.size = width;
  for (std::size_t k = 0; k < xs.size(); ++k) {
    PcpAxis a{};
    a.y = make_axis(lo, hi, 0, H, true, (int)k, s.edges);
    a.x_pix = xs[k];
    a.x_u = (float)xs[k] + 0.5f;
    s.axes.push_back(a);
  }
  return s;
}
Table rows_table(std::vector<std::vector<float>> cols) {
  Table t;
  t.rows = cols[0].size();
  for (std::size_t k = 0; k < cols.size(); ++k) t.columns.push_back(Column{std::string("c").append(std::to_string(k)), cols[k], {}});
  return t;
}
}  // namespace

TEST(LinesRaster, BresenhamHandCheckedXMajorWithSharedVertexAndNaN) {
  const float nan = std::nanf("");
  // Row 0: (0, 1, 0); row 1: (NaN, 0.5, 1). Worked out by hand with the error-term loop.
  Table t = rows_table({{0.0f, nan}, {1.0f, 0.5f}, {0.0f, 1.0f}});
  Scene s = hand_pcp(9, 4, {0, 4, 8});
  const std::uint64_t expect[4][9] = {
      {0, 0, 0, 0, 1, 0, 1, 1, 1},
      {0, 0, 1, 1, 1, 2, 0, 0, 0},
      {0, 1, 0, 0, 0, 0, 1, 1, 0},
      {1, 0, 0, 0, 0, 0, 0, 0, 1},
  };
  std::vector<std::uint64_t> e;
  for (auto& row : expect) for (auto v : row) e.push_back(v * AT_WEIGHT_ONE);
  EXPECT_EQ(count_diff(device_render(t, s), e), 0u);
  EXPECT_EQ(count_diff(raster_cpu(t, s, native_lattice(9, 4)), e), 0u);
}

TEST(LinesRaster, YMajorTiesFollowDatashaderWhoseYAxisPointsUp) {
  // Datashader 0.19.1 drew these two (Canvas(3, 9).line(df, x=[0, 1], y=["a", "b"], axis=1) with
  // (a, b) = (0, 1) and (1, 0)), image rows from the top: a tie steps x on the way up, not down.
  Table up = rows_table({{0.0f}, {1.0f}}), down = rows_table({{1.0f}, {0.0f}});
  Scene s = hand_pcp(3, 9, {0, 2});
  const std::vector<int> up_x = {2, 2, 2, 1, 1, 1, 1, 0, 0}, down_x = {0, 0, 0, 1, 1, 1, 1, 2, 2};   // per row
  for (auto [t, xs] : {std::pair{&up, up_x}, std::pair{&down, down_x}}) {
    std::vector<std::uint64_t> e(27, 0);
    for (int y = 0; y < 9; ++y) e[y * 3 + xs[y]] = AT_WEIGHT_ONE;
    EXPECT_EQ(count_diff(device_render(*t, s), e), 0u);
    EXPECT_EQ(count_diff(raster_cpu(*t, s, native_lattice(3, 9)), e), 0u);
  }
  // Every segment between two axes 12 px apart on 40 rows (every dy, steep and shallow, up and down),
  // natively and on strided lattices, against the transcription above.
  const int W = 13, H = 40;
  Scene pcp = hand_pcp(W, H, {0, 12}, 0.0, H);
  std::vector<float> a, b;
  for (int y0 = 0; y0 < H; ++y0)
    for (int y1 = 0; y1 < H; ++y1) {
      a.push_back(y0 + 0.5f);   // cell y0 from the bottom
      b.push_back(y1 + 0.5f);
    }
  for (std::size_t r = 0; r < a.size(); ++r) {
    Table one = rows_table({{a[r]}, {b[r]}});
    std::vector<std::uint64_t> e((std::size_t)W * H, 0);
    for (auto [x, y] : test::ds_bresenham_up(0, (int)a[r], 12, (int)b[r])) e[(std::size_t)(H - 1 - y) * W + x] = AT_WEIGHT_ONE;
    ASSERT_EQ(count_diff(raster_cpu(one, pcp, native_lattice(W, H)), e), 0u) << a[r] << " -> " << b[r];
  }
  Table all = rows_table({a, b});
  std::vector<std::uint64_t> e((std::size_t)W * H, 0);
  for (std::size_t r = 0; r < a.size(); ++r)
    for (auto [x, y] : test::ds_bresenham_up(0, (int)a[r], 12, (int)b[r])) e[(std::size_t)(H - 1 - y) * W + x] += AT_WEIGHT_ONE;
  EXPECT_EQ(count_diff(device_render(all, pcp), e), 0u);
  for (auto [sx, sy, px, py] : std::vector<std::array<int, 4>>{{2, 2, 1, 0}, {3, 1, 0, 0}, {1, 4, 0, 3}, {4, 4, 2, 1}}) {
    Lattice lat{};
    lat.stride_x = sx;
    lat.stride_y = sy;
    lat.phase_x = px;
    lat.phase_y = py;
    lat.native_w = W;
    lat.native_h = H;
    lat.low_w = (W - px + sx - 1) / sx;
    lat.low_h = (H - py + sy - 1) / sy;
    std::vector<std::uint64_t> el((std::size_t)lat.low_w * lat.low_h, 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const int i = at_lattice_index(lat, x, y);
        if (i >= 0) el[i] = e[(std::size_t)y * W + x];
      }
    RasterPass pass(rt());
    EXPECT_EQ(count_diff(pass.render(on_device(all), pcp, lat), el), 0u) << sx << "x" << sy;
  }
}

TEST(LinesRaster, AntialiasedAnalyticCoverage) {
  // A horizontal segment at v = 5.75 from u = 0.5 to u = 20.5 (the axes' pixel centres).
  Table t = rows_table({{4.25f}, {4.25f}});
  for (auto [w, centre, below, above, cap] :
       std::vector<std::tuple<float, int, int, int, int>>{{1.5f, 256, 128, 0, 56}, {3.0f, 256, 256, 192, 248},
                                                          {0.5f, 96, 32, 0, 0}}) {
    Scene s = hand_pcp(30, 10, {0, 20}, 0.0, 10.0, w);
    auto u = device_render(t, s);
    auto at = [&](int x, int y) { return (int)u[y * 30 + x]; };
    // Pixel (10, 5): d = 0.25; (10, 6): d = 0.75; (10, 4): d = 1.25; (21, 5): 1 past the end, d = sqrt(1 + 0.25^2).
    auto cov = [&](double d) {
      double we = std::max<double>(w, 1), in = std::min<double>(w, 1);
      return (int)std::floor(std::clamp(0.5 * (we + 1) - d, 0.0, 1.0) * in * 256 + 0.5);
    };
    EXPECT_EQ(at(10, 5), cov(0.25)) << w;
    EXPECT_EQ(at(10, 6), cov(0.75)) << w;
    EXPECT_EQ(at(10, 4), cov(1.25)) << w;
    EXPECT_EQ(at(21, 5), cov(std::sqrt(1.0 + 0.25 * 0.25))) << w;
    EXPECT_EQ(cov(0.25), centre);
    EXPECT_EQ(cov(0.75), below);
    EXPECT_EQ(cov(1.25), above);
    EXPECT_EQ(cov(std::sqrt(1.0 + 0.25 * 0.25)), cap);
    EXPECT_EQ(count_diff(u, raster_cpu(t, s, native_lattice(30, 10))), 0u) << w;
  }
}

TEST(LinesRaster, AntialiasedJoinCountsSharedVertexOnce) {
  // A straight polyline through three axes equals one segment from the first to the last.
  Table t3 = rows_table({{2.0f}, {2.0f}, {2.0f}});
  Scene s3 = hand_pcp(41, 9, {0, 20, 40}, 0.0, 9.0, 2.0f);
  Table t2 = rows_table({{2.0f}, {2.0f}});
  Scene s2 = hand_pcp(41, 9, {0, 40}, 0.0, 9.0, 2.0f);
  EXPECT_EQ(count_diff(device_render(t3, s3), device_render(t2, s2)), 0u);
}

// On lattice `lat`: the kernels' image (RasterPass with `config`) equals the twin's, and the scene
// draws something there.
static void expect_twin_on(const Table& t, const Scene& s, const Lattice& lat, const RasterConfig& config,
                           const std::string& what) {
  const auto dev = RasterPass(rt(), config).render(on_device(t), s, lat);
  const auto cpu = raster_cpu(t, s, lat);
  std::uint64_t sum = 0;
  for (auto x : cpu) sum += x;
  EXPECT_GT(sum, 0u) << what;
  EXPECT_EQ(count_diff(dev, cpu), 0u) << what << " " << s.width << "x" << s.height << " lattice " << lat.stride_x << "x"
                                      << lat.stride_y << " phase " << lat.phase_x << "," << lat.phase_y;
}

// On a random strided lattice (strides 1..5, any phase).
static void expect_twin_on_random_lattice(const Table& t, const Scene& s, std::mt19937& rng, const std::string& what) {
  const int ax = 1 + rng() % 5, ay = 1 + rng() % 5;
  expect_twin_on(t, s, frame_lattice(s.width, s.height, {ax, ay}, rng() % ax, rng() % ay), RasterConfig{}, what);
}

// A PCP of W x H with axes at xs whose x_u lie up to 2 * jitter left of the pixel centres, at a random
// anchor within 4 pixels of the origin.
static Scene jittered_pcp(int W, int H, const std::vector<int>& xs, float width, float jitter, std::mt19937& rng) {
  Scene s = hand_pcp(W, H, xs, 0.0, 1.0, width);
  for (PcpAxis& a : s.axes) a.x_u = (float)a.x_pix + 0.5f - jitter * (float)(rng() % 3);
  s.anchor_x = (int)(rng() % 9) - 4;
  s.anchor_y = (int)(rng() % 9) - 4;
  for (PcpAxis& a : s.axes) a.x_u -= (float)s.anchor_x;
  return s;
}

// The kernels visit, per major column, only the minor-axis band that a segment can reach (and per
// row only a disc's chord); the twins scan whole bounding boxes. Segments at every angle (flat,
// vertical, 45 degrees, length 0, joins), widths 0.25..7.5, discs 1.5..16, strided lattices at every
// phase and anchors off the origin: the same bits, so no pixel of weight > 0 lies outside a band.
TEST(LinesRaster, AntialiasedBandsHoldEveryCoveredPixelAtEveryAngleWidthLatticeAndAnchor) {
  std::mt19937 rng(20261221);
  for (int trial = 0; trial < 40; ++trial) {
    const int W = 40 + rng() % 60, H = 30 + rng() % 50;
    const float widths[] = {0.25f, 0.5f, 1.0f, 1.5f, 2.0f, 3.0f, 7.5f};
    // Axis positions: gaps 0 (vertical segments), 1 and a random share of the width.
    std::vector<int> xs{(int)(rng() % 8)};
    for (int k = 0; k < 3; ++k) {
      const int g = trial % 5 == 0 && k == 1 ? 0 : (k == 2 ? 1 : 1 + (int)(rng() % (W / 2)));
      xs.push_back(std::min(xs.back() + g, W - 1));
    }
    Scene s = jittered_pcp(W, H, xs, widths[trial % 7], 0.37f, rng);
    std::vector<std::vector<float>> cols(4);
    std::uniform_real_distribution<float> v(0.0f, 1.0f);
    for (int r = 0; r < 60; ++r) {
      const int kind = r % 6;   // random, flat, 45 degrees where the gap allows, repeated, tiny steps, NaN breaks
      float y = v(rng);
      for (int k = 0; k < 4; ++k) {
        float val = v(rng);
        if (kind == 1) val = y;
        if (kind == 2 && k > 0) val = std::clamp(cols[k - 1].back() + (float)(xs[k] - xs[k - 1]) / (float)H, 0.0f, 1.0f);
        if (kind == 3 && k > 0) val = cols[k - 1].back();
        if (kind == 4) val = std::clamp(y + 0.01f * (float)k, 0.0f, 1.0f);
        if (kind == 5 && k == 2 && r % 12 == 5) val = std::nanf("");
        cols[k].push_back(val);
      }
    }
    Table t = rows_table(cols);
    expect_twin_on_random_lattice(t, s, rng, "trial " + std::to_string(trial) + " width " + std::to_string(s.size));
  }
}

// Steep segments are drawn 8 rows at a time, each row's run as one 4- or 8-wide vector from its first
// pixel, and shallow ones 8 columns at a time over their joint band, where
// the block's rows lie inside the image and the segment's length. Steep and shallow segments of
// widths 0.5..3 (runs of up to 4 and of 5..8 pixels) at every slope, with axes on and near the left
// and right borders (runs crossing an edge, just inside it, on it), near the top and bottom, joins,
// NaN breaks, short segments, anchors off the origin, on the native frame and on lattices of whole
// columns (stride_y 2..4): the twin's bits, so no pixel of a run is lost, doubled or shifted, and
// nothing is written past a row.
TEST(LinesRaster, AntialiasedBlocksMatchTheTwinAtEverySlopeWidthAndBorder) {
  std::mt19937 rng(20261225);
  const float widths[] = {0.5f, 1.0f, 1.5f, 2.0f, 3.0f};
  for (int trial = 0; trial < 40; ++trial) {
    const int W = 48 + rng() % 90, H = 60 + rng() % 80;
    // Axes 1..H/3 apart (steep segments) or W/4..W/2 apart (shallow ones, odd trials), starting on
    // the left border, near it or inside, and a last one on or near the right border.
    std::vector<int> xs{(int)(rng() % 4)};
    const int gap = trial % 2 ? W / 4 + (int)(rng() % (W / 4)) : 0;
    for (int k = 0; k < 2; ++k) xs.push_back(std::min(xs.back() + (gap ? gap : 1 + (int)(rng() % (H / 3))), W - 1));
    xs.push_back(W - 1 - (int)(rng() % 4));
    if (xs[3] <= xs[2]) xs[3] = xs[2];
    Scene s = jittered_pcp(W, H, xs, widths[trial % 5], 0.41f, rng);
    std::vector<std::vector<float>> cols(4);
    std::uniform_real_distribution<float> v(0.0f, 1.0f);
    for (int r = 0; r < 96; ++r) {
      const int kind = r % 6;   // random, near the top and bottom, short, NaN breaks, along a border
      const bool top = rng() % 2;
      for (int k = 0; k < 4; ++k) {
        float val = v(rng);
        if (kind == 1) val = k % 2 ? 0.02f * v(rng) : 1.0f - 0.02f * v(rng);
        if (kind == 5) val = top ? 1.0f - 0.015f * v(rng) : 0.015f * v(rng);
        if (kind == 2 && k > 0) val = std::clamp(cols[k - 1].back() + 0.1f * (v(rng) - 0.5f), 0.0f, 1.0f);
        if (kind == 3 && k == 1 && r % 10 == 3) val = std::nanf("");
        cols[k].push_back(val);
      }
    }
    Table t = rows_table(cols);
    const int sy = 2 + rng() % 3;
    for (const Lattice& lat : {frame_lattice(W, H, {1, 1}, 0, 0), frame_lattice(W, H, {1, sy}, 0, (int)(rng() % sy))})
      expect_twin_on(t, s, lat, RasterConfig{}, "trial " + std::to_string(trial) + " width " + std::to_string(s.size));
  }
}

// Discs of the given size from columns c0, c1 over [0, 10]^2 on a W x H image, at a random anchor.
static Scene disc_scene(const Table& t, int W, int H, float size, std::mt19937& rng) {
  PlotSpec spec;
  spec.columns = {"c0", "c1"};
  spec.x_range = {{0.0, 10.0}};
  spec.y_range = {{0.0, 10.0}};
  spec.width = W;
  spec.height = H;
  spec.point_size = size;
  Scene s = build_scene(t, spec);
  s.anchor_x = (int)(rng() % 9) - 4;
  s.anchor_y = (int)(rng() % 9) - 4;
  return s;
}

TEST(PointsRaster, DiscChordsHoldEveryCoveredPixelAtEverySizeLatticeAndAnchor) {
  std::mt19937 rng(20261222);
  const float sizes[] = {1.5f, 2.0f, 3.0f, 4.0f, 5.5f, 9.0f, 16.0f};
  for (int trial = 0; trial < 28; ++trial) {
    const int W = 30 + rng() % 50, H = 20 + rng() % 40;
    std::uniform_real_distribution<float> v(0.0f, 10.0f);
    std::vector<std::vector<float>> cols(2);
    for (int r = 0; r < 80; ++r) {
      // Random, on pixel centres and on pixel corners (the chord's ends fall on centres there).
      float x = v(rng), y = v(rng);
      if (r % 3 == 1) { x = (std::floor(x * W / 10) + 0.5f) * 10 / W; y = (std::floor(y * H / 10) + 0.5f) * 10 / H; }
      if (r % 3 == 2) { x = std::floor(x * W / 10) * 10 / W; y = std::floor(y * H / 10) * 10 / H; }
      cols[0].push_back(x);
      cols[1].push_back(y);
    }
    Table t = rows_table(cols);
    Scene s = disc_scene(t, W, H, sizes[trial % 7], rng);
    expect_twin_on_random_lattice(t, s, rng, "trial " + std::to_string(trial) + " size " + std::to_string(s.size));
  }
}

// Each disc whose box lies inside the image is drawn as a fixed box: one pixel, 4x4 lattice pixels
// or (native) rows of 8-wide vectors; the rest by chords. Discs at every size the boxes take and past it, centred on pixel centres,
// corners and at random, near every border (the box just inside, on and just past the edge) and
// at anchors off the origin, with NaN rows: the twin's bits, so no pixel of a box is lost, doubled or shifted.
TEST(PointsRaster, DiscBoxesMatchTheTwinAtEverySizeLatticeBorderAndAnchor) {
  std::mt19937 rng(20261224);
  const float sizes[] = {1.5f, 2.0f, 3.0f, 4.5f, 7.0f, 8.0f, 15.0f, 16.0f, 17.0f, 22.5f, 23.0f, 24.0f, 31.0f};
  for (int trial = 0; trial < 91; ++trial) {
    const float size = sizes[trial % 13];
    const int W = 40 + rng() % 60, H = 30 + rng() % 50;
    std::uniform_real_distribution<float> unit(0.0f, 1.0f), off(-1.0f, 1.0f);
    std::vector<std::vector<float>> cols(2);
    for (int r = 0; r < 120; ++r) {
      // Pixel coordinates: inside, or within a disc's reach of a border (either side of it).
      float px = unit(rng) * W, py = unit(rng) * H;
      const float reach = size * 0.5f + 0.5f;
      if (r % 4 == 1) px = (rng() % 2 ? 0.0f : (float)W) + off(rng) * (reach + 1.0f);
      if (r % 4 == 2) py = (rng() % 2 ? 0.0f : (float)H) + off(rng) * (reach + 1.0f);
      if (r % 5 == 3) { px = std::floor(px) + 0.5f; py = std::floor(py) + 0.5f; }
      if (r % 5 == 4) { px = std::floor(px); py = std::floor(py); }
      cols[0].push_back(r % 37 == 5 ? std::nanf("") : px / (float)W * 10.0f);
      cols[1].push_back(py / (float)H * 10.0f);
    }
    Table t = rows_table(cols);
    Scene s = disc_scene(t, W, H, size, rng);
    // Private images (the boxes' owner), one work-item: its 120 rows take two blocks of the kernel's
    // 64-row loop.
    RasterConfig one_image;
    one_image.owner = Owner::Private;
    one_image.workers = 1;
    // The native frame, and a lattice frame at a random stride (1..6 per axis) and phase.
    const int ax = 1 + rng() % 6, ay = 1 + rng() % 6;
    for (const Lattice& lat : {frame_lattice(W, H, {1, 1}, 0, 0), frame_lattice(W, H, {ax, ay}, rng() % ax, rng() % ay)})
      expect_twin_on(t, s, lat, one_image, "trial " + std::to_string(trial) + " size " + std::to_string(size));
  }
}

TEST(TwinEquality, SplomAndPcpOfIrisAndFlights) {
  for (const Table* full : {&iris(), &flights_with_nan()}) {
    bool is_iris = full == &iris();
    std::vector<std::string> cols = is_iris ? std::vector<std::string>{"sepal_length", "sepal_width", "petal_length", "petal_width"}
                                            : std::vector<std::string>{"day", "hour", "delay", "distance"};
    for (PlotKind kind : {PlotKind::Splom, PlotKind::Pcp}) {
      for (float size : {0.0f, 1.0f, 1.5f, 3.0f}) {
        if (kind == PlotKind::Splom && size < 1.0f) continue;
        // The anti-aliased PCP twin scans each segment's bounding box: a head of the rows keeps it fast.
        const Table* t = (kind == PlotKind::Pcp && size > 0.0f && !is_iris) ? &flights_head() : full;
        PlotSpec spec;
        spec.kind = kind;
        spec.columns = cols;
        spec.width = 257;
        spec.height = 131;
        if (kind == PlotKind::Splom) spec.point_size = size; else spec.line_width = size;
        Scene s = build_scene(*t, spec);
        auto dev = device_render(*t, s);
        auto cpu = raster_cpu(*t, s, native_lattice(spec.width, spec.height));
        std::uint64_t sum = 0;
        for (auto v : cpu) sum += v;
        EXPECT_GT(sum, 0u);
        EXPECT_EQ(count_diff(dev, cpu), 0u) << (is_iris ? "iris" : "flights") << " kind " << (int)kind << " size " << size;
        if (kind == PlotKind::Splom && size == 1.0f) {
          // Row by row with shared cells (raster_points, the GPU path) and panel by panel (the path
          // for more than 16 axis classes), instead of cells first (point_cells, raster_cells).
          RasterConfig rows, panel_major;
          rows.point_cells = panel_major.point_cells = false;
          panel_major.defines = "-DAT_POINTS_PANEL_MAJOR";
          EXPECT_EQ(count_diff(device_render(*t, s, rows), cpu), 0u) << (is_iris ? "iris" : "flights") << " row by row";
          EXPECT_EQ(count_diff(device_render(*t, s, panel_major), cpu), 0u) << (is_iris ? "iris" : "flights") << " panel by panel";
        }
      }
    }
  }
}

// Every float of [m.lo, m.hi] (and NaN and neighbours outside): the one-step cell equals the
// searching one wherever one_step_exact says it may be used.
static std::size_t near_mismatches(const AxisMap& m, const std::vector<float>& edges, std::size_t& floats) {
  std::size_t bad = 0;
  floats = 0;
  const float inf = std::numeric_limits<float>::infinity();
  for (float v = m.lo; v <= m.hi; v = std::nextafter(v, inf), ++floats)
    bad += at_cell_near(m, edges.data(), v) != at_cell(m, edges.data(), v);
  for (float v : {std::nextafter(m.lo, -inf), std::nextafter(m.hi, inf), std::nanf(""), -inf, inf})
    bad += at_cell_near(m, edges.data(), v) != -1;
  return bad;
}

TEST(PointCells, OneStepCellsEqualTheSearchOverEveryFloatWhereTheCheckAllowsThem) {
  struct Case { double lo, hi; int n; };
  // Ranges holding 1,300 to 2^20 floats; from 1 cell to cells only a few floats wide.
  for (Case c : {Case{1000, 1001, 7}, Case{1000, 1001, 640}, Case{1000, 1001, 4096}, Case{-3.5, -3.25, 1080},
                 Case{0.1, 0.10001, 333}, Case{-1, -1 + 1.0 / 4096, 1}, Case{1.0 / 1024, 1.0 / 1024 + 1e-6, 3840}}) {
    std::vector<float> edges;
    AxisMap m = make_axis(c.lo, c.hi, 0, c.n, false, 0, edges);
    std::size_t floats = 0;
    EXPECT_TRUE(one_step_exact(m, edges)) << c.lo << " " << c.hi << " " << c.n;
    EXPECT_EQ(near_mismatches(m, edges, floats), 0u) << c.lo << " " << c.hi << " " << c.n;
    EXPECT_GT(floats, 1000u);
  }
  // lo = 1e8 + 3 is no float: the axis starts at the next one, 1e8 + 8, and the estimate is
  // 5 * 100 / 64 = 7.8 cells off. The check refuses it, and rightly.
  std::vector<float> edges;
  AxisMap m = make_axis(1e8 + 3, 1e8 + 67, 0, 100, false, 0, edges);
  std::size_t floats = 0;
  EXPECT_FALSE(one_step_exact(m, edges));
  EXPECT_GT(near_mismatches(m, edges, floats), 0u);
  EXPECT_EQ(floats, 8u);
}

// Whether point_cells takes the float estimate of v alone under margin eps, and the cell it takes.
static bool sure_cell(const AxisMap& m, float eps, float v, int& cell) {
  if (!(v >= m.lo && v <= m.hi)) return false;
  const float t = (v - m.lo) * m.scale;
  cell = (int)t;
  const float f = t - (float)cell;
  return f >= eps && f <= 1.0f - eps && cell < m.ncells;
}

// The floats of [m.lo, m.hi] whose float estimate is another cell than at_cell's (the ones the
// sure margin must keep from the estimate alone).
static std::vector<float> estimate_misses(const AxisMap& m, const std::vector<float>& edges) {
  std::vector<float> out;
  for (float v = m.lo; v <= m.hi; v = std::nextafter(v, std::numeric_limits<float>::infinity()))
    if (at_cell_estimate(m, v) != at_cell(m, edges.data(), v)) out.push_back(v);
  return out;
}

TEST(PointCells, SureEstimatesAreTheCellsOverEveryFloat) {
  struct Case { double lo, hi; int n; double origin; };
  // Every float of each range; ranges whose estimates miss a cell now and then (the cells a few
  // floats wide), up to the 32767 cells point_cells takes, and offsets from a column's origin.
  std::size_t misses = 0;
  for (Case c : {Case{1000, 1001, 7, 0}, Case{1000, 1001, 640, 0}, Case{1000, 1001, 4096, 0}, Case{-3.5, -3.25, 1080, 0},
                 Case{0.1, 0.10001, 333, 0}, Case{1.0 / 1024, 1.0 / 1024 + 1e-6, 3840, 0}, Case{1, 2, 32767, 0},
                 Case{2.5, 29.5, 1920, 0}, Case{1.7e9, 1.7e9 + 86400, 1080, 1.7e9 - 50000}}) {
    std::vector<float> edges;
    AxisMap m = make_axis(c.lo, c.hi, 0, c.n, false, 0, edges, c.origin);
    const float eps = sure_margin(m, edges);
    EXPECT_LE(eps, 1.0f / 16) << c.lo << " " << c.hi << " " << c.n;   // these axes do take the estimate
    std::size_t sure = 0, floats = 0, wrong = 0;
    const float inf = std::numeric_limits<float>::infinity();
    for (float v = m.lo; v <= m.hi; v = std::nextafter(v, inf), ++floats) {
      int cell;
      if (!sure_cell(m, eps, v, cell)) continue;
      ++sure;
      wrong += cell != at_cell(m, edges.data(), v);
    }
    EXPECT_EQ(wrong, 0u) << c.lo << " " << c.hi << " " << c.n << " margin " << eps;
    EXPECT_GT(sure, floats / 2) << c.lo << " " << c.hi << " " << c.n;
    misses += estimate_misses(m, edges).size();
  }
  EXPECT_GT(misses, 0u);   // the estimates alone would be wrong somewhere
  // The estimate 7.8 cells off (see above): never sure.
  std::vector<float> edges;
  AxisMap m = make_axis(1e8 + 3, 1e8 + 67, 0, 100, false, 0, edges);
  EXPECT_EQ(sure_margin(m, edges), 1.0f);
}

TEST(PointCells, BlocksWithUnsureValuesGiveTheTwinsBits) {
  // Values whose float estimate misses at_cell's cell (found over every float of the axis) among
  // sure ones, one in some 64-row blocks at every lane, none in others: the unsure blocks take the
  // edge lookups, the sure ones the estimate, and the image is the twin's and Datashader's.
  const double lo = 1, hi = 1.9;   // its estimates miss by a cell both ways
  const int W = 30000, H = 7;
  std::vector<float> edges;
  const AxisMap m = make_axis(lo, hi, 0, W, false, 0, edges);
  // Estimates a cell above and a cell below at_cell's, taken in turn.
  std::vector<float> above, below, misses;
  for (float v : estimate_misses(m, edges)) (at_cell_estimate(m, v) > at_cell(m, edges.data(), v) ? above : below).push_back(v);
  ASSERT_GT(above.size(), 10u);
  ASSERT_GT(below.size(), 10u);
  for (std::size_t i = 0; i < 100; ++i) misses.push_back(i % 2 ? above[i * 7 % above.size()] : below[i * 7 % below.size()]);
  ASSERT_LT(sure_margin(m, edges), 0.5f);
  Table t;
  t.rows = 64 * 200 + 17;
  std::vector<float> xs(t.rows), ys(t.rows);
  std::uint32_t state = 12345;
  auto next = [&] { return state = state * 1664525u + 1013904223u; };
  for (std::size_t r = 0; r < t.rows; ++r) {
    xs[r] = (float)(lo + (hi - lo) * (next() >> 8) / 16777216.0);
    ys[r] = (float)(r % H) + 0.5f;
  }
  for (std::size_t b = 0; b < t.rows / 64; b += 3) xs[b * 64 + b % 64] = misses[(b / 3) % misses.size()];
  t.columns = {Column{"x", xs, {}}, Column{"y", ys, {}}};
  PlotSpec spec;
  spec.columns = {"x", "y"};
  spec.x_range = {{lo, hi}};
  spec.y_range = {{0.0, (double)H}};
  spec.width = W;
  spec.height = H;
  spec.margin = 0;
  const Scene s = build_scene(t, spec);
  const Lattice lat = native_lattice(W, H);
  const auto twin = raster_cpu(t, s, lat);
  auto expect = ds_histogram(t, "x", "y", lo, hi, 0.0, H, W, H);
  for (std::size_t workers : {1, 2, 3}) {
    RasterConfig cfg;
    cfg.owner = Owner::Private;
    cfg.workers = workers;
    RasterPass pass(rt(), cfg);
    auto dev = pass.render(on_device(t), s, lat);
    EXPECT_EQ(count_diff(dev, twin), 0u) << workers;
    for (auto& v : dev) v /= AT_WEIGHT_ONE;
    EXPECT_EQ(count_diff(dev, expect), 0u) << workers;
  }
}

TEST(PointCells, ImageRowOwnersGiveTheTwinsBitsOverLaunchesFramesAndWorkers) {
  // One panel on a native lattice: image rows as owners, adding into U (or, for a frame read back,
  // into 32-bit counts, widened on the host). Flights with NaN, a view
  // that leaves some points outside the image on every side; many launches and blocks (U adds
  // over them), frames one after another with a strided one between (U from zero each frame),
  // and owner counts that do not divide the image's rows. 6000 rows on 17,473 pixels: owners for
  // any count of them; 100,000 rows: private images for 2 (the rows over 3 times the pixels).
  const Table& t = flights_head();
  PlotSpec spec;
  spec.columns = {"distance", "delay"};
  spec.x_range = {{300.0, 2500.0}};
  spec.y_range = {{-40.0, 200.0}};
  spec.width = 173;
  spec.height = 101;
  const Scene s = build_scene(t, spec);
  const Lattice lat = native_lattice(spec.width, spec.height);
  const Lattice strided = frame_lattice(spec.width, spec.height, {2, 3}, 1, 2);
  const auto twin = raster_cpu(t, s, lat), twin_strided = raster_cpu(t, s, strided);
  std::uint64_t drawn = 0;
  for (auto v : twin) drawn += v / AT_WEIGHT_ONE;
  ASSERT_GT(drawn, t.rows / 2);
  ASSERT_LT(drawn, t.rows - t.rows / 50);   // some points fall outside
  struct Cfg { std::size_t workers, chunk, block; };
  for (Cfg c : {Cfg{2, 1u << 22, 1u << 20}, Cfg{3, 2500, 1000}, Cfg{4, 1u << 22, 777}, Cfg{7, 4000, 1u << 20}}) {
    RasterConfig cfg;
    cfg.owner = Owner::Private;
    cfg.workers = c.workers;
    cfg.chunk_rows = c.chunk;
    cfg.cell_block_rows = c.block;
    RasterPass pass(rt(), cfg);
    const std::string what = std::to_string(c.workers) + " owners, launches of " + std::to_string(c.chunk);
    EXPECT_EQ(count_diff(pass.render(on_device(t), s, lat), twin), 0u) << what;
    EXPECT_TRUE(pass.last_owned()) << what;
    EXPECT_TRUE(pass.last_counted()) << what;   // read back: 32-bit counts, widened
    // On the device (as the amortizer reads it): 64-bit U, between frames of counts.
    std::vector<std::uint64_t> u(twin.size());
    rt().queue().enqueueReadBuffer(pass.render_device(on_device(t), s, lat), CL_TRUE, 0, u.size() * 8, u.data());
    EXPECT_EQ(count_diff(u, twin), 0u) << what << ", U on the device";
    EXPECT_TRUE(pass.last_owned()) << what;
    EXPECT_EQ(count_diff(pass.render(on_device(t), s, lat), twin), 0u) << what << ", again";
    EXPECT_EQ(count_diff(pass.render(on_device(t), s, strided), twin_strided), 0u) << what << ", strided";
    EXPECT_FALSE(pass.last_owned()) << what;
    EXPECT_EQ(count_diff(pass.render(on_device(t), s, lat), twin), 0u) << what << ", after the strided";
    EXPECT_TRUE(pass.last_owned()) << what;
  }
  const Table& all = flights_with_nan();
  const Scene sa = build_scene(all, spec);
  RasterConfig cfg;
  cfg.owner = Owner::Private;
  cfg.workers = 2;
  RasterPass pass(rt(), cfg);
  EXPECT_EQ(count_diff(pass.render(on_device(all), sa, lat), raster_cpu(all, sa, lat)), 0u);
  EXPECT_FALSE(pass.last_owned());
}

TEST(PointCells, ASmallFramesSpareSlotsDoNotReachALargerFramesImages) {
  // Private images add a point outside the image to a spare slot past the frame's images: inside
  // the buffer of an earlier, larger frame, where the next larger frame's images lie again.
  const Table& t = flights_with_nan();
  PlotSpec big;
  big.kind = PlotKind::Splom;
  big.columns = {"day", "hour", "delay"};
  big.width = 300;
  big.height = 200;
  PlotSpec small = big;
  small.width = 60;
  small.height = 40;
  small.margin = 2;
  small.column_ranges = {{20.0, 100.0}, {3.0, 20.0}, {-10.0, 60.0}};   // points outside every panel
  const Scene sb = build_scene(t, big), ss = build_scene(t, small);
  const Lattice lb = native_lattice(big.width, big.height), ls = native_lattice(small.width, small.height);
  const auto twin_big = raster_cpu(t, sb, lb), twin_small = raster_cpu(t, ss, ls);
  RasterConfig cfg;
  cfg.owner = Owner::Private;
  cfg.workers = 2;
  RasterPass pass(rt(), cfg);
  EXPECT_EQ(count_diff(pass.render(on_device(t), sb, lb), twin_big), 0u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(count_diff(pass.render(on_device(t), ss, ls), twin_small), 0u) << k;
    EXPECT_EQ(count_diff(pass.render(on_device(t), sb, lb), twin_big), 0u) << k;
  }
}

TEST(PointCells, FarEstimatesBlocksCategoriesAndWorkersGiveTheTwinsBits) {
  // An axis that one step cannot serve (above) takes the searching kernel; Datashader's rule holds.
  {
    Table t;
    t.rows = 5000;
    std::vector<float> xs, ys;
    for (std::size_t r = 0; r < t.rows; ++r) {
      xs.push_back((float)(1e8 + 8 * (double)(r % 9)));   // 1e8 .. 1e8 + 64, every float
      ys.push_back((float)((r * 7919) % 1000) * 0.37f);
    }
    t.columns = {Column{"x", xs, {}}, Column{"y", ys, {}}};
    PlotSpec spec;
    spec.columns = {"x", "y"};
    spec.x_range = {{1e8 + 3, 1e8 + 67}};
    spec.y_range = {{0.0, 370.0}};
    spec.width = 100;
    spec.height = 61;
    Scene s = build_scene(t, spec);
    ASSERT_FALSE(one_step_exact(s.maps[s.panels[0].xmap], s.edges));
    auto dev = device_render(t, s);
    EXPECT_EQ(count_diff(dev, raster_cpu(t, s, native_lattice(100, 61))), 0u);
    auto expect = ds_histogram(t, "x", "y", 1e8 + 3, 1e8 + 67, 0.0, 370.0, 100, 61);
    for (auto& v : dev) v /= AT_WEIGHT_ONE;
    EXPECT_EQ(count_diff(dev, expect), 0u);
  }
  // A SPLOM of flights with holes: blocks of 777 rows inside launches of 5000, several work-item
  // layouts, one carrier's rows only, and the row-by-row kernel, all equal to the twin.
  const Table& t = flights_with_nan();
  PlotSpec spec;
  spec.kind = PlotKind::Splom;
  spec.columns = {"day", "hour", "delay", "distance"};
  spec.width = 301;
  spec.height = 203;
  Scene s = build_scene(t, spec);
  const Lattice lat = native_lattice(spec.width, spec.height);
  const int origin = (int)t.column_index("origin");
  const float code = 3.0f;
  const auto twin = raster_cpu(t, s, lat), twin_cat = raster_cpu(t, s, lat, origin, code);
  ASSERT_NE(count_diff(twin, twin_cat), 0u);
  // (-DAT_CELLS_BLOCK=0: the adds one by one, which images past 2^31 words take.)
  struct Cfg { std::size_t block, chunk, workers, local; bool cells; std::string defines; };
  for (Cfg c : {Cfg{777, 5000, 3, 1, true, ""}, Cfg{1u << 20, 1u << 22, 4, 2, true, ""}, Cfg{4096, 1u << 22, 1, 1, true, ""},
                Cfg{1u << 20, 7777, 2, 1, false, ""}, Cfg{777, 5000, 3, 1, true, "-DAT_CELLS_BLOCK=0"}}) {
    RasterConfig cfg;
    cfg.owner = Owner::Private;
    cfg.cell_block_rows = c.block;
    cfg.chunk_rows = c.chunk;
    cfg.workers = c.workers;
    cfg.local_size = c.local;
    cfg.point_cells = c.cells;
    cfg.defines = c.defines;
    RasterPass pass(rt(), cfg);
    EXPECT_EQ(count_diff(pass.render(on_device(t), s, lat), twin), 0u) << c.block << " " << c.workers << c.defines;
    EXPECT_EQ(count_diff(pass.render(on_device(t), s, lat, origin, code), twin_cat), 0u) << c.block << " " << c.workers;
  }
}

TEST(Determinism, WorkersWorkGroupsAndOwnersGiveTheSameBits) {
  // Aliased and anti-aliased PCP lines and SPLOM discs: the private images' vector paths (8-column
  // blocks, 4-wide rows) and the atomic owner's scalar loops give the same bits.
  const Table& t = flights_with_nan();
  for (auto [kind, size] : std::vector<std::pair<PlotKind, float>>{
           {PlotKind::Pcp, 0.0f}, {PlotKind::Pcp, 1.0f}, {PlotKind::Pcp, 2.5f}, {PlotKind::Splom, 3.0f}}) {
    const Table& tt = size > 0.0f && kind == PlotKind::Pcp ? flights_head() : t;
    PlotSpec spec;
    spec.kind = kind;
    spec.columns = {"day", "hour", "delay", "distance"};
    spec.width = 320;
    spec.height = 200;
    if (kind == PlotKind::Pcp) spec.line_width = size; else spec.point_size = size;
    Scene s = build_scene(tt, spec);
    RasterConfig a;
    a.owner = Owner::Private;
    a.workers = 2;
    a.local_size = 1;
    auto ref = device_render(tt, s, a);
    for (auto [workers, local] : std::vector<std::pair<int, int>>{{1, 1}, {4, 2}, {8, 4}, {3, 1}}) {
      RasterConfig c;
      c.owner = Owner::Private;
      c.workers = workers;
      c.local_size = local;
      c.chunk_rows = 7777;
      EXPECT_EQ(count_diff(device_render(tt, s, c), ref), 0u) << workers << "x" << local << " size " << size;
    }
    if (rt().has_int64_atomics()) {
      RasterConfig c;
      c.owner = Owner::Atomic;
      EXPECT_EQ(count_diff(device_render(tt, s, c), ref), 0u) << "atomic, size " << size;
    }
  }
}

TEST(Overflow, EighteenMillionPointsInOnePixel) {
  const std::size_t n = 18'000'000;
  Table t;
  t.rows = n;
  t.columns = {Column{"x", std::vector<float>(n, 0.5f), {}}, Column{"y", std::vector<float>(n, 0.5f), {}}};
  PlotSpec spec;
  spec.columns = {"x", "y"};
  spec.x_range = {{0.0, 1.0}};
  spec.y_range = {{0.0, 1.0}};
  spec.width = spec.height = 2;
  Scene s = build_scene(t, spec);
  DeviceTable dt = upload_table(rt(), t);
  // The default pass, and launches as long as the 32-bit images allow: one private image holds at
  // most 2^32 / 256 - 1 rows (one worker: two launches; two or three: one), in cell blocks or not.
  struct Cfg { std::size_t workers, block; bool cells; };
  for (Cfg c : {Cfg{0, 1u << 20, true}, Cfg{1, 1u << 20, true}, Cfg{2, 1u << 20, true}, Cfg{3, 7'000'000, true},
                Cfg{1, 0, false}, Cfg{2, 0, false}}) {
    RasterConfig cfg;
    if (c.workers) {
      cfg.owner = Owner::Private;
      cfg.workers = c.workers;
      cfg.chunk_rows = std::size_t(1) << 31;
    }
    cfg.cell_block_rows = c.block;
    cfg.point_cells = c.cells;
    RasterPass pass(rt(), cfg);
    auto u = pass.render(dt, s, native_lattice(2, 2));
    // 0.5 is the edge between the two cells: it falls in cell 1 (x) and cell 1 (y, the top row).
    EXPECT_EQ(u[0 * 2 + 1], (std::uint64_t)n * AT_WEIGHT_ONE) << c.workers << " " << c.block;
    EXPECT_EQ(to_coverage(u)[1], 18000000.0f);
    EXPECT_EQ(u[0] + u[2] + u[3], 0u);
  }
}

// A table larger than a buffer goes up in chunks; one larger than the resident budget streams
// through one staging buffer every render. Both give the unchunked bits, which are the CPU twin's.
TEST(ChunkedTable, ChunksAndStreamingGiveTheUnchunkedBits) {
  const Table& t = flights_with_nan();
  const std::size_t row_bytes = t.columns.size() * sizeof(float);
  struct Limits { std::size_t buffer, resident; bool streamed; std::size_t chunks; };
  // 7777 rows per chunk (13 chunks, the last short), a chunk of one row's bytes more than 40000
  // rows (3 chunks), and the same two streamed.
  const std::vector<Limits> limits = {
      {7777 * row_bytes + row_bytes - 1, SIZE_MAX, false, (t.rows + 7776) / 7777},
      {40000 * row_bytes, SIZE_MAX, false, 3},
      {7777 * row_bytes, 0, true, (t.rows + 7776) / 7777},
      {40000 * row_bytes, t.rows * row_bytes - 1, true, 3},
  };
  std::vector<PlotSpec> specs;
  for (PlotKind kind : {PlotKind::Scatter, PlotKind::Splom, PlotKind::Pcp})
    for (float size : {0.0f, 1.0f, 2.5f}) {
      // Discs on a scatter, 1-pixel points on a SPLOM, aliased and anti-aliased lines.
      if (kind == PlotKind::Scatter && size != 2.5f) continue;
      if (kind == PlotKind::Splom && size != 1.0f) continue;
      if (kind == PlotKind::Pcp && size > 1.0f) continue;
      PlotSpec spec;
      spec.kind = kind;
      spec.columns = kind == PlotKind::Scatter ? std::vector<std::string>{"distance", "delay"}
                                               : std::vector<std::string>{"day", "hour", "delay", "distance"};
      spec.width = 211;
      spec.height = 97;
      if (kind == PlotKind::Pcp) {
        spec.line_width = size;
      } else {
        spec.point_size = size;
      }
      specs.push_back(spec);
    }
  RasterConfig cfg;
  cfg.chunk_rows = 5000;   // launches inside chunks too
  RasterPass pass(rt(), cfg);
  std::vector<std::vector<std::uint64_t>> wholes;
  for (const PlotSpec& spec : specs) {
    Scene s = build_scene(t, spec);
    const Lattice lat = native_lattice(spec.width, spec.height);
    wholes.push_back(pass.render(on_device(t), s, lat));
    std::uint64_t sum = 0;
    for (auto v : wholes.back()) sum += v;
    EXPECT_GT(sum, 0u);
    // The anti-aliased PCP twin is slow on 100k rows; the unchunked render equals it elsewhere.
    if (!(spec.kind == PlotKind::Pcp && spec.line_width > 0)) {
      EXPECT_EQ(count_diff(wholes.back(), raster_cpu(t, s, lat)), 0u) << (int)spec.kind;
    }
  }
  for (const Limits& l : limits) {
    DeviceTable dt = upload_table(rt(), t, {l.buffer, l.resident});
    EXPECT_EQ(dt.streamed, l.streamed);
    EXPECT_EQ(dt.chunk_count(), l.chunks);
    EXPECT_EQ(dt.chunks.size(), l.streamed ? 1u : l.chunks);
    for (std::size_t i = 0; i < specs.size(); ++i) {
      const PlotSpec& spec = specs[i];
      Scene s = build_scene(t, spec);
      const Lattice lat = native_lattice(spec.width, spec.height);
      EXPECT_EQ(count_diff(pass.render(dt, s, lat), wholes[i]), 0u)
          << "kind " << (int)spec.kind << " size " << spec.point_size << "/" << spec.line_width << " buffer "
          << l.buffer << " resident " << l.resident;
      // Twice in a row: a streamed table refills its staging buffer.
      if (dt.streamed) {
        EXPECT_EQ(count_diff(pass.render(dt, s, lat), wholes[i]), 0u);
      }
    }
  }
  // A buffer too small for one row is refused up front.
  EXPECT_THROW(upload_table(rt(), t, {row_bytes - 1, SIZE_MAX}), InputError);
}

// Packed columns (pack_columns) on a device that shares the host's memory (PoCL): the table on the
// device is the host's columns themselves (one buffer made on their memory, no copy), and every
// plot renders the bits of the copied table; a table not packed, or share_host off, is copied.
TEST(UploadTable, PackedColumnsAreReadInPlaceWhereTheDeviceSharesHostMemory) {
  Table t = flights_with_nan();   // a copy, packed here
  pack_columns(t);
  ASSERT_EQ(t.columns[1].data(), t.columns[0].data() + t.rows);
  ASSERT_EQ(reinterpret_cast<std::uintptr_t>(t.columns[0].data()) % 4096, 0u);
  for (std::size_t c = 0; c < t.columns.size(); ++c)
    for (std::size_t r = 0; r < t.rows; r += 997) {
      const float a = t.columns[c].data()[r], b = flights_with_nan().columns[c].data()[r];
      ASSERT_TRUE(a == b || (a != a && b != b)) << c << " " << r;
    }
  DeviceTable shared = upload_table(rt(), t), copied = upload_table(rt(), t, {0, SIZE_MAX, false}),
              unpacked = upload_table(rt(), flights_with_nan());
  ASSERT_TRUE(rt().host_unified()) << "the test device (PoCL) shares the host's memory";
  ASSERT_TRUE(shared.shared);
  EXPECT_FALSE(copied.shared);
  EXPECT_FALSE(unpacked.shared);
  ASSERT_EQ(shared.chunks.size(), 1u);
  EXPECT_EQ(shared.chunks[0].data.getInfo<CL_MEM_HOST_PTR>(), (void*)t.columns[0].data());
  EXPECT_NE(shared.chunks[0].data.getInfo<CL_MEM_FLAGS>() & CL_MEM_USE_HOST_PTR, 0u);
  RasterPass pass(rt());
  for (PlotKind kind : {PlotKind::Scatter, PlotKind::Splom, PlotKind::Pcp}) {
    PlotSpec spec;
    spec.kind = kind;
    spec.columns = kind == PlotKind::Scatter ? std::vector<std::string>{"distance", "delay"}
                                             : std::vector<std::string>{"day", "hour", "delay", "distance"};
    spec.width = 160;
    spec.height = 90;
    const Scene s = build_scene(t, spec);
    const Lattice lat = native_lattice(spec.width, spec.height);
    const auto want = pass.render(copied, s, lat);
    EXPECT_EQ(count_diff(pass.render(shared, s, lat), want), 0u) << (int)kind;
    EXPECT_EQ(count_diff(pass.render(unpacked, s, lat), want), 0u) << (int)kind;
  }
}

TEST(Runtime, AKernelThatFailsToBuildShowsTheBuildLog) {
  // A define that turns a type the kernel uses into an unknown name: the compiler's own message
  // about it must reach the user, with the file and the options.
  RasterConfig cfg;
  cfg.defines = "-Dfloat=amortile_no_such_type";
  try {
    RasterPass pass(rt(), cfg);
    ADD_FAILURE() << "the kernels built";
  } catch (const DeviceError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("kernels/raster_points.cl failed to build on " + rt().device_label()), std::string::npos) << msg;
    EXPECT_NE(msg.find("-Dfloat=amortile_no_such_type"), std::string::npos) << msg;
    EXPECT_NE(msg.find("build log:\n"), std::string::npos) << msg;
    // The log itself: the compiler names the unknown type somewhere after the header line.
    EXPECT_NE(msg.find("amortile_no_such_type", msg.find("build log:")), std::string::npos) << msg;
  }
  // The runtime stays usable.
  EXPECT_NO_THROW(RasterPass{rt()});
}

namespace {
// The table streamed through the device in 16 KiB chunks, none resident.
DeviceTable upload_streamed(const Table& t) {
  TableLimits small;
  small.max_buffer = 16 << 10;
  small.max_resident = 0;
  return upload_table(rt(), t, small);
}

// --color-by renders draw a category's rows only: on a resident one-chunk table from a copy of its
// rows in category order (sorted once per upload and column), on a streamed table by the filter.
// Both the bits of the CPU twin's filter, for points, discs and lines, on native and strided
// lattices, for every code, one that is no category's (1.5) and one past the last.
TEST(RasterCategories, EachCategoryFromItsOwnRowsEqualsTheTwinsFilter) {
  const Table& t = flights_head();
  const int col = (int)t.column_index("origin");
  const std::size_t ncat = t.columns[(std::size_t)col].categories.size();
  ASSERT_GT(ncat, 20u);
  const DeviceTable dt = upload_table(rt(), t), streamed = upload_streamed(t);
  ASSERT_TRUE(streamed.streamed);
  struct Kind { PlotKind kind; float size; std::vector<std::string> columns; };
  for (const Kind& k : {Kind{PlotKind::Scatter, 1, {"distance", "delay"}}, Kind{PlotKind::Splom, 2.5f, {"day", "hour", "delay"}},
                        Kind{PlotKind::Pcp, 0, {"day", "hour", "delay", "distance"}}, Kind{PlotKind::Pcp, 1.5f, {"hour", "delay"}}}) {
    PlotSpec spec;
    spec.kind = k.kind;
    spec.columns = k.columns;
    spec.width = 150;
    spec.height = 96;
    spec.point_size = k.size;
    spec.line_width = k.size;
    const Scene s = build_scene(t, spec);
    RasterPass pass(rt()), spass(rt());
    std::uint64_t drawn = 0;
    for (const Lattice& lat : {native_lattice(150, 96), frame_lattice(150, 96, {3, 2}, 2, 1)})
      for (float code : {0.0f, 1.0f, 7.0f, (float)(ncat - 1), 1.5f, (float)ncat}) {
        const auto twin = raster_cpu(t, s, lat, col, code);
        for (const std::uint64_t v : twin) drawn += v;
        EXPECT_EQ(count_diff(pass.render(dt, s, lat, col, code), twin), 0u) << (int)k.kind << " " << k.size << " code " << code;
        EXPECT_EQ(count_diff(spass.render(streamed, s, lat, col, code), twin), 0u) << "streamed code " << code;
      }
    EXPECT_GT(drawn, 0u);
    EXPECT_EQ(pass.category_sorts(), 1);
    EXPECT_EQ(spass.category_sorts(), 0);
  }
}
}  // namespace

namespace {
// One pass over the rows for every category's count of 1-pixel points (RasterPass::
// render_category_counts): plane k of the counts is the CPU twin's render of category k, for a
// scatter and a SPLOM (panels summed), rows top-down and bottom-up, on a resident and a streamed
// table; codes that are missing (NaN), not whole, or past ncat are no category's.
TEST(RasterCategories, OnePassCountsEqualEachCategorysTwin) {
  Table t = flights_head();
  const int col = (int)t.column_index("origin");
  {
    Column& c = t.columns[(std::size_t)col];
    std::vector<float> v(c.data(), c.data() + c.size());
    for (std::size_t r = 0; r < v.size(); r += 7) v[r] = std::numeric_limits<float>::quiet_NaN();
    for (std::size_t r = 3; r < v.size(); r += 11) v[r] = 2.5f;
    c.values = std::move(v);
    c.external = nullptr;
    c.external_rows = 0;
  }
  const std::size_t all = t.columns[(std::size_t)col].categories.size();
  ASSERT_GT(all, 20u);
  const DeviceTable dt = upload_table(rt(), t), streamed = upload_streamed(t);
  ASSERT_TRUE(streamed.streamed);
  ASSERT_GT(streamed.chunk_count(), 2u);
  const int W = 150, H = 96;
  struct Kind { PlotKind kind; std::vector<std::string> columns; };
  for (const Kind& k : {Kind{PlotKind::Scatter, {"distance", "delay"}}, Kind{PlotKind::Splom, {"day", "hour", "delay"}}}) {
    PlotSpec spec;
    spec.kind = k.kind;
    spec.columns = k.columns;
    spec.width = W;
    spec.height = H;
    spec.point_size = 1;
    const Scene s = build_scene(t, spec);
    const Lattice lat = native_lattice(W, H);
    for (const std::size_t ncat : {all, std::size_t(7)}) {   // 7: the codes from 7 up count as none
      std::vector<std::vector<std::uint64_t>> twin;
      std::uint64_t drawn = 0;
      for (std::size_t c = 0; c < ncat; ++c) {
        twin.push_back(raster_cpu(t, s, lat, col, (float)c));
        for (const std::uint64_t v : twin.back()) drawn += v;
      }
      ASSERT_GT(drawn, 0u);
      RasterPass pass(rt());
      for (const DeviceTable* table : {&dt, &streamed})
        for (const bool bottom_up : {false, true}) {
          std::vector<std::uint32_t> out((std::size_t)W * H * ncat, 0xdeadbeefu);   // cleared by the pass
          ASSERT_TRUE(pass.render_category_counts(*table, s, W, H, col, ncat, out.data(), bottom_up));
          std::size_t wrong = 0;
          for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x)
              for (std::size_t c = 0; c < ncat; ++c) {
                const std::uint64_t want = twin[c][(std::size_t)y * W + x];
                const std::size_t row = (std::size_t)(bottom_up ? H - 1 - y : y);
                wrong += (std::uint64_t)out[(row * W + x) * ncat + c] * AT_WEIGHT_ONE != want;
              }
          EXPECT_EQ(wrong, 0u) << (int)k.kind << " ncat " << ncat << (table == &dt ? " resident" : " streamed")
                               << (bottom_up ? " bottom-up" : "");
        }
    }
  }
  // Memory that reads zero already (LargeArray from 2 MiB up) is counted in place without clearing:
  // the same counts as a cleared buffer.
  PlotSpec spec;
  spec.kind = PlotKind::Scatter;
  spec.columns = {"distance", "delay"};
  spec.width = 400;
  spec.height = 300;
  spec.point_size = 1;
  const Scene s = build_scene(t, spec);
  LargeArray<std::uint32_t> fresh((std::size_t)400 * 300 * all);
  ASSERT_TRUE(fresh.zeroed);
  LargeArray<std::uint32_t> cleared(fresh.size);   // (aligned: counted in place where the device can)
  std::fill(cleared.data, cleared.data + cleared.size, 7u);
  RasterPass pass(rt());
  ASSERT_TRUE(pass.render_category_counts(dt, s, 400, 300, col, all, fresh.data, false, true));
  ASSERT_TRUE(pass.render_category_counts(dt, s, 400, 300, col, all, cleared.data, false, false));
  EXPECT_TRUE(std::equal(cleared.data, cleared.data + cleared.size, fresh.data));
  std::uint64_t sum = 0;
  for (std::size_t i = 0; i < cleared.size; ++i) sum += cleared.data[i];
  EXPECT_GT(sum, 0u);
  // Not for discs or lines: those render each category (render_device).
  spec.point_size = 2.5f;
  EXPECT_FALSE(pass.render_category_counts(dt, build_scene(t, spec), 400, 300, col, all, cleared.data));
  spec.kind = PlotKind::Pcp;
  spec.line_width = 0;
  EXPECT_FALSE(pass.render_category_counts(dt, build_scene(t, spec), 400, 300, col, all, cleared.data));
}
}  // namespace

// Zoomed 5000x into a 400x300 scatter the axes have 2M and 1.5M cells; the scene holds the edges of
// the cells within a screen of the view only (a window of at most 4 screens, snapped to whole
// screens so that a pan of a pixel keeps it). Every point in view is in Datashader's cell of the
// virtual canvas (its double, the canvas's m cells from pixel p: ds_scatter), on the device and in
// the twin; a PCP through the same view, whose segments come from vertices far outside the window,
// gets the twin's bits.
TEST(LargeCoordinates, DeepZoomHoldsTheEdgesNearTheViewOnly) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> wide(0.0f, 1000.0f), near(499.85f, 500.15f);
  std::vector<float> x, y;
  for (int r = 0; r < 60000; ++r) {
    const bool in = r % 2 == 0;
    x.push_back(in ? near(rng) : wide(rng));
    y.push_back(in ? near(rng) : wide(rng));
  }
  x.push_back(0.0f), y.push_back(0.0f), x.push_back(1000.0f), y.push_back(1000.0f);   // the ranges: 0..1000
  const Table t = rows_table({x, y});
  PlotSpec spec;
  spec.columns = {"c0", "c1"};
  spec.width = 400;
  spec.height = 300;
  SceneBuilder sb(t, spec);
  Camera cam;
  cam.zoom_about(5000, 200, 150);
  const Scene s = sb.build(cam);
  const AxisMap &mx = s.maps[0], &my = s.maps[1];
  EXPECT_EQ(mx.ncells, 2000000);
  EXPECT_EQ(my.ncells, 1500000);
  EXPECT_GT(mx.win0, 0);
  EXPECT_LT(mx.win1, mx.ncells);
  EXPECT_LE(mx.win1 - mx.win0, 4 * 400);
  EXPECT_LE(my.win1 - my.win0, 4 * 300);
  EXPECT_LE(s.edges.size(), 4u * 700 + 2);
  std::vector<double> xd(x.begin(), x.end()), yd(y.begin(), y.end());
  const auto expect = test::ds_scatter(xd, yd, 0, 1000, mx.ncells, mx.pix0, 0, 1000, my.ncells, my.pix0, 400, 300);
  std::uint64_t in_view = 0;
  for (std::uint64_t c : expect) in_view += c / AT_WEIGHT_ONE;
  EXPECT_GT(in_view, 5000u);
  EXPECT_EQ(count_diff(device_render(t, s), expect), 0u);
  EXPECT_EQ(count_diff(raster_cpu(t, s, native_lattice(400, 300)), expect), 0u);
  // A pan of a pixel: the same window, the same edges.
  Camera moved = cam;
  moved.pan(1, -1);
  EXPECT_EQ(sb.build(moved).edges, s.edges);
  // Unzoomed: every cell's edge, as before.
  const Scene plain = sb.build({});
  EXPECT_EQ(plain.maps[0].win0, 0);
  EXPECT_EQ(plain.maps[0].win1, 400);
  EXPECT_EQ(plain.edges.size(), 401u + 301u);

  PlotSpec pcp;
  pcp.kind = PlotKind::Pcp;
  pcp.columns = {"c0", "c1", "c0"};
  pcp.width = 400;
  pcp.height = 300;
  const Table few = rows_table({std::vector<float>(x.end() - 3000, x.end()), std::vector<float>(y.end() - 3000, y.end())});
  SceneBuilder pb(few, pcp);
  Camera pc;
  pc.zoom_about(40, 200, 150);   // 12000 cells a y axis, over 16 screens; segments 7700 pixels long
  const Scene ps = pb.build(pc);
  ASSERT_EQ(ps.axes.size(), 3u);
  EXPECT_GT(ps.axes[1].y.win0, 0);
  EXPECT_LT(ps.axes[1].y.win1, ps.axes[1].y.ncells);
  const auto dev = device_render(few, ps);
  std::uint64_t drawn = 0;
  for (std::uint64_t c : dev) drawn += c;
  EXPECT_GT(drawn, 1000u * AT_WEIGHT_ONE);
  EXPECT_EQ(count_diff(dev, raster_cpu(few, ps, native_lattice(400, 300))), 0u);
}

// A zoomed axis has more cells than point_cells' shorts hold: the cells in view are stored from the
// first of them (classes_cell_window), so a zoomed scatter or SPLOM still goes cells first (it fell
// back to drawing row by row on private images: flights-3m zoomed 100x took 82 ms a frame, 4.5 ms
// after). Every frame equals the twin's, native and strided, panned to every side; a SPLOM whose
// column is in view both as an x and as a y axis, at cells too far apart for one window, falls back.
TEST(LargeCoordinates, ZoomedPointsGoCellsFirstFromTheFirstCellInView) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> wide(0.0f, 1000.0f), near(499.0f, 501.0f);
  std::uniform_real_distribution<float> low(0.5f, 2.0f), high(998.0f, 999.5f);
  std::vector<float> x, y, z;
  for (int r = 0; r < 40000; ++r) {
    const int kind = r % 4;   // 0, 1: near the middle, 2: anywhere, 3: where a SPLOM's panels meet
    x.push_back(kind < 2 ? near(rng) : kind == 2 ? wide(rng) : high(rng));
    y.push_back(kind < 2 ? near(rng) : kind == 2 ? wide(rng) : low(rng));
    z.push_back(kind < 2 ? near(rng) : kind == 2 ? wide(rng) : high(rng));
  }
  for (auto* c : {&x, &y, &z}) c->push_back(0.0f), c->push_back(1000.0f);   // the ranges: 0..1000
  const Table t = rows_table({x, y, z});
  RasterPass pass(rt());
  auto check = [&](const Scene& s, const Lattice& lat, bool cells, const std::string& what) {
    const auto dev = pass.render(on_device(t), s, lat);
    EXPECT_EQ(pass.last_by_cells(), cells) << what;
    std::uint64_t drawn = 0;
    for (std::uint64_t c : dev) drawn += c / AT_WEIGHT_ONE;
    EXPECT_GT(drawn, 50u) << what;   // the comparison sees points
    EXPECT_EQ(count_diff(dev, raster_cpu(t, s, lat)), 0u) << what;
  };
  PlotSpec spec;
  spec.columns = {"c0", "c1"};
  spec.width = 400;
  spec.height = 300;
  SceneBuilder sb(t, spec);
  for (auto [dx, dy] : std::vector<std::pair<double, double>>{{0, 0}, {-150, 90}, {170, -120}, {-250, 190}}) {
    Camera cam;
    cam.zoom_about(200, 200, 150);   // 80000 x 60000 cells
    cam.pan(dx, dy);
    const Scene s = sb.build(cam);
    ASSERT_GT(s.maps[0].ncells, 32767);
    const std::string what = "scatter pan " + std::to_string(dx) + "," + std::to_string(dy);
    check(s, native_lattice(400, 300), true, what);
    check(s, frame_lattice(400, 300, {3, 2}, 1, 1), true, what + " strided");
  }
  // A SPLOM of three columns zoomed where its three panels meet: c1 in view as the upper-left panel's
  // y axis and the lower-right one's x axis, at its low end both times, one window of cells for both
  // (c0 and c2 at their high ends in two panels each).
  PlotSpec splom;
  splom.kind = PlotKind::Splom;
  splom.columns = {"c0", "c1", "c2"};
  splom.width = splom.height = 390;
  splom.margin = 0;
  SceneBuilder gb(t, splom);
  Camera meet;
  meet.zoom_about(400, 195, 195);
  const Scene ms = gb.build(meet);
  ASSERT_EQ(ms.panels.size(), 3u);
  ASSERT_GT(ms.maps[ms.panels[2].xmap].ncells, 60000);
  check(ms, native_lattice(390, 390), true, "splom");
  // Two panels in view with one class's cells 40000 apart (a scene made by hand: no layout puts them
  // so): too far apart for one window, drawn row by row.
  Camera cam;
  cam.zoom_about(200, 200, 150);
  Scene apart = sb.build(cam);
  AxisMap far = apart.maps[0];
  far.pix0 += 40000;
  apart.maps.push_back(far);
  apart.maps.push_back(apart.maps[1]);
  apart.panels.push_back({2, 3});
  check(apart, native_lattice(400, 300), false, "cells 40000 apart");
}
