// --axes: tick values and positions against the ranges and hand-computed cases, calendar ticks,
// labels with an offset, the colour bar's scale against shade's own colours, and the plot's pixels
// and the aggregate unchanged by the decorations (scatter, SPLOM, PCP, amortized frames, batch).
#include <gtest/gtest.h>

#include "tests/test_files.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "api/options.h"
#include "api/session.h"
#include "host/image_io.h"
#include "host/table.h"
#include "raster/axes.h"
#include "raster/layout.h"
#include "raster/shade.h"

namespace fs = std::filesystem;
using namespace amortile;

namespace {

Table csv_table(const std::string& text) { return parse_csv(text.data(), text.size(), "axes.csv"); }

double when(const char* iso) {
  double t = 0;
  EXPECT_TRUE(parse_time(iso, t)) << iso;
  return t;
}

const AxisTicks& find_axis(const std::vector<AxisTicks>& axes, AxisTicks::Dir dir) {
  for (const AxisTicks& a : axes)
    if (a.dir == dir) return a;
  throw std::runtime_error("no such axis");
}

std::vector<std::string> labels(const AxisTicks& a) {
  std::vector<std::string> out;
  for (const Tick& t : a.ticks) out.push_back(t.label);
  return out;
}

fs::path scratch() {
  static const fs::path dir = test_files::scratch_dir("amortile-axes-");
  return dir;
}

using test_files::slurp;

// Renders a job in this process (the command line's own path) and returns nothing; files are in
// scratch().
void render(const std::string& args, Session& session) {
  std::vector<std::string> list;
  std::istringstream in(args);
  for (std::string w; in >> w;) list.push_back(w);
  RenderJob job = validate_render(parse_option_list("render", list, render_options()));
  std::ostringstream err;
  run_render(job, session, err);
}

// Where `small` lies inside `big` (the first offset where every pixel matches), or (-1, -1).
std::pair<int, int> find_inside(const RgbaImage& big, const RgbaImage& small) {
  for (int oy = 0; oy + small.height <= big.height; ++oy)
    for (int ox = 0; ox + small.width <= big.width; ++ox) {
      bool same = true;
      for (int y = 0; y < small.height && same; ++y)
        same = std::memcmp(&big.pixels[((std::size_t)(oy + y) * big.width + ox) * 4],
                           &small.pixels[(std::size_t)y * small.width * 4], (std::size_t)small.width * 4) == 0;
      if (same) return {ox, oy};
    }
  return {-1, -1};
}

// A scatter of columns a and b of `t` at w x h, at rest.
struct Scatter {
  SceneBuilder sb;
  Scene scene;
  Scatter(const Table& t, int w, int h) : sb(t, spec(w, h)), scene(sb.build({})) {}
  static PlotSpec spec(int w, int h) {
    PlotSpec s;
    s.columns = {"a", "b"};
    s.width = w;
    s.height = h;
    return s;
  }
};

}  // namespace

TEST(AxesTicks, HandComputedScatterTicks) {
  // x: 0..100 on 800 columns: a tick every 80 px asks for a step of 10; y: -1..1 on 600 rows at
  // 48 px asks for 0.16 -> 0.2.
  const Table t = csv_table("a,b\n0,-1\n100,1\n");
  const Scatter sc(t, 800, 600);
  const auto axes = scene_ticks(sc.scene, sc.sb, t, 12, 80);
  const AxisTicks& x = find_axis(axes, AxisTicks::Dir::X);
  EXPECT_EQ(x.step, 10);
  EXPECT_EQ(labels(x), (std::vector<std::string>{"0", "10", "20", "30", "40", "50", "60", "70", "80", "90", "100"}));
  for (std::size_t k = 0; k < x.ticks.size(); ++k) EXPECT_DOUBLE_EQ(x.ticks[k].pos, 80.0 * k);
  const AxisTicks& y = find_axis(axes, AxisTicks::Dir::Y);
  EXPECT_DOUBLE_EQ(y.step, 0.2);
  // Increasing position: from the top (+1) down.
  EXPECT_EQ(labels(y), (std::vector<std::string>{"1.0", "0.8", "0.6", "0.4", "0.2", "0.0", "-0.2", "-0.4", "-0.6",
                                                 "-0.8", "-1.0"}));
  for (const Tick& tk : y.ticks) EXPECT_NEAR(tk.pos, (1.0 - tk.value) / 2.0 * 600.0, 1e-9);
}

TEST(AxesTicks, ShortAxesGetAFinerStepWhereItsLabelsFit) {
  // 0.03..999.97 on 384 px at 80 px asks for a step of 208, which rounds up to 500: one tick. The
  // step below, 200, gives 200, 400, 600, 800 at 76.8 px apart, room enough for their labels.
  const Table t = csv_table("a,b\n0.03,0\n999.97,1\n");
  const Scatter sc(t, 384, 100);
  const AxisTicks x = find_axis(scene_ticks(sc.scene, sc.sb, t, 12, 80), AxisTicks::Dir::X);
  EXPECT_EQ(x.step, 200);
  EXPECT_EQ(labels(x), (std::vector<std::string>{"200", "400", "600", "800"}));
  // 0.03..1499.97 on 300 px: 400 -> 500 gives 500 and 1000; 200 would be 40 px apart, no room for
  // "1400" and its gap (42.7 px): 500 stays.
  const Table w = csv_table("a,b\n0.03,0\n1499.97,1\n");
  const Scatter narrow(w, 300, 100);
  const AxisTicks n = find_axis(scene_ticks(narrow.scene, narrow.sb, w, 12, 80), AxisTicks::Dir::X);
  EXPECT_EQ(n.step, 500);
  EXPECT_EQ(labels(n), (std::vector<std::string>{"500", "1000"}));
}

TEST(AxesTicks, TickPositionsAgreeWithTheLayoutsCells) {
  // Odd ranges and sizes, zoomed and panned: each tick value's cell by the exact layout edges is the
  // pixel the tick stands in.
  const Table t = csv_table("a,b\n-3.7,0.001\n12.9,0.0173\n");
  PlotSpec spec;
  spec.columns = {"a", "b"};
  spec.width = 537;
  spec.height = 311;
  SceneBuilder sb(t, spec);
  for (const Camera cam : {Camera{}, Camera{2.5, -301.0, -77.0}, Camera{0.7, 40.0, 12.0}}) {
    const Scene s = sb.build(cam);
    const auto axes = scene_ticks(s, sb, t, 12, 60);
    for (const AxisTicks& a : axes) {
      ASSERT_FALSE(a.ticks.empty());
      const AxisMap& m = s.maps[a.dir == AxisTicks::Dir::X ? 0 : 1];
      const double origin = t.columns[a.dir == AxisTicks::Dir::X ? 0 : 1].origin;
      for (const Tick& tk : a.ticks) {
        // The exact cell of the tick's value, by the rule the renderer uses.
        int cell = 0;
        const double frac = (tk.value - a.lo) / (a.hi - a.lo) * m.ncells;
        if (std::abs(frac - std::round(frac)) < 1e-6) continue;   // on a cell edge: either side
        while (cell < m.ncells - 1 && axis_edge(a.lo, a.hi, origin, m.ncells, cell + 1) <= (float)(tk.value - origin)) ++cell;
        const int pixel = m.flip ? m.pix0 + m.ncells - 1 - cell : m.pix0 + cell;
        EXPECT_EQ((int)std::floor(tk.pos), pixel) << tk.label;
        EXPECT_GE(tk.pos, 0.0);
        EXPECT_LE(tk.pos, a.dir == AxisTicks::Dir::X ? spec.width : spec.height);
      }
      // Ticks are whole multiples of the step, the step a 1, 2 or 5 times a power of ten.
      const double mant = a.step / std::pow(10.0, std::floor(std::log10(a.step) + 1e-12));
      EXPECT_TRUE(std::abs(mant - 1) < 1e-9 || std::abs(mant - 2) < 1e-9 || std::abs(mant - 5) < 1e-9) << a.step;
      for (const Tick& tk : a.ticks) EXPECT_NEAR(tk.value / a.step, std::round(tk.value / a.step), 1e-6);
    }
  }
}

TEST(AxesTicks, CalendarTicksForTimeColumns) {
  // Three days on 900 columns: 12-hour ticks on UTC midnight and noon; the first tick and each
  // midnight name the date.
  const Table t = csv_table("when,v\n2024-03-01,0\n2024-03-04,1\n");
  ASSERT_TRUE(t.columns[0].time);
  PlotSpec spec;
  spec.columns = {"when", "v"};
  spec.width = 900;
  spec.height = 300;
  SceneBuilder sb(t, spec);
  const Scene s = sb.build({});
  const AxisTicks x = find_axis(scene_ticks(s, sb, t, 12, 80), AxisTicks::Dir::X);
  EXPECT_EQ(x.step, 43200);
  EXPECT_EQ(labels(x), (std::vector<std::string>{"2024-03-01 00:00", "12:00", "2024-03-02", "12:00", "2024-03-03",
                                                 "12:00", "2024-03-04"}));
  EXPECT_DOUBLE_EQ(x.ticks[2].value, when("2024-03-02"));
  EXPECT_DOUBLE_EQ(x.ticks[2].pos, 300.0);
  EXPECT_EQ(x.lo_label, "2024-03-01");

  // Eleven months on 600 columns: month starts, not multiples of a fixed number of seconds.
  const Table y = csv_table("when,v\n2024-01-15,0\n2024-12-20T06:00:00,1\n");
  spec.width = 600;
  SceneBuilder sy(y, spec);
  const AxisTicks m = find_axis(scene_ticks(sy.build({}), sy, y, 12, 80), AxisTicks::Dir::X);
  ASSERT_GE(m.ticks.size(), 3u);
  for (const Tick& tk : m.ticks) {
    const std::string iso = tk.label + "-01";   // YYYY-MM
    EXPECT_EQ(tk.label.size(), 7u) << tk.label;
    EXPECT_DOUBLE_EQ(tk.value, when(iso.c_str())) << tk.label;
  }
  // 45 days per 80 px: every second month, those of Jan, Mar, May, ...
  EXPECT_EQ(labels(m), (std::vector<std::string>{"2024-03", "2024-05", "2024-07", "2024-09", "2024-11"}));
  EXPECT_EQ(y.columns[0].time, true);
  EXPECT_EQ(tick_label(when("2024-03-01T12:30:15"), 5, true), "12:30:15");
  EXPECT_EQ(tick_label(when("2024-03-01T12:30:15"), 1e-3, true), "12:30:15.000");
}

TEST(AxesTicks, LabelsKeepTheirDigitsWithAnOffset) {
  // Values near 1e15 spread over 1: labels relative to the first tick, the offset said once.
  const Table t = csv_table("a,b\n1000000000000000,0\n1000000000000001,1\n");
  const Scatter sc(t, 500, 100);
  const AxisTicks x = find_axis(scene_ticks(sc.scene, sc.sb, t, 12, 80), AxisTicks::Dir::X);
  EXPECT_EQ(x.offset, "1e+15");
  EXPECT_EQ(labels(x), (std::vector<std::string>{"+0.0", "+0.2", "+0.4", "+0.6", "+0.8", "+1.0"}));
  for (std::size_t k = 0; k < x.ticks.size(); ++k) EXPECT_NEAR(x.ticks[k].pos, 100.0 * k, 1e-6);
  // Plain numbers: exponents for large and small magnitudes.
  EXPECT_EQ(tick_label(2500000, 500000, false), "2.5e6");
  EXPECT_EQ(tick_label(0.00002, 0.00001, false), "2e-5");
  EXPECT_EQ(tick_label(-0.5, 0.5, false), "-0.5");
  EXPECT_EQ(tick_label(1e-17, 0.1, false), "0.0");
  EXPECT_EQ(tick_label(0, 1, false), "0");
}

TEST(AxesTicks, RangeEndLabelsTellTheEndsApart) {
  // A PCP axis names its range's ends. 1e12 + [0, 999] at 6 digits is "1e+12" at both ends; each
  // end must read back within 1/1000 of the range, the labels differing.
  PlotSpec spec;
  spec.kind = PlotKind::Pcp;
  spec.columns = {"a", "b"};
  spec.width = 400;
  spec.height = 300;
  struct Case { const char* csv; const char* lo; const char* hi; };
  for (const Case& c : {Case{"a,b\n1000000000000,0\n1000000000999,1\n", "1000000000000", "1000000000999"},
                        Case{"a,b\n0.25,0\n1234567,1\n", "0.25", "1.23457e+06"},
                        Case{"a,b\n-3.000001,0\n-3.000002,1\n", "-3.000002", "-3.000001"}}) {
    const Table t = csv_table(c.csv);
    SceneBuilder sb(t, spec);
    const Scene s = sb.build({});
    const std::vector<AxisTicks> axes = scene_ticks(s, sb, t, 12, 80);
    const AxisTicks& a = axes.at(0);
    ASSERT_EQ(a.name, "a");
    EXPECT_EQ(a.lo_label, c.lo) << c.csv;
    EXPECT_EQ(a.hi_label, c.hi) << c.csv;
    const double span = a.hi - a.lo;
    EXPECT_LE(std::abs(std::stod(a.lo_label) - a.lo), span * 1e-3) << a.lo_label;
    EXPECT_LE(std::abs(std::stod(a.hi_label) - a.hi), span * 1e-3) << a.hi_label;
  }
}

TEST(AxesTicks, ZoomedPcpAxesNameTheValuesAtTheScreensEdges) {
  // a in 0..100 from row 8 (100) to row 292 (0) of 300 (margin 8). Zoomed 2x about row 150 the axis
  // runs from -134 to 434: the screen's top shows 100 - 134 / 568 * 100 = 76.4085, its bottom
  // 100 - 434 / 568 * 100 = 23.5915. Unzoomed, and panned so that the bottom end shows, the ends
  // are the column's own.
  const Table t = csv_table("a,b\n0,0\n100,1\n");
  PlotSpec spec;
  spec.kind = PlotKind::Pcp;
  spec.columns = {"a", "b"};
  spec.width = 400;
  spec.height = 300;
  SceneBuilder sb(t, spec);
  auto first = [&](const Camera& cam) {
    const Scene s = sb.build(cam);
    return scene_ticks(s, sb, t, 12, 80).at(0);
  };
  const AxisTicks plain = first({});
  EXPECT_EQ(plain.start, 8);
  EXPECT_EQ(plain.end, 292);
  EXPECT_EQ(plain.hi_label, "100");
  EXPECT_EQ(plain.lo_label, "0");
  Camera cam;
  cam.zoom_about(2, 200, 150);
  const AxisTicks zoomed = first(cam);
  EXPECT_EQ(zoomed.start, -134);
  EXPECT_EQ(zoomed.end, 434);
  EXPECT_EQ(zoomed.hi_label, "76.4085");
  EXPECT_EQ(zoomed.lo_label, "23.5915");
  cam.pan(0, -200);   // the axis from -334 to 234: its bottom end, 0, on the screen
  const AxisTicks panned = first(cam);
  EXPECT_EQ(panned.lo_label, "0");
  EXPECT_EQ(panned.hi_label, "41.1972");   // 100 - 334 / 568 * 100
}

TEST(AxesTicks, StringColumnsAreLabelledWithTheirStrings) {
  const Table t = csv_table("kind,v\nbeta,1\nalpha,2\ngamma,3\nbeta,4\n");
  PlotSpec spec;
  spec.columns = {"kind", "v"};
  spec.width = 400;
  spec.height = 100;
  SceneBuilder sb(t, spec);
  const AxisTicks x = find_axis(scene_ticks(sb.build({}), sb, t, 12, 80), AxisTicks::Dir::X);
  EXPECT_EQ(labels(x), (std::vector<std::string>{"alpha", "beta", "gamma"}));
  // Codes 0..2 on a range 0..2: the middle one in the middle.
  EXPECT_DOUBLE_EQ(x.ticks[1].pos, 200.0);
}

TEST(AxesColourBar, ScaleGivesShadesOwnColours) {
  // For every transfer, the colour bar's t of a value is the t shade gave its pixels.
  std::vector<float> v(64 * 48, 0.0f);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = (i % 7 == 0) ? 0.0f : (float)((i * 37) % 1000) / 8.0f + 0.25f;
  for (How how : {How::Linear, How::Log, How::Cbrt, How::EqHist}) {
    ShadeOptions o;
    o.how = how;
    o.cmap = "viridis";
    ShadeScale scale;
    const RgbaImage img = shade(v, 64, 48, o, &scale);
    ASSERT_FALSE(scale.empty);
    if (how == How::EqHist) {
      ASSERT_GE(scale.ranks.size(), 100u);
      EXPECT_EQ(scale.ranks.front().second, 0.0);
      EXPECT_EQ(scale.ranks.back().second, 1.0);
    }
    int checked = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (v[i] == 0.0f) continue;
      // eq_hist: the scale records some values only; check those.
      if (how == How::EqHist) {
        bool recorded = false;
        for (auto& [rv, rt] : scale.ranks) recorded |= rv == v[i];
        if (!recorded) continue;
      }
      const auto c = colormap_at("viridis", {(float)scale.t_of(v[i])})[0];
      ASSERT_EQ(img.pixels[i * 4], c[0]) << how_name(how) << " value " << v[i];
      ASSERT_EQ(img.pixels[i * 4 + 1], c[1]);
      ASSERT_EQ(img.pixels[i * 4 + 2], c[2]);
      ++checked;
    }
    EXPECT_GT(checked, 50) << how_name(how);
  }
}

TEST(AxesImage, PlotPixelsAndAggregateUnchanged) {
  Session session;
  const std::string iris = "--data " AMORTILE_SOURCE_DIR "/data/iris.csv ";
  const std::string flights = "--data " AMORTILE_SOURCE_DIR "/data/flights-100k.csv ";
  const fs::path d = scratch();
  struct Case {
    std::string args;
    bool splom;
  };
  const std::vector<Case> cases = {
      {iris + "--x sepal_length --y petal_length --size 160x120 --point-size 2", false},
      {iris + "--x petal_length --y petal_width --size 150x100 --color-by species --background white", false},
      {flights + "--plot pcp --columns day,hour,delay,distance --size 300x140 --how log", false},
      {iris + "--plot splom --columns sepal_length,sepal_width,petal_length --size 180x180 --background #102030", true},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    render(c.args + " --quiet --out " + (d / "plain.png").string() + " --aggregate " + (d / "plain.npy").string(), session);
    render(c.args + " --quiet --axes --out " + (d / "axes.png").string() + " --aggregate " + (d / "axes.npy").string(),
           session);
    EXPECT_EQ(slurp(d / "plain.npy"), slurp(d / "axes.npy"));
    const RgbaImage plain = read_image((d / "plain.png").string()), axes = read_image((d / "axes.png").string());
    ASSERT_GT(axes.width, plain.width);
    ASSERT_GT(axes.height, plain.height);
    if (!c.splom) {
      const auto at = find_inside(axes, plain);
      EXPECT_GE(at.first, 1) << "the plot is not inside the image with axes";
      // Something is drawn outside it (frame, ticks, labels): many pixels differ from the corner's.
      std::size_t drawn = 0;
      for (int y = 0; y < axes.height; ++y)
        for (int x = 0; x < axes.width; ++x) {
          const bool inside = x >= at.first && x < at.first + plain.width && y >= at.second && y < at.second + plain.height;
          drawn += !inside && std::memcmp(&axes.pixels[((std::size_t)y * axes.width + x) * 4], &axes.pixels[0], 4) != 0;
        }
      EXPECT_GT(drawn, (std::size_t)(plain.width + plain.height) * 2);
    } else {
      // SPLOM: frames lie in the gaps between panels; every panel's cells are as they were. The plot
      // lies where the x labels' column starts: find it by the first panel's cells.
      bool found = false;
      for (int oy = 0; oy + plain.height <= axes.height && !found; ++oy)
        for (int ox = 0; ox + plain.width <= axes.width && !found; ++ox) {
          bool same = true;
          // Panels of a 3-column SPLOM at 180x180: 2x2 grid of 90x90 cells, margin 8.
          for (int py = 0; py < 2 && same; ++py)
            for (int px = 0; px <= py && same; ++px)
              for (int y = 8; y < 82 && same; ++y)
                same = std::memcmp(&axes.pixels[((std::size_t)(oy + py * 90 + y) * axes.width + ox + px * 90 + 8) * 4],
                                   &plain.pixels[((std::size_t)(py * 90 + y) * plain.width + px * 90 + 8) * 4], 74 * 4) == 0;
          found = same;
        }
      EXPECT_TRUE(found) << "the panels' cells are not in the image with axes";
    }
  }
}

TEST(AxesImage, LabelsAreDrawnWhereTheTicksAre) {
  // A white background: every tick label's box below the plot holds dark ink, and the gaps between
  // the labels hold none.
  const Table t = csv_table("a,b\n0,0\n100,10\n50,5\n");
  const Scatter sc(t, 400, 200);
  const Scene& s = sc.scene;
  const int font = axes_font_px(400, 200);
  const auto axes = scene_ticks(s, sc.sb, t, font);
  Decorations deco;
  deco.background = Rgba{255, 255, 255, 255};
  const RgbaImage plot = blank_image(400, 200, 255);
  const AxesImage out = draw_axes(plot, s, axes, deco);
  const AxisTicks& x = find_axis(axes, AxisTicks::Dir::X);
  auto ink = [&](int x0, int x1, int y0, int y1) {
    int n = 0;
    for (int y = y0; y < y1; ++y)
      for (int xx = std::max(0, x0); xx < std::min(out.image.width, x1); ++xx)
        n += out.image.pixels[((std::size_t)y * out.image.width + xx) * 4] < 128;
    return n;
  };
  const int y0 = out.plot_y + 200 + 6, y1 = y0 + font + 2;
  ASSERT_GE(x.ticks.size(), 4u);
  for (std::size_t k = 0; k < x.ticks.size(); ++k) {
    const int cx = out.plot_x + (int)x.ticks[k].pos;
    EXPECT_GT(ink(cx - font, cx + font, y0, y1), 4) << x.ticks[k].label;
    if (k + 1 < x.ticks.size()) {
      const int nx = out.plot_x + (int)x.ticks[k + 1].pos;
      EXPECT_EQ(ink((cx + nx) / 2 - 2, (cx + nx) / 2 + 2, y0, y1), 0) << "between " << x.ticks[k].label;
    }
  }
  // The frame: one dark pixel ring around the plot.
  EXPECT_LT(out.image.pixels[((std::size_t)(out.plot_y - 1) * out.image.width + out.plot_x + 50) * 4], 128);
  EXPECT_LT(out.image.pixels[((std::size_t)(out.plot_y + 100) * out.image.width + out.plot_x + 400) * 4], 128);
}

TEST(AxesImage, AmortizedFramesGetTheNativeImagesAxes) {
  // The last frame of a converged amortized sequence is the native image, axes included.
  Session session;
  const fs::path d = scratch();
  const std::string base = "--data " AMORTILE_SOURCE_DIR "/data/flights-100k.csv --x distance --y delay "
                           "--y-range -60,180 --size 120x90 --axes --quiet";
  render(base + " --out " + (d / "native.png").string(), session);
  fs::create_directories(d / "fr");
  render(base + " --amort 2 --frame-out " + (d / "fr/f%d.png").string() + " --out " + (d / "amort.png").string(),
         session);
  EXPECT_EQ(slurp(d / "native.png"), slurp(d / "amort.png"));
  EXPECT_EQ(slurp(d / "native.png"), slurp(d / "fr/f3.png"));
  // An unconverged frame has the same size and axes (its plot differs).
  const RgbaImage f0 = read_image((d / "fr/f0.png").string()), nat = read_image((d / "native.png").string());
  EXPECT_EQ(f0.width, nat.width);
  EXPECT_EQ(f0.height, nat.height);
}
