// Image and array writers: round trips, the NPY layout byte by byte, and the atomic-write rules
// (errors name the path, nothing is left behind, an existing file survives a failed write).
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <string>

#include "host/error.h"
#include "host/image_io.h"

namespace amortile {
namespace {

namespace fs = std::filesystem;

// A fresh, empty folder per test, removed afterwards.
class ImageIo : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("amortile-io-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_, fs::perms::owner_all, fs::perm_options::add, ec);
    for (const auto& e : fs::recursive_directory_iterator(dir_, ec))
      fs::permissions(e.path(), fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(dir_, ec);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::set<std::string> listing(const fs::path& d) const {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(d)) names.insert(e.path().filename().string());
    return names;
  }
  std::set<std::string> listing() const { return listing(dir_); }
  fs::path dir_;
};

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}
void spit(const std::string& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary);
  f << s;
}

// 5x3 test image: every pixel different, with opaque, half-transparent and fully transparent alpha
// (a transparent pixel keeps its colour: the files hold straight alpha).
RgbaImage test_image() {
  RgbaImage img;
  img.width = 5;
  img.height = 3;
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) {
      const int i = y * 5 + x;
      img.pixels.push_back(static_cast<std::uint8_t>(17 * i));
      img.pixels.push_back(static_cast<std::uint8_t>(255 - 13 * i));
      img.pixels.push_back(static_cast<std::uint8_t>((x * 60 + y * 7) % 256));
      img.pixels.push_back(static_cast<std::uint8_t>(y == 0 ? 255 : y == 1 ? 128 : (x == 0 ? 0 : 40 * x)));
    }
  return img;
}

void expect_same(const RgbaImage& a, const RgbaImage& b) {
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  for (std::size_t i = 0; i < a.pixels.size(); ++i)
    EXPECT_EQ(int(a.pixels[i]), int(b.pixels[i])) << "byte " << i << " (pixel " << i / 4 << ")";
}

TEST_F(ImageIo, PngRoundTrip) {
  const RgbaImage img = test_image();
  write_image(path("a.png"), img);
  expect_same(read_image(path("a.png")), img);
  write_image(path("b.PNG"), img);   // extension case does not matter
  expect_same(read_image(path("b.PNG")), img);
  EXPECT_EQ(listing(), (std::set<std::string>{"a.png", "b.PNG"}));   // no temporaries left
  auto in = OIIO::ImageInput::open(path("a.png"));
  ASSERT_TRUE(in);
  EXPECT_STREQ(in->format_name(), "png");
}

TEST_F(ImageIo, PngOverwritesExistingFile) {
  spit(path("a.png"), "old");
  write_image(path("a.png"), test_image());
  expect_same(read_image(path("a.png")), test_image());
}

TEST_F(ImageIo, TiffRoundTrip) {
  const RgbaImage img = test_image();
  write_image(path("a.tif"), img);
  write_image(path("b.tiff"), img);
  expect_same(read_image(path("a.tif")), img);
  expect_same(read_image(path("b.tiff")), img);
  auto in = OIIO::ImageInput::open(path("a.tif"));
  ASSERT_TRUE(in);
  EXPECT_STREQ(in->format_name(), "tiff");
  EXPECT_EQ(in->spec().format, OIIO::TypeDesc::UINT8);
  EXPECT_EQ(listing(), (std::set<std::string>{"a.tif", "b.tiff"}));
}

TEST_F(ImageIo, ExrWrittenAsHalfAndReadable) {
  const RgbaImage img = test_image();
  write_image(path("a.exr"), img);
  {
    auto in = OIIO::ImageInput::open(path("a.exr"));
    ASSERT_TRUE(in);
    EXPECT_STREQ(in->format_name(), "openexr");
    EXPECT_EQ(in->spec().format, OIIO::TypeDesc::HALF);
    EXPECT_EQ(in->spec().nchannels, 4);
    // Stored premultiplied (OpenEXR's convention): pixel (1,1) has alpha 128/255.
    std::vector<float> f(5 * 3 * 4);
    ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, f.data()));
    const std::size_t i = (1 * 5 + 1) * 4;
    const float a = 128.0f / 255.0f;
    EXPECT_NEAR(f[i + 3], a, 1e-3);
    EXPECT_NEAR(f[i + 0], img.pixels[i] / 255.0f * a, 2e-3);
  }
  const RgbaImage back = read_image(path("a.exr"));
  ASSERT_EQ(back.width, 5);
  ASSERT_EQ(back.height, 3);
  for (std::size_t p = 0; p < 15; ++p) {
    const int alpha = img.pixels[p * 4 + 3];
    EXPECT_EQ(back.pixels[p * 4 + 3], alpha) << "pixel " << p;
    if (alpha == 0) continue;   // colour of a transparent pixel is not kept under premultiplication
    const int tol = alpha == 255 ? 1 : 3;
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(back.pixels[p * 4 + c], img.pixels[p * 4 + c], tol) << "pixel " << p << " channel " << c;
  }
}

TEST_F(ImageIo, ReadRgbAddsOpaqueAlpha) {
  const std::string p = path("rgb.png");
  {
    auto out = OIIO::ImageOutput::create(p);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(2, 1, 3, OIIO::TypeDesc::UINT8);
    ASSERT_TRUE(out->open(p, spec));
    const std::uint8_t rgb[6] = {1, 2, 3, 250, 251, 252};
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, rgb));
    ASSERT_TRUE(out->close());
  }
  const RgbaImage img = read_image(p);
  EXPECT_EQ(img.pixels, (std::vector<std::uint8_t>{1, 2, 3, 255, 250, 251, 252, 255}));
}

TEST_F(ImageIo, ReadMissingFileIsInputError) {
  EXPECT_THROW(read_image(path("missing.png")), InputError);
  spit(path("junk.png"), "this is not a png");
  EXPECT_THROW(read_image(path("junk.png")), InputError);
}

TEST_F(ImageIo, NpyLayout) {
  const float data[6] = {0.0f, 1.5f, -2.0f, 3.25f, 1e-3f, 65504.0f};
  write_npy_f32(path("a.npy"), data, 2, 3);
  const std::string s = slurp(path("a.npy"));
  ASSERT_GE(s.size(), 10u);
  EXPECT_EQ(s.substr(0, 6), std::string("\x93NUMPY", 6));
  EXPECT_EQ(s[6], '\x01');   // version 1.0
  EXPECT_EQ(s[7], '\x00');
  const std::size_t header_len =
      static_cast<unsigned char>(s[8]) | (static_cast<std::size_t>(static_cast<unsigned char>(s[9])) << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  ASSERT_EQ(s.size(), 10 + header_len + 6 * 4);
  const std::string header = s.substr(10, header_len);
  const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }";
  EXPECT_EQ(header.substr(0, dict.size()), dict);
  EXPECT_EQ(header.back(), '\n');
  for (std::size_t i = dict.size(); i + 1 < header.size(); ++i) EXPECT_EQ(header[i], ' ') << i;
  // Little-endian float32, C order: 1.5f = 0x3fc00000, -2.0f = 0xc0000000.
  const std::string body = s.substr(10 + header_len);
  EXPECT_EQ(body.substr(4, 4), std::string("\x00\x00\xc0\x3f", 4));
  EXPECT_EQ(body.substr(8, 4), std::string("\x00\x00\x00\xc0", 4));
  for (int i = 0; i < 6; ++i) {
    const unsigned char* b = reinterpret_cast<const unsigned char*>(body.data()) + 4 * i;
    const std::uint32_t u = b[0] | (b[1] << 8) | (b[2] << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
    float f;
    std::memcpy(&f, &u, 4);
    EXPECT_EQ(f, data[i]) << i;
  }
  EXPECT_EQ(listing(), (std::set<std::string>{"a.npy"}));
}

TEST_F(ImageIo, NpyLargerShapeStillAligned) {
  std::vector<float> data(1234 * 777, 0.5f);
  write_npy_f32(path("big.npy"), data.data(), 1234, 777);
  const std::string s = slurp(path("big.npy"));
  const std::size_t header_len = static_cast<unsigned char>(s[8]) | (static_cast<unsigned char>(s[9]) << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  EXPECT_NE(s.find("'shape': (1234, 777), }"), std::string::npos);
  EXPECT_EQ(s.size(), 10 + header_len + data.size() * 4);
}

TEST_F(ImageIo, WriteFileAtomic) {
  write_file_atomic(path("a.json"), "{\"x\": 1}\n");
  EXPECT_EQ(slurp(path("a.json")), "{\"x\": 1}\n");
  write_file_atomic(path("a.json"), "second");
  EXPECT_EQ(slurp(path("a.json")), "second");
  write_file_atomic(path("empty"), "");
  EXPECT_EQ(slurp(path("empty")), "");
  EXPECT_EQ(listing(), (std::set<std::string>{"a.json", "empty"}));
}

TEST_F(ImageIo, UnknownExtensionCreatesNothing) {
  for (const char* name : {"a.jpg", "a", "a.png.bak"}) {
    try {
      write_image(path(name), test_image());
      ADD_FAILURE() << "expected InputError for " << name;
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(path(name)), std::string::npos) << m;
      EXPECT_NE(m.find(".png"), std::string::npos) << m;
      EXPECT_NE(m.find(".tif"), std::string::npos) << m;
      EXPECT_NE(m.find(".exr"), std::string::npos) << m;
    }
  }
  EXPECT_TRUE(listing().empty());
}

TEST_F(ImageIo, MissingFolderIsInputErrorAndLeavesNothing) {
  const std::string target = path("no/such/folder/a.png");
  try {
    write_image(target, test_image());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(target), std::string::npos) << m;
    EXPECT_NE(m.find("does not exist"), std::string::npos) << m;
  }
  const float f[1] = {1.0f};
  EXPECT_THROW(write_npy_f32(path("no/a.npy"), f, 1, 1), InputError);
  EXPECT_THROW(write_file_atomic(path("no/a.txt"), "x"), InputError);
  spit(path("plainfile"), "x");   // a file where a folder should be
  EXPECT_THROW(write_file_atomic(path("plainfile/a.txt"), "x"), InputError);
  EXPECT_EQ(listing(), (std::set<std::string>{"plainfile"}));
}

TEST_F(ImageIo, ExistingFileSurvivesRejectedWrite) {
  spit(path("keep.jpg"), "OLD CONTENTS");
  EXPECT_THROW(write_image(path("keep.jpg"), test_image()), InputError);
  EXPECT_EQ(slurp(path("keep.jpg")), "OLD CONTENTS");
  EXPECT_EQ(listing(), (std::set<std::string>{"keep.jpg"}));
}

TEST_F(ImageIo, FailedRenameRemovesTemporaryAndKeepsTarget) {
  // The target is a non-empty folder: the image is written to the temporary, then the rename fails.
  fs::create_directory(dir_ / "d.png");
  spit(path("d.png/inside"), "OLD");
  EXPECT_THROW(write_image(path("d.png"), test_image()), InputError);
  EXPECT_THROW(write_file_atomic(path("d.png"), "new"), InputError);
  const float f[1] = {1.0f};
  EXPECT_THROW(write_npy_f32(path("d.png"), f, 1, 1), InputError);
  EXPECT_TRUE(fs::is_directory(dir_ / "d.png"));
  EXPECT_EQ(slurp(path("d.png/inside")), "OLD");
  EXPECT_EQ(listing(), (std::set<std::string>{"d.png"}));   // no temporaries left
}

TEST_F(ImageIo, UnwritableFolderKeepsOldFile) {
  write_image(path("old.png"), test_image());
  const std::string before = slurp(path("old.png"));
  fs::permissions(dir_, fs::perms::owner_read | fs::perms::owner_exec);
  {
    // Root ignores permissions; the test needs a folder the process really cannot write.
    std::ofstream probe(path("probe"));
    if (probe) {
      probe.close();
      fs::remove(path("probe"));
      fs::permissions(dir_, fs::perms::owner_all);
      GTEST_SKIP() << "running with permission to write anywhere (root?)";
    }
  }
  RgbaImage other = test_image();
  other.pixels[0] ^= 0xff;
  try {
    write_image(path("old.png"), other);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path("old.png")), std::string::npos) << m;
    EXPECT_NE(m.find("ermission"), std::string::npos) << m;
  }
  EXPECT_THROW(write_file_atomic(path("old.png"), "x"), InputError);
  fs::permissions(dir_, fs::perms::owner_all);
  EXPECT_EQ(slurp(path("old.png")), before);
  EXPECT_EQ(listing(), (std::set<std::string>{"old.png"}));
}

}  // namespace
}  // namespace amortile
