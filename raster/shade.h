#pragma once
// Shading: a native accumulation -> RGBA8 through a transfer function, a colormap and a background.
// Follows Datashader 0.19's conventions: zero counts are transparent (show the background); the
// span is the min..max of the non-zero values.
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "host/image_io.h"

namespace amortile {

enum class How { Linear, Log, Cbrt, EqHist };
How parse_how(const std::string& name);   // throws InputError listing the choices
const char* how_name(How how);              // the name parse_how reads

struct Rgba { std::uint8_t r = 0, g = 0, b = 0, a = 0; };
Rgba parse_color(const std::string& text);   // "#rrggbb", "#rrggbbaa", a few names, "transparent"

// 256-entry colormap by name: viridis, inferno, magma, plasma, fire, greys (also gray, blues...).
const std::vector<std::array<std::uint8_t, 3>>& colormap(const std::string& name);   // throws InputError

struct ShadeOptions {
  How how = How::EqHist;
  std::string cmap = "fire";
  Rgba background{0, 0, 0, 0};
  // Threads the shading runs on (the image in parts of whole 16-pixel blocks): 0, as many as the
  // machine has (up to 8) where each gets 2^17 pixels or more. The same bytes for any number.
  unsigned threads = 0;
};

// How one shaded image's values map to t in [0, 1] along the colormap: what a colour bar shows.
struct ShadeScale {
  How how = How::EqHist;
  bool empty = true;           // no data pixel
  double vmin = 0, vmax = 0;   // the span of the data values
  // eq_hist: (value, t) pairs in increasing order, the first data value, then the first value at or
  // past each 1/256 step of t, and the last.
  std::vector<std::pair<double, double>> ranks;
  // t of a value: linear, log and cbrt exactly as shade maps it; eq_hist that of the largest
  // recorded value <= v.
  double t_of(double v) const;
};

// values: width*height accumulation values (units of full coverage), row 0 = top. `scale`, when
// given, receives the mapping used.
RgbaImage shade(const std::vector<float>& values, int width, int height, const ShadeOptions& options,
                ShadeScale* scale = nullptr);
// The same into `img`, whose buffer is kept where it is large enough (frames of a view: no fresh
// 4 * width * height bytes to allocate and fault in per frame). Every pixel is written.
void shade_into(RgbaImage& img, const std::vector<float>& values, int width, int height, const ShadeOptions& options,
                ShadeScale* scale = nullptr);

// The colours at each t of a colormap, exactly as shade picks them.
std::vector<std::array<std::uint8_t, 3>> colormap_at(const std::string& cmap, const std::vector<float>& t);

// Categorical: one accumulation per category; colours mixed by count, alpha from the total count.
RgbaImage shade_categorical(const std::vector<std::vector<float>>& per_category, int width, int height,
                            const std::vector<Rgba>& colors, const ShadeOptions& options,
                            ShadeScale* scale = nullptr);

// Default category colours (Datashader's Sets1to3 palette order), enough for `n` categories.
std::vector<Rgba> category_colors(std::size_t n);

}  // namespace amortile
