#pragma once
// Layouts: how the rows of a table become primitives on screen. A Scene holds only small arrays
// (axis maps, exact cell edges, panels, PCP axes); the kernels read the table columns directly.
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "host/table.h"
#include "kernels/shared_types.h"

namespace amortile {

enum class PlotKind { Scatter, Splom, Pcp };
PlotKind parse_plot(const std::string& name);   // throws InputError listing the choices

struct PlotSpec {
  PlotKind kind = PlotKind::Scatter;
  std::vector<std::string> columns;   // scatter: {x, y}; splom / pcp: two or more
  std::optional<std::pair<double, double>> x_range, y_range;   // scatter; pcp: y_range for every axis
  std::vector<std::pair<double, double>> column_ranges;         // splom / pcp: each column's (empty: none given)
  int width = 800, height = 600;
  int margin = -1;                    // -1: the layout's default (default_margin)
  float point_size = 1.0f;            // native pixels; 1 = bin into the pixel that holds the point
  float line_width = 0.0f;            // native pixels; 0 = aliased 1-pixel lines
  // Set when the table is one part of a larger one (an MPI rank's share of a file): the whole
  // table's rows and each column's data_range over the whole table (in the order of `columns`),
  // used where no range is given. The warnings about the data (no rows, a range that holds none of a
  // column) are then the caller's to make about the whole.
  struct Whole {
    std::size_t rows = 0;
    std::vector<std::pair<double, double>> ranges;
  };
  std::optional<Whole> whole;
};

int default_margin(PlotKind kind);

struct Scene {
  enum class Primitive { Points, Lines };
  Primitive primitive = Primitive::Points;
  int width = 0, height = 0;
  float size = 1.0f;                  // point size or line width
  std::vector<AxisMap> maps;          // points: two per panel
  std::vector<float> edges;           // every axis map's ncells + 1 exact edges
  std::vector<PanelDesc> panels;      // points
  std::vector<PcpAxis> axes;          // lines
  // A whole pixel that moves with the camera's whole-pixel pans (floor of its offset): anti-aliased
  // footprints are evaluated in coordinates relative to it, so that such a pan changes no float in
  // them (kernels/shared_types.h at_coord).
  int anchor_x = 0, anchor_y = 0;
  // When set, the table the maps' columns index: the builder's columns (the same data), then view
  // columns (view_column) for axes on columns whose float32 offsets are inexact (Unix times in
  // milliseconds, float64 data) in views whose cells are finer than those offsets resolve well, so
  // that every value is in its double's cell at any zoom.
  // Whoever draws the scene reads this table instead of the builder's (RasterPass::table_for, raster_cpu).
  std::shared_ptr<const Table> view_table;
};

// The camera: screen = zoom * base + offset, per axis, base being the pixel coordinates of the layout
// at rest. A pan by whole pixels at zoom 1 shifts every cell by whole pixels, so the image shifts
// exactly; a zoom re-lays the cells (rounded to whole pixels) with exact edges again.
struct Camera {
  double zoom = 1.0, off_x = 0.0, off_y = 0.0;
  void pan(double dx, double dy) { off_x += dx; off_y += dy; }
  void zoom_about(double f, double px, double py) {
    zoom *= f;
    off_x = f * (off_x - px) + px;
    off_y = f * (off_y - py) + py;
  }
  bool operator==(const Camera&) const = default;
};

// Builds scenes of one table and spec for any camera; the column ranges are computed once.
class SceneBuilder {
 public:
  // Throws InputError for unknown columns, bad ranges, sizes, and a table without rows when a range
  // comes from the data.
  SceneBuilder(const Table& table, PlotSpec spec);
  Scene build(const Camera& camera = {}) const;
  const PlotSpec& spec() const { return spec_; }
  const Table& table() const { return table_; }
  // Each column's range [lo, hi] (given or from the data), in the order of spec().columns.
  const std::vector<std::pair<double, double>>& ranges() const { return ranges_; }
  // What the user should be told though the scene is valid (each a sentence without a prefix): a
  // table without rows under given ranges, a string column on an axis, a given range that holds
  // none of its column. Front ends print them.
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  const Table& table_;
  PlotSpec spec_;
  int margin_ = 0;
  std::vector<int> cols_;
  std::vector<std::pair<double, double>> ranges_;
  std::vector<double> origins_;   // each column's origin (Column::origin): the maps are in offsets
  std::vector<std::string> warnings_;
  // The last view table built, and what it was built for (one view column per axis needing one).
  struct ViewKey {
    int column;
    double origin, lo, hi;
    int ncells;
    bool operator==(const ViewKey&) const = default;
  };
  mutable std::vector<ViewKey> view_keys_;
  mutable std::shared_ptr<const Table> view_table_;
};

// Builds the scene at rest; throws InputError for unknown columns, bad ranges or an image too small.
Scene build_scene(const Table& table, const PlotSpec& spec);

// One axis: values [lo, hi] (both inclusive) onto `ncells` cells starting at pixel `pix0`, for a
// column of float32 offsets from `origin` (Column::origin). Appends the exact edges to `edges`: edge c
// is axis_edge(lo, hi, origin, ncells, c), edge 0 the smallest offset >= lo, edge ncells the largest
// <= hi. Bounded cost: at most 64 evaluations of the rule per edge, whatever the range. With a
// window [win0, win1) of cells (win1 = -1: ncells), only edges win0 .. win1 (AxisMap::win0, win1).
AxisMap make_axis(double lo, double hi, int pix0, int ncells, bool flip, int column, std::vector<float>& edges,
                  double origin = 0.0, int win0 = 0, int win1 = -1);
// The smallest finite float offset v whose value origin + v falls in cell c or later by Datashader's
// rule on [lo, hi] with `ncells` cells (+inf when none does).
float axis_edge(double lo, double hi, double origin, int ncells, int c);

// Whether at_cell_near (one correction step from the float estimate) finds at_cell's cell for every
// float in [m.lo, m.hi]: the estimate is monotone in v, so it suffices that, for every cell, the
// estimates at the cell's first and last float are at most one cell off (with and without flushing
// subnormal intermediate results to zero, which OpenCL devices may do).
bool one_step_exact(const AxisMap& m, const std::vector<float>& edges);

// The margin `eps` within which point_cells trusts the float estimate alone: a value v in [m.lo,
// m.hi] whose t = (v - m.lo) * m.scale (as the device forms it, with or without subnormals flushed)
// lies in [c + eps, c + 1 - eps] for a cell c < ncells is in cell c by the edges (at_cell's cell),
// checked at every edge. The smallest of 2^-12, 2^-10, ..., 2^-4 that holds; 1 when none does (the
// estimate is then never trusted).
float sure_margin(const AxisMap& m, const std::vector<float>& edges);

// Stores the values x[r * stride] (double, NaN = missing) of a column as float32 offsets from its
// origin that the axis [lo, hi] of `ncells` cells (make_axis's edges) puts in the cell Datashader's
// rule gives the double value, and outside [lo, hi] exactly when the double is: the nearest offset
// where that is in the cell, else the cell's first or last float. Exact for this one axis whatever
// the values' digits (a column on several axes of other sizes stays exact on this one only); where
// a cell holds no float at all (cells finer than the offsets' resolution) the nearest is kept.
// dst: n floats of the caller's to write them to (the column's own slot of a packed table, which
// stays packed), else Column::values.
void snap_to_axis(Column& column, const double* x, std::size_t n, std::ptrdiff_t stride, double lo, double hi,
                  int ncells,
                  float* dst = nullptr);
// The ends of snap_to_axis only, for a column on axes of several sizes over one range [lo, hi] (a
// SPLOM's): the offsets in `dst` (the column's, from x) inside the range's floats exactly when the
// double is inside [lo, hi], so that no value of the data's own range falls off every axis (its
// cell on each axis stays the offset's).
void clamp_to_range(Column& column, const double* x, std::size_t n, std::ptrdiff_t stride, double lo, double hi,
                    float* dst);

// A view column: the values of `column` as read (Column::read_value) as float32 offsets from
// `origin`, each in the cell Datashader's rule on [lo, hi] with `ncells` cells gives the value as
// read, and outside [lo, hi] exactly when that value is: the nearest offset, moved by a float step
// or a few where its rounding crossed a cell's edge (where a cell holds no float at all, the nearest
// is kept). With `origin` near the visible cells the offsets there resolve them however deep the
// zoom (the origin of the whole column does not: 2^-24 of its spread).
Column view_column(const Column& column, double origin, double lo, double hi, int ncells);
// The origin of the view columns of values [lo, hi] in view: their midpoint rounded to a multiple of
// the smallest power of two at least hi - lo (so that small pans keep it).
double view_origin(double lo, double hi);

// NaN-ignoring min/max of a column, widened by +-1 when it is a single value (or all NaN: 0..1).
std::pair<double, double> data_range(const Column& column);

}  // namespace amortile
