// Image files through OpenImageIO: round trips of the pixel types the library writes, and files that are not
// what their extension says (corrupt, misnamed, unknown extension), which are read with the extension's reader
// only and reported with the file and that format; OpenEXR headers are checked against the file first.
#include "hdrslam/io/image_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include "hdrslam/radiometry/calibration_files.h"
#include "support/png_declaring_size.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::ReadText;
using testing::TempDir;
using testing::WriteText;

// A 8x6 ramp with distinct channels, so a swap or a shift shows.
cv::Mat Ramp(int type) {
  cv::Mat image(6, 8, type);
  for (int v = 0; v < image.rows; ++v)
    for (int u = 0; u < image.cols; ++u)
      for (int c = 0; c < image.channels(); ++c) {
        const int value = 10 * u + 7 * v + 50 * c;
        uchar* pixel = image.ptr(v) + u * image.elemSize() + c * image.elemSize1();
        if (image.depth() == CV_8U) *pixel = static_cast<uchar>(value);
        if (image.depth() == CV_16U) *reinterpret_cast<std::uint16_t*>(pixel) = static_cast<std::uint16_t>(300 * value);
        if (image.depth() == CV_32F) *reinterpret_cast<float*>(pixel) = 0.01f * static_cast<float>(value);
      }
  return image;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(ImageIo, RoundTripsThePixelTypes) {
  TempDir dir;
  for (const auto& [name, type] : std::vector<std::pair<std::string, int>>{
           {"rgb.png", CV_8UC3}, {"depth.png", CV_16UC1}, {"grey.pgm", CV_8UC1}, {"float.exr", CV_32FC3}}) {
    SCOPED_TRACE(name);
    const cv::Mat image = Ramp(type);
    WriteImage(dir / name, image);
    EXPECT_TRUE(Equal(ReadImage(dir / name), image));
    const ImageInfo info = ReadImageInfo(dir / name);
    EXPECT_EQ(info.width, 8);
    EXPECT_EQ(info.height, 6);
    EXPECT_EQ(info.channels, image.channels());
  }
  // The extension's case does not matter.
  WriteImage(dir / "upper.PNG", Ramp(CV_8UC3));
  EXPECT_TRUE(Equal(ReadImage(dir / "upper.PNG"), Ramp(CV_8UC3)));
}

TEST(ImageIo, CorruptFilesNameTheFileAndTheFormatOfTheExtension) {
  TempDir dir;
  WriteText(dir / "text.png", "this is a text file, not an image\n");
  std::string message = ErrorOf([&] { ReadImage(dir / "text.png"); });
  EXPECT_THAT(message, HasSubstr((dir / "text.png").string()));
  EXPECT_THAT(message, HasSubstr("not a PNG file (no PNG signature)"));  // the structure check, before libpng
  message = ErrorOf([&] { ReadImageInfo(dir / "text.png"); });
  EXPECT_THAT(message, HasSubstr((dir / "text.png").string()));

  WriteText(dir / "text.exr", "neither is this\n");
  message = ErrorOf([&] { ReadImage(dir / "text.exr"); });
  EXPECT_THAT(message, HasSubstr((dir / "text.exr").string()));
  EXPECT_THAT(message, HasSubstr("not an OpenEXR file"));  // CheckExrHeader, before OpenImageIO

  // A PNG cut short inside its pixels: the header reads, the rows do not.
  WriteImage(dir / "whole.png", Ramp(CV_16UC1));
  const auto size = fs::file_size(dir / "whole.png");
  fs::copy_file(dir / "whole.png", dir / "cut.png");
  fs::resize_file(dir / "cut.png", size - 20);
  message = ErrorOf([&] { ReadImage(dir / "cut.png"); });
  EXPECT_THAT(message, HasSubstr((dir / "cut.png").string()));
  EXPECT_THAT(message, HasSubstr("truncated PNG file: it does not end with a complete IEND chunk"));

  EXPECT_THAT(ErrorOf([&] { ReadImage(dir / "absent.png"); }), HasSubstr("image file not found"));
}

// A PNG's frame is checked before libpng sees it (libpng's default handler would print a bare "libpng error:"
// line first): the signature, IHDR first, a complete IEND at the end. Each break is our message naming the file.
TEST(ImageIo, ABrokenPngFrameIsRejectedBeforeDecoding) {
  TempDir dir;
  WriteImage(dir / "whole.png", Ramp(CV_8UC3));
  const std::string whole = ReadText(dir / "whole.png");
  const auto broken = [&](const std::string& name, const std::string& bytes) {
    WriteText(dir / name, bytes);
    return ErrorOf([&] { ReadImage(dir / name); });
  };
  EXPECT_THAT(broken("short.png", whole.substr(0, 20)), HasSubstr("short.png: truncated PNG file of 20 bytes"));
  std::string no_ihdr = whole;
  no_ihdr.replace(12, 4, "IDAT");
  EXPECT_THAT(broken("no_ihdr.png", no_ihdr), HasSubstr("no_ihdr.png: broken PNG file: the first chunk is not"));
  EXPECT_THAT(broken("no_iend.png", whole.substr(0, whole.size() - 1)),
              HasSubstr("no_iend.png: truncated PNG file: it does not end with a complete IEND chunk"));
  EXPECT_THAT(broken("empty.png", ""), HasSubstr("empty.png: not a PNG file (no PNG signature)"));
  EXPECT_EQ(ReadImage(dir / "whole.png").cols, Ramp(CV_8UC3).cols);  // an intact one still reads
  fs::create_directory(dir / "dir.png");
  EXPECT_THAT(ErrorOf([&] { ReadImage(dir / "dir.png"); }), HasSubstr("dir.png: is a directory, not a regular file"));
}

// A valid PNG named .jpg used to be read as PNG (OpenImageIO tries all its readers when the extension's one
// fails); now it is an error that says what the extension promised.
TEST(ImageIo, AMisnamedFileIsAnErrorNotAGuess) {
  TempDir dir;
  WriteImage(dir / "frame.png", Ramp(CV_8UC3));
  fs::copy_file(dir / "frame.png", dir / "frame.jpg");
  const std::string message = ErrorOf([&] { ReadImage(dir / "frame.jpg"); });
  EXPECT_THAT(message, HasSubstr((dir / "frame.jpg").string()));
  EXPECT_THAT(message, HasSubstr("cannot read image as JPG"));
  EXPECT_THAT(message, HasSubstr("not a JPEG file"));
}

TEST(ImageIo, UnknownOrMissingExtensionsAreErrors) {
  TempDir dir;
  WriteImage(dir / "frame.png", Ramp(CV_8UC3));
  for (const auto& [name, why] : std::vector<std::pair<std::string, std::string>>{
           {"frame.xyz", "no image reader for the extension '.xyz'"},
           {"frame", "image file without an extension"},
           {"frame.", "image file without an extension"}}) {
    SCOPED_TRACE(name);
    fs::copy_file(dir / "frame.png", dir / name);
    const std::string message = ErrorOf([&] { ReadImage(dir / name); });
    EXPECT_THAT(message, HasSubstr((dir / name).string()));
    EXPECT_THAT(message, HasSubstr(why));
  }
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Found by fuzzing (tests/fuzz/regression/vignetting/): OpenEXR allocates an attribute of unknown type at its
// declared size before reading it, 1.7 GB for a 500-byte file, 1.6 s per input under ASan.
TEST(ImageIo, ExrAttributesLargerThanTheFileAreErrors) {
  TempDir dir;
  // A unit-maximum map, so that the vignetting reader accepts the intact file.
  cv::Mat map(6, 8, CV_32FC3, cv::Scalar(1.0f, 1.0f, 1.0f));
  WriteImage(dir / "map.exr", map);
  const std::string good = ReadBytes(dir / "map.exr");
  EXPECT_NO_THROW(CheckExrHeader(dir / "map.exr"));
  EXPECT_NO_THROW(ReadVignetting(dir / "map.exr"));

  // An attribute of an unknown type, declaring 0x696c6863 bytes ("chli", as in the fuzzer's input), put first.
  std::string huge = good.substr(0, 8) + std::string("junk\0opaque\0", 12) + "chli" + good.substr(8);
  WriteBytes(dir / "huge.exr", huge);
  for (const auto& read : std::vector<std::function<void()>>{[&] { ReadImage(dir / "huge.exr"); },
                                                              [&] { ReadVignetting(dir / "huge.exr"); }}) {
    const std::string message = ErrorOf(read);
    EXPECT_THAT(message, HasSubstr((dir / "huge.exr").string()));
    EXPECT_THAT(message, HasSubstr("OpenEXR attribute 'junk' (opaque) declares 1768712291 bytes"));
  }

  // Found by fuzzing as well: a data window 458753 px wide made OpenEXR allocate 88 MB of line buffer before
  // anything was read. Too many bytes for an image hdrslam reads, or too many chunks for the file's size.
  const std::string window_attribute("dataWindow\0box2i\0\x10\0\0\0", 21);
  const std::size_t window = good.find(window_attribute);
  ASSERT_NE(window, std::string::npos);
  const auto with_corners = [&](std::int32_t xmax, std::int32_t ymax) {  // after xmin, ymin
    std::string bytes = good;
    std::memcpy(bytes.data() + window + window_attribute.size() + 8, &xmax, 4);  // little-endian host
    std::memcpy(bytes.data() + window + window_attribute.size() + 12, &ymax, 4);
    return bytes;
  };
  WriteBytes(dir / "big.exr", with_corners(65535, 65535));  // sides within 65536, 48 GiB of pixels
  for (const auto& read : std::vector<std::function<void()>>{[&] { ReadImage(dir / "big.exr"); },
                                                              [&] { ReadVignetting(dir / "big.exr"); }}) {
    const std::string message = ErrorOf(read);
    EXPECT_THAT(message, HasSubstr((dir / "big.exr").string()));
    EXPECT_THAT(message, HasSubstr("OpenEXR header declares 65536x65536 pixels of 12 bytes"));
  }
  // A side beyond 65536: the fuzzer's 458753 px wide window, and a later finding, 7497061x2 (90 MB of pixels,
  // within the byte bound, but OpenEXR cleared 16 lines of that width, 720 MB, before our checks: 7 s under ASan).
  for (const auto& [xmax, ymax, size] : std::vector<std::tuple<std::int32_t, std::int32_t, std::string>>{
           {458752, 327680, "458753x327681"}, {7497060, 1, "7497061x2"}}) {
    WriteBytes(dir / "wide.exr", with_corners(xmax, ymax));
    for (const auto& read : std::vector<std::function<void()>>{[&] { ReadImage(dir / "wide.exr"); },
                                                                [&] { ReadVignetting(dir / "wide.exr"); }}) {
      const std::string message = ErrorOf(read);
      EXPECT_THAT(message, HasSubstr((dir / "wide.exr").string()));
      EXPECT_THAT(message, HasSubstr("OpenEXR data window " + size + " has a side beyond 65536 pixels"));
    }
  }
  WriteBytes(dir / "tall.exr", with_corners(7, 59999));
  EXPECT_THAT(ErrorOf([&] { ReadImage(dir / "tall.exr"); }), HasSubstr("chunks, whose offsets alone need more"));

  // Cut inside the header (the first attribute's name is "channels").
  WriteBytes(dir / "cut.exr", good.substr(0, 12));
  EXPECT_THAT(ErrorOf([&] { ReadImage(dir / "cut.exr"); }), HasSubstr("OpenEXR header cut short"));
  WriteBytes(dir / "magic.exr", "v/1");
  EXPECT_THAT(ErrorOf([&] { ReadImage(dir / "magic.exr"); }), HasSubstr("not an OpenEXR file"));
}

// Issue 19: a 746 KB PNG declaring 16000x16000 was decoded (893 MB, 4.5 s) before being skipped as the wrong
// size. The header is compared first: this one's pixels are garbage, so any attempt to decode them would fail.
TEST(ImageIo, TheSizeIsComparedBeforeAnyPixelIsDecoded) {
  TempDir dir;
  const fs::path bomb = dir / "bomb.png";
  WriteText(bomb, testing::PngDeclaringSize(16000, 16000));
  EXPECT_EQ(ReadImageInfo(bomb).width, 16000);
  cv::Size found;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_TRUE(ReadRgb8OfSize(bomb, {160, 120}, &found).empty());
  EXPECT_TRUE(ReadImageOfSize(bomb, {160, 120}, nullptr).empty());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(found, cv::Size(16000, 16000));
  EXPECT_LT(seconds, 0.5);
  // An image of the expected size is read as ReadRgb8 / ReadImage read it.
  WriteImage(dir / "ramp.png", Ramp(CV_8UC3));
  WriteImage(dir / "ramp16.png", Ramp(CV_16UC1));
  EXPECT_EQ(cv::norm(ReadRgb8OfSize(dir / "ramp.png", {8, 6}, &found), Ramp(CV_8UC3), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(ReadImageOfSize(dir / "ramp16.png", {8, 6}, &found), Ramp(CV_16UC1), cv::NORM_INF), 0.0);
  EXPECT_TRUE(ReadRgb8OfSize(dir / "ramp.png", {6, 8}, &found).empty());
  EXPECT_EQ(found, cv::Size(8, 6));
}

// Issue 19: no EXR channel hdrslam writes holds NaN or Inf; a half channel beyond half's range is float.
TEST(ImageIo, ExrChannelsAreFiniteAndHalfOnlyWithinItsRange) {
  TempDir dir;
  cv::Mat small(6, 8, CV_32F, cv::Scalar(2.0)), large(6, 8, CV_32F, cv::Scalar(1.0));
  large.at<float>(3, 5) = 1e6f;  // half's largest is 65504
  // Named in alphabetical order: OpenEXR stores channels sorted by name.
  WriteExrChannels(dir / "a.exr", {{"a_small", small, true}, {"b_large", large, true}});
  auto input = OIIO::ImageInput::open((dir / "a.exr").string());
  ASSERT_TRUE(input);
  EXPECT_EQ(input->spec().channelformat(0), OIIO::TypeDesc::HALF);
  EXPECT_EQ(input->spec().channelformat(1), OIIO::TypeDesc::FLOAT);
  std::vector<float> pixels(6 * 8 * 2);
  ASSERT_TRUE(input->read_image(0, 0, 0, 2, OIIO::TypeDesc::FLOAT, pixels.data()));
  input->close();
  EXPECT_EQ(pixels[(3 * 8 + 5) * 2 + 1], 1e6f);

  cv::Mat bad = small.clone();
  bad.at<float>(4, 2) = std::numeric_limits<float>::infinity();
  EXPECT_THAT(ErrorOf([&] { WriteExrChannels(dir / "b.exr", {{"a_small", small, true}, {"bad", bad, false}}); }),
              AllOf(HasSubstr((dir / "b.exr").string()), HasSubstr("channel 'bad', pixel (2, 4) is inf")));
  EXPECT_FALSE(fs::exists(dir / "b.exr"));
}

}  // namespace
}  // namespace hdrslam
