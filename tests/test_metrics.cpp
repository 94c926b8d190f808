// Image metrics against trusted references: the Sharma, Wu & Dalal (2005) CIEDE2000 test pairs, and
// scikit-image 0.19 (Debian's python3-skimage, run as a child process) on image pairs of several
// kinds: SSIM within 1e-6, mean Delta E within 0.02 (skimage rounds its RGB -> XYZ matrix).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "amort/metrics.h"
#include "host/error.h"
#include "host/image_io.h"

using namespace amortile;
namespace fs = std::filesystem;

namespace {

fs::path scratch() {
  static fs::path p = [] {
    fs::path d = fs::temp_directory_path() / ("amortile_test_metrics_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return p;
}

std::map<std::string, double> parse_kv(const std::string& text) {
  std::map<std::string, double> kv;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    auto eq = line.find('=');
    if (eq != std::string::npos) kv[line.substr(0, eq)] = std::stod(line.substr(eq + 1));
  }
  return kv;
}

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  int status = pclose(p);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd << "\n" << out;
  return out;
}

// scikit-image's metrics of each (a, b) pair, in one Python process.
std::vector<std::map<std::string, double>> skimage(const std::vector<std::pair<fs::path, fs::path>>& files) {
  std::string cmd = "/usr/bin/python3 " AMORTILE_SOURCE_DIR "/tests/tools/skimage_metrics.py";
  for (auto& [a, b] : files) cmd += " '" + a.string() + "' '" + b.string() + "'";
  std::vector<std::map<std::string, double>> out;
  std::string text = run(cmd + " 2>&1"), block;
  for (std::size_t pos = 0, end; (end = text.find("--\n", pos)) != std::string::npos; pos = end + 3)
    out.push_back(parse_kv(text.substr(pos, end - pos)));
  EXPECT_EQ(out.size(), files.size()) << text;
  out.resize(files.size());
  return out;
}

RgbaImage image(int w, int h) { return blank_image(w, h, 255); }   // opaque white

std::uint8_t clamp8(double v) { return (std::uint8_t)std::lround(std::min(255.0, std::max(0.0, v))); }

// Image pairs of different kinds: (reference, test).
std::vector<std::pair<std::string, std::pair<RgbaImage, RgbaImage>>> pairs() {
  std::vector<std::pair<std::string, std::pair<RgbaImage, RgbaImage>>> out;
  std::mt19937 rng(11);
  const int W = 97, H = 61;
  // 1. A smooth colour gradient against the same with noise.
  {
    RgbaImage a = image(W, H), b = image(W, H);
    std::normal_distribution<double> n(0, 6);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        std::size_t i = ((std::size_t)y * W + x) * 4;
        double v[3] = {255.0 * x / W, 255.0 * y / H, 128 + 100 * std::sin(x * 0.2)};
        for (int c = 0; c < 3; ++c) {
          a.pixels[i + c] = clamp8(v[c]);
          b.pixels[i + c] = clamp8(v[c] + n(rng));
        }
      }
    out.push_back({"gradient+noise", {a, b}});
  }
  // 2. Random pixels against the same shifted by one pixel (low SSIM).
  {
    RgbaImage a = image(W, H), b = image(W, H);
    for (std::size_t i = 0; i < a.pixels.size(); ++i)
      if (i % 4 != 3) a.pixels[i] = (std::uint8_t)(rng() & 255);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c)
          b.pixels[((std::size_t)y * W + x) * 4 + c] = a.pixels[((std::size_t)y * W + (x + 1) % W) * 4 + c];
    out.push_back({"random+shift", {a, b}});
  }
  // 3. A density-plot-like image (sparse bright lines on black) against a 2x nearest upscale of
  //    its even pixels (what a low-resolution frame looks like).
  {
    RgbaImage a = image(W, H), b = image(W, H);
    for (std::size_t i = 0; i < a.pixels.size(); ++i)
      if (i % 4 != 3) a.pixels[i] = 0;
    for (int k = 0; k < 40; ++k) {
      double y0 = rng() % H, y1 = rng() % H;
      for (int x = 0; x < W; ++x) {
        int y = (int)std::lround(y0 + (y1 - y0) * x / (W - 1));
        std::size_t i = ((std::size_t)y * W + x) * 4;
        a.pixels[i] = clamp8(a.pixels[i] + 60);
        a.pixels[i + 1] = clamp8(a.pixels[i + 1] + 25);
        a.pixels[i + 2] = clamp8(a.pixels[i + 2] + 5);
      }
    }
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c)
          b.pixels[((std::size_t)y * W + x) * 4 + c] = a.pixels[((std::size_t)(y / 2 * 2) * W + x / 2 * 2) * 4 + c];
    out.push_back({"lines+nearest", {a, b}});
  }
  // 4. A colour cast: every pixel's blue raised by 9 (Delta E near the thresholds).
  {
    RgbaImage a = out[0].second.first, b = a;
    for (std::size_t i = 2; i < b.pixels.size(); i += 4) b.pixels[i] = clamp8(b.pixels[i] + 9);
    out.push_back({"blue cast", {a, b}});
  }
  // 5. Saturated primaries against greys (large Delta E, hue-sensitive CIEDE2000).
  {
    RgbaImage a = image(33, 21), b = image(33, 21);
    for (int y = 0; y < 21; ++y)
      for (int x = 0; x < 33; ++x) {
        std::size_t i = ((std::size_t)y * 33 + x) * 4;
        int k = (x / 3 + y / 3) % 6;
        const std::uint8_t prim[6][3] = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {255, 255, 0}, {0, 255, 255}, {255, 0, 255}};
        for (int c = 0; c < 3; ++c) a.pixels[i + c] = prim[k][c];
        std::uint8_t g = (std::uint8_t)(rng() & 255);
        for (int c = 0; c < 3; ++c) b.pixels[i + c] = (std::uint8_t)(g / (c + 1));
      }
    out.push_back({"primaries vs greys", {a, b}});
  }
  // 6. Identical images: SSIM exactly 1, Delta E 0.
  out.push_back({"identical", {out[2].second.first, out[2].second.first}});
  return out;
}

}  // namespace

TEST(Metrics, Ciede2000MatchesTheSharmaTestPairs) {
  std::ifstream in(AMORTILE_SOURCE_DIR "/tests/data/ciede2000-sharma2005.txt");
  std::string line;
  int pairs = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    int id;
    Lab x, y;
    double want;
    s >> id >> x.L >> x.a >> x.b >> y.L >> y.a >> y.b >> want;
    ASSERT_TRUE(s) << line;
    // The table gives 4 decimals; the formula is symmetric.
    EXPECT_NEAR(delta_e2000(x, y), want, 5e-5) << "pair " << id;
    EXPECT_NEAR(delta_e2000(y, x), want, 5e-5) << "pair " << id << " swapped";
    ++pairs;
  }
  EXPECT_EQ(pairs, 34);
  // METRICS.md: pair 1 has Delta E*ab 4.0011.
  EXPECT_NEAR(delta_e76({50, 2.6772, -79.7751}, {50, 0, -82.7485}), 4.0011, 5e-5);
}

TEST(Metrics, SrgbToLabHandValues) {
  // White is L* 100, a* = b* = 0 (the matrix rows sum to the white point); black is 0.
  Lab w = srgb8_to_lab(255, 255, 255), k = srgb8_to_lab(0, 0, 0);
  EXPECT_NEAR(w.L, 100, 1e-4);
  EXPECT_NEAR(w.a, 0, 1e-3);
  EXPECT_NEAR(w.b, 0, 1e-3);
  EXPECT_EQ(k.L, 0);
  // sRGB 8 on the linear segment: c = 8/255 / 12.92 = 0.0024281; Y = c; f = Y/(3 (6/29)^2) + 4/29;
  // L* = 116 f - 16 = 903.2963 Y = 2.1933.
  EXPECT_NEAR(srgb8_to_lab(8, 8, 8).L, 903.296296 * (8.0 / 255 / 12.92), 1e-4);
}

TEST(Metrics, SsimAndDeltaEMatchScikitImage) {
  auto ps = pairs();
  std::vector<std::pair<fs::path, fs::path>> files;
  for (std::size_t n = 0; n < ps.size(); ++n) {
    files.push_back({scratch() / ("a" + std::to_string(n) + ".png"), scratch() / ("b" + std::to_string(n) + ".png")});
    write_image(files.back().first.string(), ps[n].second.first);
    write_image(files.back().second.string(), ps[n].second.second);
  }
  auto refs = skimage(files);
  for (std::size_t n = 0; n < ps.size(); ++n) {
    const std::string& name = ps[n].first;
    auto& ref = refs[n];
    ASSERT_EQ(ref.size(), 5u) << name;
    ImageComparison got = compare_images(read_image(files[n].first.string()), read_image(files[n].second.string()));
    EXPECT_NEAR(got.ssim, ref["ssim"], 1e-6) << name;
    EXPECT_NEAR(got.delta_e76_mean, ref["delta_e76_mean"], 0.02) << name;
    EXPECT_NEAR(got.delta_e00_mean, ref["delta_e00_mean"], 0.02) << name;
    // Shares count pixels on either side of a threshold, which the rounded matrix can move.
    EXPECT_NEAR(got.share_de76_ge2, ref["share_de76_ge2"], 0.01) << name;
    EXPECT_NEAR(got.share_de76_ge4, ref["share_de76_ge4"], 0.01) << name;
    std::printf("%-20s ssim %.9f (skimage %.9f)  dE76 %.4f (%.4f)  dE00 %.4f (%.4f)\n", name.c_str(), got.ssim,
                ref["ssim"], got.delta_e76_mean, ref["delta_e76_mean"], got.delta_e00_mean, ref["delta_e00_mean"]);
    if (name == "identical") {
      EXPECT_EQ(got.ssim, 1.0);
      EXPECT_EQ(got.delta_e76_mean, 0.0);
    }
  }
  EXPECT_GE(ps.size(), 5u);
}

TEST(Metrics, CompareCommandPrintsTheMetricsAndWritesTheClasses) {
  auto ps = pairs();
  const fs::path a = scratch() / "ca.png", b = scratch() / "cb.png", d = scratch() / "cd.png";
  write_image(a.string(), ps[0].second.first);
  write_image(b.string(), ps[0].second.second);
  const std::string bin = AMORTILE_BIN;
  auto kv = parse_kv(run(bin + " compare '" + a.string() + "' '" + b.string() + "' --diff '" + d.string() + "'"));
  ImageComparison want = compare_images(ps[0].second.first, ps[0].second.second);
  ASSERT_EQ(kv.size(), 5u);
  EXPECT_NEAR(kv["ssim"], want.ssim, 1e-9);
  EXPECT_NEAR(kv["delta_e76_mean"], want.delta_e76_mean, 1e-8);
  EXPECT_NEAR(kv["delta_e00_mean"], want.delta_e00_mean, 1e-8);
  EXPECT_NEAR(kv["share_de76_ge2"], want.share_de76_ge2, 1e-9);
  RgbaImage classes = read_image(d.string());
  EXPECT_EQ(classes.pixels, delta_e_classes(want.delta_e76, want.width, want.height).pixels);
  // Bad input: exit 1, a message naming the problem, no diff image.
  const fs::path small = scratch() / "small.png", d2 = scratch() / "cd2.png";
  write_image(small.string(), image(20, 20));
  for (std::string args : {"'" + a.string() + "' '" + small.string() + "'", "'" + a.string() + "' nope.png",
                           "'" + a.string() + "'", "'" + a.string() + "' '" + b.string() + "' --frobnicate 1",
                           "'" + a.string() + "' '" + b.string() + "' --background transparent"}) {
    int status = std::system((bin + " compare " + args + " --diff '" + d2.string() + "' > /dev/null 2>&1").c_str());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << args;
    EXPECT_FALSE(fs::exists(d2)) << args;
  }
}

TEST(Metrics, AlphaIsCompositedOverTheBackground) {
  RgbaImage a = image(16, 12), b = image(16, 12);
  for (std::size_t i = 0; i < a.pixels.size(); i += 4) {
    a.pixels[i] = 200;
    a.pixels[i + 3] = 0;   // fully transparent: white over a white background
    b.pixels[i] = b.pixels[i + 1] = b.pixels[i + 2] = 255;
  }
  ImageComparison c = compare_images(a, b);
  EXPECT_EQ(c.delta_e76_mean, 0.0);
  EXPECT_EQ(c.ssim, 1.0);
  // Half transparent red over black: (255 * 128 + 0 * 127 + 127) / 255 = 128.
  RgbaImage h = image(1, 1);
  h.pixels = {255, 0, 0, 128};
  const std::uint8_t black[3] = {0, 0, 0};
  EXPECT_EQ(composite_rgb(h, black), (std::vector<std::uint8_t>{128, 0, 0}));
  EXPECT_THROW(compare_images(image(16, 12), image(16, 13)), InputError);
  EXPECT_THROW(compare_images(image(10, 12), image(10, 12)), InputError);   // smaller than the window
}

TEST(Metrics, ClassificationImageFollowsTheThresholds) {
  std::vector<float> de = {0.0f, 0.5f, 1.999f, 2.0f, 3.99f, 4.0f, 40.0f};
  RgbaImage c = delta_e_classes(de, 7, 1);
  auto px = [&](int i) { return std::vector<int>(c.pixels.begin() + i * 4, c.pixels.begin() + i * 4 + 4); };
  const std::vector<int> none = {0, 0, 0, 0}, blue = {0x1f, 0x77, 0xb4, 255}, orange = {0xff, 0x7f, 0x0e, 255},
                         red = {0xd6, 0x27, 0x28, 255};
  EXPECT_EQ(px(0), none);
  EXPECT_EQ(px(1), blue);
  EXPECT_EQ(px(2), blue);
  EXPECT_EQ(px(3), orange);
  EXPECT_EQ(px(4), orange);
  EXPECT_EQ(px(5), red);
  EXPECT_EQ(px(6), red);
}

#include "bench/synthetic.h"

TEST(Synthetic, TheStudysTableIsTheSameOnEveryRun) {
  // SplitMix64's first output for seed 0 is 0xe220a8397b1dcdaf (Vigna's reference generator).
  EXPECT_EQ(amortile::bench::splitmix64(0), 0xe220a8397b1dcdafull);
  Table a = amortile::bench::synthetic_table(5000, 3), b = amortile::bench::synthetic_table(5000, 3);
  ASSERT_EQ(a.columns.size(), 4u);
  for (std::size_t c = 0; c < 4; ++c) {
    EXPECT_EQ(a.columns[c].values, b.columns[c].values);
    for (float v : a.columns[c].values) ASSERT_TRUE(std::isfinite(v));
  }
  // Eight clusters in c0: centres 0..7 with offsets within +-1.2.
  for (float v : a.columns[0].values) {
    EXPECT_GE(v, -1.2f);
    EXPECT_LE(v, 8.2f);
  }
  EXPECT_NE(amortile::bench::synthetic_table(10, 4).columns[0].values, amortile::bench::synthetic_table(10, 3).columns[0].values);
}
