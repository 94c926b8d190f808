#include "host/text.h"

#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

#include "host/error.h"

namespace amortile {
namespace {

const std::string& font_path(bool bold) {
  static const std::string regular = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
  static const std::string heavy = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf";
  const std::string& p = bold ? heavy : regular;
  if (!std::filesystem::exists(p))
    throw InputError("--axes needs the font " + p + ": install it with `apt-get install fonts-dejavu-core`");
  return p;
}

struct Glyph {
  int x0 = 0, y0 = 0, w = 0, h = 0;   // bitmap box relative to the pen on the baseline
  int advance = 0;
  std::vector<float> coverage;        // w * h, 0..1
};

struct FontKey {
  bool bold;
  int px;
  auto operator<=>(const FontKey&) const = default;
};

struct Cache {
  std::mutex mutex;
  std::map<std::tuple<bool, int, std::string>, Glyph> glyphs;
  std::map<FontKey, std::pair<int, int>> extents;   // ascent, descent
  std::map<FontKey, int> bar_end;                     // text_size("|").xend

  const Glyph& glyph(bool bold, int px, const std::string& cp) {
    auto key = std::make_tuple(bold, px, cp);
    auto it = glyphs.find(key);
    if (it != glyphs.end()) return it->second;
    const std::string& font = font_path(bold);
    Glyph g;
    const OIIO::ROI box = OIIO::ImageBufAlgo::text_size(cp, px, font);
    if (box.defined() && box.width() > 0 && box.height() > 0) {
      g.x0 = box.xbegin;
      g.y0 = box.ybegin;
      g.w = box.width();
      g.h = box.height();
      OIIO::ImageBuf buf(OIIO::ImageSpec(g.w, g.h, 1, OIIO::TypeDesc::FLOAT));
      OIIO::ImageBufAlgo::zero(buf);
      const float white[1] = {1.0f};
      OIIO::ImageBufAlgo::render_text(buf, -g.x0, -g.y0, cp, px, font, white);
      g.coverage.resize((std::size_t)g.w * g.h);
      buf.get_pixels(OIIO::ROI(0, g.w, 0, g.h, 0, 1, 0, 1), OIIO::TypeDesc::FLOAT, g.coverage.data());
    }
    // The pen advance: how far a following '|' moves.
    auto bar = bar_end.find({bold, px});
    if (bar == bar_end.end())
      bar = bar_end.emplace(FontKey{bold, px}, OIIO::ImageBufAlgo::text_size("|", px, font).xend).first;
    g.advance = OIIO::ImageBufAlgo::text_size(cp + "|", px, font).xend - bar->second;
    return glyphs.emplace(key, std::move(g)).first->second;
  }

  std::pair<int, int> extent(bool bold, int px) {
    auto it = extents.find({bold, px});
    if (it != extents.end()) return it->second;
    const OIIO::ROI box = OIIO::ImageBufAlgo::text_size("Mgjpq|()", px, font_path(bold));
    return extents.emplace(FontKey{bold, px}, std::make_pair(-box.ybegin, box.yend)).first->second;
  }
};

Cache& cache() {
  static Cache c;
  return c;
}

// The UTF-8 text as code points, each as its bytes (a malformed byte stands alone).
std::vector<std::string> code_points(const std::string& s) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = (unsigned char)s[i];
    std::size_t n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 1;
    if (i + n > s.size()) n = 1;
    out.push_back(s.substr(i, n));
    i += n;
  }
  return out;
}

}  // namespace

TextMetrics text_metrics(const std::string& text, int px, bool bold) {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mutex);
  TextMetrics m;
  for (const std::string& cp : code_points(text)) m.width += c.glyph(bold, px, cp).advance;
  std::tie(m.ascent, m.descent) = c.extent(bold, px);
  return m;
}

void draw_text(RgbaImage& image, int x, int baseline, const std::string& text, int px, TextColor color,
               bool bold) {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mutex);
  const double src[3] = {(double)color.r, (double)color.g, (double)color.b};
  int pen = x;
  for (const std::string& cp : code_points(text)) {
    const Glyph& g = c.glyph(bold, px, cp);
    for (int j = 0; j < g.h; ++j) {
      const int y = baseline + g.y0 + j;
      if (y < 0 || y >= image.height) continue;
      for (int i = 0; i < g.w; ++i) {
        const int xx = pen + g.x0 + i;
        if (xx < 0 || xx >= image.width) continue;
        const double a = std::clamp((double)g.coverage[(std::size_t)j * g.w + i], 0.0, 1.0);
        if (a <= 0.0) continue;
        std::uint8_t* p = &image.pixels[((std::size_t)y * image.width + xx) * 4];
        const double da = p[3] / 255.0, oa = a + da * (1.0 - a);
        for (int k = 0; k < 3; ++k)
          p[k] = (std::uint8_t)std::lround(std::clamp((src[k] * a + p[k] * da * (1.0 - a)) / oa, 0.0, 255.0));
        p[3] = (std::uint8_t)std::lround(oa * 255.0);
      }
    }
    pen += g.advance;
  }
}

}  // namespace amortile
