#pragma once
// Text on RGBA8 images, for axes and legends: glyphs drawn once per process by OpenImageIO's
// render_text (FreeType) with DejaVu Sans (Debian's fonts-dejavu-core), cached, then composited.
// Drawing a whole label through render_text costs about 0.5 ms (it opens the font every call); a
// cached glyph costs microseconds, and the result is the same pixels render_text draws (it places
// glyphs at whole-pixel pen positions, without kerning, as the cache does).
#include <string>

#include "host/image_io.h"

namespace amortile {

struct TextColor { std::uint8_t r = 0, g = 0, b = 0; };

struct TextMetrics {
  int width = 0;     // pen advance of the whole text
  int ascent = 0;    // pixels above the baseline of the font's tallest glyphs
  int descent = 0;   // pixels below it
};

// The font's metrics for `text` at `px` pixels (bold: DejaVu Sans Bold). Throws InputError naming
// the font package when the font is missing.
TextMetrics text_metrics(const std::string& text, int px, bool bold = false);

// Draws `text` (UTF-8) with its left end of the baseline at (x, baseline), alpha-composited "over"
// the image; pixels outside the image are skipped.
void draw_text(RgbaImage& image, int x, int baseline, const std::string& text, int px, TextColor color,
               bool bold = false);

}  // namespace amortile
