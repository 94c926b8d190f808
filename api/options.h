#pragma once
// Option text becomes a render description here, in one place for every front end (the command
// line, batch jobs, the server): the same text gets the same meaning and the same message.
// Options are parsed into a flat name -> value map first, so a batch job (a JSON object), a command
// line and a server's start-up share one meaning.
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "amort/amortizer.h"
#include "amort/controller.h"
#include "host/table.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"
#include "raster/shade.h"

namespace amortile {

using OptionMap = std::map<std::string, std::string>;

struct OptionSpec {
  const char* name;
  const char* value;   // nullptr: a flag without a value
  const char* help;
};

// The options of `amortile render` (and of a batch job), with their help.
const std::vector<OptionSpec>& render_options();
// `--name value` / `--name=value` / `--flag` pairs against `specs`; throws InputError on an unknown
// option, a missing value or an option given twice. `command` names the command in messages.
OptionMap parse_option_list(const std::string& command, const std::vector<std::string>& args,
                            const std::vector<OptionSpec>& specs);
// The options block of a help text ("  --name VALUE    help" lines).
std::string options_help(const std::vector<OptionSpec>& specs);

// A validated render job: the scene description every front end renders.
struct RenderJob {
  std::string data;
  LoadOptions load;
  PlotSpec spec;
  std::string plot_name;
  std::string x, y, color_by;
  ShadeOptions shade;
  std::string out, aggregate;
  std::string summary;   // --summary FILE.json: what was drawn (api/summary.h)
  RasterConfig raster;
  TableLimits limits;
  std::string owner_name = "auto";
  bool quiet = false;
  bool timings = false;
  bool axes = false;               // --axes: decorations around every image written
  // Amortized sequences (amortized when level > 0 or frames > 0).
  int level = 0;
  Mode mode = Mode::Isotropic;
  long frames = 0;
  std::string frame_out, camera_path, log;
  PhaseAnchor anchor = PhaseAnchor::World;
  ReconRule rule = ReconRule::Robust;   // --reconstruct
  bool auto_level = false;         // --amort auto
  std::string controller = "model";
  ControllerParams control;
  std::vector<std::string> warnings;   // about the options alone (SceneBuilder warns about the data)
  bool sequence() const {
    return level > 0 || auto_level || frames > 0 || !camera_path.empty() || !frame_out.empty() || !log.empty();
  }
};


// Checks every option of one render and turns the text into a RenderJob; throws InputError naming
// the option and what to give instead. needs_output: a render must name an output (the server's
// views need none).
RenderJob validate_render(const OptionMap& options, bool needs_output = true);

// Value parsers; each throws InputError naming the option (`opt`, without the dashes).
double parse_number(const std::string& opt, const std::string& text);
int parse_int(const std::string& opt, const std::string& text, int lo, int hi);
std::vector<std::string> split(const std::string& s, char sep);
std::pair<double, double> parse_range(const std::string& opt, const std::string& text);
std::pair<int, int> parse_size(const std::string& text);
// --delimiter: one printable ASCII character other than the quote, or "tab" / "\\t" / a tab.
char parse_delimiter(const std::string& text);
// Refuses an output path with another extension, in a folder that does not exist, or unwritable.
// create_folder: a missing folder is made later (make_output_folder), so it must only be creatable.
void check_output_path(const std::string& opt, const std::string& path, const std::set<std::string>& exts,
                       bool create_folder = false);
// Creates the folder of `path` and its parents where missing; throws InputError naming `opt`.
void make_output_folder(const std::string& opt, const std::string& path);
// A printf pattern with exactly one integer conversion (%d, %04d, ...) and no other %.
std::string frame_path(const std::string& pattern, long frame);

}  // namespace amortile
