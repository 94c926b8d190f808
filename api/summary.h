#pragma once
// What a render drew, for its user and for programs: the rows read, drawn and dropped (missing,
// out of range), the range of every axis, the image size, the level, and the colours of
// --color-by. One line on stderr (summary_line) and the same as JSON (to_json, --summary FILE.json).
//
// The rows are counted on the host, from the table's columns, by the rule the kernels apply
// (kernels/shared_types.h at_cell; the edges of raster/layout.cpp keep exactly these values): a value
// is drawn when it is not NaN and origin + offset lies in its axis range, both ends inclusive. The
// counts are of the layout at rest; a camera path that pans rows out of view does not change them.
#include <cstddef>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "amort/sampling.h"
#include "api/session.h"
#include "raster/layout.h"
#include "raster/shade.h"

namespace amortile {

// Every row read falls in exactly one of drawn, missing and out_of_range.
struct RowCounts {
  std::size_t read = 0;           // the table's rows (not counting malformed rows skipped)
  std::size_t skipped = 0;        // malformed rows skipped under --bad-rows skip
  std::size_t drawn = 0;          // every used value present and in range: drawn in full
  std::size_t missing = 0;        // a missing value (NaN) in a used column (the --color-by column too)
  std::size_t out_of_range = 0;   // no missing value, but one outside its range (scatter: --x-range/--y-range)
  // Of missing and out_of_range: rows still drawn in part. SPLOM: in the panels of two of its columns
  // that are present; PCP: on the segments between two adjacent axes that are. Scatter: none.
  std::size_t partly_drawn = 0;
  std::vector<std::size_t> per_category;   // --color-by: rows drawn in full, by category code
};

// Counts the rows of `table` for a plot of `kind` over `columns` (table column indices) with
// `ranges` (one per column, [lo, hi] inclusive). cat_column: the --color-by column (-1: none), ncat
// its categories. rest: the scene at rest of those columns, when it reads view columns
// (Scene::view_table): a column an axis reads from one is tested as that axis tests it.
RowCounts count_rows(const Table& table, PlotKind kind, const std::vector<int>& columns,
                     const std::vector<std::pair<double, double>>& ranges, int cat_column = -1,
                     std::size_t ncat = 0, const Scene* rest = nullptr);

// How the image was rendered: natively, or as an amortized sequence.
struct DrawnLevel {
  bool amortized = false;
  bool auto_level = false;        // --amort auto
  int level = 1;                  // the last frame's level
  Mode mode = Mode::Isotropic;
  long frames = 1;
  std::optional<Camera> camera;   // the last frame's camera, with --camera-path
};

struct RenderSummary {
  struct Axis {
    std::string axis;             // scatter: "x" or "y"; splom and pcp: "" (one entry per column)
    std::string column;
    double lo = 0, hi = 0;
    bool given = false;           // --x-range / --y-range, else the data's min..max
    bool time = false;            // a time column: lo and hi are seconds since the epoch
    int digits = 15;              // significant digits that tell its values apart (as text)
  };
  struct Category {
    std::string name;
    Rgba color;
    std::size_t rows = 0;         // drawn in full
  };
  std::string data, plot;
  RowCounts rows;
  std::vector<Axis> axes;
  int width = 0, height = 0;
  DrawnLevel level;
  std::string color_by;           // "" without --color-by
  std::vector<Category> categories;
};

// rows: the rows counted elsewhere (the sums over MPI ranks' parts); null: counted from the table.
RenderSummary summarize_render(const RenderJob& job, const PreparedJob& prepared, const DrawnLevel& level,
                               const RowCounts* rows = nullptr);
nlohmann::json to_json(const RenderSummary& summary);
// One line without a newline, e.g. "scatter of iris.csv: 150 rows read, 150 drawn, 0 missing, 0 out
// of range; x petal_length 1..6.9, y petal_width 0.1..2.5; 800x600, native".
std::string summary_line(const RenderSummary& summary);
// "#rrggbb".
std::string hex_color(const Rgba& color);

// After a render: the line on `err` (unless job.quiet) and job.summary written (atomically).
void report_summary(const RenderJob& job, const PreparedJob& prepared, const DrawnLevel& level, std::ostream& err,
                    const RowCounts* rows = nullptr);

}  // namespace amortile
