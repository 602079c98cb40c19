// .klg reading and writing: frame headers are indexed once at open, payloads decoded per frame (zlib for depth,
// OpenImageIO's in-memory JPEG codec for colour, so no image codec beyond the existing dependencies).
#include "hdrslam/io/klg.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <system_error>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <opencv2/imgproc.hpp>
#include <zlib.h>

#include "hdrslam/io/oiio_error.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the .klg reader assumes a little-endian host (the format is the logger's memory layout)"
#endif

namespace hdrslam {
namespace {

constexpr std::int64_t kFrameHeaderBytes = 8 + 4 + 4;  // int64 timestamp, int32 depth size, int32 image size

std::int64_t RawDepthBytes(const KlgOptions& o) { return std::int64_t{o.width} * o.height * 2; }
std::int64_t RawImageBytes(const KlgOptions& o) { return std::int64_t{o.width} * o.height * 3; }
// Upper bounds on plausible payloads: zlib's worst case, and a JPEG of pure noise at quality 100 (< 2 bytes
// per sample) plus its markers. Larger sizes mean a corrupt header, not a big frame.
std::int64_t MaxDepthBytes(const KlgOptions& o) { return static_cast<std::int64_t>(compressBound(RawDepthBytes(o))); }
std::int64_t MaxImageBytes(const KlgOptions& o) { return 2 * RawImageBytes(o) + 65536; }

}  // namespace

bool KlgOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(KlgOptions, width, 1, 16384);
  HDRSLAM_CHECK_OPTION_IN(KlgOptions, height, 1, 16384);
  return true;
}

bool KlgWriterOptions::Check() const {
  format.Check();
  HDRSLAM_CHECK_OPTION_IN(KlgWriterOptions, zlib_level, 1, 9);
  HDRSLAM_CHECK_OPTION_IN(KlgWriterOptions, jpeg_quality, 1, 100);
  return true;
}

// ------------------------------------------------------------------------------------------------ reader
KlgReader::KlgReader(const std::filesystem::path& path, const KlgOptions& options)
    : path_(path), options_(options) {
  options_.Check();
  CheckInputFile(path_, ".klg log");
  std::error_code ec;
  const std::uintmax_t file_bytes = std::filesystem::file_size(path_, ec);
  if (ec) ThrowFileError(path_, "cannot open .klg log: " + ec.message());
  file_ = std::fopen(path_.c_str(), "rb");
  if (!file_) ThrowFileError(path_, "cannot open .klg log for reading");
  // A constructor that throws gets no destructor call: close the file here, or every rejected log leaks a
  // descriptor (found by fuzzing: libFuzzer saw the FILE outlive each execution).
  try {
    IndexFrames(static_cast<std::int64_t>(file_bytes));
  } catch (...) {
    std::fclose(file_);
    file_ = nullptr;
    throw;
  }
}

void KlgReader::IndexFrames(std::int64_t size) {

  std::int32_t count = 0;
  if (size < 4 || std::fread(&count, 4, 1, file_) != 1)
    ThrowFileError(path_, fmt::format("not a .klg log: {} bytes, too short for the int32 frame count", size));
  if (count < 0) ThrowFileError(path_, fmt::format("not a .klg log: negative frame count {}", count));

  // Walk the headers. The count is not trusted for the allocation: a frame takes at least 17 bytes.
  frames_.reserve(static_cast<std::size_t>(std::min<std::int64_t>(count, size / (kFrameHeaderBytes + 1))));
  std::int64_t offset = 4;
  for (int i = 0; i < count; ++i) {
    if (size - offset < kFrameHeaderBytes)
      Fail(i, fmt::format("truncated: the file ends inside the frame header ({} of {} bytes; the log declares "
                          "{} frames)",
                          size - offset, kFrameHeaderBytes, count));
    unsigned char header[kFrameHeaderBytes];
    if (fseeko(file_, static_cast<off_t>(offset), SEEK_SET) != 0 || std::fread(header, sizeof header, 1, file_) != 1)
      Fail(i, "read error in the frame header");
    FrameEntry entry;
    std::memcpy(&entry.timestamp_us, header, 8);
    std::memcpy(&entry.depth_size, header + 8, 4);
    std::memcpy(&entry.image_size, header + 12, 4);
    if (entry.depth_size <= 0 || entry.depth_size > MaxDepthBytes(options_))
      Fail(i, fmt::format("bad depth size {} bytes (expected 1..{} for {}x{} depth: {} raw, less zlib-compressed)",
                          entry.depth_size, MaxDepthBytes(options_), options_.width, options_.height,
                          RawDepthBytes(options_)));
    if (entry.image_size < 0 || entry.image_size > MaxImageBytes(options_))
      Fail(i, fmt::format("bad image size {} bytes (expected 0..{} for {}x{} colour: 0 none, {} raw, else JPEG)",
                          entry.image_size, MaxImageBytes(options_), options_.width, options_.height,
                          RawImageBytes(options_)));
    entry.payload_offset = offset + kFrameHeaderBytes;
    const std::int64_t payload = std::int64_t{entry.depth_size} + entry.image_size;
    if (size - entry.payload_offset < payload)
      Fail(i, fmt::format("truncated: the frame needs {} bytes of depth and colour, the file has {} left (the "
                          "log declares {} frames)",
                          payload, size - entry.payload_offset, count));
    offset = entry.payload_offset + payload;
    frames_.push_back(entry);
  }
  if (offset != size)
    ThrowFileError(path_, fmt::format("the log declares {} frames but {} more bytes follow the last of them (a log "
                                      "whose writer did not finish writes a count of 0)",
                                      count, size - offset));
}

KlgReader::~KlgReader() {
  if (file_) std::fclose(file_);
}

void KlgReader::Fail(int frame, const std::string& message) const {
  ThrowFileError(path_, fmt::format("frame {}: {}", frame, message));
}

void KlgReader::Seek(int index) {
  HDRSLAM_CHECK(index >= 0 && index <= num_frames(), "{}: KlgReader::Seek({}) outside [0, {}]", path_.string(),
                index, num_frames());
  next_ = index;
}

bool KlgReader::Next(KlgFrame* frame) {
  if (next_ >= num_frames()) return false;
  const int index = next_;
  const FrameEntry& entry = frames_[index];
  const int w = options_.width, h = options_.height;

  depth_bytes_.resize(entry.depth_size);
  image_bytes_.resize(entry.image_size);
  if (fseeko(file_, static_cast<off_t>(entry.payload_offset), SEEK_SET) != 0 ||
      std::fread(depth_bytes_.data(), 1, depth_bytes_.size(), file_) != depth_bytes_.size() ||
      (entry.image_size > 0 && std::fread(image_bytes_.data(), 1, image_bytes_.size(), file_) != image_bytes_.size()))
    Fail(index, "read error (was the file changed while reading?)");

  frame->timestamp_s = static_cast<double>(entry.timestamp_us) * 1e-6;

  // Depth: raw iff its size is exactly width*height*2 (the logger's rule), else zlib.
  frame->depth.create(h, w, CV_16U);
  if (entry.depth_size == RawDepthBytes(options_)) {
    std::memcpy(frame->depth.data, depth_bytes_.data(), depth_bytes_.size());
  } else {
    uLongf out_bytes = static_cast<uLongf>(RawDepthBytes(options_));
    const int status = uncompress(frame->depth.data, &out_bytes, depth_bytes_.data(), depth_bytes_.size());
    if (status == Z_BUF_ERROR)
      Fail(index, fmt::format("depth decompresses to more than {} bytes ({}x{} uint16): wrong resolution, or corrupt",
                              RawDepthBytes(options_), w, h));
    if (status != Z_OK) Fail(index, fmt::format("corrupt zlib depth ({} bytes): {}", entry.depth_size, zError(status)));
    if (static_cast<std::int64_t>(out_bytes) != RawDepthBytes(options_))
      Fail(index, fmt::format("depth decompresses to {} bytes, expected {} ({}x{} uint16): wrong resolution?",
                              out_bytes, RawDepthBytes(options_), w, h));
  }

  // Colour: none, raw R G B, or JPEG.
  if (entry.image_size == 0) {
    frame->rgb.release();
  } else if (entry.image_size == RawImageBytes(options_)) {
    frame->rgb.create(h, w, CV_8UC3);
    std::memcpy(frame->rgb.data, image_bytes_.data(), image_bytes_.size());
  } else {
    if (entry.image_size < 4 || image_bytes_[0] != 0xFF || image_bytes_[1] != 0xD8)
      Fail(index, fmt::format("colour of {} bytes is neither raw ({} bytes) nor a JPEG (no FF D8 marker)",
                              entry.image_size, RawImageBytes(options_)));
    OIIO::Filesystem::IOMemReader memory(image_bytes_.data(), image_bytes_.size());
    void* proxy = &memory;
    OIIO::ImageSpec config;
    config.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy);
    // The JPEG reader only: ImageInput::open() tries every other reader OpenImageIO has on bytes the JPEG reader
    // rejects (about 30, each a few hundred microseconds or more), for a payload that can only be a JPEG.
    auto input = OIIO::ImageInput::create("jpeg");
    if (!input) Fail(index, "no OpenImageIO JPEG reader: " + OIIO::geterror());
    OIIO::ImageSpec spec;
    if (!input->open("frame.jpg", spec, config))
      Fail(index, "corrupt JPEG colour: " + internal::TakeOiioError(*input));
    if (spec.width != w || spec.height != h || spec.nchannels != 3)
      Fail(index, fmt::format("JPEG colour is {}x{} with {} channels, expected {}x{} RGB", spec.width, spec.height,
                              spec.nchannels, w, h));
    frame->rgb.create(h, w, CV_8UC3);
    // Row by row: read_image() goes through a 64 MB scratch buffer per call (OpenImageIO 2.4's read_scanlines
    // chunk), a cost per frame that decoding into the frame's own rows avoids.
    for (int y = 0; y < h; ++y)
      if (!input->read_scanline(y, 0, OIIO::TypeDesc::UINT8, frame->rgb.ptr(y)))
        Fail(index, "corrupt JPEG colour: " + internal::TakeOiioError(*input));
    if (options_.jpeg_channels_swapped) cv::cvtColor(frame->rgb, frame->rgb, cv::COLOR_BGR2RGB);
  }
  ++next_;
  return true;
}

// ------------------------------------------------------------------------------------------------ writer
struct KlgWriter::Impl {
  KlgWriterOptions options;
  AtomicFile atomic;
  std::FILE* file = nullptr;
  std::vector<unsigned char> depth_buffer, image_buffer;
  cv::Mat swapped;

  Impl(const std::filesystem::path& path, const KlgWriterOptions& o) : options(o), atomic(path) {}
  ~Impl() {
    if (file) std::fclose(file);
  }
  void Put(const void* data, std::size_t bytes) {
    if (bytes > 0 && std::fwrite(data, 1, bytes, file) != bytes)
      ThrowFileError(atomic.target(), "write error (disk full?)");
  }
};

KlgWriter::KlgWriter(const std::filesystem::path& path, const KlgWriterOptions& options) {
  options.Check();
  CheckOutputPath(path);
  impl_ = std::make_unique<Impl>(path, options);
  impl_->file = std::fopen(impl_->atomic.temp_path().c_str(), "wb");
  if (!impl_->file) ThrowFileError(path, "cannot open for writing");
  const std::int32_t placeholder = 0;  // the count is written by Close()
  impl_->Put(&placeholder, 4);
}

KlgWriter::~KlgWriter() = default;

void KlgWriter::Write(double timestamp_s, const cv::Mat& rgb, const cv::Mat& depth) {
  HDRSLAM_CHECK(impl_->file, "{}: KlgWriter::Write after Close", impl_->atomic.target().string());
  const KlgOptions& format = impl_->options.format;
  const int w = format.width, h = format.height;
  const std::string target = impl_->atomic.target().string();
  HDRSLAM_CHECK(depth.type() == CV_16U && depth.cols == w && depth.rows == h,
                "{}: frame {}: depth must be {}x{} CV_16U millimetres, got {}x{} type {}", target, frames_, w, h,
                depth.cols, depth.rows, depth.type());
  const bool has_image = impl_->options.image != KlgImageEncoding::kNone;
  if (has_image)
    HDRSLAM_CHECK(rgb.type() == CV_8UC3 && rgb.cols == w && rgb.rows == h,
                  "{}: frame {}: colour must be {}x{} CV_8UC3 RGB, got {}x{} type {}", target, frames_, w, h,
                  rgb.cols, rgb.rows, rgb.type());
  HDRSLAM_CHECK(frames_ < std::numeric_limits<std::int32_t>::max(), "{}: too many frames for a .klg", target);

  const cv::Mat depth_c = depth.isContinuous() ? depth : depth.clone();
  const std::size_t raw_depth = RawDepthBytes(format);
  const unsigned char* depth_data = depth_c.data;
  std::size_t depth_bytes = raw_depth;
  if (impl_->options.compress_depth) {
    uLongf bound = compressBound(raw_depth);
    impl_->depth_buffer.resize(bound);
    if (compress2(impl_->depth_buffer.data(), &bound, depth_c.data, raw_depth, impl_->options.zlib_level) != Z_OK)
      ThrowFileError(target, fmt::format("frame {}: zlib compression failed", frames_));
    // A compressed payload of exactly the raw size would be read as raw: keep raw then (it is no larger).
    if (bound < raw_depth) {
      depth_data = impl_->depth_buffer.data();
      depth_bytes = bound;
    }
  }

  const unsigned char* image_data = nullptr;
  std::size_t image_bytes = 0;
  if (has_image) {
    const cv::Mat rgb_c = rgb.isContinuous() ? rgb : rgb.clone();
    image_data = rgb_c.data;
    image_bytes = RawImageBytes(format);
    if (impl_->options.image == KlgImageEncoding::kJpeg) {
      const cv::Mat* source = &rgb_c;
      if (format.jpeg_channels_swapped) {
        cv::cvtColor(rgb_c, impl_->swapped, cv::COLOR_RGB2BGR);
        source = &impl_->swapped;
      }
      impl_->image_buffer.clear();
      OIIO::Filesystem::IOVecOutput memory(impl_->image_buffer);
      void* proxy = &memory;
      OIIO::ImageSpec spec(w, h, 3, OIIO::TypeDesc::UINT8);
      spec.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy);
      spec.attribute("Compression", fmt::format("jpeg:{}", impl_->options.jpeg_quality));
      auto output = OIIO::ImageOutput::create("frame.jpg");
      if (!output || !output->open("frame.jpg", spec) ||
          !output->write_image(OIIO::TypeDesc::UINT8, source->data) || !output->close())
        ThrowFileError(target, fmt::format("frame {}: JPEG encoding failed: {}", frames_,
                                           output ? output->geterror() : OIIO::geterror()));
      // A JPEG of exactly the raw size would be read as raw: keep the raw bytes then (lossless).
      if (impl_->image_buffer.size() != image_bytes) {
        image_data = impl_->image_buffer.data();
        image_bytes = impl_->image_buffer.size();
      }
    }
    if (image_data == rgb_c.data) {  // raw: copy before rgb_c (a possible clone) goes out of scope
      impl_->image_buffer.assign(rgb_c.data, rgb_c.data + image_bytes);
      image_data = impl_->image_buffer.data();
    }
  }

  const std::int64_t timestamp_us = static_cast<std::int64_t>(std::llround(timestamp_s * 1e6));
  const std::int32_t depth_size = static_cast<std::int32_t>(depth_bytes);
  const std::int32_t image_size = static_cast<std::int32_t>(image_bytes);
  impl_->Put(&timestamp_us, 8);
  impl_->Put(&depth_size, 4);
  impl_->Put(&image_size, 4);
  impl_->Put(depth_data, depth_bytes);
  impl_->Put(image_data, image_bytes);
  ++frames_;
}

void KlgWriter::Close() {
  if (!impl_->file) return;
  const std::int32_t count = frames_;
  if (std::fseek(impl_->file, 0, SEEK_SET) != 0) ThrowFileError(impl_->atomic.target(), "seek failed");
  impl_->Put(&count, 4);
  const bool ok = std::fclose(impl_->file) == 0;
  impl_->file = nullptr;
  if (!ok) ThrowFileError(impl_->atomic.target(), "write error on close (disk full?)");
  impl_->atomic.Commit();
}

}  // namespace hdrslam
