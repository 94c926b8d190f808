#pragma once
// Image quality, exactly as ../shared/docs/METRICS.md defines it (checked against scikit-image
// 0.19.3 in tests/test_metrics.cpp): SSIM with an 11x11 Gaussian window (sigma 1.5, population
// statistics, valid windows only, mean of R, G, B), CIELAB from sRGB (D65) and the per-pixel colour
// differences CIE76 (Delta E*ab) and CIEDE2000. All in double.
#include <cstdint>
#include <vector>

#include "host/image_io.h"

namespace amortile {

struct Lab {
  double L, a, b;
};

Lab srgb8_to_lab(std::uint8_t r, std::uint8_t g, std::uint8_t b);
double delta_e76(const Lab& x, const Lab& y);
// CIEDE2000 with kL = kC = kH = 1 (Sharma, Wu & Dalal 2005).
double delta_e2000(const Lab& x, const Lab& y);

// RGB of an RGBA8 image, alpha composited over `background` (RGB): what a viewer shows.
std::vector<std::uint8_t> composite_rgb(const RgbaImage& image, const std::uint8_t background[3]);

// SSIM of two RGB8 images (width*height*3 bytes each); both at least 11x11. Throws InputError.
double ssim_rgb(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b, int width, int height);

struct ImageComparison {
  int width = 0, height = 0;
  double ssim = 0;
  double delta_e76_mean = 0, delta_e00_mean = 0;
  double share_de76_ge2 = 0, share_de76_ge4 = 0;   // fractions of the pixels
  std::vector<float> delta_e76;                     // per pixel, row 0 = top
};

// A reference image prepared once (composited, in Lab) for comparing many test images against it.
class ReferenceImage {
 public:
  explicit ReferenceImage(const RgbaImage& reference, const std::uint8_t background[3] = nullptr);
  ImageComparison compare(const RgbaImage& test) const;   // as compare_images(reference, test)
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  std::uint8_t background_[3];
  std::vector<std::uint8_t> rgb_;
  std::vector<Lab> lab_;
};

// Both images composited over `background` (default white) first. Throws InputError when the
// sizes differ or an image is smaller than the SSIM window.
ImageComparison compare_images(const RgbaImage& a, const RgbaImage& b, const std::uint8_t background[3] = nullptr);

// The Delta E classification image (paper, Fig. 1): identical pixels transparent, Delta E*ab < 2
// blue, < 4 orange, >= 4 red.
RgbaImage delta_e_classes(const std::vector<float>& delta_e76, int width, int height);

}  // namespace amortile
