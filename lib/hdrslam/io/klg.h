// ElasticFusion / Kintinuous `.klg` logs (docs/formats.md "ElasticFusion .klg log"): the RGB-D format their
// users most ask to convert to and from, read as a stream of frames and written for conversion and tests.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace hdrslam {

// A .klg stores depth in millimetres: depth_m = value / kKlgDepthScale.
inline constexpr double kKlgDepthScale = 1000.0;

struct KlgFrame {
  double timestamp_s = 0.0;  // the log's int64 microseconds / 1e6
  cv::Mat rgb;               // CV_8UC3, R G B order; empty when the frame stores no colour (image size 0)
  cv::Mat depth;             // CV_16U, millimetres (kKlgDepthScale per metre), 0 = no depth
};

struct KlgOptions {
  // The log does not store the resolution; ElasticFusion's default is 640x480.
  int width = 640;   // pixels
  int height = 480;  // pixels
  // JPEG colour as Kintinuous' logger writes it: its RGB bytes go to OpenCV's encoder, which takes them for
  // B G R, so the JPEG's nominal channels are swapped and ElasticFusion's OpenCV decoder swaps them back.
  // true reproduces that (reading and writing); false: the JPEG holds true RGB.
  bool jpeg_channels_swapped = true;
  bool Check() const;  // throws hdrslam::Error naming the field
};

// Streams the frames of a .klg. Open() walks the frame headers once (seeking past the payloads), so a
// truncated file, negative or implausible sizes and a frame count that disagrees with the file are reported
// before the first frame, naming the file and the frame; Next() decodes (zlib / JPEG) and reports corrupt
// payloads the same way. Buffers of `frame` are reused when they have the right size.
class KlgReader {
 public:
  explicit KlgReader(const std::filesystem::path& path, const KlgOptions& options = {});
  ~KlgReader();
  KlgReader(const KlgReader&) = delete;
  KlgReader& operator=(const KlgReader&) = delete;

  int num_frames() const { return static_cast<int>(frames_.size()); }
  int next_index() const { return next_; }  // index of the frame Next() reads
  const std::filesystem::path& path() const { return path_; }
  const KlgOptions& options() const { return options_; }

  // Reads frame next_index() into *frame; false after the last frame.
  bool Next(KlgFrame* frame);
  // Rewinds so that Next() reads frame `index` (0 <= index <= num_frames()).
  void Seek(int index);

 private:
  struct FrameEntry {
    std::int64_t timestamp_us = 0;
    std::int32_t depth_size = 0, image_size = 0;
    std::int64_t payload_offset = 0;  // bytes from the start of the file to the depth payload
  };
  [[noreturn]] void Fail(int frame, const std::string& message) const;
  void IndexFrames(std::int64_t file_bytes);  // the header walk of the constructor

  std::filesystem::path path_;
  KlgOptions options_;
  std::FILE* file_ = nullptr;
  std::vector<FrameEntry> frames_;
  int next_ = 0;
  std::vector<unsigned char> depth_bytes_, image_bytes_;  // reused read buffers
};

enum class KlgImageEncoding {
  kJpeg,  // as Kintinuous' logger (quality KlgWriterOptions::jpeg_quality)
  kRaw,   // width*height*3 bytes R G B
  kNone,  // image size 0: depth only
};

struct KlgWriterOptions {
  KlgOptions format;            // resolution and JPEG channel convention
  bool compress_depth = true;   // zlib (as the logger) or raw width*height*2 bytes
  int zlib_level = 1;           // 1..9; the logger uses Z_BEST_SPEED
  KlgImageEncoding image = KlgImageEncoding::kJpeg;
  int jpeg_quality = 90;        // 1..100; the logger uses 90
  bool Check() const;
};

// Writes a .klg frame by frame into a temporary beside the target; Close() writes the frame count and renames
// it into place, so a reader never sees a partial log. Destroying an unclosed writer discards the temporary.
class KlgWriter {
 public:
  explicit KlgWriter(const std::filesystem::path& path, const KlgWriterOptions& options = {});
  ~KlgWriter();
  KlgWriter(const KlgWriter&) = delete;
  KlgWriter& operator=(const KlgWriter&) = delete;

  // rgb: CV_8UC3 R G B (ignored, may be empty, with KlgImageEncoding::kNone); depth: CV_16U millimetres; both
  // of the options' resolution. Timestamps are rounded to microseconds.
  void Write(double timestamp_s, const cv::Mat& rgb, const cv::Mat& depth);
  void Close();
  int frames_written() const { return frames_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int frames_ = 0;
};

}  // namespace hdrslam
