#include "frontends/cli.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "amort/metrics.h"
#include "api/session.h"
#include "frontends/serve.h"
#include "host/cl_runtime.h"
#include "host/error.h"
#include "host/image_io.h"
#include "host/parse.h"

namespace amortile {

namespace {

const char* kTopHelp =
    "amortile: headless OpenCL density rendering of large tables.\n"
    "\n"
    "usage: amortile COMMAND [OPTIONS]\n"
    "  render   draw one image of a table (scatter, splom or pcp)\n"
    "  batch    run many renders from a JSON file in one process\n"
    "  compare  image quality of one image against another: SSIM, CIELAB Delta E\n"
    "  serve    explore a table in a browser: pan, zoom, converging while the mouse rests\n"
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
  o << options_help(render_options());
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
    "Under mpirun, {\"split\": \"rows\", \"jobs\": [...]} (the default) splits every job's table between\n"
    "the ranks, rank 0 writing each job's outputs; \"split\": \"jobs\" gives each rank whole jobs (job i\n"
    "to rank i mod N).\n"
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

}  // namespace

BatchFile read_batch(const std::string& path, const OptionMap& global) {
  BatchFile batch;
  std::ifstream f(path);
  if (!f) throw InputError("cannot open batch file '" + path + "'");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception& e) {
    throw InputError("batch file '" + path + "' is not valid JSON: " + e.what());
  }
  if (doc.is_object() && doc.contains("split")) {
    if (!doc["split"].is_string() || (doc["split"] != "rows" && doc["split"] != "jobs"))
      throw InputError("batch file '" + path + "': \"split\" must be \"rows\" or \"jobs\" (how mpirun's ranks share the work)");
    batch.split = doc["split"].get<std::string>();
  }
  if (doc.is_object() && doc.contains("jobs")) doc = doc["jobs"];
  if (!doc.is_array()) throw InputError("batch file '" + path + "' must hold a list of jobs (or {\"jobs\": [...]})");
  const auto base = std::filesystem::path(path).parent_path();
  std::vector<RenderJob> jobs;
  std::set<std::string> known;
  std::vector<std::string> job_keys;   // what a job may name (not "device")
  for (auto& s : render_options()) {
    known.insert(s.name);
    if (std::string(s.name) != "device") job_keys.push_back(s.name);
  }
  for (std::size_t i = 0; i < doc.size(); ++i) {
    const auto& job = doc[i];
    if (!job.is_object()) throw InputError("batch job " + std::to_string(i) + " in '" + path + "' is not an object");
    OptionMap o;
    for (auto it = job.begin(); it != job.end(); ++it) {
      if (!known.count(it.key()) || it.key() == "device")
        throw InputError("batch job " + std::to_string(i) + " in '" + path + "': unknown option \"" + it.key() +
                         "\"" +
                         (it.key() == "device" ? " (give --device to `amortile batch`)" : did_you_mean(it.key(), job_keys)) +
                         "; the options are those of `amortile render --help`");
      std::string v = json_value_to_option(it.key(), it.value(), i);
      if (v == "\x01" "false") continue;
      const bool file = it.key() == "data" || it.key() == "out" || it.key() == "aggregate" || it.key() == "summary";
      if (file && !v.empty() && std::filesystem::path(v).is_relative())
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
  batch.jobs = std::move(jobs);
  return batch;
}

namespace {

int run_batch(const std::string& path, const OptionMap& global, std::ostream& err) {
  std::vector<RenderJob> jobs = read_batch(path, global).jobs;
  Session session;
  if (global.count("device")) session.device_selector = global.at("device");
  // Every job against its table (columns, ranges, sizes, colours) before the first one runs.
  std::vector<PreparedJob> prepared;
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    try {
      ProgressLine progress{!jobs[i].quiet && isatty(fileno(stderr)) != 0, err, {}};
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
  static const std::vector<OptionSpec> batch_specs = {{"device", "INDEX|NAME", ""}, {"quiet", nullptr, ""}};
  static const std::vector<OptionSpec> compare_specs = {{"diff", "FILE.png", ""}, {"background", "COLOR", ""}};
  if (command == "batch") return parse_option_list(command, args, batch_specs);
  if (command == "compare") return parse_option_list(command, args, compare_specs);
  return parse_option_list(command, args, render_options());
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
    if (command == "serve") {
      if (help) { out << serve_help(); return kExitOk; }
      return run_serve(rest, out, err);
    }
    if (command == "devices") {
      if (help) { out << kDevicesHelp; return kExitOk; }
      if (!rest.empty()) throw InputError("devices takes no arguments");
      return run_devices(out);
    }
    throw InputError("unknown command '" + command + "'" +
                     did_you_mean(command, {"render", "batch", "compare", "serve", "devices"}) +
                     "; use render, batch, compare, serve or devices (see amortile --help)");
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
