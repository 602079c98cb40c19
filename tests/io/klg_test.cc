// .klg logs: raw and compressed round trips (depth exact, JPEG colour approximate, the logger's channel
// convention), and malformed files (truncated, negative sizes, wrong frame count, corrupt payloads) reported
// with the file and the frame.
#include "hdrslam/io/klg.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "support/test_support.h"

namespace hdrslam {
namespace {

using ::testing::HasSubstr;

constexpr int kW = 160, kH = 120;

// Depth: a tilted plane with a random pattern of holes, values up to ~8 m in millimetres.
cv::Mat MakeDepth(int frame) {
  std::mt19937 rng(100 + frame);
  std::uniform_int_distribution<int> hole(0, 19);
  cv::Mat depth(kH, kW, CV_16U);
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u)
      depth.at<std::uint16_t>(v, u) = hole(rng) == 0 ? 0 : static_cast<std::uint16_t>(800 + 7 * u + 3 * v + 50 * frame);
  return depth;
}

// Colour: smooth gradients (JPEG reproduces them within a few levels), red-dominated so that a channel swap
// shows.
cv::Mat MakeRgb(int frame) {
  cv::Mat rgb(kH, kW, CV_8UC3);
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u)
      rgb.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<uchar>(180 + (u + frame) % 60), static_cast<uchar>(40 + v / 2),
                                          static_cast<uchar>(20 + u / 8));
  return rgb;
}

KlgWriterOptions Options(bool compress, KlgImageEncoding image) {
  KlgWriterOptions o;
  o.format.width = kW;
  o.format.height = kH;
  o.compress_depth = compress;
  o.image = image;
  o.jpeg_quality = 95;
  return o;
}

void WriteLog(const std::filesystem::path& path, const KlgWriterOptions& options, int frames) {
  KlgWriter writer(path, options);
  for (int i = 0; i < frames; ++i) writer.Write(1305031102.175304 + i / 30.0, MakeRgb(i), MakeDepth(i));
  writer.Close();
}

KlgOptions ReadOptions() {
  KlgOptions o;
  o.width = kW;
  o.height = kH;
  return o;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  const cv::Scalar m = cv::mean(diff);
  return (m[0] + m[1] + m[2]) / 3.0;
}

TEST(Klg, RawRoundTripIsExact) {
  testing::TempDir dir;
  const auto path = dir / "raw.klg";
  WriteLog(path, Options(false, KlgImageEncoding::kRaw), 4);
  // Raw sizes: every frame is 16 + w*h*2 + w*h*3 bytes after the int32 count.
  EXPECT_EQ(std::filesystem::file_size(path), 4u + 4u * (16u + kW * kH * 5u));
  KlgReader reader(path, ReadOptions());
  ASSERT_EQ(reader.num_frames(), 4);
  KlgFrame frame;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(reader.Next(&frame));
    EXPECT_NEAR(frame.timestamp_s, 1305031102.175304 + i / 30.0, 0.6e-6);  // rounded to microseconds
    ASSERT_EQ(frame.depth.type(), CV_16U);
    ASSERT_EQ(frame.rgb.type(), CV_8UC3);
    EXPECT_EQ(cv::norm(frame.depth, MakeDepth(i), cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(frame.rgb, MakeRgb(i), cv::NORM_INF), 0.0);
  }
  EXPECT_FALSE(reader.Next(&frame));
  reader.Seek(2);
  ASSERT_TRUE(reader.Next(&frame));
  EXPECT_EQ(cv::norm(frame.depth, MakeDepth(2), cv::NORM_INF), 0.0);
}

TEST(Klg, CompressedDepthIsExactAndJpegColourClose) {
  testing::TempDir dir;
  const auto path = dir / "compressed.klg";
  WriteLog(path, Options(true, KlgImageEncoding::kJpeg), 3);
  EXPECT_LT(std::filesystem::file_size(path), 3u * kW * kH * 2u);  // smaller than the raw depth alone
  KlgReader reader(path, ReadOptions());
  ASSERT_EQ(reader.num_frames(), 3);
  KlgFrame frame;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(reader.Next(&frame));
    EXPECT_EQ(cv::norm(frame.depth, MakeDepth(i), cv::NORM_INF), 0.0);
    ASSERT_EQ(frame.rgb.size(), cv::Size(kW, kH));
    // Quality 95 on smooth gradients (with 4:2:0 chroma): within a few levels on average.
    EXPECT_LT(MeanAbsDiff(frame.rgb, MakeRgb(i)), 3.0);
  }
}

TEST(Klg, JpegFollowsTheLoggersChannelConvention) {
  testing::TempDir dir;
  const auto path = dir / "jpeg.klg";
  WriteLog(path, Options(true, KlgImageEncoding::kJpeg), 1);
  KlgFrame frame;
  // The JPEG's nominal channels are B G R (the logger hands RGB bytes to an encoder that expects BGR): read
  // without the swap, the red-dominated image comes back blue-dominated.
  KlgOptions plain = ReadOptions();
  plain.jpeg_channels_swapped = false;
  KlgReader raw_reader(path, plain);
  ASSERT_TRUE(raw_reader.Next(&frame));
  const cv::Scalar nominal = cv::mean(frame.rgb);
  EXPECT_GT(nominal[2], 150.0);
  EXPECT_LT(nominal[0], 60.0);
  KlgReader reader(path, ReadOptions());
  ASSERT_TRUE(reader.Next(&frame));
  const cv::Scalar rgb = cv::mean(frame.rgb);
  EXPECT_GT(rgb[0], 150.0);  // R
  EXPECT_LT(rgb[2], 60.0);   // B
}

TEST(Klg, DepthOnlyFramesHaveNoColour) {
  testing::TempDir dir;
  const auto path = dir / "depth_only.klg";
  {
    KlgWriter writer(path, Options(true, KlgImageEncoding::kNone));
    writer.Write(2.0, cv::Mat(), MakeDepth(0));
    writer.Close();
  }
  KlgReader reader(path, ReadOptions());
  KlgFrame frame;
  ASSERT_TRUE(reader.Next(&frame));
  EXPECT_TRUE(frame.rgb.empty());
  EXPECT_EQ(cv::norm(frame.depth, MakeDepth(0), cv::NORM_INF), 0.0);
  EXPECT_DOUBLE_EQ(frame.timestamp_s, 2.0);
}

TEST(Klg, WriterIsAtomicAndChecksItsInput) {
  testing::TempDir dir;
  const auto path = dir / "atomic.klg";
  {
    KlgWriter writer(path, Options(true, KlgImageEncoding::kRaw));
    writer.Write(0.0, MakeRgb(0), MakeDepth(0));
    EXPECT_FALSE(std::filesystem::exists(path));  // not before Close()
    const std::string message = testing::ErrorOf([&] { writer.Write(0.1, MakeRgb(0), cv::Mat(kH, kW, CV_32F)); });
    EXPECT_THAT(message, HasSubstr("frame 1"));
    EXPECT_THAT(message, HasSubstr("CV_16U"));
  }
  EXPECT_TRUE(testing::ListFiles(dir.path()).empty());  // an unclosed writer leaves nothing
  KlgWriterOptions bad = Options(true, KlgImageEncoding::kJpeg);
  bad.jpeg_quality = 0;
  EXPECT_THAT(testing::ErrorOf([&] { KlgWriter w(path, bad); }), HasSubstr("jpeg_quality"));
}

// ----------------------------------------------------------------------------------------- malformed files
std::vector<char> ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void WriteBytes(const std::filesystem::path& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}
// Byte offset of frame `index`'s header in a log whose frames are all raw.
std::size_t RawFrameOffset(int index) { return 4 + index * (16 + kW * kH * 5); }

class KlgMalformed : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteLog(good_, Options(false, KlgImageEncoding::kRaw), 3);
    bytes_ = ReadBytes(good_);
  }
  std::string OpenError(const std::vector<char>& bytes) {
    WriteBytes(bad_, bytes);
    return testing::ErrorOf([&] { KlgReader reader(bad_, ReadOptions()); });
  }
  testing::TempDir dir_;
  std::filesystem::path good_ = dir_ / "good.klg", bad_ = dir_ / "bad.klg";
  std::vector<char> bytes_;
};

TEST_F(KlgMalformed, TruncatedPayloadNamesFileAndFrame) {
  std::vector<char> cut(bytes_.begin(), bytes_.begin() + RawFrameOffset(2) + 16 + 1000);
  const std::string message = OpenError(cut);
  EXPECT_THAT(message, HasSubstr(bad_.string()));
  EXPECT_THAT(message, HasSubstr("frame 2: truncated"));
}

TEST_F(KlgMalformed, TruncatedHeaderNamesFileAndFrame) {
  std::vector<char> cut(bytes_.begin(), bytes_.begin() + RawFrameOffset(1) + 10);
  const std::string message = OpenError(cut);
  EXPECT_THAT(message, HasSubstr(bad_.string()));
  EXPECT_THAT(message, HasSubstr("frame 1: truncated"));
  EXPECT_THAT(message, HasSubstr("header"));
}

TEST_F(KlgMalformed, NegativeSizesAreRejected) {
  std::vector<char> bytes = bytes_;
  const std::int32_t negative = -5;
  std::memcpy(bytes.data() + RawFrameOffset(1) + 8, &negative, 4);  // depth size of frame 1
  std::string message = OpenError(bytes);
  EXPECT_THAT(message, HasSubstr(bad_.string()));
  EXPECT_THAT(message, HasSubstr("frame 1: bad depth size -5"));
  bytes = bytes_;
  std::memcpy(bytes.data() + RawFrameOffset(2) + 12, &negative, 4);  // image size of frame 2
  message = OpenError(bytes);
  EXPECT_THAT(message, HasSubstr("frame 2: bad image size -5"));
  bytes = bytes_;
  const std::int32_t huge = 1 << 30;
  std::memcpy(bytes.data() + RawFrameOffset(0) + 8, &huge, 4);
  EXPECT_THAT(OpenError(bytes), HasSubstr("frame 0: bad depth size"));
  bytes = bytes_;
  std::memcpy(bytes.data(), &negative, 4);
  EXPECT_THAT(OpenError(bytes), HasSubstr("negative frame count -5"));
}

TEST_F(KlgMalformed, WrongFrameCountIsReported) {
  std::vector<char> bytes = bytes_;
  const std::int32_t more = 5, fewer = 2, zero = 0;
  std::memcpy(bytes.data(), &more, 4);
  std::string message = OpenError(bytes);
  EXPECT_THAT(message, HasSubstr("frame 3: truncated"));
  EXPECT_THAT(message, HasSubstr("declares 5 frames"));
  std::memcpy(bytes.data(), &fewer, 4);
  message = OpenError(bytes);
  EXPECT_THAT(message, HasSubstr(bad_.string()));
  EXPECT_THAT(message, HasSubstr("declares 2 frames but"));
  std::memcpy(bytes.data(), &zero, 4);  // an unfinished logger's file
  EXPECT_THAT(OpenError(bytes), HasSubstr("declares 0 frames but"));
  EXPECT_THAT(OpenError({'a', 'b'}), HasSubstr("too short"));
}

TEST_F(KlgMalformed, CorruptPayloadsFailInNextWithTheFrame) {
  const auto compressed = dir_ / "compressed.klg";
  WriteLog(compressed, Options(true, KlgImageEncoding::kJpeg), 2);
  std::vector<char> bytes = ReadBytes(compressed);
  // Garble frame 1's zlib stream (after its 2-byte zlib header).
  std::int32_t depth0 = 0, image0 = 0;
  std::memcpy(&depth0, bytes.data() + 4 + 8, 4);
  std::memcpy(&image0, bytes.data() + 4 + 12, 4);
  const std::size_t frame1 = 4 + 16 + depth0 + image0;
  for (int i = 2; i < 40; ++i) bytes[frame1 + 16 + i] = static_cast<char>(0xA5 ^ i);
  WriteBytes(bad_, bytes);
  KlgReader reader(bad_, ReadOptions());
  KlgFrame frame;
  ASSERT_TRUE(reader.Next(&frame));  // frame 0 is intact
  std::string message = testing::ErrorOf([&] { reader.Next(&frame); });
  EXPECT_THAT(message, HasSubstr(bad_.string()));
  EXPECT_THAT(message, HasSubstr("frame 1:"));
  EXPECT_THAT(message, HasSubstr("depth"));

  // Garble frame 0's JPEG marker.
  bytes = ReadBytes(compressed);
  bytes[4 + 16 + depth0] = 0;
  WriteBytes(bad_, bytes);
  KlgReader jpeg_reader(bad_, ReadOptions());
  message = testing::ErrorOf([&] { jpeg_reader.Next(&frame); });
  EXPECT_THAT(message, HasSubstr("frame 0: colour"));

  // Keep the marker, zero the rest of the JPEG (libjpeg skips garbage to the next marker, so there must be
  // none): the JPEG reader's own message, as no other reader is tried.
  bytes = ReadBytes(compressed);
  std::fill(bytes.begin() + 4 + 16 + depth0 + 2, bytes.begin() + 4 + 16 + depth0 + image0, '\0');
  WriteBytes(bad_, bytes);
  KlgReader garbled_jpeg_reader(bad_, ReadOptions());
  message = testing::ErrorOf([&] { garbled_jpeg_reader.Next(&frame); });
  EXPECT_THAT(message, HasSubstr(bad_.string()));
  EXPECT_THAT(message, HasSubstr("frame 0: corrupt JPEG colour"));
  EXPECT_THAT(message, HasSubstr("JPEG"));

  // The right bytes at the wrong resolution: the depth does not decompress to width*height*2.
  KlgOptions wrong = ReadOptions();
  wrong.width = 2 * kW;
  KlgReader wrong_reader(compressed, wrong);
  message = testing::ErrorOf([&] { wrong_reader.Next(&frame); });
  EXPECT_THAT(message, HasSubstr("frame 0: depth decompresses to"));
  EXPECT_THAT(message, HasSubstr("wrong resolution"));
}

// Found by fuzzing (tests/fuzz/regression/klg/): a log rejected by the constructor's header walk used to keep its
// file open (no destructor runs after a throwing constructor).
TEST(Klg, RejectedLogsDoNotLeakFileDescriptors) {
  testing::TempDir dir;
  std::string log(4 + 16, '\0');
  const std::int32_t count = 1, bad_depth_size = -5;
  std::memcpy(log.data(), &count, 4);
  std::memcpy(log.data() + 12, &bad_depth_size, 4);
  testing::WriteText(dir / "bad.klg", log);
  auto open_descriptors = [] {
    return std::distance(std::filesystem::directory_iterator("/proc/self/fd"), std::filesystem::directory_iterator{});
  };
  const auto before = open_descriptors();
  for (int i = 0; i < 50; ++i)
    EXPECT_THAT(testing::ErrorOf([&] { KlgReader reader(dir / "bad.klg"); }), HasSubstr("bad depth size -5"));
  EXPECT_EQ(open_descriptors(), before);
}

}  // namespace
}  // namespace hdrslam
