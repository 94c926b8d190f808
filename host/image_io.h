#pragma once
// Writing images (PNG, TIFF, EXR through OpenImageIO) and aggregates (.npy), always to a temporary
// file in the same folder, renamed over the target only on success.
#include <cstdint>
#include <string>
#include <vector>

namespace amortile {

struct RgbaImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;   // RGBA8, row 0 = top, width*height*4 bytes
};

// A width x height image with every byte `fill` (0: transparent black).
inline RgbaImage blank_image(int width, int height, std::uint8_t fill = 0) {
  RgbaImage img;
  img.width = width;
  img.height = height;
  img.pixels.assign((std::size_t)width * height * 4, fill);
  return img;
}

// Format by extension (.png, .tif/.tiff, .exr). Throws InputError for an unknown extension or a path
// that cannot be written.
void write_image(const std::string& path, const RgbaImage& image);
RgbaImage read_image(const std::string& path);

// The image as PNG file bytes (the writer's settings: zlib level 1, the "sub" filter; lossless) and
// as JPEG (libjpeg-turbo, 4:2:0, alpha dropped: transparent pixels show their RGB, 0 for unshaded).
std::vector<std::uint8_t> encode_png(const RgbaImage& image);
std::vector<std::uint8_t> encode_jpeg(const RgbaImage& image, int quality);

// float32 array of shape (height, width), C order, row 0 = top.
void write_npy_f32(const std::string& path, const float* data, int height, int width);

// Throws InputError unless a file can be created beside `path` (creates its temporary and removes it
// again; `path` itself is not touched): checked before a long render, not after it.
void check_writable(const std::string& path);

// Writes `bytes` to `path` atomically (temporary file + rename).
void write_file_atomic(const std::string& path, const std::string& bytes);

}  // namespace amortile
