#include "host/cli.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "amort/amortizer.h"
#include "amort/camera_path.h"
#include "amort/controller.h"
#include "amort/metrics.h"
#include "host/cl_runtime.h"
#include "host/error.h"
#include "host/image_io.h"
#include "host/parse.h"
#include "host/table.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"
#include "raster/shade.h"

namespace amortile {

namespace {

struct OptionSpec {
  const char* name;
  const char* value;   // nullptr: a flag without a value
  const char* help;
};

const std::vector<OptionSpec>& render_options() {
  static const std::vector<OptionSpec> specs = {
      {"data", "PATH", "table to draw: .csv, .csv.gz or .npy (required)"},
      {"plot", "scatter|splom|pcp", "layout (default scatter)"},
      {"x", "COL", "scatter: column on the x axis"},
      {"y", "COL", "scatter: column on the y axis"},
      {"columns", "A,B,...", "splom / pcp: the columns, in order"},
      {"x-range", "MIN,MAX", "scatter: x range (default: the data's min..max; both ends inclusive; numbers or ISO dates)"},
      {"y-range", "MIN,MAX", "scatter: y range (default: the data's min..max)"},
      {"size", "WxH", "image size in pixels (default 800x600)"},
      {"margin", "PX", "blank border around each plot area (default 0 for scatter, 8 for splom and pcp)"},
      {"point-size", "PX", "point diameter in pixels; 1 bins each point into its pixel (default 1)"},
      {"line-width", "PX", "pcp line width; 0 = aliased 1-pixel lines (default 0)"},
      {"how", "linear|log|cbrt|eq_hist", "transfer function (default eq_hist)"},
      {"cmap", "NAME", "colormap: viridis, inferno, magma, plasma, fire, greys (default fire)"},
      {"color-by", "COL", "colour by a categorical (string) column: counts per category, colours mixed"},
      {"background", "COLOR|transparent", "#rrggbb, #rrggbbaa, a colour name or transparent (default)"},
      {"out", "FILE", "image to write: .png, .tif/.tiff or .exr"},
      {"aggregate", "FILE.npy", "write the native accumulation: float32 (H, W), row 0 = top, 1.0 = one point"},
      {"bad-rows", "error|skip", "malformed CSV rows: stop with an error (default) or skip and count them"},
      {"na-values", "A,B,...", "CSV texts read as missing values, besides pandas' defaults (NA, NaN, null, N/A, ...)"},
      {"device", "INDEX|NAME", "OpenCL device (default $AMORTILE_DEVICE, else the first GPU, else the first CPU)"},
      {"owner", "auto|private|atomic", "raster kernel shape (default auto: private images on CPUs)"},
      {"workers", "N", "private images / work-items of the raster pass (default: compute units)"},
      {"local-size", "N", "work-group size of the raster pass (default 1)"},
      {"max-buffer", "BYTES", "largest table buffer (K, M, G suffixes; default: the device's largest allocation)"},
      {"max-resident", "BYTES", "table bytes kept on the device; a larger table streams through in chunks every frame (default: half the device's memory; 0: always stream)"},
      {"chunk-rows", "N", "rows per raster launch (default 1048576; smaller on devices that need it)"},
      {"amort", "A|auto", "amortize at level A (1..64: frames at 1/A resolution, reconstructed), or auto"},
      {"target-fps", "F", "with --amort auto: the frame rate to hold (frame time = raster + reconstruction)"},
      {"controller", "model|paper", "with --amort auto: fitted fixed + per-pixel model (default) or the paper's"},
      {"min-level", "N", "with --amort auto: lowest level (default 1)"},
      {"max-level", "N", "with --amort auto: highest level (default 16)"},
      {"mode", "isotropic|horizontal|vertical", "amortization mode (default isotropic: A x A phases)"},
      {"frames", "N", "frames to render (default: the camera path's, else A*A isotropic / A otherwise)"},
      {"frame-out", "PATTERN", "write every frame, e.g. 'frames/f%04d.png' (one printf integer)"},
      {"camera-path", "PATH.json", "[{\"frames\": N, \"pan_px\": [dx, dy], \"zoom\": f, \"about_px\": [x, y]}, ...]"},
      {"log", "FRAMES.csv", "per frame: frame,level,mode,phase_x,phase_y,{render,reconstruct,total,controller}_ms,next_level"},
      {"phase-anchor", "world|screen", "amortization phase fixed to the world (default) or the screen (the paper)"},
      {"quiet", nullptr, "no progress on stderr"},
      {"timings", nullptr, "print the time of each stage (load, device, render, shade, write) on stderr"},
  };
  return specs;
}

const char* kTopHelp =
    "amortile: headless OpenCL density rendering of large tables.\n"
    "\n"
    "usage: amortile COMMAND [OPTIONS]\n"
    "  render   draw one image of a table (scatter, splom or pcp)\n"
    "  batch    run many renders from a JSON file in one process\n"
    "  compare  image quality of one image against another: SSIM, CIELAB Delta E\n"
    "  devices  list the OpenCL platforms and devices\n"
    "\n"
    "`amortile COMMAND --help` describes a command.\n"
    "exit codes: 0 success, 1 bad input (file, option, value), 2 device or runtime error\n";

std::string render_help() {
  std::ostringstream o;
  o << "usage: amortile render --data PATH [OPTIONS]\n\n"
       "Draws a density image of a table. Example:\n"
       "  amortile render --data flights-3m.csv.gz --plot pcp --columns day,hour,delay,distance \\\n"
       "      --size 1920x1080 --how eq_hist --cmap fire --out pcp.png\n\noptions:\n";
  for (auto& s : render_options()) {
    std::string left = std::string("  --") + s.name + (s.value ? std::string(" ") + s.value : "");
    o << left << std::string(left.size() < 34 ? 34 - left.size() : 1, ' ') << s.help << "\n";
  }
  o << "\nexit codes: 0 success, 1 bad input, 2 device or runtime error. Outputs are written to a\n"
       "temporary file and renamed, so a failure never leaves a partial file.\n"
       "\nenvironment:\n"
       "  AMORTILE_DEVICE          default --device\n"
       "  AMORTILE_DEVICE_MEMORY   make the device look this small (e.g. 256M): tables stream, and\n"
       "                           allocations beyond it fail as on a full device (for testing)\n";
  return o.str();
}

const char* kBatchHelp =
    "usage: amortile batch JOBS.json [--device INDEX|NAME] [--quiet]\n\n"
    "Runs many renders in one process, sharing the device context, the compiled kernels and the loaded\n"
    "tables. JOBS.json is a list of jobs (or {\"jobs\": [...]}); a job is an object holding the options\n"
    "of one `amortile render`, named without the dashes, e.g.\n"
    "  [{\"data\": \"data/iris.csv\", \"plot\": \"scatter\", \"x\": \"sepal_length\", \"y\": \"sepal_width\",\n"
    "    \"size\": \"400x400\", \"out\": \"iris.png\"},\n"
    "   {\"data\": \"data/iris.csv\", \"plot\": \"splom\", \"columns\": [\"sepal_length\", \"petal_length\"],\n"
    "    \"out\": \"iris-splom.png\"}]\n"
    "Relative paths are relative to the folder of JOBS.json. All jobs are checked before the first runs;\n"
    "a job that fails stops the batch with its index in the message.\n"
    "exit codes: 0 success, 1 bad input, 2 device or runtime error\n";

const char* kCompareHelp =
    "usage: amortile compare REFERENCE.png TEST.png [--diff CLASSES.png] [--background COLOR]\n\n"
    "Prints, as key=value lines, how far TEST is from REFERENCE (same size, at least 11x11):\n"
    "  ssim=            SSIM: 11x11 Gaussian window (sigma 1.5), population statistics, valid windows\n"
    "                   only, mean of R, G, B (scikit-image structural_similarity with\n"
    "                   gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=255)\n"
    "  delta_e76_mean=  mean CIELAB Delta E*ab (CIE76), sRGB D65\n"
    "  delta_e00_mean=  mean CIEDE2000\n"
    "  share_de76_ge2=  fraction of pixels with Delta E*ab >= 2 (just noticeable is about 2.3)\n"
    "  share_de76_ge4=  fraction with Delta E*ab >= 4\n"
    "--diff writes the classification image: identical pixels transparent, Delta E*ab < 2 blue,\n"
    "< 4 orange, >= 4 red. Images with alpha are composited over --background first (default white).\n"
    "exit codes: 0 success, 1 bad input\n";

const char* kDevicesHelp =
    "usage: amortile devices\n\nLists every OpenCL device as INDEX: PLATFORM: DEVICE (TYPE, VERSION). Pass the\n"
    "index or part of the name to --device, or set AMORTILE_DEVICE.\n";

// ---- value parsing ---------------------------------------------------------------------------

double parse_number(const std::string& opt, const std::string& text) {
  double v = 0;
  auto res = std::from_chars(text.data(), text.data() + text.size(), v);
  if (res.ec != std::errc() || res.ptr != text.data() + text.size() || !std::isfinite(v))
    throw InputError("--" + opt + " '" + text + "' is not a number");
  return v;
}

int parse_int(const std::string& opt, const std::string& text, int lo, int hi) {
  long long v = 0;
  auto res = std::from_chars(text.data(), text.data() + text.size(), v);
  if (res.ec != std::errc() || res.ptr != text.data() + text.size())
    throw InputError("--" + opt + " '" + text + "' is not a whole number");
  if (v < lo || v > hi)
    throw InputError("--" + opt + " " + text + " is out of range; give " + std::to_string(lo) + ".." + std::to_string(hi));
  return (int)v;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) { out.push_back(cur); cur.clear(); }
    else cur += c;
  }
  out.push_back(cur);
  return out;
}

// A number, or an ISO 8601 date or date-time (seconds since the epoch, as time columns hold them).
double parse_bound(const std::string& opt, const std::string& text) {
  double t;
  if (parse_time(text, t)) return t;
  return parse_number(opt, text);
}

std::pair<double, double> parse_range(const std::string& opt, const std::string& text) {
  auto parts = split(text, ',');
  if (parts.size() != 2) throw InputError("--" + opt + " '" + text + "' is not MIN,MAX");
  double lo = parse_bound(opt, parts[0]), hi = parse_bound(opt, parts[1]);
  if (!(lo < hi)) throw InputError("--" + opt + " " + text + ": MIN must be less than MAX");
  return {lo, hi};
}

constexpr long long kMaxPixels = 1ll << 28;   // 16384 x 16384

std::pair<int, int> parse_size(const std::string& text) {
  auto x = text.find('x');
  if (x == std::string::npos) throw InputError("--size '" + text + "' is not WIDTHxHEIGHT, e.g. 1920x1080");
  int w = parse_int("size", text.substr(0, x), 1, 1 << 20);
  int h = parse_int("size", text.substr(x + 1), 1, 1 << 20);
  if ((long long)w * h > kMaxPixels)
    throw InputError("--size " + text + " has " + std::to_string((long long)w * h) + " pixels, more than the " +
                     std::to_string(kMaxPixels) + " this tool renders; use a smaller size");
  return {w, h};
}

std::string extension_of(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = (char)std::tolower((unsigned char)c);
  return e;
}

void check_output_path(const std::string& opt, const std::string& path, const std::set<std::string>& exts) {
  std::string e = extension_of(path);
  if (!exts.count(e)) {
    std::string list;
    for (auto& x : exts) list += (list.empty() ? "" : ", ") + x;
    throw InputError("--" + opt + " '" + path + "': unknown extension '" + e + "'; use " + list);
  }
  auto dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    throw InputError("--" + opt + " '" + path + "': folder '" + dir.string() + "' does not exist; create it first");
  try {
    check_writable(path);
  } catch (const InputError& e) {
    throw InputError("--" + opt + ": " + e.what());
  }
}

// ---- the render command ----------------------------------------------------------------------

struct Progress {
  bool enabled;
  std::ostream& err;
  std::string last;
  void show(const std::string& what) {
    if (!enabled) return;
    err << "\r" << what << std::string(last.size() > what.size() ? last.size() - what.size() : 0, ' ') << std::flush;
    last = what;
  }
  void done() {
    if (enabled && !last.empty()) err << "\r" << std::string(last.size(), ' ') << "\r" << std::flush;
    last.clear();
  }
};

// What a process keeps between renders: the device, compiled kernels, loaded tables.
struct Session {
  std::string device_selector;
  std::unique_ptr<Runtime> runtime;
  std::map<std::string, std::shared_ptr<Table>> tables;
  std::map<std::string, std::shared_ptr<DeviceTable>> device_tables;
  std::map<std::string, std::unique_ptr<RasterPass>> passes;

  Runtime& rt() {
    if (!runtime) runtime = std::make_unique<Runtime>(device_selector);
    return *runtime;
  }
};

// A validated render job.
struct RenderJob {
  std::string data;
  LoadOptions load;
  PlotSpec spec;
  std::string plot_name;
  std::string x, y, color_by;
  ShadeOptions shade;
  std::string out, aggregate;
  RasterConfig raster;
  TableLimits limits;
  std::string owner_name = "auto";
  bool quiet = false;
  bool timings = false;
  // Amortized sequences (amortized when level > 0 or frames > 0).
  int level = 0;
  Mode mode = Mode::Isotropic;
  long frames = 0;
  std::string frame_out, camera_path, log;
  PhaseAnchor anchor = PhaseAnchor::World;
  bool auto_level = false;         // --amort auto
  std::string controller = "model";
  ControllerParams control;
  std::vector<std::string> warnings;   // about the options alone (SceneBuilder warns about the data)
  bool sequence() const {
    return level > 0 || auto_level || frames > 0 || !camera_path.empty() || !frame_out.empty() || !log.empty();
  }
};

// A printf pattern with exactly one integer conversion (%d, %04d, ...) and no other %.
std::string frame_path(const std::string& pattern, long frame) {
  char buf[4096];
  std::snprintf(buf, sizeof buf, pattern.c_str(), (int)frame);
  return buf;
}

void check_frame_pattern(const std::string& pattern) {
  int conversions = 0;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') { ++i; continue; }
    std::size_t j = i + 1;
    while (j < pattern.size() && (std::isdigit((unsigned char)pattern[j]) || pattern[j] == '0')) ++j;
    if (j >= pattern.size() || pattern[j] != 'd' || j - i > 4)
      throw InputError("--frame-out '" + pattern + "': use one integer conversion such as %04d");
    ++conversions;
    i = j;
  }
  if (conversions != 1)
    throw InputError("--frame-out '" + pattern + "' needs exactly one integer conversion such as %04d");
}

RenderJob validate_render(const OptionMap& o) {
  RenderJob j;
  auto get = [&](const char* k, const std::string& dflt = "") {
    auto it = o.find(k);
    return it == o.end() ? dflt : it->second;
  };
  j.data = get("data");
  if (j.data.empty()) throw InputError("render needs --data PATH (a .csv, .csv.gz or .npy table); see --help");
  std::string br = get("bad-rows", "error");
  if (br == "error") j.load.bad_rows = BadRows::Error;
  else if (br == "skip") j.load.bad_rows = BadRows::Skip;
  else throw InputError("--bad-rows '" + br + "': use error or skip");
  if (o.count("na-values")) {
    j.load.na_values = split(get("na-values"), ',');
    for (auto& v : j.load.na_values)
      if (v.empty()) throw InputError("--na-values '" + get("na-values") + "' has an empty value (empty fields are missing already)");
  }
  j.plot_name = get("plot", "scatter");
  j.spec.kind = parse_plot(j.plot_name);
  if (o.count("size")) std::tie(j.spec.width, j.spec.height) = parse_size(get("size"));
  if (o.count("margin")) j.spec.margin = parse_int("margin", get("margin"), 0, 1 << 20);
  if (o.count("point-size")) {
    double ps = parse_number("point-size", get("point-size"));
    if (ps < 1 || ps > 1024) throw InputError("--point-size " + get("point-size") + ": give 1..1024 pixels");
    j.spec.point_size = (float)ps;
  }
  if (o.count("line-width")) {
    double lw = parse_number("line-width", get("line-width"));
    if (lw < 0 || lw > 1024) throw InputError("--line-width " + get("line-width") + ": give 0..1024 pixels");
    j.spec.line_width = (float)lw;
  }
  if (j.spec.kind == PlotKind::Scatter) {
    j.x = get("x");
    j.y = get("y");
    if (j.x.empty() || j.y.empty()) throw InputError("--plot scatter needs --x COL and --y COL");
    j.spec.columns = {j.x, j.y};
    if (o.count("x-range")) j.spec.x_range = parse_range("x-range", get("x-range"));
    if (o.count("y-range")) j.spec.y_range = parse_range("y-range", get("y-range"));
  } else {
    if (!o.count("columns")) throw InputError("--plot " + j.plot_name + " needs --columns A,B,... (two or more)");
    j.spec.columns = split(get("columns"), ',');
    for (auto& c : j.spec.columns)
      if (c.empty()) throw InputError("--columns '" + get("columns") + "' has an empty column name");
    if (j.spec.columns.size() < 2) throw InputError("--plot " + j.plot_name + " needs at least two --columns");
    if (o.count("x-range") || o.count("y-range"))
      throw InputError("--x-range and --y-range apply to --plot scatter only");
  }
  j.shade.how = parse_how(get("how", "eq_hist"));
  j.shade.cmap = get("cmap", "fire");
  colormap(j.shade.cmap);   // throws on an unknown name
  j.shade.background = parse_color(get("background", "transparent"));
  j.color_by = get("color-by");
  j.out = get("out");
  j.aggregate = get("aggregate");
  const bool seq = o.count("amort") || o.count("frames") || o.count("camera-path") || o.count("frame-out") || o.count("log");
  if (j.out.empty() && j.aggregate.empty() && !seq)
    throw InputError("render needs --out FILE (.png, .tif, .exr) and/or --aggregate FILE.npy");
  if (!j.out.empty()) check_output_path("out", j.out, {".png", ".tif", ".tiff", ".exr"});
  if (!j.aggregate.empty()) check_output_path("aggregate", j.aggregate, {".npy"});
  j.owner_name = get("owner", "auto");
  if (j.owner_name == "auto") j.raster.owner = Owner::Auto;
  else if (j.owner_name == "private") j.raster.owner = Owner::Private;
  else if (j.owner_name == "atomic") j.raster.owner = Owner::Atomic;
  else throw InputError("--owner '" + j.owner_name + "': use auto, private or atomic");
  if (o.count("workers")) j.raster.workers = parse_int("workers", get("workers"), 1, 4096);
  if (o.count("local-size")) j.raster.local_size = parse_int("local-size", get("local-size"), 1, 1024);
  if (o.count("max-buffer")) {
    j.limits.max_buffer = parse_bytes("--max-buffer", get("max-buffer"));
    if (j.limits.max_buffer == 0) throw InputError("--max-buffer 0: give at least one row's bytes");
  }
  if (o.count("max-resident")) j.limits.max_resident = parse_bytes("--max-resident", get("max-resident"));
  if (o.count("chunk-rows")) j.raster.chunk_rows = parse_int("chunk-rows", get("chunk-rows"), 1, 1 << 30);
  j.quiet = o.count("quiet") > 0;
  j.timings = o.count("timings") > 0;
  if (o.count("amort") && get("amort") == "auto") j.auto_level = true;
  else if (o.count("amort")) j.level = parse_int("amort", get("amort"), 1, 64);
  if (o.count("mode")) j.mode = parse_mode(get("mode"));
  for (const char* opt : {"target-fps", "controller", "min-level", "max-level"})
    if (o.count(opt) && !j.auto_level) throw InputError(std::string("--") + opt + " needs --amort auto");
  if (j.auto_level) {
    if (!o.count("target-fps")) throw InputError("--amort auto needs --target-fps F (frames per second)");
    const double fps = parse_number("target-fps", get("target-fps"));
    if (!(fps > 0.0) || fps > 1e6) throw InputError("--target-fps " + get("target-fps") + " must be above 0 (and at most 1e6)");
    j.control.target_ms = 1000.0 / fps;
    j.control.mode = j.mode;
    if (o.count("min-level")) j.control.min_level = parse_int("min-level", get("min-level"), 1, 64);
    if (o.count("max-level")) j.control.max_level = parse_int("max-level", get("max-level"), 1, 64);
    if (j.control.min_level > j.control.max_level)
      throw InputError("--min-level " + std::to_string(j.control.min_level) + " is above --max-level " +
                       std::to_string(j.control.max_level));
    j.control.start_level = j.control.min_level;
    j.controller = get("controller", "model");
    make_controller(j.controller, j.control);   // throws on an unknown name
  }
  if (o.count("frames")) j.frames = parse_int("frames", get("frames"), 1, (int)kMaxFrames);
  j.frame_out = get("frame-out");
  if (!j.frame_out.empty()) {
    check_frame_pattern(j.frame_out);
    check_output_path("frame-out", frame_path(j.frame_out, 0), {".png", ".tif", ".tiff", ".exr"});
  }
  j.camera_path = get("camera-path");
  if (o.count("frames") && !o.count("amort") && j.camera_path.empty())
    j.warnings.push_back("--frames " + get("frames") +
                         " without --amort or --camera-path renders the same native frame each time; add --amort A "
                         "to amortize");
  j.log = get("log");
  if (!j.log.empty()) check_output_path("log", j.log, {".csv"});
  std::string anchor = get("phase-anchor", "world");
  if (anchor == "world") j.anchor = PhaseAnchor::World;
  else if (anchor == "screen") j.anchor = PhaseAnchor::Screen;
  else throw InputError("--phase-anchor '" + anchor + "': use world or screen");
  if (j.sequence() && !j.color_by.empty())
    throw InputError("--color-by cannot be combined with amortized sequences (--amort, --frames) yet");
  if (j.sequence() && j.out.empty() && j.aggregate.empty() && j.frame_out.empty() && j.log.empty())
    throw InputError("an amortized sequence needs --out, --aggregate, --frame-out or --log");
  return j;
}

struct StageTimer {
  bool enabled;
  std::ostream& err;
  std::chrono::steady_clock::time_point t = std::chrono::steady_clock::now();
  void mark(const char* stage) {
    auto now = std::chrono::steady_clock::now();
    if (enabled)
      err << "amortile: " << stage << " " << std::chrono::duration<double, std::milli>(now - t).count() << " ms\n";
    t = now;
  }
};

// An amortized (or native, level 1) sequence of frames through the Amortizer.
void run_sequence(const RenderJob& j, const SceneBuilder& scenes, const DeviceTable& dt, RasterPass& pass,
                  Runtime& rt, Progress& progress, std::ostream& err) {
  (void)err;
  const int W = j.spec.width, H = j.spec.height;
  int level = j.level > 0 ? j.level : 1;
  std::unique_ptr<LevelController> controller;
  if (j.auto_level) {
    controller = make_controller(j.controller, j.control);
    level = controller->level();
  }
  std::vector<Camera> cameras;
  if (!j.camera_path.empty()) cameras = camera_frames(load_camera_path(j.camera_path, W, H));
  long frames = j.frames;
  if (frames == 0 && j.auto_level && cameras.empty()) frames = 100;
  if (frames == 0) frames = cameras.empty() ? (j.mode == Mode::Isotropic ? (long)level * level : level) : (long)cameras.size();
  while ((long)cameras.size() < frames) cameras.push_back(cameras.empty() ? Camera{} : cameras.back());
  for (long f = 0; f < frames; ++f) scenes.build(cameras[f]);   // a camera that goes too far fails now
  Amortizer amortizer(rt, pass, dt, scenes, j.anchor);
  std::ostringstream log;
  log << "frame,level,mode,phase_x,phase_y,render_ms,reconstruct_ms,total_ms,controller_ms,next_level\n";
  std::vector<std::uint64_t> acc;
  for (long f = 0; f < frames; ++f) {
    FrameInfo info = amortizer.render(cameras[f], level, j.mode);
    // The controller is fed the whole frame (raster + reconstruction) and picks the next level.
    if (controller) level = controller->feed(info.total_ms);
    log << info.frame << "," << info.level << "," << mode_name(info.mode) << "," << info.phase_x << ","
        << info.phase_y << "," << info.render_ms << "," << info.reconstruct_ms << "," << info.total_ms << ","
        << std::setprecision(17) << info.total_ms << std::setprecision(6) << "," << level << "\n";   // exact: replayable
    const bool last = f + 1 == frames;
    if (!j.frame_out.empty() || last) acc = amortizer.accumulation();
    if (!j.frame_out.empty())
      write_image(frame_path(j.frame_out, f), shade(to_coverage(acc), W, H, j.shade));
    progress.show("frame " + std::to_string(f + 1) + "/" + std::to_string(frames));
  }
  std::vector<float> total = to_coverage(acc);
  if (!j.out.empty()) write_image(j.out, shade(total, W, H, j.shade));
  if (!j.aggregate.empty()) write_npy_f32(j.aggregate, total.data(), H, W);
  if (!j.log.empty()) write_file_atomic(j.log, log.str());
}

// A job checked against its table: loaded (cached in the session), the layout built once, the
// colour column found. Every job of a batch is prepared before the first one runs.
struct PreparedJob {
  std::string key;
  std::shared_ptr<Table> table;
  std::unique_ptr<SceneBuilder> scenes;
  int cat_column = -1;
  std::size_t ncat = 0;
};

PreparedJob prepare_render(const RenderJob& j, Session& session, Progress& progress, std::ostream& err) {
  PreparedJob p;
  p.key = j.data + (j.load.bad_rows == BadRows::Skip ? "#skip" : "#error");
  for (const std::string& v : j.load.na_values) p.key += "#na=" + v;
  std::shared_ptr<Table>& table = session.tables[p.key];
  if (!table) {
    progress.show("loading " + j.data + " ...");
    table = std::make_shared<Table>(load_table(j.data, j.load));
    progress.done();
    if (table->skipped_rows && !j.quiet)
      err << "amortile: skipped " << table->skipped_rows << " malformed rows of " << j.data << "\n";
    for (const std::string& w : table->warnings) err << "amortile: warning: " << w << "\n";
  }
  p.table = table;
  p.scenes = std::make_unique<SceneBuilder>(*table, j.spec);
  for (const std::string& w : j.warnings) err << "amortile: warning: " << w << "\n";
  for (const std::string& w : p.scenes->warnings()) err << "amortile: warning: " << w << "\n";
  if (!j.color_by.empty()) {
    p.cat_column = (int)table->column_index(j.color_by);
    const Column& c = table->columns[p.cat_column];
    if (!c.categorical())
      throw InputError("--color-by '" + j.color_by + "' is a numeric column; colour by a string (categorical) column");
    p.ncat = c.categories.size();
    if (p.ncat > 64)
      throw InputError("--color-by '" + j.color_by + "' has " + std::to_string(p.ncat) +
                       " categories; at most 64 can be told apart by colour");
  }
  return p;
}

void run_render(const RenderJob& j, Session& session, std::ostream& err, PreparedJob* prepared = nullptr) {
  Progress progress{!j.quiet && isatty(fileno(stderr)) != 0, err, {}};
  StageTimer timer{j.timings, err};
  PreparedJob own;
  if (!prepared) {
    own = prepare_render(j, session, progress, err);
    prepared = &own;
  }
  timer.mark("load");
  const std::string& key = prepared->key;
  const Table* table = prepared->table.get();
  const SceneBuilder& scenes = *prepared->scenes;
  const Scene scene = scenes.build({});
  const int cat_column = prepared->cat_column;
  const std::size_t ncat = prepared->ncat;
  timer.mark("layout");
  Runtime& rt = session.rt();
  timer.mark("device");
  const std::string dkey = key + "#" + std::to_string(j.limits.max_buffer) + "#" + std::to_string(j.limits.max_resident);
  std::shared_ptr<DeviceTable> dt = session.device_tables[dkey];
  if (!dt) {
    progress.show("uploading " + j.data + " ...");
    // The Session keeps `table` alive as long as `dt` (a streamed table reads it every frame).
    dt = std::make_shared<DeviceTable>(upload_table(rt, *table, j.limits));
    session.device_tables[dkey] = dt;
  }
  std::string pass_key = j.owner_name + "/" + std::to_string(j.raster.workers) + "/" + std::to_string(j.raster.local_size) + "/" + std::to_string(j.raster.chunk_rows);
  auto& pass = session.passes[pass_key];
  timer.mark("upload");
  if (!pass) pass = std::make_unique<RasterPass>(rt, j.raster);
  timer.mark("kernels");
  if (j.sequence()) {
    run_sequence(j, scenes, *dt, *pass, rt, progress, err);
    timer.mark("sequence");
    progress.done();
    return;
  }
  const Lattice lat = native_lattice(j.spec.width, j.spec.height);
  const std::size_t n = (std::size_t)j.spec.width * j.spec.height;
  std::vector<float> total(n, 0.0f);
  RgbaImage image;
  if (cat_column < 0) {
    auto acc = pass->render(*dt, scene, lat, -1, 0.0f,
                            [&](double f) { progress.show("rendering " + std::to_string(int(f * 100)) + "%"); });
    total = to_coverage(acc);
    if (!j.out.empty()) image = shade(total, j.spec.width, j.spec.height, j.shade);
  } else {
    std::vector<std::vector<float>> per(ncat);
    std::vector<std::uint64_t> sum(n, 0);
    for (std::size_t k = 0; k < ncat; ++k) {
      auto acc = pass->render(*dt, scene, lat, cat_column, (float)k, [&](double f) {
        progress.show("rendering category " + std::to_string(k + 1) + "/" + std::to_string(ncat) + " " +
                      std::to_string(int(f * 100)) + "%");
      });
      for (std::size_t i = 0; i < n; ++i) sum[i] += acc[i];
      per[k] = to_coverage(acc);
    }
    total = to_coverage(sum);
    if (!j.out.empty())
      image = shade_categorical(per, j.spec.width, j.spec.height, category_colors(ncat), j.shade);
  }
  timer.mark("render+shade");
  progress.show("writing ...");
  if (!j.out.empty()) write_image(j.out, image);
  if (!j.aggregate.empty()) write_npy_f32(j.aggregate, total.data(), j.spec.height, j.spec.width);
  timer.mark("write");
  progress.done();
}

int run_devices(std::ostream& out) {
  for (auto& d : list_devices())
    out << d.index << ": " << d.label() << " (" << d.type << ", " << d.version << ")\n";
  return kExitOk;
}

std::string json_value_to_option(const std::string& key, const nlohmann::json& v, std::size_t job) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "" : "\x01" "false";
  if (v.is_number_integer()) return std::to_string(v.get<long long>());
  if (v.is_number()) {
    std::ostringstream o;
    o.precision(17);
    o << v.get<double>();
    return o.str();
  }
  if (v.is_array()) {
    std::string s;
    for (auto& e : v) {
      if (!e.is_string() && !e.is_number())
        throw InputError("batch job " + std::to_string(job) + ": \"" + key + "\" must list strings or numbers");
      s += (s.empty() ? "" : ",") + (e.is_string() ? e.get<std::string>() : json_value_to_option(key, e, job));
    }
    return s;
  }
  throw InputError("batch job " + std::to_string(job) + ": \"" + key + "\" has a value of the wrong type");
}

int run_batch(const std::string& path, const OptionMap& global, std::ostream& err) {
  std::ifstream f(path);
  if (!f) throw InputError("cannot open batch file '" + path + "'");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception& e) {
    throw InputError("batch file '" + path + "' is not valid JSON: " + e.what());
  }
  if (doc.is_object() && doc.contains("jobs")) doc = doc["jobs"];
  if (!doc.is_array()) throw InputError("batch file '" + path + "' must hold a list of jobs (or {\"jobs\": [...]})");
  const auto base = std::filesystem::path(path).parent_path();
  std::vector<RenderJob> jobs;
  std::set<std::string> known;
  for (auto& s : render_options()) known.insert(s.name);
  for (std::size_t i = 0; i < doc.size(); ++i) {
    const auto& job = doc[i];
    if (!job.is_object()) throw InputError("batch job " + std::to_string(i) + " in '" + path + "' is not an object");
    OptionMap o;
    for (auto it = job.begin(); it != job.end(); ++it) {
      if (!known.count(it.key()) || it.key() == "device")
        throw InputError("batch job " + std::to_string(i) + " in '" + path + "': unknown option \"" + it.key() +
                         "\"" + (it.key() == "device" ? " (give --device to `amortile batch`)" : "") +
                         "; the options are those of `amortile render --help`");
      std::string v = json_value_to_option(it.key(), it.value(), i);
      if (v == "\x01" "false") continue;
      if ((it.key() == "data" || it.key() == "out" || it.key() == "aggregate") && !v.empty() &&
          std::filesystem::path(v).is_relative())
        v = (base / v).string();
      o[it.key()] = v;
    }
    if (global.count("quiet")) o["quiet"] = "";
    try {
      jobs.push_back(validate_render(o));
    } catch (const InputError& e) {
      throw InputError("batch job " + std::to_string(i) + " in '" + path + "': " + e.what());
    }
  }
  Session session;
  if (global.count("device")) session.device_selector = global.at("device");
  // Every job against its table (columns, ranges, sizes, colours) before the first one runs.
  std::vector<PreparedJob> prepared;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    try {
      Progress progress{!jobs[i].quiet && isatty(fileno(stderr)) != 0, err, {}};
      prepared.push_back(prepare_render(jobs[i], session, progress, err));
    } catch (const InputError& e) {
      throw InputError("batch job " + std::to_string(i) + " in '" + path + "': " + e.what());
    }
  }
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    try {
      run_render(jobs[i], session, err, &prepared[i]);
    } catch (const InputError& e) {
      throw InputError("batch job " + std::to_string(i) + " in '" + path + "': " + e.what());
    } catch (const DeviceError& e) {
      throw DeviceError("batch job " + std::to_string(i) + " in '" + path + "': " + e.what());
    }
  }
  if (!global.count("quiet") && isatty(fileno(stderr)))
    err << "amortile: " << jobs.size() << " jobs done\n";
  return kExitOk;
}

}  // namespace

OptionMap parse_options(const std::string& command, const std::vector<std::string>& args) {
  std::map<std::string, const OptionSpec*> specs;
  static const OptionSpec batch_specs[] = {{"device", "INDEX|NAME", ""}, {"quiet", nullptr, ""}};
  static const OptionSpec compare_specs[] = {{"diff", "FILE.png", ""}, {"background", "COLOR", ""}};
  if (command == "batch") {
    for (auto& s : batch_specs) specs[s.name] = &s;
  } else if (command == "compare") {
    for (auto& s : compare_specs) specs[s.name] = &s;
  } else {
    for (auto& s : render_options()) specs[s.name] = &s;
  }
  OptionMap out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0)
      throw InputError(command + ": unexpected argument '" + a + "'; options start with --, see `amortile " +
                       command + " --help`");
    std::string name = a.substr(2), value;
    bool has_value = false;
    if (auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    auto it = specs.find(name);
    if (it == specs.end())
      throw InputError(command + ": unknown option '--" + name + "'; see `amortile " + command + " --help`");
    if (it->second->value) {
      if (!has_value) {
        if (i + 1 >= args.size()) throw InputError("--" + name + " needs a value: " + it->second->value);
        value = args[++i];
      }
    } else if (has_value) {
      throw InputError("--" + name + " takes no value");
    }
    if (out.count(name)) throw InputError("--" + name + " is given twice");
    out[name] = value;
  }
  return out;
}

int run_compare(const std::vector<std::string>& rest, std::ostream& out) {
  std::vector<std::string> files;
  std::size_t i = 0;
  for (; i < rest.size() && rest[i].rfind("--", 0) != 0; ++i) files.push_back(rest[i]);
  if (files.size() != 2) throw InputError("compare needs two images: amortile compare REFERENCE.png TEST.png (see --help)");
  OptionMap o = parse_options("compare", std::vector<std::string>(rest.begin() + (long)i, rest.end()));
  const std::string diff = o.count("diff") ? o["diff"] : "";
  if (!diff.empty()) check_output_path("diff", diff, {".png", ".tif", ".tiff", ".exr"});
  std::uint8_t background[3] = {255, 255, 255};
  if (o.count("background")) {
    auto c = parse_color(o["background"]);
    if (c.a != 255) throw InputError("--background '" + o["background"] + "': give an opaque colour to composite over");
    background[0] = c.r;
    background[1] = c.g;
    background[2] = c.b;
  }
  const RgbaImage a = read_image(files[0]), b = read_image(files[1]);
  ImageComparison r;
  try {
    r = compare_images(a, b, background);
  } catch (const InputError& e) {
    throw InputError(files[0] + " vs " + files[1] + ": " + e.what());
  }
  if (!diff.empty()) write_image(diff, delta_e_classes(r.delta_e76, r.width, r.height));
  out << std::setprecision(10) << "ssim=" << r.ssim << "\ndelta_e76_mean=" << r.delta_e76_mean
      << "\ndelta_e00_mean=" << r.delta_e00_mean << "\nshare_de76_ge2=" << r.share_de76_ge2
      << "\nshare_de76_ge4=" << r.share_de76_ge4 << "\n";
  return kExitOk;
}

int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
      out << kTopHelp;
      return args.empty() ? kExitBadInput : kExitOk;
    }
    const std::string command = args[0];
    std::vector<std::string> rest(args.begin() + 1, args.end());
    bool help = std::find(rest.begin(), rest.end(), "--help") != rest.end() ||
                std::find(rest.begin(), rest.end(), "-h") != rest.end();
    if (command == "render") {
      if (help) { out << render_help(); return kExitOk; }
      RenderJob job = validate_render(parse_options("render", rest));
      Session session;
      auto o = parse_options("render", rest);
      if (o.count("device")) session.device_selector = o["device"];
      run_render(job, session, err);
      return kExitOk;
    }
    if (command == "batch") {
      if (help) { out << kBatchHelp; return kExitOk; }
      if (rest.empty() || rest[0].rfind("--", 0) == 0)
        throw InputError("batch needs a jobs file: amortile batch JOBS.json (see --help)");
      std::string path = rest[0];
      OptionMap global = parse_options("batch", std::vector<std::string>(rest.begin() + 1, rest.end()));
      return run_batch(path, global, err);
    }
    if (command == "compare") {
      if (help) { out << kCompareHelp; return kExitOk; }
      return run_compare(rest, out);
    }
    if (command == "devices") {
      if (help) { out << kDevicesHelp; return kExitOk; }
      if (!rest.empty()) throw InputError("devices takes no arguments");
      return run_devices(out);
    }
    throw InputError("unknown command '" + command + "'; use render, batch, compare or devices (see amortile --help)");
  } catch (const InputError& e) {
    err << "amortile: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const DeviceError& e) {
    err << "amortile: device error: " << e.what() << "\n";
    return kExitDevice;
  } catch (const cl::Error& e) {
    err << "amortile: device error: " << e.what() << " failed with " << cl_error_name(e.err()) << "\n";
    return kExitDevice;
  } catch (const std::bad_alloc&) {
    err << "amortile: error: out of host memory; use a smaller --size or a smaller table\n";
    return kExitDevice;
  } catch (const std::exception& e) {
    err << "amortile: error: " << e.what() << "\n";
    return kExitDevice;
  }
}

}  // namespace amortile
