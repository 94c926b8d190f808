// Shading: transfer functions, colormap lookup, backgrounds and categorical mixing, against cases
// worked out by hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

#include "host/error.h"
#include "raster/shade.h"

namespace amortile {
namespace {

using Rgb = std::array<std::uint8_t, 3>;

struct Px {
  int r, g, b, a;
  bool operator==(const Px&) const = default;
};
std::ostream& operator<<(std::ostream& os, const Px& p) {
  return os << "(" << p.r << "," << p.g << "," << p.b << "," << p.a << ")";
}

Px px(const RgbaImage& img, int x, int y) {
  const std::size_t i = (static_cast<std::size_t>(y) * img.width + x) * 4;
  return {img.pixels[i], img.pixels[i + 1], img.pixels[i + 2], img.pixels[i + 3]};
}
Px opaque(const Rgb& c) { return {c[0], c[1], c[2], 255}; }

ShadeOptions opts(How how, const std::string& cmap, Rgba bg = {0, 0, 0, 0}) {
  ShadeOptions o;
  o.how = how;
  o.cmap = cmap;
  o.background = bg;
  return o;
}

TEST(Colormap, EndpointsMatchPublishedValues) {
  EXPECT_EQ(colormap("viridis")[0], (Rgb{68, 1, 84}));
  EXPECT_EQ(colormap("viridis")[255], (Rgb{253, 231, 37}));
  EXPECT_EQ(colormap("fire")[0], (Rgb{0, 0, 0}));
  EXPECT_EQ(colormap("fire")[255], (Rgb{255, 255, 255}));
  // matplotlib's float tables * 255, rounded: inferno[0] = (0.001462, 0.000466, 0.013866),
  // inferno[255] = (0.988362, 0.998364, 0.644924); plasma[0] = (0.050383, 0.029803, 0.527975).
  EXPECT_EQ(colormap("inferno")[0], (Rgb{0, 0, 4}));
  EXPECT_EQ(colormap("inferno")[255], (Rgb{252, 255, 164}));
  EXPECT_EQ(colormap("plasma")[0], (Rgb{13, 8, 135}));
  EXPECT_EQ(colormap("magma")[255], (Rgb{252, 253, 191}));
  EXPECT_EQ(colormap("greys")[0], (Rgb{255, 255, 255}));
  EXPECT_EQ(colormap("greys")[255], (Rgb{0, 0, 0}));
  for (const char* name : {"viridis", "inferno", "magma", "plasma", "fire", "greys", "blues"})
    EXPECT_EQ(colormap(name).size(), 256u) << name;
}

TEST(Colormap, FireGoesThroughRedAndYellow) {
  // colorcet's fire: black -> red -> yellow -> white; red dominates early, blue comes last.
  const auto& fire = colormap("fire");
  EXPECT_GT(fire[64][0], 100);
  EXPECT_LT(fire[64][2], 20);
  EXPECT_EQ(fire[192][0], 255);
  EXPECT_GT(fire[192][1], 120);
  for (int i = 1; i < 256; ++i) EXPECT_GE(fire[i][0], fire[i - 1][0]) << i;
}

TEST(Colormap, NamesAreCaseInsensitiveWithGreyAliases) {
  EXPECT_EQ(&colormap("Viridis"), &colormap("viridis"));
  EXPECT_EQ(&colormap("gray"), &colormap("greys"));
  EXPECT_EQ(&colormap("GREY"), &colormap("greys"));
}

TEST(Colormap, UnknownNameListsChoices) {
  try {
    colormap("jet");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("jet"), std::string::npos) << m;
    EXPECT_NE(m.find("viridis"), std::string::npos) << m;
    EXPECT_NE(m.find("fire"), std::string::npos) << m;
  }
}

TEST(Shade, LinearHandCase) {
  // Values 0, 1, 2, 4: 0 is empty; span 1..4, so t = 0, 1/3, 1 -> colormap positions 0, 85, 255.
  const auto& v = colormap("viridis");
  const RgbaImage img = shade({0, 1, 2, 4}, 4, 1, opts(How::Linear, "viridis"));
  ASSERT_EQ(img.width, 4);
  ASSERT_EQ(img.height, 1);
  ASSERT_EQ(img.pixels.size(), 16u);
  EXPECT_EQ(px(img, 0, 0), (Px{0, 0, 0, 0}));
  EXPECT_EQ(px(img, 1, 0), opaque(v[0]));
  EXPECT_EQ(px(img, 2, 0), opaque(v[85]));
  EXPECT_EQ(px(img, 3, 0), opaque(v[255]));
}

TEST(Shade, LinearInterpolatesBetweenEntries) {
  // Span 1..3: t(2) = 0.5 -> position 127.5, halfway between entries 127 and 128 (rounded).
  const auto& v = colormap("viridis");
  const RgbaImage img = shade({1, 2, 3}, 3, 1, opts(How::Linear, "viridis"));
  const Px mid = px(img, 1, 0);
  for (int c = 0; c < 3; ++c) {
    const double expect = (v[127][c] + v[128][c]) / 2.0;
    const int got = c == 0 ? mid.r : c == 1 ? mid.g : mid.b;
    EXPECT_LE(std::abs(got - expect), 0.5) << "channel " << c;
  }
}

TEST(Shade, LogHandCase) {
  // vmin = 1: log1p(e - 1) = 1, log1p(e^3 - 1) = 3, so t = 0, 1/3, 1 -> positions 0, 85, 255.
  // (Linear would give t = (e-1)/(e^3-1) = 0.09 for the middle pixel.)
  const auto& m = colormap("magma");
  const float e = std::exp(1.0f);
  const RgbaImage img = shade({0, 1, e, e * e * e}, 4, 1, opts(How::Log, "magma"));
  EXPECT_EQ(px(img, 0, 0), (Px{0, 0, 0, 0}));
  EXPECT_EQ(px(img, 1, 0), opaque(m[0]));
  EXPECT_EQ(px(img, 2, 0), opaque(m[85]));
  EXPECT_EQ(px(img, 3, 0), opaque(m[255]));
}

TEST(Shade, CbrtHandCase) {
  // vmin = 5: cbrt(6 - 5) = 1, cbrt(32 - 5) = 3, so t = 0, 1/3, 1.
  const auto& p = colormap("plasma");
  const RgbaImage img = shade({5, 0, 6, 32}, 2, 2, opts(How::Cbrt, "plasma"));
  EXPECT_EQ(px(img, 0, 0), opaque(p[0]));
  EXPECT_EQ(px(img, 1, 0), (Px{0, 0, 0, 0}));
  EXPECT_EQ(px(img, 0, 1), opaque(p[85]));
  EXPECT_EQ(px(img, 1, 1), opaque(p[255]));
}

TEST(Shade, EqHistHandCase) {
  // Non-zero values 1,1,2,5,5,5,9 (N = 7): cumulative counts 2, 3, 6, 7.
  // t = (cum - 2) / (7 - 2): t(1) = 0, t(2) = 1/5, t(5) = 4/5, t(9) = 1 -> positions 0, 51, 204, 255.
  const auto& f = colormap("fire");
  const std::vector<float> values = {5, 0, 1, 9, 2, 5, 1, 5};
  const RgbaImage img = shade(values, 4, 2, opts(How::EqHist, "fire"));
  const Px expect[8] = {opaque(f[204]), {0, 0, 0, 0}, opaque(f[0]),   opaque(f[255]),
                        opaque(f[51]),  opaque(f[204]), opaque(f[0]), opaque(f[204])};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(px(img, i % 4, i / 4), expect[i]) << "pixel " << i;
}

TEST(Shade, EqHistMatchesRankReferenceOnRandomData) {
  // Random values with many ties; greys is strictly darker towards its end, so compare the
  // resulting order of brightness with the order of the values and check ties share a colour.
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> level(0, 40);
  const int w = 97, h = 53;
  std::vector<float> values(w * h);
  for (float& v : values) {
    const int l = level(rng);
    v = l < 10 ? 0.0f : std::pow(1.7f, static_cast<float>(l - 10)) * 0.01f;
  }
  const RgbaImage img = shade(values, w, h, opts(How::EqHist, "greys"));
  std::vector<int> idx;
  for (int i = 0; i < w * h; ++i)
    if (values[i] != 0.0f) idx.push_back(i);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return values[a] < values[b]; });
  const auto& g = colormap("greys");
  EXPECT_EQ(img.pixels[idx.front() * 4], g[0][0]);
  EXPECT_EQ(img.pixels[idx.back() * 4], g[255][0]);
  for (std::size_t k = 1; k < idx.size(); ++k) {
    const int prev = img.pixels[idx[k - 1] * 4], cur = img.pixels[idx[k] * 4];
    if (values[idx[k]] == values[idx[k - 1]]) EXPECT_EQ(cur, prev);
    else EXPECT_LE(cur, prev);
  }
  // Reference t for one value, from ranks: the value at the median position.
  const float probe = values[idx[idx.size() / 2]];
  const auto n = static_cast<double>(idx.size());
  const double cmin = static_cast<double>(std::count(values.begin(), values.end(), values[idx.front()]));
  const double cum = static_cast<double>(
      std::count_if(values.begin(), values.end(), [&](float v) { return v != 0.0f && v <= probe; }));
  const double pos = (cum - cmin) / (n - cmin) * 255.0;
  const int lo = static_cast<int>(pos);
  const double expect = g[lo][0] + (pos - lo) * (g[std::min(lo + 1, 255)][0] - g[lo][0]);
  EXPECT_LE(std::abs(img.pixels[idx[idx.size() / 2] * 4] - expect), 0.5 + 1e-9);
}

TEST(Shade, EqualValuesMapToTopOfColormap) {
  const auto& v = colormap("viridis");
  for (How how : {How::Linear, How::Log, How::Cbrt, How::EqHist}) {
    const RgbaImage img = shade({0, 3, 3, 0}, 2, 2, opts(how, "viridis"));
    EXPECT_EQ(px(img, 0, 0), (Px{0, 0, 0, 0}));
    EXPECT_EQ(px(img, 1, 0), opaque(v[255]));
    EXPECT_EQ(px(img, 0, 1), opaque(v[255]));
  }
}

TEST(Shade, BackgroundShowsThroughZeroAndNan) {
  const auto& f = colormap("fire");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const RgbaImage img =
      shade({0, nan, 2, 4, 0, 0}, 3, 2, opts(How::Linear, "fire", parse_color("#102030")));
  EXPECT_EQ(px(img, 0, 0), (Px{16, 32, 48, 255}));
  EXPECT_EQ(px(img, 1, 0), (Px{16, 32, 48, 255}));
  EXPECT_EQ(px(img, 2, 0), opaque(f[0]));
  EXPECT_EQ(px(img, 0, 1), opaque(f[255]));
  EXPECT_EQ(px(img, 1, 1), (Px{16, 32, 48, 255}));
  EXPECT_EQ(px(img, 2, 1), (Px{16, 32, 48, 255}));
}

TEST(Shade, AllEmptyIsAllBackground) {
  const RgbaImage img = shade(std::vector<float>(6, 0.0f), 3, 2, opts(How::EqHist, "fire", {1, 2, 3, 4}));
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) EXPECT_EQ(px(img, x, y), (Px{1, 2, 3, 4}));
}

TEST(Shade, RowZeroIsTopAndLayoutIsRowMajor) {
  // Only the value at x = 2, y = 0 (index 2) is set: it must land in the first row, third pixel.
  const RgbaImage img = shade({0, 0, 7, 0, 0, 0}, 3, 2, opts(How::Linear, "fire"));
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) EXPECT_EQ(px(img, x, y).a, (x == 2 && y == 0) ? 255 : 0) << x << "," << y;
}

TEST(Shade, WrongSizeThrows) {
  EXPECT_THROW(shade({1, 2, 3}, 2, 2, opts(How::Linear, "fire")), std::invalid_argument);
  EXPECT_THROW(shade({1}, 1, 1, opts(How::Linear, "nope")), InputError);
}

TEST(ParseHow, NamesAndErrors) {
  EXPECT_EQ(parse_how("linear"), How::Linear);
  EXPECT_EQ(parse_how("LOG"), How::Log);
  EXPECT_EQ(parse_how("cbrt"), How::Cbrt);
  EXPECT_EQ(parse_how("eq_hist"), How::EqHist);
  try {
    parse_how("sqrt");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("sqrt"), std::string::npos) << m;
    EXPECT_NE(m.find("eq_hist"), std::string::npos) << m;
  }
}

TEST(ParseColor, AcceptedForms) {
  auto same = [](Rgba a, Rgba b) { return a.r == b.r && a.g == b.g && a.b == b.b && a.a == b.a; };
  EXPECT_TRUE(same(parse_color("#ff8000"), {255, 128, 0, 255}));
  EXPECT_TRUE(same(parse_color("#FF800080"), {255, 128, 0, 128}));
  EXPECT_TRUE(same(parse_color("#0a0B0c"), {10, 11, 12, 255}));
  EXPECT_TRUE(same(parse_color("transparent"), {0, 0, 0, 0}));
  EXPECT_TRUE(same(parse_color("black"), {0, 0, 0, 255}));
  EXPECT_TRUE(same(parse_color("White"), {255, 255, 255, 255}));
  EXPECT_TRUE(same(parse_color("red"), {255, 0, 0, 255}));
  EXPECT_TRUE(same(parse_color("green"), {0, 128, 0, 255}));
  EXPECT_TRUE(same(parse_color("blue"), {0, 0, 255, 255}));
  EXPECT_TRUE(same(parse_color("gray"), {128, 128, 128, 255}));
}

TEST(ParseColor, ErrorsNameTheValueAndTheForms) {
  for (const char* bad : {"#12345", "#1234567", "#gg0000", "purple", "", "ff0000", "#ff00zz80"}) {
    try {
      parse_color(bad);
      ADD_FAILURE() << "expected InputError for \"" << bad << "\"";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(std::string("\"") + bad + "\""), std::string::npos) << m;
      EXPECT_NE(m.find("#rrggbb"), std::string::npos) << m;
      EXPECT_NE(m.find("transparent"), std::string::npos) << m;
    }
  }
}

TEST(CategoryColors, Sets1to3OrderAndCycling) {
  const auto c = category_colors(23);
  ASSERT_EQ(c.size(), 23u);
  EXPECT_EQ(c[0].r, 0xe4); EXPECT_EQ(c[0].g, 0x1a); EXPECT_EQ(c[0].b, 0x1c); EXPECT_EQ(c[0].a, 255);
  EXPECT_EQ(c[1].r, 0x37); EXPECT_EQ(c[1].g, 0x7e); EXPECT_EQ(c[1].b, 0xb8);
  EXPECT_EQ(c[9].r, 0x66); EXPECT_EQ(c[9].g, 0xc2); EXPECT_EQ(c[9].b, 0xa5);
  EXPECT_EQ(c[21].r, 0xff); EXPECT_EQ(c[21].g, 0xed); EXPECT_EQ(c[21].b, 0x6f);
  EXPECT_EQ(c[22].r, c[0].r); EXPECT_EQ(c[22].g, c[0].g); EXPECT_EQ(c[22].b, c[0].b);
  EXPECT_TRUE(category_colors(0).empty());
}

// Three pixels: empty; 3 x red + 1 x blue (total 4); 1 x blue (total 1). Linear over totals {4, 1}:
// alpha(4) = 255, alpha(1) = min_alpha = 40. Mixed colour of pixel 1: (3*255/4, 0, 1*255/4) =
// (191.25, 0, 63.75) -> (191, 0, 64).
const std::vector<std::vector<float>> kCats = {{0, 3, 0}, {0, 1, 1}};
const std::vector<Rgba> kRedBlue = {{255, 0, 0, 255}, {0, 0, 255, 255}};

TEST(ShadeCategorical, MixOnTransparentBackground) {
  const RgbaImage img = shade_categorical(kCats, 3, 1, kRedBlue, opts(How::Linear, "fire"));
  EXPECT_EQ(px(img, 0, 0), (Px{0, 0, 0, 0}));
  EXPECT_EQ(px(img, 1, 0), (Px{191, 0, 64, 255}));
  EXPECT_EQ(px(img, 2, 0), (Px{0, 0, 255, 40}));
}

TEST(ShadeCategorical, MixOverOpaqueBackground) {
  // Pixel 2 over white with alpha 40/255: r = g = 255 * (1 - 40/255) = 215, b = 255.
  const RgbaImage img = shade_categorical(kCats, 3, 1, kRedBlue, opts(How::Linear, "fire", {255, 255, 255, 255}));
  EXPECT_EQ(px(img, 0, 0), (Px{255, 255, 255, 255}));
  EXPECT_EQ(px(img, 1, 0), (Px{191, 0, 64, 255}));
  EXPECT_EQ(px(img, 2, 0), (Px{215, 215, 255, 255}));
}

TEST(ShadeCategorical, MixOverHalfTransparentBackground) {
  // Over (0,0,0,128): out alpha = 40/255 + 128/255 * 215/255 = 0.58009 -> 148;
  // blue = 255 * (40/255) / 0.58009 = 68.95 -> 69.
  const RgbaImage img = shade_categorical(kCats, 3, 1, kRedBlue, opts(How::Linear, "fire", {0, 0, 0, 128}));
  EXPECT_EQ(px(img, 0, 0), (Px{0, 0, 0, 128}));
  EXPECT_EQ(px(img, 2, 0), (Px{0, 0, 69, 148}));
}

TEST(ShadeCategorical, AlphaFollowsTransfer) {
  // Totals 1, e, e^3 under log: log1p(0) = 0, log1p(e - 1) = 1, log1p(e^3 - 1) = 3 -> t = 0, 1/3, 1;
  // alpha = 40 + 215 t = 40, 111.67 (-> 112), 255. (Linear would give t(e) = 0.09 -> alpha 59.)
  const float e = std::exp(1.0f);
  const std::vector<std::vector<float>> cats = {{1, e, e * e * e}};
  const std::vector<Rgba> col = {{10, 20, 30, 255}};
  const RgbaImage img = shade_categorical(cats, 3, 1, col, opts(How::Log, "fire"));
  EXPECT_EQ(px(img, 0, 0), (Px{10, 20, 30, 40}));
  EXPECT_EQ(px(img, 1, 0), (Px{10, 20, 30, 112}));
  EXPECT_EQ(px(img, 2, 0), (Px{10, 20, 30, 255}));
}

// Determinism: the same bytes on any number of threads (parts of the image), for every transfer.
TEST(ShadeCategorical, SameBytesOnAnyNumberOfThreads) {
  std::mt19937 rng(7);
  const int w = 129, h = 41;
  std::vector<std::vector<float>> cats(3, std::vector<float>(w * h, 0.0f));
  for (auto& c : cats)
    for (float& v : c) v = rng() % 3 == 0 ? (float)(rng() % 70000) / (rng() % 2 ? 1.0f : 256.0f) : 0.0f;
  for (How how : {How::EqHist, How::Linear, How::Log, How::Cbrt}) {
    ShadeOptions o = opts(how, "fire", {16, 32, 48, 128});
    o.threads = 1;
    const RgbaImage one = shade_categorical(cats, w, h, category_colors(3), o);
    for (unsigned threads : {2u, 3u, 8u}) {
      o.threads = threads;
      EXPECT_EQ(shade_categorical(cats, w, h, category_colors(3), o).pixels, one.pixels) << how_name(how) << threads;
    }
  }
}

TEST(ShadeCategorical, TooFewColoursOrWrongSize) {
  EXPECT_THROW(shade_categorical(kCats, 3, 1, {kRedBlue[0]}, opts(How::Linear, "fire")), InputError);
  EXPECT_THROW(shade_categorical({{1, 2}}, 3, 1, kRedBlue, opts(How::Linear, "fire")), std::invalid_argument);
}

// eq_hist by brute force: t of a value from its rank among all data values (non-zero and finite),
// cdf(v) = #(data <= v) / N, t = (cdf(v) - cdf(vmin)) / (1 - cdf(vmin)).
struct RankReference {
  std::vector<float> data;
  double n = 0, cmin = 0;
  explicit RankReference(const std::vector<float>& values) {
    for (float v : values)
      if (v != 0.0f && std::isfinite(v)) data.push_back(v);
    std::sort(data.begin(), data.end());
    n = (double)data.size();
    cmin = (double)(std::upper_bound(data.begin(), data.end(), data.front()) - data.begin());
  }
  double t(float v) const {
    const double cum = (double)(std::upper_bound(data.begin(), data.end(), v) - data.begin());
    return (cum - cmin) / (n - cmin);
  }
  // Every data pixel's grey (the red channel of "greys") against the reference; the pixels checked.
  std::size_t check_greys(const std::vector<float>& values, const RgbaImage& img) const {
    const auto& g = colormap("greys");
    std::size_t checked = 0;
    for (std::size_t i = 0; i < values.size(); ++i) {
      const float v = values[i];
      if (!(v != 0.0f && std::isfinite(v))) continue;
      const double pos = t(v) * 255.0;
      const int lo = std::min(254, (int)pos);
      const double expect = g[lo][0] + (pos - lo) * (g[lo + 1][0] - g[lo][0]);
      EXPECT_LE(std::abs(img.pixels[i * 4] - expect), 0.51) << "pixel " << i << " value " << v;
      if (std::abs(img.pixels[i * 4] - expect) > 0.51) break;
      ++checked;
    }
    return checked;
  }
};

TEST(Shade, EqHistRanksMixedWholeFractionalAndLargeValues) {
  // Whole numbers below 2^16 are counted in a table and the rest sorted: every pixel's colour against
  // a brute-force rank reference, on values that interleave the two sets (k, k + 0.5, and whole
  // numbers from 65530 to 70000), with empty pixels, NaN and infinity.
  std::mt19937 rng(99);
  const int w = 211, h = 67;
  std::vector<float> values(w * h);
  for (float& v : values) {
    const int kind = (int)(rng() % 6);
    const int k = 1 + (int)(rng() % 300);
    v = kind == 0 ? 0.0f
        : kind == 1 ? (float)k
        : kind == 2 ? (float)k + 0.5f
        : kind == 3 ? (float)(65530 + rng() % 4470)
        : kind == 4 ? (float)k * 0.25f
                    : (rng() % 50 == 0 ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity());
  }
  for (unsigned threads : {1u, 2u, 3u, 7u}) {   // the image in parts of whole blocks, one thread each
    ShadeOptions o = opts(How::EqHist, "greys");
    o.threads = threads;
    const RgbaImage img = shade(values, w, h, o);
    EXPECT_GT(RankReference(values).check_greys(values, img), 8000u) << threads << " threads";
  }
}

// Shading anti-aliased coverage, mostly multiples of 1/256 below 4096 (the fixed grid counted in a
// table), among values off it: multiples of 1/256 from 4096 up, of 1/512 and 1/1024, negative ones,
// whole numbers, empty pixels, NaN and infinity. Every pixel's colour, and every (value, t) of the
// colour bar's record, against a brute-force rank reference.
TEST(Shade, EqHistRanksCoverageOnTheFixedGridAndOffIt) {
  std::mt19937 rng(20261224);
  const int w = 233, h = 71;
  std::vector<float> values(w * h);
  for (float& v : values) {
    const int kind = (int)(rng() % 10);
    const int k = 1 + (int)(rng() % 3000);
    v = kind <= 4 ? (float)k / 256.0f
        : kind == 5 ? 4096.0f + (float)(rng() % 2000) / 256.0f
        : kind == 6 ? (float)(2 * k + 1) / (rng() % 2 ? 512.0f : 1024.0f)
        : kind == 7 ? (rng() % 3 == 0 ? -(float)k / 256.0f : (float)(k % 40))
        : kind == 8 ? 0.0f
                    : (rng() % 2 ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity());
  }
  const RankReference ref(values);
  for (unsigned threads : {1u, 2u, 3u, 7u}) {   // the image in parts of whole blocks, one thread each
    SCOPED_TRACE(std::to_string(threads) + " threads");
    ShadeScale scale;
    ShadeOptions o = opts(How::EqHist, "greys");
    o.threads = threads;
    const RgbaImage img = shade(values, w, h, o, &scale);
    EXPECT_GT(ref.check_greys(values, img), 11000u);
    ASSERT_GT(scale.ranks.size(), 100u);
    EXPECT_EQ(scale.ranks.front().first, ref.data.front());
    EXPECT_EQ(scale.ranks.back().first, ref.data.back());
    for (auto [v, t] : scale.ranks) {
      EXPECT_TRUE(std::binary_search(ref.data.begin(), ref.data.end(), (float)v)) << v;
      EXPECT_NEAR(t, ref.t((float)v), 1e-6) << v;
    }
  }
}

TEST(Shade, LargeImageEqHist) {
  // 3840x2160, a smooth ramp with empties: the output must be deterministic and monotone.
  const int w = 3840, h = 2160;
  std::vector<float> values(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      values[static_cast<std::size_t>(y) * w + x] = (x % 7 == 0) ? 0.0f : static_cast<float>(x + y) * 0.25f;
  const RgbaImage a = shade(values, w, h, opts(How::EqHist, "greys"));
  const RgbaImage b = shade(values, w, h, opts(How::EqHist, "greys"));
  EXPECT_EQ(a.pixels, b.pixels);
  EXPECT_EQ(px(a, 1, 0), opaque(colormap("greys")[0]));
  EXPECT_EQ(px(a, w - 1, h - 1), opaque(colormap("greys")[255]));
  EXPECT_EQ(px(a, 0, 5).a, 0);
  EXPECT_GE(px(a, 100, 10).r, px(a, 101, 10).r);
}

}  // namespace
// Sparse images go by blocks of 16 pixels, all-zero blocks passed on whole; shade_into keeps the
// buffer of the image it is given. Lone data values at every offset of a block, full blocks, -0, NaN
// and infinity among zeros, a tail that is no whole block (37 x 23 = 851 pixels), shaded into a fresh
// image, into one that held another (larger, smaller, same size) image's bytes and a different
// background: every pixel against a per-pixel reference (ranks for eq_hist, the span for linear).
TEST(Shade, SparseBlocksAndReusedImagesGiveEveryPixel) {
  const int w = 37, h = 23, n = w * h;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  std::mt19937 rng(1224);
  std::vector<float> values(n, 0.0f);
  for (int b = 0; b < n / 16; ++b) {
    const int kind = b % 5;   // 0: empty block, 1: one value at offset b mod 16, 2: full, 3: odd empties
    for (int k = 0; k < 16; ++k) {
      float& v = values[b * 16 + k];
      if (kind == 1 && k == (b / 5) % 16) v = 1.0f + (float)(rng() % 7);
      if (kind == 2) v = 0.25f * (float)(1 + rng() % 40);
      if (kind == 3) v = k % 4 == 0 ? -0.0f : k % 4 == 1 ? nan : k % 4 == 2 ? -inf : 0.0f;
      if (kind == 4 && k == 15) v = 3.0f;
    }
  }
  values[n - 1] = 9.5f;   // in the tail
  values[n - 3] = inf;
  const auto& g = colormap("greys");
  for (How how : {How::EqHist, How::Linear})
    for (Rgba bg : {Rgba{0, 0, 0, 0}, Rgba{16, 32, 48, 255}}) {
      SCOPED_TRACE(std::string(how_name(how)) + " bg alpha " + std::to_string(bg.a));
      const ShadeOptions o = opts(how, "greys", bg);
      std::vector<float> data;
      for (float v : values)
        if (v != 0.0f && std::isfinite(v)) data.push_back(v);
      const float lo = *std::min_element(data.begin(), data.end()), hi = *std::max_element(data.begin(), data.end());
      const RankReference ranks(values);
      auto check = [&](const RgbaImage& img) {
        ASSERT_EQ(img.width, w);
        ASSERT_EQ(img.height, h);
        ASSERT_EQ(img.pixels.size(), (std::size_t)n * 4);
        int data_px = 0;
        for (int i = 0; i < n; ++i) {
          const float v = values[i];
          const std::uint8_t* p = &img.pixels[(std::size_t)i * 4];
          if (!(v != 0.0f && std::isfinite(v))) {
            ASSERT_EQ((Px{p[0], p[1], p[2], p[3]}), (Px{bg.r, bg.g, bg.b, bg.a})) << "empty pixel " << i;
            continue;
          }
          const double t = how == How::EqHist ? ranks.t(v) : (v - lo) / (double)(hi - lo);
          const double pos = t * 255.0;
          const int l = std::min(254, (int)pos);
          const double expect = g[l][0] + (pos - l) * (g[l + 1][0] - g[l][0]);
          ASSERT_LE(std::abs(p[0] - expect), 0.51) << "pixel " << i << " value " << v;
          ASSERT_EQ(p[3], 255) << "pixel " << i;
          ++data_px;
        }
        EXPECT_EQ(data_px, (int)data.size());
      };
      const RgbaImage fresh = shade(values, w, h, o);
      check(fresh);
      for (unsigned threads : {2u, 5u}) {
        ShadeOptions ot = o;
        ot.threads = threads;
        check(shade(values, w, h, ot));
      }
      for (int other_w : {60, 20, 37}) {
        RgbaImage reused;
        reused.width = other_w;
        reused.height = 23;
        reused.pixels.assign((std::size_t)other_w * 23 * 4, 0xAB);
        shade_into(reused, values, w, h, o);
        check(reused);
        EXPECT_EQ(reused.pixels, fresh.pixels);
      }
    }
}

}  // namespace amortile
