#pragma once
// The amortization's hard cases (paper §4.1.3, §4.2; issue "where the method fails"), as camera
// paths with scene changes, and a runner that scores every frame of the paper's and the robust
// reconstruction against the native render of the same frame, beside the bilinear and FSR upscales
// of that frame's low-resolution native render. bench_cases charts them; tests bound them.
#include <string>
#include <vector>

#include "amort/amortizer.h"
#include "host/table.h"
#include "raster/shade.h"

namespace amortile {

struct CaseFrame {
  Camera camera;
  int scene = 0;           // which of the runner's scenes is shown
  bool announce = false;   // the caller says the scene changed (Amortizer::refresh) at this frame
  int level = 0;           // this frame's level (0: the case's); the baselines upscale from it too
  int width = 0, height = 0;   // this frame's image size (0: the case's): a window resize
  Mode mode = Mode::Isotropic;   // the level's shape (amort/sampling.h); the baselines upscale from it
};

// Every case name, in chart order.
const std::vector<std::string>& case_names();
// The camera path of case `name` at W x H and level a (isotropic). Throws InputError naming the
// choices for an unknown name.
std::vector<CaseFrame> case_path(const std::string& name, int width, int height, int a);
// How many scenes a case shows: scene 0 is the table, 1 its rows at or below the median of a column
// (rows-filtered*, rows-appended), 2 the table with points of size 2 or lines of width 1 where
// scene 0 has points of size 1 or aliased lines (size-changed), 3 and 4 the table coloured by two
// categorical columns (color-by-changed*; CaseScene.cat_column).
int case_scenes(const std::string& name);

enum CaseMethod { kPaper = 0, kRobust, kBilinear, kFsr, kCaseMethods };
const char* case_method_name(int m);   // "paper", "robust", "bilinear", "fsr"

struct CaseFrameScore {
  int frame = 0;
  double ssim[kCaseMethods] = {};
  double de76[kCaseMethods] = {};
  double ms[kCaseMethods] = {};   // amortized: raster + reconstruction; baselines: low render + shade + upscale
};

// The scene-change cases' second table: the rows whose `column` value lies at or below its median
// (a region of the plot empties, the rest stays). Throws InputError for an unknown column.
Table rows_at_or_below_median(const Table& table, const std::string& column);
// `spec` with no margin and its data ranges fixed to `table`'s, so that a scene of some of its rows
// keeps the full table's axes (a filter empties part of the plot).
PlotSpec case_spec(const Table& table, PlotSpec spec);

struct CaseScene {
  const DeviceTable* table;
  const SceneBuilder* scenes;
  int cat_column = -1;     // colour-by: the categorical column's index in the table, or -1
  std::size_t ncat = 0;    // its categories
};

// `table` with a categorical column `name` added: the first letter of each value of the categorical
// column `column` (flights: an airport's region; 22 categories of origin). Throws InputError for
// a column that is not categorical.
Table with_first_letters(const Table& table, const std::string& column, const std::string& name);

// Runs `path` through two amortizers (paper, robust) at level a (or a frame's own) and its mode, and
// the baselines; shading `shading` on every image (the amortized ones from their accumulations;
// a colour-by scene's per category, mixed as shade_categorical does).
// Scene k of the path is scenes[k]; low_scenes[k] is the same scene laid out at (W / a) x (H / a)
// for the baselines (W and H divisible by a, and by every frame's level; a frame at another level
// or size lays the scene out at its size itself). A frame of another size, or of a scene coloured by
// another column, starts new amortizers, as a front end's view does (api/view.h): their history
// starts again.
std::vector<CaseFrameScore> run_case(Runtime& rt, RasterPass& pass, const std::vector<CaseScene>& scenes,
                                     const std::vector<CaseScene>& low_scenes, const std::vector<CaseFrame>& path,
                                     int a, const ShadeOptions& shading,
                                     float scale_tol = Amortizer::kScaleTolerance, bool bilinear_fill = false,
                                     bool scale_clamp = true);

}  // namespace amortile
