#include "amort/metrics.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "host/error.h"

namespace amortile {

namespace {
constexpr double kPi = 3.14159265358979323846;

double srgb_to_linear(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }

double lab_f(double t) {
  constexpr double d = 6.0 / 29.0;
  return t > d * d * d ? std::cbrt(t) : t / (3 * d * d) + 4.0 / 29.0;
}

double deg(double rad) { return rad * 180.0 / kPi; }
double rad(double deg) { return deg * kPi / 180.0; }

// Hue angle in degrees, 0..360; 0 for a neutral colour (a = b = 0), as Sharma et al. specify.
double hue(double b, double a) {
  if (a == 0 && b == 0) return 0;
  double h = deg(std::atan2(b, a));
  return h < 0 ? h + 360 : h;
}
}  // namespace

Lab srgb8_to_lab(std::uint8_t r8, std::uint8_t g8, std::uint8_t b8) {
  const double r = srgb_to_linear(r8 / 255.0), g = srgb_to_linear(g8 / 255.0), b = srgb_to_linear(b8 / 255.0);
  const double X = 0.4123908 * r + 0.3575843 * g + 0.1804808 * b;
  const double Y = 0.2126390 * r + 0.7151687 * g + 0.0721923 * b;
  const double Z = 0.0193308 * r + 0.1191948 * g + 0.9505322 * b;
  const double fx = lab_f(X / 0.9504559), fy = lab_f(Y / 1.0), fz = lab_f(Z / 1.0890578);
  return {116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)};
}

double delta_e76(const Lab& x, const Lab& y) {
  const double dL = x.L - y.L, da = x.a - y.a, db = x.b - y.b;
  return std::sqrt(dL * dL + da * da + db * db);
}

double delta_e2000(const Lab& x, const Lab& y) {
  // Sharma, Wu & Dalal (2005), eqs. 1-22.
  const double C1 = std::hypot(x.a, x.b), C2 = std::hypot(y.a, y.b);
  const double Cbar = (C1 + C2) / 2;
  const double Cbar7 = std::pow(Cbar, 7);
  const double G = 0.5 * (1 - std::sqrt(Cbar7 / (Cbar7 + std::pow(25.0, 7))));
  const double a1 = (1 + G) * x.a, a2 = (1 + G) * y.a;
  const double Cp1 = std::hypot(a1, x.b), Cp2 = std::hypot(a2, y.b);
  const double hp1 = hue(x.b, a1), hp2 = hue(y.b, a2);
  const double dLp = y.L - x.L, dCp = Cp2 - Cp1;
  double dhp = 0;
  if (Cp1 * Cp2 != 0) {
    dhp = hp2 - hp1;
    if (dhp > 180) dhp -= 360;
    else if (dhp < -180) dhp += 360;
  }
  const double dHp = 2 * std::sqrt(Cp1 * Cp2) * std::sin(rad(dhp / 2));
  const double Lbarp = (x.L + y.L) / 2, Cbarp = (Cp1 + Cp2) / 2;
  double hbarp = hp1 + hp2;
  if (Cp1 * Cp2 != 0) {
    if (std::abs(hp1 - hp2) <= 180) hbarp = (hp1 + hp2) / 2;
    else if (hp1 + hp2 < 360) hbarp = (hp1 + hp2 + 360) / 2;
    else hbarp = (hp1 + hp2 - 360) / 2;
  }
  const double T = 1 - 0.17 * std::cos(rad(hbarp - 30)) + 0.24 * std::cos(rad(2 * hbarp)) +
                   0.32 * std::cos(rad(3 * hbarp + 6)) - 0.20 * std::cos(rad(4 * hbarp - 63));
  const double dtheta = 30 * std::exp(-std::pow((hbarp - 275) / 25, 2));
  const double Cbarp7 = std::pow(Cbarp, 7);
  const double RC = 2 * std::sqrt(Cbarp7 / (Cbarp7 + std::pow(25.0, 7)));
  const double L50 = (Lbarp - 50) * (Lbarp - 50);
  const double SL = 1 + 0.015 * L50 / std::sqrt(20 + L50);
  const double SC = 1 + 0.045 * Cbarp, SH = 1 + 0.015 * Cbarp * T;
  const double RT = -std::sin(rad(2 * dtheta)) * RC;
  const double tL = dLp / SL, tC = dCp / SC, tH = dHp / SH;
  return std::sqrt(tL * tL + tC * tC + tH * tH + RT * tC * tH);
}

std::vector<std::uint8_t> composite_rgb(const RgbaImage& image, const std::uint8_t background[3]) {
  const std::size_t n = (std::size_t)image.width * image.height;
  std::vector<std::uint8_t> out(n * 3);
  for (std::size_t i = 0; i < n; ++i) {
    const int alpha = image.pixels[i * 4 + 3];
    for (int c = 0; c < 3; ++c) {
      const int v = image.pixels[i * 4 + c];
      // Straight (unpremultiplied) alpha, rounded to nearest: v a + bg (1 - a).
      out[i * 3 + c] = (std::uint8_t)((v * alpha + background[c] * (255 - alpha) + 127) / 255);
    }
  }
  return out;
}

double ssim_rgb(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b, int W, int H) {
  constexpr int R = 5;   // 11 taps: sigma 1.5, truncated at 3.5 sigma as scipy's gaussian_filter does
  if (W < 2 * R + 1 || H < 2 * R + 1)
    throw InputError("SSIM needs images of at least 11x11 pixels; these are " + std::to_string(W) + "x" + std::to_string(H));
  if (a.size() != (std::size_t)W * H * 3 || b.size() != a.size()) throw InputError("internal: SSIM image sizes");
  double w[2 * R + 1], wsum = 0;
  for (int k = -R; k <= R; ++k) wsum += w[k + R] = std::exp(-0.5 * k * k / (1.5 * 1.5));
  for (double& v : w) v /= wsum;
  constexpr double C1 = (0.01 * 255) * (0.01 * 255), C2 = (0.03 * 255) * (0.03 * 255);
  const int VW = W - 2 * R, VH = H - 2 * R;   // the valid windows' centres
  // Per channel: Gaussian-weighted means of x, y, x², y², xy, rows first (valid columns only),
  // then columns (valid rows only).
  double total = 0;
  std::vector<double> rows((std::size_t)5 * VW * H), mom(5);
  for (int c = 0; c < 3; ++c) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < VW; ++x) {
        double s[5] = {0, 0, 0, 0, 0};
        for (int k = 0; k <= 2 * R; ++k) {
          const std::size_t i = ((std::size_t)y * W + x + k) * 3 + c;
          const double p = a[i], q = b[i];
          s[0] += w[k] * p;
          s[1] += w[k] * q;
          s[2] += w[k] * p * p;
          s[3] += w[k] * q * q;
          s[4] += w[k] * p * q;
        }
        for (int m = 0; m < 5; ++m) rows[((std::size_t)m * H + y) * VW + x] = s[m];
      }
    double sum = 0;
    for (int y = 0; y < VH; ++y)
      for (int x = 0; x < VW; ++x) {
        for (int m = 0; m < 5; ++m) {
          double s = 0;
          for (int k = 0; k <= 2 * R; ++k) s += w[k] * rows[((std::size_t)m * H + y + k) * VW + x];
          mom[m] = s;
        }
        const double ux = mom[0], uy = mom[1];
        const double vx = mom[2] - ux * ux, vy = mom[3] - uy * uy, vxy = mom[4] - ux * uy;
        sum += ((2 * ux * uy + C1) * (2 * vxy + C2)) / ((ux * ux + uy * uy + C1) * (vx + vy + C2));
      }
    total += sum / ((double)VW * VH);
  }
  return total / 3;
}

namespace {
const std::uint8_t kWhite[3] = {255, 255, 255};

// Lab of every pixel of an RGB8 image.
std::vector<Lab> to_lab(const std::vector<std::uint8_t>& rgb) {
  std::vector<Lab> out(rgb.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = srgb8_to_lab(rgb[i * 3], rgb[i * 3 + 1], rgb[i * 3 + 2]);
  return out;
}
}  // namespace

ReferenceImage::ReferenceImage(const RgbaImage& reference, const std::uint8_t background[3])
    : width_(reference.width), height_(reference.height) {
  if (!background) background = kWhite;
  std::copy(background, background + 3, background_);
  rgb_ = composite_rgb(reference, background_);
  lab_ = to_lab(rgb_);
}

ImageComparison ReferenceImage::compare(const RgbaImage& test) const {
  if (test.width != width_ || test.height != height_)
    throw InputError("the images differ in size: " + std::to_string(width_) + "x" + std::to_string(height_) +
                     " and " + std::to_string(test.width) + "x" + std::to_string(test.height));
  ImageComparison r;
  r.width = width_;
  r.height = height_;
  const auto rgb = composite_rgb(test, background_);
  r.ssim = ssim_rgb(rgb_, rgb, width_, height_);
  const std::size_t n = (std::size_t)width_ * height_;
  r.delta_e76.resize(n);
  double s76 = 0, s00 = 0;
  std::size_t ge2 = 0, ge4 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Lab& x = lab_[i];
    if (rgb[i * 3] == rgb_[i * 3] && rgb[i * 3 + 1] == rgb_[i * 3 + 1] && rgb[i * 3 + 2] == rgb_[i * 3 + 2]) {
      r.delta_e76[i] = 0;   // identical pixels: both differences are exactly 0
      continue;
    }
    const Lab y = srgb8_to_lab(rgb[i * 3], rgb[i * 3 + 1], rgb[i * 3 + 2]);
    const double d76 = delta_e76(x, y);
    r.delta_e76[i] = (float)d76;
    s76 += d76;
    s00 += delta_e2000(x, y);
    ge2 += d76 >= 2;
    ge4 += d76 >= 4;
  }
  r.delta_e76_mean = s76 / n;
  r.delta_e00_mean = s00 / n;
  r.share_de76_ge2 = (double)ge2 / n;
  r.share_de76_ge4 = (double)ge4 / n;
  return r;
}

ImageComparison compare_images(const RgbaImage& a, const RgbaImage& b, const std::uint8_t background[3]) {
  if (a.width != b.width || a.height != b.height)
    throw InputError("the images differ in size: " + std::to_string(a.width) + "x" + std::to_string(a.height) +
                     " and " + std::to_string(b.width) + "x" + std::to_string(b.height));
  return ReferenceImage(a, background).compare(b);
}

RgbaImage delta_e_classes(const std::vector<float>& de, int width, int height) {
  RgbaImage img = blank_image(width, height);
  for (std::size_t i = 0; i < de.size(); ++i) {
    if (!(de[i] > 0)) continue;   // identical: transparent
    static const std::uint8_t blue[4] = {0x1f, 0x77, 0xb4, 255}, orange[4] = {0xff, 0x7f, 0x0e, 255},
                              red[4] = {0xd6, 0x27, 0x28, 255};
    const std::uint8_t* c = de[i] < 2 ? blue : de[i] < 4 ? orange : red;
    std::copy(c, c + 4, img.pixels.begin() + i * 4);
  }
  return img;
}

}  // namespace amortile
