#include "api/options.h"

#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "amort/camera_path.h"
#include "host/error.h"
#include "host/image_io.h"
#include "host/parse.h"

namespace amortile {

const std::vector<OptionSpec>& render_options() {
  static const std::vector<OptionSpec> specs = {
      {"data", "PATH", "table to draw: .csv, .csv.gz or .npy, or a quoted pattern ('parts/*.csv') of files with the same columns, read as one table (required)"},
      {"plot", "scatter|splom|pcp", "layout (default scatter)"},
      {"x", "COL", "scatter: column on the x axis"},
      {"y", "COL", "scatter: column on the y axis"},
      {"columns", "A,B,...", "splom / pcp: the columns, in order"},
      {"x-range", "MIN,MAX", "scatter: x range (default: the data's min..max; both ends inclusive; numbers or ISO dates)"},
      {"y-range", "MIN,MAX", "scatter: y range (default: the data's min..max); pcp: one range for every axis (default: each column's own)"},
      {"ranges", "MIN,MAX;MIN,MAX;...", "splom / pcp: each column's range, in --columns order (default: each column's data)"},
      {"size", "WxH", "image size in pixels (default 800x600)"},
      {"margin", "PX", "blank border around each plot area (default 0 for scatter, 8 for splom and pcp)"},
      {"point-size", "PX", "point diameter in pixels; 1 bins each point into its pixel (default 1)"},
      {"line-width", "PX", "pcp line width; 0 = aliased 1-pixel lines (default 0)"},
      {"how", "linear|log|cbrt|eq_hist", "transfer function (default eq_hist)"},
      {"cmap", "NAME", "colormap: viridis, inferno, magma, plasma, fire, greys (default fire)"},
      {"color-by", "COL", "colour by a categorical (string) column: counts per category, colours mixed"},
      {"background", "COLOR|transparent", "#rrggbb, #rrggbbaa, a colour name or transparent (default)"},
      {"out", "FILE", "image to write: .png, .tif/.tiff or .exr"},
      {"axes", nullptr, "draw axes around the plot: frame, ticks, labels, column names, colour bar or legend (the plot's pixels stay as they are)"},
      {"aggregate", "FILE.npy", "write the native accumulation: float32 (H, W), row 0 = top, 1.0 = one point"},
      {"summary", "FILE.json", "write what was drawn (rows drawn and dropped, ranges, size, level, colours) as JSON"},
      {"bad-rows", "error|skip", "malformed CSV rows: stop with an error (default) or skip and count them"},
      {"na-values", "A,B,...", "CSV texts read as missing values, besides pandas' defaults (NA, NaN, null, N/A, ...)"},
      {"delimiter", "CHAR|tab", "CSV field delimiter: one character such as ';' or '|', or tab (default ',')"},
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
      {"reconstruct", "robust|paper", "reconstruction rule: robust (default: zoom, scene changes) or the paper's"},
      {"quiet", nullptr, "no progress on stderr"},
      {"timings", nullptr, "print the time of each stage (load, device, render, shade, write) on stderr"},
  };
  return specs;
}

OptionMap parse_option_list(const std::string& command, const std::vector<std::string>& args,
                            const std::vector<OptionSpec>& list) {
  std::map<std::string, const OptionSpec*> specs;
  std::vector<std::string> names;
  for (auto& s : list) {
    specs[s.name] = &s;
    names.push_back(s.name);
  }
  OptionMap out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0) {
      // "-out": a dash short of an option.
      const std::string hint =
          a.size() > 1 && a[0] == '-' ? did_you_mean(a.substr(1, a.find('=') - 1), names, "--") : "";
      // `--data parts/*.csv` unquoted: the shell gave the files as arguments.
      std::size_t last = i;
      while (last > 0 && args[last - 1].rfind("--", 0) != 0) --last;
      if (hint.empty() && last > 0 && (args[last - 1] == "--data" || args[last - 1].rfind("--data=", 0) == 0))
        throw InputError(command + ": unexpected argument '" + a + "' after --data " + args[last - 1 + (args[last - 1] == "--data")] +
                         "; a --data pattern goes in quotes (--data 'parts/*.csv'), so that the shell does not "
                         "expand it into several arguments");
      throw InputError(command + ": unexpected argument '" + a + "'" + hint + "; options start with --, see `amortile " +
                       command + " --help`");
    }
    std::string name = a.substr(2), value;
    bool has_value = false;
    if (auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    auto it = specs.find(name);
    if (it == specs.end())
      throw InputError(command + ": unknown option '--" + name + "'" + did_you_mean(name, names, "--") +
                       "; see `amortile " + command + " --help`");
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

std::string options_help(const std::vector<OptionSpec>& specs) {
  std::ostringstream o;
  for (auto& s : specs) {
    std::string left = std::string("  --") + s.name + (s.value ? std::string(" ") + s.value : "");
    o << left << std::string(left.size() < 34 ? 34 - left.size() : 1, ' ') << s.help << "\n";
  }
  return o.str();
}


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
static double parse_bound(const std::string& opt, const std::string& text) {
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

static bool ends_with_nocase(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (std::size_t i = 0; i < suffix.size(); ++i)
    if (std::tolower((unsigned char)s[s.size() - suffix.size() + i]) != std::tolower((unsigned char)suffix[i]))
      return false;
  return true;
}

char parse_delimiter(const std::string& text) {
  if (text == "tab" || text == "\\t" || text == "\t") return '\t';
  const unsigned char c = text.size() == 1 ? (unsigned char)text[0] : 0;
  if (text.size() != 1 || c < 0x20 || c > 0x7e)
    throw InputError("--delimiter '" + text + "' is not one character; give one such as ';' or '|', or tab");
  if (c == '"') throw InputError("--delimiter '\"': the quote encloses fields; give another character");
  return (char)c;
}

static constexpr long long kMaxPixels = 1ll << 28;   // 16384 x 16384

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

static std::string extension_of(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = (char)std::tolower((unsigned char)c);
  return e;
}

void check_output_path(const std::string& opt, const std::string& path, const std::set<std::string>& exts,
                       bool create_folder) {
  std::string e = extension_of(path);
  if (!exts.count(e)) {
    std::string list;
    for (auto& x : exts) list += (list.empty() ? "" : ", ") + x;
    throw InputError("--" + opt + " '" + path + "': unknown extension '" + e + "'; use " + list);
  }
  auto dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (create_folder && !std::filesystem::is_directory(dir, ec)) {
    // Made before the first write (make_output_folder): its nearest existing ancestor must take it.
    std::filesystem::path up = dir;
    while (!up.empty() && !std::filesystem::exists(up, ec)) up = up.parent_path();
    if (up.empty()) up = ".";
    if (!std::filesystem::is_directory(up, ec))
      throw InputError("--" + opt + " '" + path + "': '" + up.string() + "' is not a folder");
    if (::access(up.c_str(), W_OK | X_OK) != 0)
      throw InputError("--" + opt + " '" + path + "': cannot create folder '" + dir.string() + "' in '" + up.string() +
                       "': " + std::strerror(errno));
    return;
  }
  if (!std::filesystem::is_directory(dir, ec))
    throw InputError("--" + opt + " '" + path + "': folder '" + dir.string() + "' does not exist; create it first");
  try {
    check_writable(path);
  } catch (const InputError& e) {
    throw InputError("--" + opt + ": " + e.what());
  }
}

void make_output_folder(const std::string& opt, const std::string& path) {
  const auto dir = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (dir.empty() || std::filesystem::is_directory(dir, ec)) return;
  if (!std::filesystem::create_directories(dir, ec) && ec)
    throw InputError("--" + opt + " '" + path + "': cannot create folder '" + dir.string() + "': " + ec.message());
}

std::string frame_path(const std::string& pattern, long frame) {
  char buf[4096];
  std::snprintf(buf, sizeof buf, pattern.c_str(), (int)frame);
  return buf;
}

static void check_frame_pattern(const std::string& pattern) {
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
RenderJob validate_render(const OptionMap& o, bool needs_output) {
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
  if (o.count("delimiter")) {
    j.load.delimiter = parse_delimiter(get("delimiter"));
    if (ends_with_nocase(j.data, ".npy") || ends_with_nocase(j.data, ".npy.gz"))
      throw InputError("--delimiter applies to CSV files; '" + j.data + "' is an NPY file");
  }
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
    if (o.count("ranges")) throw InputError("--ranges applies to --plot splom and pcp; scatter takes --x-range and --y-range");
  } else {
    if (!o.count("columns")) throw InputError("--plot " + j.plot_name + " needs --columns A,B,... (two or more)");
    j.spec.columns = split(get("columns"), ',');
    for (auto& c : j.spec.columns)
      if (c.empty()) throw InputError("--columns '" + get("columns") + "' has an empty column name");
    if (j.spec.columns.size() < 2) throw InputError("--plot " + j.plot_name + " needs at least two --columns");
    if (o.count("x-range") || (o.count("y-range") && j.spec.kind != PlotKind::Pcp))
      throw InputError(std::string("--x-range and --y-range apply to --plot scatter only") +
                       (j.spec.kind == PlotKind::Pcp ? " (pcp takes --y-range: one range for every axis)" : ""));
    if (o.count("y-range")) j.spec.y_range = parse_range("y-range", get("y-range"));
    if (o.count("ranges")) {
      if (o.count("y-range")) throw InputError("give --ranges or --y-range, not both");
      for (const std::string& r : split(get("ranges"), ';')) j.spec.column_ranges.push_back(parse_range("ranges", r));
      if (j.spec.column_ranges.size() != j.spec.columns.size())
        throw InputError("--ranges gives " + std::to_string(j.spec.column_ranges.size()) + " ranges for " +
                         std::to_string(j.spec.columns.size()) + " --columns; give one MIN,MAX per column, separated by ';'");
    }
  }
  j.shade.how = parse_how(get("how", "eq_hist"));
  j.shade.cmap = get("cmap", "fire");
  colormap(j.shade.cmap);   // throws on an unknown name
  j.shade.background = parse_color(get("background", "transparent"));
  j.color_by = get("color-by");
  j.out = get("out");
  j.aggregate = get("aggregate");
  j.summary = get("summary");
  const bool seq = o.count("amort") || o.count("frames") || o.count("camera-path") || o.count("frame-out") || o.count("log");
  if (needs_output && j.out.empty() && j.aggregate.empty() && j.summary.empty() && !seq)
    throw InputError("render needs --out FILE (.png, .tif, .exr), --aggregate FILE.npy and/or --summary FILE.json");
  if (!j.out.empty()) check_output_path("out", j.out, {".png", ".tif", ".tiff", ".exr"});
  if (!j.aggregate.empty()) check_output_path("aggregate", j.aggregate, {".npy"});
  if (!j.summary.empty()) check_output_path("summary", j.summary, {".json"});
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
  j.axes = o.count("axes") > 0;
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
    check_output_path("frame-out", frame_path(j.frame_out, 0), {".png", ".tif", ".tiff", ".exr"}, true);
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
  j.rule = parse_rule(get("reconstruct", "robust"));
  for (const char* opt : {"reconstruct", "phase-anchor"})
    if (o.count(opt) && !j.sequence())
      j.warnings.push_back(std::string("--") + opt + " " + get(opt) +
                           " applies to amortized sequences only; add --amort A (this render is native)");
  if (needs_output && j.sequence() && j.out.empty() && j.aggregate.empty() && j.frame_out.empty() && j.log.empty() &&
      j.summary.empty())
    throw InputError("an amortized sequence needs --out, --aggregate, --frame-out, --log or --summary");
  if (needs_output && j.axes && j.out.empty() && j.frame_out.empty())
    j.warnings.push_back("--axes draws on images, and no image is written: give --out or --frame-out (--aggregate is the plot's accumulation, without axes)");
  return j;
}

}  // namespace amortile
