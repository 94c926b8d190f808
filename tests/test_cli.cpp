// The command-line program end to end: determinism across thread counts, work-group sizes and
// OpenCL implementations (separate processes), every bad input, batch, help.
#include <gtest/gtest.h>

#include "tests/test_files.h"
#include <sys/wait.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <cstring>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <unistd.h>

#include "amort/controller.h"
#include "host/cl_runtime.h"
#include "host/image_io.h"
#include "host/table.h"
#include "raster/layout.h"
#include "raster/shade.h"

namespace fs = std::filesystem;

namespace {

struct CliRun {
  int code;
  std::string out, err;
};

fs::path scratch() {
  static const fs::path dir = test_files::scratch_dir("amortile-cli-");
  return dir;
}

using test_files::slurp;

// Runs the amortile binary with `env` prepended (VAR=value ...), in the scratch folder.
CliRun run_cli_bin(const std::string& args, const std::string& env = "") {
  fs::path out = scratch() / "stdout.txt", err = scratch() / "stderr.txt";
  std::string cmd = "cd '" + scratch().string() + "' && env POCL_CACHE_DIR='" AMORTILE_BUILD_DIR "/pocl-cache' " + env +
                    " '" AMORTILE_BIN "' " + args + " > '" + out.string() + "' 2> '" + err.string() + "'";
  int status = std::system(cmd.c_str());
  CliRun r{WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), slurp(out), slurp(err)};
  return r;
}

const std::string kData = AMORTILE_SOURCE_DIR "/data/";
const std::string kPcp = "render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour,delay,distance --size 401x233 --quiet";

bool has_rusticl() {
  CliRun r = run_cli_bin("devices", "RUSTICL_ENABLE=llvmpipe");
  return r.code == 0 && r.out.find("rusticl") != std::string::npos;
}

}  // namespace

TEST(CliDeterminism, SameBitsAcrossThreadsWorkGroupsAndImplementations) {
  struct Variant { std::string name, env, args; };
  std::vector<Variant> variants = {
      {"pocl-1-thread", "POCL_MAX_PTHREAD_COUNT=1", "--device portable"},
      {"pocl-2-threads", "POCL_MAX_PTHREAD_COUNT=2", "--device portable"},
      {"pocl-wg2", "", "--device portable --workers 4 --local-size 2"},
      {"pocl-wg4-atomic", "", "--device portable --owner atomic"},
  };
  if (has_rusticl()) variants.push_back({"rusticl", "RUSTICL_ENABLE=llvmpipe", "--device rusticl"});
  else ADD_FAILURE() << "Rusticl (mesa-opencl-icd, RUSTICL_ENABLE=llvmpipe) is not available";
  // PCP aliased and anti-aliased; discs as 4x4 boxes (SPLOM, size 3), as rows of 8-wide vectors
  // (size 8) and on lattice frames (one pixel and 4x4 boxes, amortized).
  const std::string scatter = "render --data " + kData + "flights-100k.csv --plot scatter --x distance --y delay --size 401x233 --quiet";
  for (std::string extra : {"", " --line-width 1.5", " --plot splom --point-size 3", "scatter --point-size 8",
                            "scatter --point-size 3 --amort 4 --frames 5", "scatter --point-size 9 --amort 3 --frames 4"}) {
    std::string args = kPcp + extra;
    if (extra.find("splom") != std::string::npos)
      args = "render --data " + kData + "flights-100k.csv --plot splom --columns day,hour,delay --size 401x233 --quiet --point-size 3";
    if (extra.rfind("scatter", 0) == 0) args = scatter + extra.substr(7);
    std::string ref_npy, ref_png;
    for (auto& v : variants) {
      CliRun r = run_cli_bin(args + " " + v.args + " --out " + v.name + ".png --aggregate " + v.name + ".npy", v.env);
      ASSERT_EQ(r.code, 0) << v.name << ": " << r.err;
      std::string npy = slurp(scratch() / (v.name + ".npy")), png = slurp(scratch() / (v.name + ".png"));
      ASSERT_GT(npy.size(), 401u * 233u * 4u);
      if (ref_npy.empty()) { ref_npy = npy; ref_png = png; continue; }
      EXPECT_TRUE(npy == ref_npy) << v.name << " aggregate differs" << extra;
      EXPECT_TRUE(png == ref_png) << v.name << " PNG differs" << extra;
    }
  }
}

TEST(CliErrors, EveryBadInputNamesTheProblemExitsNonZeroAndWritesNothing) {
  fs::create_directories(scratch() / "bad");
  {
    std::ofstream(scratch() / "bad" / "malformed.csv") << "a,b\n1,2\n3\n4,5\n";
    std::ofstream(scratch() / "bad" / "no-colours.csv") << "x,y,c\n1,2,\n2,3,\n";
    std::ofstream(scratch() / "bad" / "jobs-bad.json") << "[{\"data\": \"x.csv\",]";
    std::ofstream(scratch() / "bad" / "jobs-overflow.json") << "[{\"data\": \"x.csv\", \"margin\": 1e400}]";
    std::ofstream(scratch() / "bad" / "path-notjson.json") << "[{frames: 3}]";
    std::ofstream(scratch() / "bad" / "path-zoom0.json") << "[{\"frames\": 3, \"zoom\": 0}]";
    std::ofstream(scratch() / "bad" / "path-nan.json") << "[{\"frames\": 3, \"pan_px\": [NaN, 0]}]";
    std::ofstream(scratch() / "bad" / "path-million.json") << "[{\"frames\": 1000000}]";
    std::ofstream(scratch() / "bad" / "path-far.json") << "[{\"frames\": 1000, \"zoom\": 1.5}]";
    std::ofstream(scratch() / "bad" / "path-huge.json") << "[{\"frames\": 3, \"zoom\": 1e999}]";
    std::ofstream(scratch() / "bad" / "path-typo.json") << "[{\"frames\": 3, \"zom\": 2}]";
    std::ofstream(scratch() / "bad" / "semicolon.csv") << "a;b\n1;2\n";
    std::ofstream(scratch() / "bad" / "tabs.csv") << "a\tb\n1\t2\n";
    std::ofstream(scratch() / "bad" / "jobs-key.json") << "[{\"data\": \"x.csv\", \"colour-by\": \"species\"}]";
    std::ofstream(scratch() / "bad" / "afile") << "not a folder";
  }
  const std::string iris = "--data " + kData + "iris.csv --plot scatter --x sepal_length --y sepal_width";
  struct Case { std::string args, env; int code; std::vector<std::string> says; };
  std::vector<Case> cases = {
      {"render --data nope.csv --plot scatter --x a --y b", "", 1, {"nope.csv", "cannot open"}},
      {"render --data " + kData + "iris.csv --plot scatter --x sepal_length --y nope", "", 1, {"unknown column 'nope'", "sepal_width"}},
      {"render --data bad/malformed.csv --plot scatter --x a --y b", "", 1, {"malformed.csv:3", "expected 2 fields"}},
      {"render " + iris + " --size 0x10", "", 1, {"--size"}},
      {"render " + iris + " --size -5x10", "", 1, {"--size"}},
      {"render " + iris + " --size abcx10", "", 1, {"--size", "abc"}},
      {"render " + iris + " --size 640", "", 1, {"--size", "WIDTHxHEIGHT"}},
      {"render " + iris + " --size 100000x100000", "", 1, {"--size", "pixels"}},
      {"render " + iris + " --how sqrt", "", 1, {"sqrt"}},
      {"render " + iris + " --max-buffer 0", "", 1, {"--max-buffer 0"}},
      {"render " + iris + " --max-buffer 12Q", "", 1, {"--max-buffer '12Q'", "byte count"}},
      {"render " + iris + " --max-buffer 99999999999G", "", 1, {"--max-buffer", "too large"}},
      {"render " + iris + " --max-buffer 19", "", 1, {"--max-buffer", "one row"}},
      {"render " + iris + " --max-resident -1", "", 1, {"--max-resident '-1'"}},
      {"render " + iris + " --cmap rainbowz", "", 1, {"rainbowz"}},
      {"render " + iris + " --background purplish", "", 1, {"purplish"}},
      {"render --data " + kData + "iris.csv --plot hexbin --columns a,b", "", 1, {"hexbin", "scatter, splom or pcp"}},
      {"render " + iris + " --frobnicate 3", "", 1, {"--frobnicate"}},
      {"render " + iris + " --point-size 0", "", 1, {"--point-size"}},
      {"render " + iris + " --line-width -1", "", 1, {"--line-width"}},
      {"render " + iris + " --color-by sepal_length", "", 1, {"numeric column"}},
      {"render --data bad/no-colours.csv --x x --y y --color-by c", "", 1, {"--color-by 'c' has no values"}},
      {"render " + iris + " --device 99", "", 1, {"--device '99'", "devices"}},
      {"render " + iris + " --x-range 5,1", "", 1, {"--x-range"}},
      {"render --data " + kData + "iris.csv --plot pcp --columns sepal_length", "", 1, {"at least two"}},
      {"render " + iris + " --out-of 3", "", 1, {"unknown option"}},
      {"render " + iris + " --out nodir/x.png", "", 1, {"nodir", "does not exist"}},
      {"render " + iris + " --out x.bmp", "", 1, {".bmp"}},
      {"render " + iris, "OCL_ICD_VENDORS=/nonexistent OCL_ICD_FILENAMES=", 2, {"no OpenCL platform", "pocl-opencl-icd"}},
      {"batch bad/jobs-bad.json", "", 1, {"jobs-bad.json", "not valid JSON"}},
      {"batch bad/jobs-overflow.json", "", 1, {"jobs-overflow.json", "not valid JSON", "1e400"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-notjson.json", "", 1, {"path-notjson.json", "not valid JSON"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-zoom0.json", "", 1, {"path-zoom0.json", "step 0", "zoom"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-nan.json", "", 1, {"path-nan.json", "not valid JSON"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-million.json", "", 1, {"path-million.json", "more than 100000 frames"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-far.json", "", 1, {"path-far.json", "zoomed in beyond"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-huge.json", "", 1, {"path-huge.json", "1e999"}},
      {"render " + iris + " --amort 2 --camera-path bad/nope.json", "", 1, {"nope.json", "cannot open"}},
      {"render " + iris + " --amort 0", "", 1, {"--amort 0", "1..64"}},
      {"render " + iris + " --amort -3", "", 1, {"--amort -3", "1..64"}},
      {"render " + iris + " --amort 100000000000", "", 1, {"--amort 100000000000", "1..64"}},
      {"render " + iris + " --amort fast", "", 1, {"--amort 'fast'"}},
      {"render " + iris + " --amort 2 --mode diagonal", "", 1, {"diagonal", "isotropic"}},
      {"render " + iris + " --amort 2 --frames 0", "", 1, {"--frames 0"}},
      {"render " + iris + " --amort 2 --frames 1000000", "", 1, {"--frames 1000000"}},
      {"render " + iris + " --amort 2 --phase-anchor moon", "", 1, {"--phase-anchor 'moon'"}},
      {"render " + iris + " --amort auto --target-fps 0", "", 1, {"--target-fps 0"}},
      {"render " + iris + " --amort auto --target-fps nan", "", 1, {"--target-fps 'nan'"}},
      {"render " + iris + " --out /proc/amortile-cannot/x.png", "", 1, {"/proc/amortile-cannot", "does not exist"}},
      {"render " + iris + " --out /proc/x.png", "", 1, {"--out: cannot write \"/proc/x.png\""}},
      {"render " + iris + " --aggregate /proc/x.npy --out out.png", "", 1, {"--aggregate: cannot write"}},
      {"render " + iris + " --amort 2 --log /proc/x.csv", "", 1, {"--log: cannot write"}},
      {"render " + iris + " --amort 2 --frame-out /proc/f%03d.png", "", 1, {"--frame-out: cannot write"}},
      {"batch nope.json", "", 1, {"nope.json"}},
      {"frobnicate", "", 1, {"unknown command"}},
      // Near misses get a suggestion; far ones do not (checked below).
      {"render " + iris + " --colour-by species", "", 1, {"unknown option '--colour-by' (did you mean '--color-by'?)"}},
      {"render " + iris + " --aggregat x.npy", "", 1, {"(did you mean '--aggregate'?)"}},
      {"render " + iris + " -out x.png", "", 1, {"unexpected argument '-out' (did you mean '--out'?)"}},
      // A --data pattern the shell expanded: the files come as arguments.
      {"render --data a.csv b.csv --plot pcp --columns x,y --out x.png", "", 1,
       {"unexpected argument 'b.csv' after --data a.csv", "--data 'parts/*.csv'"}},
      {"render --data " + kData + "nothing-*.csv --plot pcp --columns x,y --out x.png", "", 1, {"nothing-*.csv' matches no file"}},
      {"render --data " + kData + "iris.csv --x sepal_lenght --y sepal_width", "", 1,
       {"unknown column 'sepal_lenght'", "(did you mean 'sepal_length'?)", "it has: sepal_length"}},
      {"render " + iris + " --color-by Species", "", 1, {"unknown column 'Species'", "(did you mean 'species'?)"}},
      {"render --data " + kData + "iris.csv --plot pcp --columns sepal_length,petal_widht", "", 1,
       {"(did you mean 'petal_width'?)"}},
      {"batch bad/jobs-key.json", "", 1, {"batch job 0", "unknown option \"colour-by\" (did you mean 'color-by'?)"}},
      {"rendr --data x.csv", "", 1, {"unknown command 'rendr' (did you mean 'render'?)"}},
      {"render " + iris + " --amort 2 --camera-path bad/path-typo.json", "", 1, {"unknown field \"zom\" (did you mean 'zoom'?)"}},
      {"render --data bad/malformed.csv --plot scatter --x a --y b", "", 1, {"malformed.csv:3", "give --bad-rows skip"}},
      // Delimiters.
      {"render --data bad/semicolon.csv --x a --y b", "", 1,
       {"semicolon.csv:1: the header is one field, 'a;b'", "give --delimiter ';'"}},
      {"render --data bad/tabs.csv --x a --y b", "", 1, {"tabs.csv:1:", "give --delimiter tab"}},
      {"render --data bad/semicolon.csv --x a --y b --delimiter ';;'", "", 1, {"--delimiter ';;' is not one character"}},
      {"render --data bad/semicolon.csv --x a --y b --delimiter ''", "", 1, {"--delimiter '' is not one character"}},
      {"render --data bad/semicolon.csv --x a --y b --delimiter '\"'", "", 1, {"--delimiter '\"'", "quote"}},
      {"render --data bad/x.npy --x c0 --y c1 --delimiter ';'", "", 1, {"--delimiter applies to CSV files", "x.npy"}},
      {"render --data bad/semicolon.csv --x a --y c --delimiter ';'", "", 1, {"unknown column 'c'", "it has: a, b"}},
      // --summary is an output as the others are.
      {"render " + iris + " --summary s.txt", "", 1, {"--summary 's.txt': unknown extension '.txt'", ".json"}},
      {"render " + iris + " --summary nodir/s.json", "", 1, {"--summary 'nodir/s.json'", "does not exist"}},
      {"render " + iris + " --summary /proc/s.json", "", 1, {"--summary: cannot write"}},
      // --frame-out makes its folder, where a folder can be made.
      {"render " + iris + " --amort 2 --frame-out 'bad/afile/f%02d.png'", "", 1, {"--frame-out", "'bad/afile' is not a folder"}},
      {"render " + iris + " --amort 2 --frame-out 'bad/afile/sub/f%02d.png'", "", 1, {"'bad/afile' is not a folder"}},
  };
  for (auto& c : cases) {
    fs::remove(scratch() / "out.png");
    fs::remove(scratch() / "out.npy");
    std::string args = c.args;
    if (args.find("--out ") == std::string::npos && args.rfind("batch", 0) != 0 && args != "frobnicate")
      args += " --out out.png --aggregate out.npy";
    CliRun r = run_cli_bin(args, c.env);
    EXPECT_EQ(r.code, c.code) << args << "\n" << r.err;
    for (auto& s : c.says) EXPECT_NE(r.err.find(s), std::string::npos) << args << "\nstderr: " << r.err << "\nmissing: " << s;
    EXPECT_FALSE(fs::exists(scratch() / "out.png")) << args;
    EXPECT_FALSE(fs::exists(scratch() / "out.npy")) << args;
    EXPECT_EQ(r.err.find("terminate"), std::string::npos) << args;
  }
  EXPECT_FALSE(fs::exists(scratch() / "s.txt"));
  EXPECT_FALSE(fs::exists(scratch() / "bad" / "afile" / "f00.png"));
  // Far from every name: no suggestion.
  for (const std::string& far : std::vector<std::string>{
           "render " + iris + " --frobnicate 3 --out out.png",
           "render --data " + kData + "iris.csv --x length --y sepal_width --out out.png", "frobnicate"}) {
    CliRun r = run_cli_bin(far);
    EXPECT_EQ(r.code, 1) << far;
    EXPECT_EQ(r.err.find("did you mean"), std::string::npos) << far << ": " << r.err;
  }
}

// A table without rows: an error when a range must come from the data, an empty image and a warning
// when every range is given. Quiet surprises get a warning each; a batch checks every job's columns
// against its table before the first job writes anything.
TEST(CliWarnings, EmptyTablesSilentSurprisesAndBatchChecks) {
  fs::create_directories(scratch() / "warn");
  std::ofstream(scratch() / "warn" / "header.csv") << "a,b\n";
  std::ofstream(scratch() / "warn" / "allbad.csv") << "a,b\n1,2,3\n4\n";
  struct Case { std::string args; int code; std::vector<std::string> says; bool writes; };
  const std::string iris = "--data " + kData + "iris.csv --plot scatter ";
  const std::vector<Case> cases = {
      {"--data warn/header.csv --plot scatter --x a --y b", 1, {"warn/header.csv: no rows", "header"}, false},
      {"--data warn/header.csv --plot scatter --x a --y b --x-range 0,1", 1, {"no rows"}, false},
      {"--data warn/header.csv --plot pcp --columns a,b", 1, {"no rows"}, false},
      {"--data warn/allbad.csv --bad-rows skip --plot splom --columns a,b", 1, {"no rows", "2 in all", "skipped"}, false},
      {"--data warn/header.csv --plot scatter --x a --y b --x-range 0,1 --y-range 0,1", 0,
       {"warning: warn/header.csv: no rows", "empty"}, true},
      {iris + "--x species --y petal_width", 0, {"warning: column 'species' holds strings (3 distinct)", "codes 0..2"}, true},
      {"--data " + kData + "iris.csv --plot pcp --columns species,petal_width", 0, {"column 'species' holds strings"}, true},
      {iris + "--x sepal_length --y petal_width --x-range 100,200", 0,
       {"warning: --x-range 100,200 holds none of column 'sepal_length'", "4.3..7.9", "empty"}, true},
      {iris + "--x sepal_length --y petal_width --frames 3", 0, {"warning: --frames 3 without --amort"}, true},
      {iris + "--x sepal_length --y petal_width --reconstruct paper", 0,
       {"warning: --reconstruct paper applies to amortized sequences only"}, true},
  };
  for (const Case& c : cases) {
    fs::remove(scratch() / "out.png");
    CliRun r = run_cli_bin("render " + c.args + " --out out.png");
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    for (auto& w : c.says) EXPECT_NE(r.err.find(w), std::string::npos) << c.args << "\nstderr: " << r.err << "\nmissing: " << w;
    EXPECT_EQ(fs::exists(scratch() / "out.png"), c.writes) << c.args;
  }
  // A column with no values: Datashader's range for it, -1..1, and a warning that blames no option
  // (none was given).
  std::ofstream(scratch() / "warn" / "allnan.csv") << "a,b\n,1\nnan,2\nNA,3\n";
  CliRun nan = run_cli_bin("render --data warn/allnan.csv --plot scatter --x a --y b --out out.png");
  EXPECT_EQ(nan.code, 0) << nan.err;
  EXPECT_NE(nan.err.find("warning: column 'a' has no values"), std::string::npos) << nan.err;
  EXPECT_NE(nan.err.find("x a -1..1, y b 1..3"), std::string::npos) << nan.err;
  EXPECT_EQ(nan.err.find("--x-range"), std::string::npos) << nan.err;
  // No warning where nothing is surprising.
  CliRun plain = run_cli_bin("render " + iris + "--x sepal_length --y petal_width --x-range 5,6 --out out.png");
  EXPECT_EQ(plain.code, 0);
  EXPECT_EQ(plain.err.find("warning"), std::string::npos) << plain.err;
  // The empty image of a header-only table with given ranges: every pixel transparent.
  CliRun e = run_cli_bin("render --data warn/header.csv --plot scatter --x a --y b --x-range 0,1 --y-range 0,1 --size 7x5 --out out.png");
  ASSERT_EQ(e.code, 0) << e.err;
  const amortile::RgbaImage img = amortile::read_image((scratch() / "out.png").string());
  ASSERT_EQ(img.pixels.size(), 7u * 5u * 4u);
  for (std::size_t i = 3; i < img.pixels.size(); i += 4) EXPECT_EQ(img.pixels[i], 0);
  // A misspelt column in the second job stops the batch before the first job writes.
  std::ofstream(scratch() / "warn" / "jobs.json")
      << R"([{"data": ")" << kData << R"(iris.csv", "x": "sepal_length", "y": "sepal_width", "out": "w1.png"},
             {"data": ")" << kData << R"(iris.csv", "x": "sepal_lenght", "y": "sepal_width", "out": "w2.png"}])";
  CliRun b = run_cli_bin("batch warn/jobs.json");
  EXPECT_EQ(b.code, 1);
  EXPECT_NE(b.err.find("batch job 1"), std::string::npos) << b.err;
  EXPECT_NE(b.err.find("unknown column 'sepal_lenght'"), std::string::npos) << b.err;
  EXPECT_FALSE(fs::exists(scratch() / "warn" / "w1.png"));
}

TEST(CliHelp, EveryCommandHasHelp) {
  for (std::string c : {"", "render ", "batch ", "devices "}) {
    CliRun r = run_cli_bin(c + "--help");
    EXPECT_EQ(r.code, 0) << c;
    EXPECT_NE(r.out.find("usage: amortile"), std::string::npos) << c;
  }
  EXPECT_NE(run_cli_bin("render --help").out.find("--color-by"), std::string::npos);
  EXPECT_NE(run_cli_bin("--help").out.find("exit codes"), std::string::npos);
}

TEST(CliAggregate, RowZeroIsTheTopAndOnePointIsOne) {
  {
    std::ofstream f(scratch() / "corner.csv");
    f << "x,y\n0,10\n0,10\n10,0\n5,5\n";
  }
  CliRun r = run_cli_bin("render --data corner.csv --x x --y y --size 4x3 --aggregate corner.npy --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  std::string npy = slurp(scratch() / "corner.npy");
  ASSERT_EQ(npy.substr(0, 6), std::string("\x93NUMPY", 6));
  std::size_t hl = (unsigned char)npy[8] | ((unsigned char)npy[9] << 8);
  std::string header = npy.substr(10, hl);
  EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos) << header;
  EXPECT_NE(header.find("(3, 4)"), std::string::npos) << header;
  ASSERT_EQ(npy.size(), 10 + hl + 12 * 4);
  std::vector<float> v(12);
  std::memcpy(v.data(), npy.data() + 10 + hl, 48);
  // (0, 10): the top-left pixel, twice; (10, 0): bottom-right; (5, 5): column floor(5*4/10) = 2,
  // row from the bottom floor(5*3/10) = 1, i.e. image row 1.
  std::vector<float> expect = {2, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  EXPECT_EQ(v, expect);
}

// Reads a float32 .npy written by --aggregate (the header checked above).
std::vector<float> read_aggregate(const fs::path& p) {
  std::string npy = slurp(p);
  std::size_t hl = (unsigned char)npy[8] | ((unsigned char)npy[9] << 8);
  std::vector<float> v((npy.size() - 10 - hl) / 4);
  std::memcpy(v.data(), npy.data() + 10 + hl, v.size() * 4);
  return v;
}

TEST(CliAggregate, ASingleRowDrawsOnePointOrOnePolyline) {
  // One row: each column's range is min == max, widened to [v - 1, v + 1], so the point sits in the
  // middle: x = 1 in [0, 2] -> column 20 of 40; y = 2 in [1, 3] -> cell 15 from the bottom of 30,
  // image row 14. A row of empty fields draws nothing, and is no error.
  std::ofstream(scratch() / "one.csv") << "x,y\n1,2\n";
  std::ofstream(scratch() / "empty-row.csv") << "x,y\n,\n";
  CliRun r = run_cli_bin("render --data one.csv --x x --y y --size 40x30 --aggregate one.npy --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  std::vector<float> v = read_aggregate(scratch() / "one.npy");
  ASSERT_EQ(v.size(), 1200u);
  std::vector<float> expect(1200, 0.0f);
  expect[14 * 40 + 20] = 1;
  EXPECT_EQ(v, expect);
  // As a PCP, one horizontal line at mid-height between two axes.
  r = run_cli_bin("render --data one.csv --plot pcp --columns x,y --size 40x30 --margin 0 --aggregate one-pcp.npy --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  v = read_aggregate(scratch() / "one-pcp.npy");
  double sum = 0;
  int rows_hit = 0;
  for (int y = 0; y < 30; ++y) {
    double row = 0;
    for (int x = 0; x < 40; ++x) row += v[y * 40 + x];
    rows_hit += row > 0;
    sum += row;
  }
  EXPECT_EQ(rows_hit, 1);
  EXPECT_EQ(sum, 40.0);
  r = run_cli_bin("render --data empty-row.csv --x x --y y --size 40x30 --aggregate none.npy --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(read_aggregate(scratch() / "none.npy"), std::vector<float>(1200, 0.0f));
}

// Dates on an axis and in --x-range, missing values spelled as words, and --na-values, end to end:
// the aggregate counts exactly the rows the test computes from the text it wrote.
TEST(CliData, DatesInRangesAndMissingWords) {
  std::ofstream f(scratch() / "times.csv");
  f << "when,v\n";
  int expect = 0;
  for (int h = 0; h < 96; ++h) {   // every 30 min from 2024-03-03T00:00Z, two days
    const int s = h * 1800;
    char when[40];
    std::snprintf(when, sizeof when, "2024-03-%02dT%02d:%02d:00%s", 3 + s / 86400, s % 86400 / 3600, s % 3600 / 60,
                  h % 2 ? "Z" : "+00:00");
    std::string v = h % 7 == 0 ? "NA" : h == 20 ? "x" : std::to_string(h % 5);
    if (h % 2 == 0 && h % 7 != 0) v = h == 40 ? "null" : v;
    f << when << "," << v << "\n";
    const bool missing = h % 7 == 0 || h == 20 || h == 40;
    expect += !missing && s >= 6 * 3600 && s <= 12 * 3600;   // 06:00..12:00 inclusive
  }
  f.close();
  const std::string view = "render --data times.csv --x when --y v --size 13x5 --y-range 0,4 "
                           "--x-range 2024-03-03T06:00:00Z,2024-03-03T12:00:00Z --aggregate times.npy";
  CliRun words = run_cli_bin(view);
  EXPECT_EQ(words.code, 0) << words.err;
  EXPECT_NE(words.err.find("column 'v' (2) is read as strings"), std::string::npos) << words.err;
  EXPECT_NE(words.err.find("1 of its 81 values is not a number, the first 'x' on line 22"), std::string::npos)
      << words.err;
  EXPECT_NE(words.err.find("--na-values x"), std::string::npos) << words.err;
  CliRun r = run_cli_bin(view + " --na-values x");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  const std::vector<float> agg = read_aggregate(scratch() / "times.npy");
  double sum = 0;
  for (float c : agg) sum += c;
  EXPECT_EQ(sum, expect);
  EXPECT_GT(expect, 5);
  CliRun bad = run_cli_bin(view + " --na-values x,,y");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("--na-values 'x,,y' has an empty value"), std::string::npos) << bad.err;
  CliRun notdate = run_cli_bin("render --data times.csv --x when --y v --x-range 2024-02-30,2024-03-04 --out out.png");
  EXPECT_EQ(notdate.code, 1);
  EXPECT_NE(notdate.err.find("--x-range '2024-02-30' is not a number"), std::string::npos) << notdate.err;
}

TEST(CliProgress, ProgressOnlyOnATerminal) {
  // Under a pseudo-terminal (util-linux `script`) the load, upload and render show a line rewritten
  // in place; with stderr a file (every other test) no progress is written at all.
  if (std::system("command -v script > /dev/null 2>&1") != 0) GTEST_SKIP() << "no `script` to make a terminal";
  const std::string render = std::string("'") + AMORTILE_BIN + "' render --data " + kData +
                             "flights-100k.csv --plot pcp --columns day,hour --size 120x60 --out tty.png";
  const std::string cmd = "cd '" + scratch().string() + "' && POCL_CACHE_DIR='" AMORTILE_BUILD_DIR "/pocl-cache' script -qec \"" +
                          render + "\" tty.log > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string tty = slurp(scratch() / "tty.log");
  EXPECT_NE(tty.find("\rloading "), std::string::npos) << tty;
  EXPECT_NE(tty.find("\rrendering "), std::string::npos) << tty;
  EXPECT_NE(tty.find("rows read"), std::string::npos) << tty;   // the summary after it
  CliRun plain = run_cli_bin("render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour --size 120x60 --out tty.png");
  EXPECT_EQ(plain.code, 0);
  EXPECT_EQ(plain.err.find('\r'), std::string::npos) << plain.err;
  EXPECT_NE(plain.err.find("rows read"), std::string::npos);
}

TEST(CliBatch, AxesInABatchJobAreTheSingleRendersAxes) {
  {
    std::ofstream f(scratch() / "axes-jobs.json");
    f << R"([{"data": ")" << kData << R"(iris.csv", "x": "sepal_length", "y": "petal_length", "size": "120x90",
              "axes": true, "out": "ba.png"},
             {"data": ")" << kData << R"(iris.csv", "x": "sepal_length", "y": "petal_length", "size": "120x90",
              "axes": false, "out": "bn.png"}])";
  }
  CliRun b = run_cli_bin("batch axes-jobs.json --quiet");
  ASSERT_EQ(b.code, 0) << b.err;
  const std::string iris = "render --data " + kData + "iris.csv --x sepal_length --y petal_length --size 120x90 --quiet";
  ASSERT_EQ(run_cli_bin(iris + " --axes --out sa.png").code, 0);
  ASSERT_EQ(run_cli_bin(iris + " --out sn.png").code, 0);
  EXPECT_EQ(slurp(scratch() / "ba.png"), slurp(scratch() / "sa.png"));
  EXPECT_EQ(slurp(scratch() / "bn.png"), slurp(scratch() / "sn.png"));
  EXPECT_NE(slurp(scratch() / "ba.png"), slurp(scratch() / "bn.png"));
  const amortile::RgbaImage with = amortile::read_image((scratch() / "ba.png").string()),
                            without = amortile::read_image((scratch() / "bn.png").string());
  EXPECT_GT(with.width, without.width);
  EXPECT_GT(with.height, without.height);
}

TEST(CliBatch, JobsShareOneProcessAndMatchSingleRenders) {
  {
    std::ofstream f(scratch() / "jobs.json");
    f << R"([{"data": ")" << kData << R"(iris.csv", "plot": "scatter", "x": "sepal_length", "y": "petal_length",
              "size": "120x90", "out": "b0.png", "aggregate": "b0.npy"},
             {"data": ")" << kData << R"(flights-100k.csv", "plot": "pcp", "columns": ["day", "hour", "delay"],
              "size": "200x100", "how": "log", "cmap": "viridis", "aggregate": "b1.npy", "out": "b1.png"},
             {"data": ")" << kData << R"(iris.csv", "plot": "splom", "columns": "sepal_length,sepal_width,petal_length",
              "size": [150, 150], "color-by": "species", "background": "#000000", "out": "b2.png"}])";
  }
  // "size": [150, 150] is not WxH: the whole batch must be refused before anything is written.
  CliRun bad = run_cli_bin("batch jobs.json --quiet");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("batch job 2"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(scratch() / "b0.png"));
  std::string text = slurp(scratch() / "jobs.json");
  text.replace(text.find("[150, 150]"), 10, "\"150x150\"");
  std::ofstream(scratch() / "jobs.json") << text;
  CliRun r = run_cli_bin("batch jobs.json --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  CliRun s0 = run_cli_bin("render --data " + kData + "iris.csv --x sepal_length --y petal_length --size 120x90 --out s0.png --aggregate s0.npy --quiet");
  CliRun s1 = run_cli_bin("render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour,delay --size 200x100 --how log --cmap viridis --out s1.png --aggregate s1.npy --quiet");
  CliRun s2 = run_cli_bin("render --data " + kData + "iris.csv --plot splom --columns sepal_length,sepal_width,petal_length --size 150x150 --color-by species --background '#000000' --out s2.png --quiet");
  ASSERT_EQ(s0.code + s1.code + s2.code, 0) << s0.err << s1.err << s2.err;
  for (auto [a, b] : std::vector<std::pair<std::string, std::string>>{
           {"b0.png", "s0.png"}, {"b0.npy", "s0.npy"}, {"b1.png", "s1.png"}, {"b1.npy", "s1.npy"}, {"b2.png", "s2.png"}}) {
    std::string x = slurp(scratch() / a);
    EXPECT_FALSE(x.empty()) << a;
    EXPECT_TRUE(x == slurp(scratch() / b)) << a << " != " << b;
  }
}

TEST(CliColorBy, PixelsOfOneCategoryTakeItsColour) {
  using amortile::RgbaImage; using amortile::Table; using amortile::Rgba;
  CliRun r = run_cli_bin("render --data " + kData + "iris.csv --x petal_length --y petal_width --size 60x40 --color-by species --out cat.png --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  RgbaImage img = amortile::read_image((scratch() / "cat.png").string());
  Table t = amortile::load_table(kData + "iris.csv");
  auto xr = amortile::data_range(t.column("petal_length")), yr = amortile::data_range(t.column("petal_width"));
  // Which categories land in each pixel, by Datashader's rule computed here.
  std::map<int, std::set<int>> cats;
  for (std::size_t i = 0; i < t.rows; ++i) {
    double x = t.column("petal_length").values[i], y = t.column("petal_width").values[i];
    int cx = x == xr.second ? 59 : (int)std::floor((x - xr.first) * 60 / (xr.second - xr.first));
    int cy = y == yr.second ? 39 : (int)std::floor((y - yr.first) * 40 / (yr.second - yr.first));
    cats[(39 - cy) * 60 + cx].insert((int)t.column("species").values[i]);
  }
  auto colors = amortile::category_colors(3);
  int checked = 0;
  for (auto& [pix, set] : cats) {
    if (set.size() != 1) continue;
    const std::uint8_t* p = &img.pixels[pix * 4];
    Rgba c = colors[*set.begin()];
    EXPECT_EQ(p[0], c.r);
    EXPECT_EQ(p[1], c.g);
    EXPECT_EQ(p[2], c.b);
    EXPECT_GT(p[3], 0);
    ++checked;
  }
  EXPECT_GT(checked, 20);
  EXPECT_EQ(img.pixels[3], 0);   // the top-left corner is empty: transparent
}

TEST(CliAmortized, FramesLogAndLastFrameEqualNative) {
  fs::create_directories(scratch() / "fr");
  const std::string base = "render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour,delay --size 97x61 --quiet";
  CliRun r = run_cli_bin(base + " --amort 2 --frame-out 'fr/f%02d.png' --log am.csv --aggregate am.npy");
  ASSERT_EQ(r.code, 0) << r.err;
  CliRun n = run_cli_bin(base + " --aggregate nat.npy");
  ASSERT_EQ(n.code, 0) << n.err;
  EXPECT_TRUE(slurp(scratch() / "am.npy") == slurp(scratch() / "nat.npy"));   // a² = 4 frames: exact
  // The table in 64 KiB chunks streamed through the device every frame: the same bits, native and
  // amortized.
  for (const char* amort : {"", " --amort 2"}) {
    fs::remove(scratch() / "st.npy");
    CliRun st = run_cli_bin(base + amort + " --max-buffer 64K --max-resident 0 --aggregate st.npy");
    ASSERT_EQ(st.code, 0) << st.err;
    EXPECT_TRUE(slurp(scratch() / "st.npy") == slurp(scratch() / "nat.npy")) << amort;
  }
  // A device of 640 KiB (simulated) holds no 2.3 MiB table: it streams by default; told to keep the
  // table resident, the allocation fails and it streams all the same. (The amortizer's buffers at
  // 97x61 take 44 bytes a pixel, 255 KiB, beside the raster's and the stream's; PoCL frees buffers
  // asynchronously, so the limit leaves room.) Too small for the images: a device error, exit 2,
  // nothing written.
  for (const char* extra : {"", " --max-resident 1G", " --amort 2"}) {
    fs::remove(scratch() / "st.npy");
    CliRun st = run_cli_bin(base + extra + " --aggregate st.npy", "AMORTILE_DEVICE_MEMORY=640K");
    ASSERT_EQ(st.code, 0) << extra << st.err;
    EXPECT_TRUE(slurp(scratch() / "st.npy") == slurp(scratch() / "nat.npy")) << extra;
  }
  for (const char* mem : {"64K", "1K"}) {
    fs::remove(scratch() / "st.npy");
    CliRun oom = run_cli_bin(base + " --aggregate st.npy", std::string("AMORTILE_DEVICE_MEMORY=") + mem);
    EXPECT_EQ(oom.code, 2) << mem << oom.err;
    EXPECT_TRUE(oom.err.find("out of memory") != std::string::npos || oom.err.find("use a smaller --size") != std::string::npos)
        << oom.err;
    EXPECT_FALSE(fs::exists(scratch() / "st.npy"));
  }
  CliRun badmem = run_cli_bin(base + " --aggregate st.npy", "AMORTILE_DEVICE_MEMORY=lots");
  EXPECT_EQ(badmem.code, 1);
  EXPECT_NE(badmem.err.find("AMORTILE_DEVICE_MEMORY 'lots'"), std::string::npos) << badmem.err;
  for (int f = 0; f < 4; ++f) EXPECT_TRUE(fs::exists(scratch() / "fr" / ("f0" + std::to_string(f) + ".png"))) << f;
  EXPECT_FALSE(fs::exists(scratch() / "fr" / "f04.png"));
  std::istringstream log(slurp(scratch() / "am.csv"));
  std::string line;
  std::getline(log, line);
  EXPECT_EQ(line, "frame,level,mode,phase_x,phase_y,render_ms,reconstruct_ms,total_ms,controller_ms,next_level");
  const char* phases[] = {"0,0", "1,1", "0,1", "1,0"};
  for (int f = 0; f < 4; ++f) {
    ASSERT_TRUE(std::getline(log, line));
    EXPECT_EQ(line.rfind(std::to_string(f) + ",2,isotropic," + phases[f] + ",", 0), 0u) << line;
  }
  EXPECT_FALSE(std::getline(log, line));
  std::ofstream(scratch() / "bad-path.json") << R"([{"frames": 3, "zoom": 0}])";
  CliRun bad = run_cli_bin(base + " --amort 2 --camera-path bad-path.json --out badpath.png");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("bad-path.json"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(scratch() / "badpath.png"));
  CliRun badpat = run_cli_bin(base + " --amort 2 --frame-out 'fr/f.png'");
  EXPECT_EQ(badpat.code, 1);
  EXPECT_NE(badpat.err.find("--frame-out"), std::string::npos) << badpat.err;
}

// --color-by in an amortized sequence: after a cycle at rest, the image (colours mixed per
// category, with --axes' legend) and the aggregate are the native render's bits; each frame written.
// Categories that would not fit the device's memory are refused before anything is written.
TEST(CliAmortized, ColorByConvergesToTheNativeImage) {
  fs::create_directories(scratch() / "cat-frames");
  const std::string base = "render --data " + kData + "iris.csv --plot splom --columns sepal_length,petal_length,petal_width "
                           "--size 120x90 --point-size 2 --color-by species --axes --quiet";
  CliRun n = run_cli_bin(base + " --out cat-native.png --aggregate cat-native.npy");
  CliRun a = run_cli_bin(base + " --amort 3 --frames 9 --out cat-amort.png --aggregate cat-amort.npy --frame-out 'cat-frames/f%d.png'");
  CliRun first = run_cli_bin(base + " --amort 3 --frames 1 --out cat-first.png");
  ASSERT_EQ(n.code + a.code + first.code, 0) << n.err << a.err << first.err;
  EXPECT_TRUE(slurp(scratch() / "cat-amort.png") == slurp(scratch() / "cat-native.png"));
  EXPECT_TRUE(slurp(scratch() / "cat-amort.npy") == slurp(scratch() / "cat-native.npy"));
  EXPECT_FALSE(slurp(scratch() / "cat-first.png") == slurp(scratch() / "cat-native.png"));   // one frame is not a cycle
  EXPECT_TRUE(slurp(scratch() / "cat-frames" / "f8.png") == slurp(scratch() / "cat-native.png"));
  fs::remove(scratch() / "cat-big.png");
  CliRun big = run_cli_bin(base + " --amort 3 --frames 9 --out cat-big.png", "AMORTILE_DEVICE_MEMORY=1M");
  EXPECT_EQ(big.code, 1) << big.err;
  EXPECT_NE(big.err.find("--color-by 'species': 3 categories amortized at 120x90"), std::string::npos) << big.err;
  EXPECT_FALSE(fs::exists(scratch() / "cat-big.png"));
}

// 1-pixel points coloured by a column: the native image comes from one pass that counts every
// category (RasterPass::render_category_counts), the amortized one from a render per category;
// after a cycle at rest they are the same image, for a scatter and a SPLOM of 22 categories.
TEST(CliAmortized, OnePassColorByEqualsThePerCategoryRenders) {
  {   // flights-100k with each origin's first letter as its region (22 of them)
    std::ifstream in(kData + "flights-100k.csv");
    std::ofstream out(scratch() / "regions.csv");
    std::string line;
    std::getline(in, line);
    out << line << ",region\n";
    while (std::getline(in, line)) {
      std::size_t f = 0;
      for (int c = 0; c < 4; ++c) f = line.find(',', f) + 1;
      out << line << ',' << line[f] << '\n';
    }
  }
  for (const std::string plot : {"--x distance --y delay", "--plot splom --columns day,delay,distance"}) {
    const std::string base = "render --data regions.csv " + plot + " --size 128x72 --point-size 1 --color-by region --quiet";
    CliRun n = run_cli_bin(base + " --out cat1-native.png --aggregate cat1-native.npy");
    CliRun a = run_cli_bin(base + " --amort 2 --frames 4 --out cat1-amort.png --aggregate cat1-amort.npy");
    ASSERT_EQ(n.code + a.code, 0) << n.err << a.err;
    EXPECT_TRUE(slurp(scratch() / "cat1-amort.png") == slurp(scratch() / "cat1-native.png")) << plot;
    EXPECT_TRUE(slurp(scratch() / "cat1-amort.npy") == slurp(scratch() / "cat1-native.npy")) << plot;
    // A device too small for every category's counts at once (a quarter of 2 MB < 128 x 72 x 22 x 4
    // bytes) renders each category natively instead: the same image.
    CliRun small = run_cli_bin(base + " --out cat1-small.png", "AMORTILE_DEVICE_MEMORY=2M");
    ASSERT_EQ(small.code, 0) << small.err;
    EXPECT_TRUE(slurp(scratch() / "cat1-small.png") == slurp(scratch() / "cat1-native.png")) << plot;
  }
}

TEST(CliAmortized, ReconstructRuleAndRefreshSteps) {
  // A zoom: the rules differ (robust clamps history taken at another scale); both end exact once the
  // camera stops. A "refresh" step after convergence makes that frame a first frame: the same bits as
  // the sequence's first frame, not the native view.
  const std::string base = "render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour,delay --size 96x64 --quiet --amort 4";
  std::ofstream(scratch() / "zoom-path.json") << R"([{"frames": 12, "zoom": 1.05}])";
  std::ofstream(scratch() / "zoom-rest.json") << R"([{"frames": 12, "zoom": 1.05}, {"frames": 16}])";
  std::map<std::string, std::string> zoomed, rested;
  for (const char* rule : {"robust", "paper"}) {
    fs::remove(scratch() / "rule.npy");
    ASSERT_EQ(run_cli_bin(base + " --camera-path zoom-path.json --reconstruct " + rule + " --aggregate rule.npy").code, 0);
    zoomed[rule] = slurp(scratch() / "rule.npy");
    fs::remove(scratch() / "rule.npy");
    ASSERT_EQ(run_cli_bin(base + " --camera-path zoom-rest.json --reconstruct " + rule + " --aggregate rule.npy").code, 0);
    rested[rule] = slurp(scratch() / "rule.npy");
  }
  EXPECT_NE(zoomed["robust"], zoomed["paper"]);
  EXPECT_EQ(rested["robust"], rested["paper"]);
  CliRun bad = run_cli_bin(base + " --reconstruct fancy --aggregate bad.npy");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("--reconstruct 'fancy': use robust (the default) or paper"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(scratch() / "bad.npy"));
  std::ofstream(scratch() / "first.json") << R"([{"frames": 1}])";
  std::ofstream(scratch() / "kept.json") << R"([{"frames": 16}, {"frames": 1}])";
  std::ofstream(scratch() / "again.json") << R"([{"frames": 16}, {"frames": 1, "refresh": true}])";
  std::map<std::string, std::string> out;
  for (const char* path : {"first", "kept", "again"}) {
    fs::remove(scratch() / "ref.npy");
    CliRun r = run_cli_bin(base + " --camera-path " + path + ".json --aggregate ref.npy");
    ASSERT_EQ(r.code, 0) << r.err;
    out[path] = slurp(scratch() / "ref.npy");
  }
  EXPECT_EQ(out["again"], out["first"]);
  EXPECT_NE(out["kept"], out["first"]);
}

TEST(CliAmortized, AutoLevelLogsWhatTheControllerWasFedAndReplays) {
  // --amort auto: each row says the time fed to the controller and the level it chose; the next row
  // runs at that level, and feeding the logged times to a fresh controller repeats every choice.
  const std::string base = "render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour,delay --size 160x90 --quiet";
  for (const char* name : {"paper", "model"}) {
    CliRun r = run_cli_bin(base + " --amort auto --target-fps 5000 --controller " + name +
                           " --min-level 2 --max-level 9 --frames 30 --log auto.csv --out auto.png");
    ASSERT_EQ(r.code, 0) << r.err;
    std::istringstream log(slurp(scratch() / "auto.csv"));
    std::string line;
    std::getline(log, line);
    amortile::ControllerParams p;
    p.target_ms = 1000.0 / 5000;
    p.min_level = 2;
    p.max_level = 9;
    p.start_level = 2;
    auto replay = amortile::make_controller(name, p);
    int rows = 0, prev_next = 2;
    std::set<int> levels;
    while (std::getline(log, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
      ASSERT_EQ(f.size(), 10u) << line;
      const int level = std::stoi(f[1]), next = std::stoi(f[9]);
      EXPECT_EQ(level, prev_next) << line;
      EXPECT_EQ(replay->level(), level);
      EXPECT_EQ(replay->feed(std::stod(f[8])), next) << name << " " << line;
      EXPECT_GE(next, 2);
      EXPECT_LE(next, 9);
      levels.insert(level);
      prev_next = next;
      ++rows;
    }
    EXPECT_EQ(rows, 30);
    EXPECT_GT(levels.size(), 1u) << name << ": level 2 cannot hold 5000 fps (0.2 ms) here, the controller must move";
  }
  for (auto [args, needle] : std::vector<std::pair<std::string, std::string>>{
           {" --target-fps 5 --out x.png", "--target-fps needs --amort auto"},
           {" --amort auto --out x.png", "--target-fps"},
           {" --amort auto --target-fps 5 --controller pid --out x.png", "--controller 'pid'"},
           {" --amort auto --target-fps 0 --out x.png", "--target-fps 0"},
           {" --amort auto --target-fps fast --out x.png", "--target-fps 'fast'"},
           {" --amort auto --target-fps 5 --min-level 6 --max-level 3 --out x.png", "--min-level 6"},
           {" --amort 3 --max-level 4 --out x.png", "--max-level needs --amort auto"}}) {
    CliRun bad = run_cli_bin(base + args);
    EXPECT_EQ(bad.code, 1) << args;
    EXPECT_NE(bad.err.find(needle), std::string::npos) << args << ": " << bad.err;
    EXPECT_FALSE(fs::exists(scratch() / "x.png")) << args;
  }
}

// ---------------------------------------------------------------------------------------------
// What was drawn: the summary line and --summary FILE.json

namespace {

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(slurp(p)); }

std::string hex(const amortile::Rgba& c) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c.r, c.g, c.b);
  return buf;
}

double aggregate_sum(const fs::path& p) {
  double sum = 0;
  for (float v : read_aggregate(p)) sum += v;
  return sum;
}

// Ten rows whose fate under --x-range 0,10 --y-range 0,10 is known by hand: 5 in the ranges, 3 with a
// missing value (one of them also out of range: missing counts first), 2 out of range; both ends of
// a range are inside it.
void write_sum_csv(const fs::path& p) {
  std::ofstream(p) << "u,v,kind\n"
                      "1,1,a\n"       // drawn
                      "2,2,b\n"       // drawn
                      "NA,3,a\n"      // missing
                      "4,,b\n"        // missing
                      "5,5,\n"        // drawn; without a category under --color-by
                      "100,5,a\n"     // out of range (x)
                      "3,-50,b\n"     // out of range (y)
                      "10,10,a\n"     // drawn: the upper ends
                      "0,0,b\n"       // drawn: the lower ends
                      "NA,-50,a\n";   // missing, and out of range too
}

// Six rows, four with a missing value: SPLOM draws three of those in part, PCP two.
void write_part_csv(const fs::path& p) {
  std::ofstream(p) << "p,q,r\n"
                      "1,2,3\n"      // drawn
                      "NA,2,3\n"     // missing; SPLOM (q, r), PCP q-r
                      "1,NA,3\n"     // missing; SPLOM (p, r), no PCP segment
                      "NA,NA,3\n"    // missing; nothing
                      "4,5,6\n"      // drawn
                      "2,3,NA\n";    // missing; SPLOM (p, q), PCP p-q
}

}  // namespace

TEST(CliSummary, HandCountedRowsMissingAndOutOfRange) {
  write_sum_csv(scratch() / "sum.csv");
  const std::string base = "render --data sum.csv --x u --y v --x-range 0,10 --y-range 0,10 --size 10x10";
  CliRun r = run_cli_bin(base + " --aggregate sum.npy --summary sum.json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("amortile: scatter of sum.csv: 10 rows read, 5 drawn, 3 missing, 2 out of range; "
                       "x u 0..10, y v 0..10; 10x10, native\n"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(aggregate_sum(scratch() / "sum.npy"), 5.0);   // what the summary says was drawn, was
  nlohmann::json j = read_json(scratch() / "sum.json");
  EXPECT_EQ(j["data"], "sum.csv");
  EXPECT_EQ(j["plot"], "scatter");
  EXPECT_EQ(j["rows"]["read"], 10);
  EXPECT_EQ(j["rows"]["drawn"], 5);
  EXPECT_EQ(j["rows"]["missing"], 3);
  EXPECT_EQ(j["rows"]["out_of_range"], 2);
  EXPECT_EQ(j["rows"]["partly_drawn"], 0);
  EXPECT_EQ(j["rows"]["skipped_malformed"], 0);
  ASSERT_EQ(j["axes"].size(), 2u);
  EXPECT_EQ(j["axes"][0]["axis"], "x");
  EXPECT_EQ(j["axes"][0]["column"], "u");
  EXPECT_EQ(j["axes"][0]["min"], 0.0);
  EXPECT_EQ(j["axes"][0]["max"], 10.0);
  EXPECT_EQ(j["axes"][0]["given"], true);
  EXPECT_EQ(j["axes"][1]["axis"], "y");
  EXPECT_EQ(j["width"], 10);
  EXPECT_EQ(j["height"], 10);
  EXPECT_EQ(j["level"]["amortized"], false);
  EXPECT_TRUE(j["color_by"].is_null());

  // --color-by: a row without a category is missing; the rows drawn by category and their colours.
  fs::remove(scratch() / "sum.json");
  r = run_cli_bin(base + " --color-by kind --aggregate sum.npy --summary sum.json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto colors = amortile::category_colors(2);
  EXPECT_NE(r.err.find("10 rows read, 4 drawn, 4 missing, 2 out of range;"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("; kind: a " + hex(colors[0]) + ", b " + hex(colors[1]) + "\n"), std::string::npos) << r.err;
  EXPECT_EQ(aggregate_sum(scratch() / "sum.npy"), 4.0);
  j = read_json(scratch() / "sum.json");
  EXPECT_EQ(j["rows"]["drawn"], 4);
  EXPECT_EQ(j["rows"]["missing"], 4);
  EXPECT_EQ(j["color_by"]["column"], "kind");
  ASSERT_EQ(j["color_by"]["categories"].size(), 2u);
  EXPECT_EQ(j["color_by"]["categories"][0]["name"], "a");
  EXPECT_EQ(j["color_by"]["categories"][0]["color"], hex(colors[0]));
  EXPECT_EQ(j["color_by"]["categories"][0]["rows"], 2);   // rows 1 and 8
  EXPECT_EQ(j["color_by"]["categories"][1]["name"], "b");
  EXPECT_EQ(j["color_by"]["categories"][1]["rows"], 2);   // rows 2 and 9

  // --quiet: no line, the file all the same; --summary alone is output enough.
  fs::remove(scratch() / "sum.json");
  r = run_cli_bin(base + " --quiet --summary sum.json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(read_json(scratch() / "sum.json")["rows"]["drawn"], 5);
}

// Random rows, counted here from the numbers written: the same counts, and the aggregate's total.
TEST(CliSummary, CountsMatchAnIndependentCount) {
  std::ofstream f(scratch() / "rand.csv");
  f << "x,y\n";
  std::mt19937 rng(17);
  std::size_t drawn = 0, missing = 0, out = 0;
  for (int i = 0; i < 3000; ++i) {
    const int x = int(rng() % 141) - 20, y = int(rng() % 141) - 20;   // -20..120 against 0..100
    const bool nx = rng() % 20 == 0, ny = rng() % 25 == 0;
    f << (nx ? "NA" : std::to_string(x)) << "," << (ny ? "" : std::to_string(y)) << "\n";
    if (nx || ny) ++missing;
    else if (x < 0 || x > 100 || y < 0 || y > 100) ++out;
    else ++drawn;
  }
  f.close();
  CliRun r = run_cli_bin("render --data rand.csv --x x --y y --x-range 0,100 --y-range 0,100 --size 64x48 "
                         "--aggregate rand.npy --summary rand.json --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = read_json(scratch() / "rand.json");
  EXPECT_EQ(j["rows"]["read"], 3000);
  EXPECT_EQ(j["rows"]["drawn"], drawn);
  EXPECT_EQ(j["rows"]["missing"], missing);
  EXPECT_EQ(j["rows"]["out_of_range"], out);
  EXPECT_GT(missing, 100u);
  EXPECT_GT(out, 500u);
  EXPECT_EQ(aggregate_sum(scratch() / "rand.npy"), double(drawn));
}

// SPLOM and PCP draw a row with a missing value in part: SPLOM in the panels of any two present
// columns, PCP on the segments between two adjacent present axes.
TEST(CliSummary, SplomAndPcpRowsDrawnInPart) {
  write_part_csv(scratch() / "part.csv");
  for (auto [plot, part] : std::vector<std::pair<std::string, int>>{{"splom", 3}, {"pcp", 2}}) {
    CliRun r = run_cli_bin("render --data part.csv --plot " + plot + " --columns p,q,r --size 60x60 --summary part.json");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find(plot + " of part.csv: 6 rows read, 2 drawn, 4 missing, 0 out of range (" + std::to_string(part) +
                         " of them drawn in part); p 1..4, q 2..5, r 3..6; 60x60, native"),
              std::string::npos)
        << r.err;
    const nlohmann::json j = read_json(scratch() / "part.json");
    EXPECT_EQ(j["plot"], plot);
    EXPECT_EQ(j["rows"]["drawn"], 2);
    EXPECT_EQ(j["rows"]["missing"], 4);
    EXPECT_EQ(j["rows"]["partly_drawn"], part) << plot;
    ASSERT_EQ(j["axes"].size(), 3u);
    EXPECT_FALSE(j["axes"][0].contains("axis"));
    EXPECT_EQ(j["axes"][2]["column"], "r");
    EXPECT_EQ(j["axes"][2]["min"], 3.0);
    EXPECT_EQ(j["axes"][2]["max"], 6.0);
    EXPECT_EQ(j["axes"][2]["given"], false);
  }
  // The PCP row "1,NA,3" alone draws nothing, "NA,2,3" alone draws a segment: the rule counted above.
  std::ofstream(scratch() / "part1.csv") << "p,q,r\n1,2,3\n4,5,6\n1,NA,3\n";
  std::ofstream(scratch() / "part2.csv") << "p,q,r\n1,2,3\n4,5,6\n";
  CliRun a = run_cli_bin("render --data part1.csv --plot pcp --columns p,q,r --size 60x60 --aggregate p1.npy --quiet");
  CliRun b = run_cli_bin("render --data part2.csv --plot pcp --columns p,q,r --size 60x60 --aggregate p2.npy --quiet");
  ASSERT_EQ(a.code + b.code, 0) << a.err << b.err;
  EXPECT_TRUE(slurp(scratch() / "p1.npy") == slurp(scratch() / "p2.npy"));
}

// Time columns give their ranges as dates; amortized renders their level, frames and camera; a
// batch writes each job's summary beside the jobs file.
TEST(CliSummary, DatesLevelsCamerasAndBatch) {
  std::ofstream(scratch() / "when.csv") << "when,v\n2024-03-01,1\n2024-03-02T06:00:00Z,2\n2024-03-03T12:00:00Z,3\n";
  CliRun r = run_cli_bin("render --data when.csv --x when --y v --size 40x30 --summary when.json --out when.png");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("x when 2024-03-01..2024-03-03T12:00:00Z, y v 1..3;"), std::string::npos) << r.err;
  nlohmann::json j = read_json(scratch() / "when.json");
  EXPECT_EQ(j["axes"][0]["time"], true);
  EXPECT_EQ(j["axes"][0]["min"], 19783.0 * 86400);   // 2024-03-01: 19723 days to 2024-01-01, + 31 + 29
  EXPECT_EQ(j["axes"][0]["max"], 19785.0 * 86400 + 12 * 3600);
  EXPECT_EQ(j["axes"][0]["min_text"], "2024-03-01");
  EXPECT_EQ(j["axes"][0]["max_text"], "2024-03-03T12:00:00Z");
  EXPECT_FALSE(j["axes"][1].contains("min_text"));
  r = run_cli_bin("render --data when.csv --x when --y v --size 40x30 --x-range 2024-03-01,2024-03-02T12:00:00Z --out when.png");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("3 rows read, 2 drawn, 0 missing, 1 out of range; x when 2024-03-01..2024-03-02T12:00:00Z"),
            std::string::npos)
      << r.err;

  const std::string pcp = "render --data " + kData + "flights-100k.csv --plot pcp --columns day,hour,delay --size 97x61";
  r = run_cli_bin(pcp + " --amort 2 --out am.png --summary am.json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("97x61, amortized level 2 isotropic, 4 frames\n"), std::string::npos) << r.err;
  j = read_json(scratch() / "am.json");
  EXPECT_EQ(j["level"]["amortized"], true);
  EXPECT_EQ(j["level"]["level"], 2);
  EXPECT_EQ(j["level"]["mode"], "isotropic");
  EXPECT_EQ(j["level"]["frames"], 4);
  EXPECT_EQ(j["level"]["auto"], false);
  EXPECT_FALSE(j["level"].contains("camera"));
  EXPECT_EQ(j["rows"]["read"], 100000);
  std::ofstream(scratch() / "sum-path.json") << R"([{"frames": 3, "pan_px": [2, 1]}, {"frames": 2, "zoom": 2, "about_px": [0, 0]}])";
  r = run_cli_bin(pcp + " --amort 3 --mode horizontal --camera-path sum-path.json --out am.png --summary am.json");
  ASSERT_EQ(r.code, 0) << r.err;
  // Pans of (2, 1) three times, then two zooms by 2 about (0, 0): offset (6, 3) * 4, zoom 4.
  EXPECT_NE(r.err.find("amortized level 3 horizontal, 5 frames, last camera zoom 4 offset 24,12 px\n"), std::string::npos)
      << r.err;
  j = read_json(scratch() / "am.json");
  EXPECT_EQ(j["level"]["camera"]["zoom"], 4.0);
  EXPECT_EQ(j["level"]["camera"]["offset_px"], nlohmann::json::parse("[24.0, 12.0]"));
  r = run_cli_bin(pcp + " --amort auto --target-fps 5000 --min-level 2 --max-level 3 --frames 6 --out am.png --summary am.json");
  ASSERT_EQ(r.code, 0) << r.err;
  j = read_json(scratch() / "am.json");
  EXPECT_EQ(j["level"]["auto"], true);
  EXPECT_EQ(j["level"]["frames"], 6);
  EXPECT_NE(r.err.find("amortized auto, last level " + std::to_string(j["level"]["level"].get<int>())), std::string::npos)
      << r.err;

  fs::create_directories(scratch() / "sumjobs");
  std::ofstream(scratch() / "sumjobs" / "jobs.json")
      << R"([{"data": "../sum.csv", "x": "u", "y": "v", "x-range": "0,10", "y-range": "0,10", "summary": "j0.json"},
             {"data": "../part.csv", "plot": "pcp", "columns": ["p", "q", "r"], "out": "j1.png", "summary": "j1.json"}])";
  write_sum_csv(scratch() / "sum.csv");
  write_part_csv(scratch() / "part.csv");
  r = run_cli_bin("batch sumjobs/jobs.json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("scatter of sumjobs/../sum.csv: 10 rows read, 5 drawn"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("pcp of sumjobs/../part.csv: 6 rows read, 2 drawn"), std::string::npos) << r.err;
  EXPECT_EQ(read_json(scratch() / "sumjobs" / "j0.json")["rows"]["out_of_range"], 2);
  EXPECT_EQ(read_json(scratch() / "sumjobs" / "j1.json")["rows"]["partly_drawn"], 2);
  fs::remove(scratch() / "sumjobs" / "j0.json");
  r = run_cli_bin("batch sumjobs/jobs.json --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("rows read"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(scratch() / "sumjobs" / "j0.json"));
}

// --delimiter end to end: the same picture from a ';'-, a tab- and a gzip ';'-separated copy of a
// comma file; in a batch, a job with another delimiter reads its own table of the same file.
TEST(CliData, DelimiterEndToEnd) {
  const std::string text = slurp(kData + "iris.csv");
  auto with = [&](char d) {
    std::string t = text;
    for (char& c : t)
      if (c == ',') c = d;
    return t;
  };
  std::ofstream(scratch() / "iris-semi.csv") << with(';');
  std::ofstream(scratch() / "iris-tab.csv") << with('\t');
  {
    const std::string semi = with(';');
    gzFile g = gzopen((scratch() / "iris-semi.csv.gz").c_str(), "wb");
    ASSERT_NE(g, nullptr);
    gzwrite(g, semi.data(), unsigned(semi.size()));
    gzclose(g);
  }
  const std::string view = " --x petal_length --y sepal_width --color-by species --size 60x40 --quiet";
  CliRun ref = run_cli_bin("render --data " + kData + "iris.csv" + view + " --out d0.png");
  ASSERT_EQ(ref.code, 0) << ref.err;
  int k = 1;
  for (auto [file, delim] : std::vector<std::pair<std::string, std::string>>{
           {"iris-semi.csv", "';'"}, {"iris-tab.csv", "tab"}, {"iris-tab.csv", "'\\t'"}, {"iris-semi.csv.gz", "';'"}}) {
    std::string out = "d";   // (not "d" + to_string: GCC 12 warns -Wrestrict on it, wrongly)
    out += std::to_string(k++) + ".png";
    CliRun r = run_cli_bin("render --data " + file + " --delimiter " + delim + view + " --out " + out);
    ASSERT_EQ(r.code, 0) << file << " " << delim << ": " << r.err;
    EXPECT_TRUE(slurp(scratch() / out) == slurp(scratch() / "d0.png")) << file << " " << delim;
  }
  // A job that reads the file as ';'-separated and one that reads it as one column (--delimiter ',').
  std::ofstream(scratch() / "delim-jobs.json")
      << R"([{"data": "iris-semi.csv", "delimiter": ";", "x": "petal_length", "y": "sepal_width", "summary": "dj0.json"},
             {"data": "iris-semi.csv", "delimiter": ",", "plot": "scatter", "x": "sepal_length;sepal_width;petal_length;petal_width;species",
              "y": "sepal_length;sepal_width;petal_length;petal_width;species", "summary": "dj1.json"}])";
  CliRun b = run_cli_bin("batch delim-jobs.json --quiet");
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(read_json(scratch() / "dj0.json")["rows"]["drawn"], 150);
  EXPECT_EQ(read_json(scratch() / "dj1.json")["axes"][0]["column"], "sepal_length;sepal_width;petal_length;petal_width;species");
}

// A positive pan_px moves the picture right and down, by whole native pixels per frame; --amort 1
// with a camera path renders the native image of its last camera, which an amortized render of the
// same path equals once the camera has rested a cycle. --frame-out makes its folder.
TEST(CliAmortized, PanMovesThePictureRightAndDownAndAmort1IsTheNativeLastView) {
  const int W = 97, H = 61;
  const std::string base = "render --data " + kData + "flights-100k.csv --x distance --y delay --size 97x61 --quiet";
  std::ofstream(scratch() / "pan.json") << R"([{"frames": 2, "pan_px": [3, 2]}])";
  std::ofstream(scratch() / "pan-rest.json") << R"([{"frames": 2, "pan_px": [3, 2]}, {"frames": 9}])";
  CliRun n = run_cli_bin(base + " --aggregate pan-native.npy");
  CliRun a1 = run_cli_bin(base + " --amort 1 --camera-path pan.json --aggregate pan-a1.npy");
  CliRun a1r = run_cli_bin(base + " --amort 1 --camera-path pan-rest.json --aggregate pan-a1r.npy");
  CliRun a3 = run_cli_bin(base + " --amort 3 --camera-path pan-rest.json --aggregate pan-a3.npy --frame-out 'made/deeper/f%02d.png'");
  ASSERT_EQ(n.code + a1.code + a1r.code + a3.code, 0) << n.err << a1.err << a1r.err << a3.err;
  const std::vector<float> native = read_aggregate(scratch() / "pan-native.npy"), moved = read_aggregate(scratch() / "pan-a1.npy");
  ASSERT_EQ(native.size(), std::size_t(W * H));
  ASSERT_EQ(moved.size(), native.size());
  // Two frames of (3, 2): the native picture 6 pixels to the right and 4 down, nothing where it came from.
  double kept = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float want = x >= 6 && y >= 4 ? native[(y - 4) * W + (x - 6)] : 0.0f;
      ASSERT_EQ(moved[y * W + x], want) << x << "," << y;
      kept += want;
    }
  EXPECT_GT(kept, 1000.0);
  EXPECT_TRUE(slurp(scratch() / "pan-a1r.npy") == slurp(scratch() / "pan-a1.npy"));   // the rest holds the camera
  EXPECT_TRUE(slurp(scratch() / "pan-a3.npy") == slurp(scratch() / "pan-a1.npy"));    // 9 = 3 x 3 frames at rest
  for (int f = 0; f < 11; ++f) {
    char name[16];
    std::snprintf(name, sizeof name, "f%02d.png", f);
    EXPECT_TRUE(fs::exists(scratch() / "made" / "deeper" / name)) << name;
  }
}
