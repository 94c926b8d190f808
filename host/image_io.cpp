// Image and array output. Every writer goes through AtomicFile: the bytes go to a temporary file in
// the target's folder ("<dir>/.<stem>.tmp-<pid>-<n><ext>", keeping the real extension last so that
// OpenImageIO picks the right format), which is renamed onto the target only once it is complete.
// On any failure the temporary is removed and the target is left as it was.
//
// Alpha: RgbaImage holds straight (unassociated) alpha, like PNG. PNG and TIFF are written and read
// with "oiio:UnassociatedAlpha" = 1, so OpenImageIO stores and returns the bytes unchanged. OpenEXR
// has associated alpha by definition, so EXR files are written as half floats in 0..1 with colour
// premultiplied by alpha (value / 255 * alpha / 255), and read_image divides it back out.
#include "host/image_io.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <turbojpeg.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "host/error.h"

namespace amortile {
namespace {

namespace fs = std::filesystem;

std::string in_quotes(const std::string& s) { return "\"" + s + "\""; }

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A temporary file beside `target`, removed on destruction unless commit() renamed it onto target.
class AtomicFile {
 public:
  explicit AtomicFile(const std::string& target) : target_(target) {
    const fs::path t(target);
    if (t.filename().empty()) throw InputError("cannot write " + in_quotes(target) + ": not a file name");
    fs::path dir = t.parent_path();
    const std::string dir_shown = dir.empty() ? "." : dir.string();
    std::error_code ec;
    const fs::file_status st = fs::status(dir.empty() ? fs::path(".") : dir, ec);
    if (!fs::exists(st))
      throw InputError("cannot write " + in_quotes(target) + ": folder " + in_quotes(dir_shown) +
                       " does not exist");
    if (!fs::is_directory(st))
      throw InputError("cannot write " + in_quotes(target) + ": " + in_quotes(dir_shown) + " is not a folder");
    static std::atomic<unsigned> counter{0};
    std::string name = ".";   // appended piece by piece: GCC 12 warns (-Wrestrict, wrongly) on "." + string
    name += t.stem().string();
    name += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    name += t.extension().string();
    temp_ = (dir / name).string();
  }
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile() {
    if (stream_) std::fclose(stream_);
    if (created_ && !committed_) {
      std::error_code ec;
      fs::remove(temp_, ec);
    }
  }

  const std::string& temp() const { return temp_; }

  // Creates the temporary (exclusively) and returns a stream on it; the error names the reason.
  std::FILE* open() {
    std::FILE* f = std::fopen(temp_.c_str(), "wbx");
    if (!f) {
      const int err = errno;
      throw InputError("cannot write " + in_quotes(target_) + ": " + std::strerror(err) + " (creating " +
                       in_quotes(temp_) + ")");
    }
    created_ = true;
    stream_ = f;
    return f;
  }

  // Creates the temporary and closes it again, for writers (OpenImageIO) that open it themselves.
  void create_empty() {
    open();
    close_stream();
  }

  void write(const void* data, std::size_t size) {
    if (size && std::fwrite(data, 1, size, stream_) != size) fail_errno("writing");
  }

  void close_stream() {
    std::FILE* f = stream_;
    stream_ = nullptr;
    if (f && std::fclose(f) != 0) fail_errno("closing");
  }

  [[noreturn]] void fail(const std::string& reason) const {
    throw InputError("cannot write " + in_quotes(target_) + ": " + reason);
  }

  void commit() {
    close_stream();
    std::error_code ec;
    fs::rename(temp_, target_, ec);
    if (ec) fail(ec.message());
    committed_ = true;
  }

 private:
  [[noreturn]] void fail_errno(const char* what) {
    const int err = errno;
    fail(std::string(std::strerror(err)) + " (" + what + " " + in_quotes(temp_) + ")");
  }

  std::string target_, temp_;
  std::FILE* stream_ = nullptr;
  bool created_ = false, committed_ = false;
};

enum class Format { Png, Tiff, Exr };

Format format_for(const std::string& path) {
  const std::string ext = lower(fs::path(path).extension().string());
  if (ext == ".png") return Format::Png;
  if (ext == ".tif" || ext == ".tiff") return Format::Tiff;
  if (ext == ".exr") return Format::Exr;
  const std::string what = ext.empty() ? std::string("no image extension")
                                       : "unsupported image extension " +
                                             in_quotes(fs::path(path).extension().string());
  throw InputError("cannot write " + in_quotes(path) + ": " + what + "; use .png, .tif, .tiff or .exr");
}

std::string oiio_error(const OIIO::ImageOutput* out) {
  std::string e = out ? out->geterror() : std::string();
  if (e.empty()) e = OIIO::geterror();
  return e.empty() ? std::string("OpenImageIO reported an error") : e;
}

void write_oiio(AtomicFile& file, Format format, const RgbaImage& image) {
  file.create_empty();
  auto out = OIIO::ImageOutput::create(file.temp());
  if (!out) file.fail(oiio_error(nullptr));
  OIIO::ImageSpec spec(image.width, image.height, 4,
                       format == Format::Exr ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::UINT8);
  if (format != Format::Exr) spec.attribute("oiio:UnassociatedAlpha", 1);
  // Speed over size, all lossless: PNG at zlib level 1 with the cheap "sub" row filter (about twice
  // as fast as libpng's adaptive filtering for ~20% more bytes), TIFF as zip level 1, EXR as OIIO's
  // default (zip).
  if (format == Format::Png) {
    spec.attribute("png:compressionLevel", 1);
    spec.attribute("png:filter", 16);   // PNG_FILTER_SUB
  }
  if (format == Format::Tiff) spec.attribute("compression", "zip:1");
  if (!out->open(file.temp(), spec)) file.fail(oiio_error(out.get()));
  bool ok = true;
  if (format == Format::Exr) {
    // Premultiplied floats, converted to half by OpenImageIO, in strips of 64 rows.
    constexpr int kStrip = 64;
    const std::size_t row_values = static_cast<std::size_t>(image.width) * 4;
    std::vector<float> strip(row_values * kStrip);
    for (int y0 = 0; y0 < image.height && ok; y0 += kStrip) {
      const int y1 = std::min(image.height, y0 + kStrip);
      const std::uint8_t* p = &image.pixels[static_cast<std::size_t>(y0) * row_values];
      const std::size_t count = static_cast<std::size_t>(y1 - y0) * image.width;
      for (std::size_t i = 0; i < count; ++i) {
        const float a = p[i * 4 + 3] / 255.0f;
        for (int c = 0; c < 3; ++c) strip[i * 4 + c] = p[i * 4 + c] / 255.0f * a;
        strip[i * 4 + 3] = a;
      }
      ok = out->write_scanlines(y0, y1, 0, OIIO::TypeDesc::FLOAT, strip.data());
    }
  } else {
    ok = out->write_image(OIIO::TypeDesc::UINT8, image.pixels.data());
  }
  if (!ok) {
    const std::string e = oiio_error(out.get());
    out->close();
    file.fail(e);
  }
  if (!out->close()) file.fail(oiio_error(out.get()));
  out.reset();
}

}  // namespace

std::vector<std::uint8_t> encode_png(const RgbaImage& image) {
  std::vector<unsigned char> bytes;
  OIIO::Filesystem::IOVecOutput proxy(bytes);
  auto out = OIIO::ImageOutput::create("frame.png", &proxy);
  if (!out) throw std::runtime_error("PNG encoder: " + oiio_error(nullptr));
  OIIO::ImageSpec spec(image.width, image.height, 4, OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:UnassociatedAlpha", 1);
  spec.attribute("png:compressionLevel", 1);
  spec.attribute("png:filter", 16);   // PNG_FILTER_SUB
  if (!out->open("frame.png", spec) || !out->write_image(OIIO::TypeDesc::UINT8, image.pixels.data()) ||
      !out->close())
    throw std::runtime_error("PNG encoder: " + oiio_error(out.get()));
  return std::vector<std::uint8_t>(bytes.begin(), bytes.end());
}

std::vector<std::uint8_t> encode_jpeg(const RgbaImage& image, int quality) {
  tjhandle tj = tjInitCompress();
  if (!tj) throw std::runtime_error("JPEG encoder: cannot start libjpeg-turbo");
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  const int rc = tjCompress2(tj, image.pixels.data(), image.width, 0, image.height, TJPF_RGBA, &buf, &size, TJSAMP_420,
                             quality, TJFLAG_FASTDCT);
  std::vector<std::uint8_t> out;
  if (rc == 0) out.assign(buf, buf + size);
  const std::string err = rc == 0 ? "" : tjGetErrorStr2(tj);
  tjFree(buf);
  tjDestroy(tj);
  if (rc != 0) throw std::runtime_error("JPEG encoder: " + err);
  return out;
}

void write_image(const std::string& path, const RgbaImage& image) {
  const Format format = format_for(path);   // before anything is written
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height) * 4)
    throw std::invalid_argument("write_image: image of " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + " with " +
                                std::to_string(image.pixels.size()) + " bytes");
  AtomicFile file(path);
  write_oiio(file, format, image);
  file.commit();
}

RgbaImage read_image(const std::string& path) {
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) {
    std::string e = OIIO::geterror();
    if (e.empty()) e = "not a readable image";
    throw InputError("cannot read image " + in_quotes(path) + ": " + e);
  }
  const OIIO::ImageSpec spec = in->spec();
  const int w = spec.width, h = spec.height, nch = spec.nchannels;
  if (w <= 0 || h <= 0 || nch <= 0)
    throw InputError("cannot read image " + in_quotes(path) + ": empty image");
  const bool associated = std::string(in->format_name()) == "openexr";
  const bool as_float = spec.format.is_floating_point() || associated;
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);

  // Channel c of pixel i, as a 0..255 value (floats) or byte.
  std::vector<float> f;
  std::vector<std::uint8_t> b;
  bool ok;
  if (as_float) {
    f.resize(n * nch);
    ok = in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, f.data());
  } else {
    b.resize(n * nch);
    ok = in->read_image(0, 0, 0, nch, OIIO::TypeDesc::UINT8, b.data());
  }
  if (!ok) {
    std::string e = in->geterror();
    throw InputError("cannot read image " + in_quotes(path) + ": " + (e.empty() ? "read failed" : e));
  }
  in->close();

  RgbaImage img;
  img.width = w;
  img.height = h;
  img.pixels.resize(n * 4);
  const int alpha_ch = nch == 2 ? 1 : nch >= 4 ? 3 : -1;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* p = &img.pixels[i * 4];
    if (as_float) {
      const float* s = &f[i * nch];
      float a = alpha_ch >= 0 ? std::clamp(s[alpha_ch], 0.0f, 1.0f) : 1.0f;
      float rgb[3];
      for (int c = 0; c < 3; ++c) rgb[c] = s[nch >= 3 ? c : 0];
      if (associated && alpha_ch >= 0) {
        for (float& v : rgb) v = a > 0.0f ? v / a : 0.0f;
      }
      for (int c = 0; c < 3; ++c)
        p[c] = static_cast<std::uint8_t>(std::lround(std::clamp(rgb[c], 0.0f, 1.0f) * 255.0f));
      p[3] = static_cast<std::uint8_t>(std::lround(a * 255.0f));
    } else {
      const std::uint8_t* s = &b[i * nch];
      for (int c = 0; c < 3; ++c) p[c] = s[nch >= 3 ? c : 0];
      p[3] = alpha_ch >= 0 ? s[alpha_ch] : 255;
    }
  }
  return img;
}

void write_npy_f32(const std::string& path, const float* data, int height, int width) {
  if (height < 0 || width < 0) throw std::invalid_argument("write_npy_f32: negative shape");
  const std::size_t n = static_cast<std::size_t>(height) * static_cast<std::size_t>(width);
  if (n && !data) throw std::invalid_argument("write_npy_f32: no data");

  // NPY format 1.0: magic, version, little-endian uint16 header length, then a Python dict literal
  // padded with spaces and ended by '\n' so that the data start at a multiple of 64 bytes.
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(height) +
                     ", " + std::to_string(width) + "), }";
  const std::size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict.push_back('\n');
  const std::size_t header_len = dict.size();
  std::string head = "\x93NUMPY";
  head.push_back('\x01');
  head.push_back('\x00');
  head.push_back(static_cast<char>(header_len & 0xff));
  head.push_back(static_cast<char>(header_len >> 8));
  head += dict;

  AtomicFile file(path);
  file.open();
  file.write(head.data(), head.size());
  if constexpr (std::endian::native == std::endian::little) {
    file.write(data, n * sizeof(float));
  } else {
    std::vector<std::uint32_t> chunk;
    for (std::size_t i = 0; i < n; i += 65536) {
      const std::size_t m = std::min<std::size_t>(65536, n - i);
      chunk.resize(m);
      std::memcpy(chunk.data(), data + i, m * sizeof(float));
      for (auto& u : chunk)
        u = (u >> 24) | ((u >> 8) & 0xff00u) | ((u << 8) & 0xff0000u) | (u << 24);
      file.write(chunk.data(), m * sizeof(float));
    }
  }
  file.commit();
}

void check_writable(const std::string& path) {
  AtomicFile probe(path);
  probe.create_empty();
}   // the probe removes its temporary

void write_file_atomic(const std::string& path, const std::string& bytes) {
  AtomicFile file(path);
  file.open();
  file.write(bytes.data(), bytes.size());
  file.commit();
}

}  // namespace amortile
