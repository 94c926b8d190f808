#pragma once
// Axes, ticks, legends and colour bars (`--axes`). One tick computation (scene_ticks) serves the
// images and the `serve` page (the server sends them with every frame), so the two never disagree.
// Decorations are drawn after shading around the plot: the plot's pixels and the aggregate stay bit
// for bit what they are without them (draw_axes pastes the plot unchanged and draws only outside
// the plot area: the image's cells, its margins for SPLOM panel frames and PCP axis ends, and the
// margins it adds).
#include <string>
#include <utility>
#include <vector>

#include "host/image_io.h"
#include "raster/layout.h"
#include "raster/shade.h"

namespace amortile {

struct Tick {
  double pos = 0;      // screen pixel coordinate of the value (continuous; 0 = the image's left / top edge)
  double value = 0;
  std::string label;
};

struct AxisTicks {
  enum class Dir { X, Y, Pcp };
  Dir dir = Dir::X;
  std::size_t column = 0;      // index into the spec's columns
  std::string name;            // the column's name
  bool time = false;           // a time column: labels are UTC dates and times
  double lo = 0, hi = 0;       // the column's range
  // Screen extent of the axis's cells: x axes from lo (start) to hi (end); y and PCP axes from hi
  // (start, the top) to lo (end). `at`: x axes the bottom edge of the panel, y axes its left edge,
  // PCP the axis's pixel column.
  double start = 0, end = 0, at = 0;
  double step = 0;             // tick step in the column's units (0: no ticks)
  std::string offset;          // non-empty: labels are value - offset (too many digits otherwise)
  std::string lo_label, hi_label;   // the range's ends as text (PCP axes show them)
  std::vector<Tick> ticks;     // ticks on screen, in increasing position
};

// Ticks of every axis of `scene` (built by `scenes` for some camera): 1-2-5 steps, calendar steps for
// time columns (seconds .. hours aligned to UTC midnight, days, months, years), at least
// `spacing_px` apart and wide enough for labels of a `font_px` font. Scatter: one x and one y axis;
// SPLOM: the x axes of the bottom row and the y axes of the left column; PCP: every axis (no ticks,
// its range's ends). A string column's ticks stand at its codes, labelled with the strings. Only
// ticks inside the image and the axis's cells are listed.
std::vector<AxisTicks> scene_ticks(const Scene& scene, const SceneBuilder& scenes, const Table& table,
                                   int font_px = 12, double spacing_px = 80);

// The label of value v on an axis of the given step (and time-ness); exposed for tests.
std::string tick_label(double v, double step, bool time, bool first = false);

// What draw_axes adds besides the axes.
struct Decorations {
  const ShadeScale* scale = nullptr;   // a colour bar of this scale (null: none)
  std::string cmap;
  std::vector<std::pair<std::string, Rgba>> legend;   // --color-by: category names and colours
  Rgba background{0, 0, 0, 0};         // of the margins; text is black, white on dark backgrounds
};

struct AxesImage {
  RgbaImage image;
  int plot_x = 0, plot_y = 0;   // where the plot's (0, 0) lies in `image`
};

// Font size of the decorations for a plot of this size.
int axes_font_px(int width, int height);

// The plot with its axes around it.
AxesImage draw_axes(const RgbaImage& plot, const Scene& scene, const std::vector<AxisTicks>& axes,
                    const Decorations& deco);

}  // namespace amortile
