#include "hdrslam/io/image_io.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <OpenImageIO/strutil.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>
#include <unordered_map>

#include "hdrslam/io/oiio_error.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/provenance.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

constexpr std::uint64_t kMaxImageBytes = std::uint64_t{1} << 30;
constexpr float kMaxHalf = 65504.0f;  // the largest finite half; beyond it a half channel holds +-Inf
constexpr std::int64_t kMaxExrSide = std::int64_t{1} << 16;  // per side of an OpenEXR data window

// `path` opened for the header checks below, once it is known to be a regular file; its size in `file_size`.
std::ifstream OpenImageFile(const fs::path& path, std::uint64_t* file_size) {
  CheckInputFile(path, "image file");
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::error_code ec;
  *file_size = fs::file_size(path, ec);
  if (ec) ThrowFileError(path, "cannot read the file size: " + ec.message());
  return in;
}

// Checks a PNG's frame without decoding it: the signature, an IHDR chunk first, a complete IEND chunk at the end
// (the first 33 and the last 12 bytes). A broken one throws naming the file; given to libpng it would print a
// bare "libpng error:" line from libpng's default handler first, which OpenImageIO 2.4 does not let us replace.
void CheckPngStructure(const fs::path& path) {
  std::uint64_t file_size = 0;
  std::ifstream in = OpenImageFile(path, &file_size);
  // Signature (8), IHDR's length 13 and type (8), its data (13) and CRC (4); at the end IEND: length 0, type, CRC.
  static const std::string kSignature("\x89PNG\r\n\x1a\n", 8), kIhdr("\0\0\0\x0dIHDR", 8);
  static const std::string kIend("\0\0\0\0IEND\xae\x42\x60\x82", 12);
  std::string head(33, '\0'), tail(12, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  if (in.gcount() < 8 || head.compare(0, 8, kSignature) != 0)
    ThrowFileError(path, "not a PNG file (no PNG signature)");
  if (file_size < head.size() + tail.size())
    ThrowFileError(path, fmt::format("truncated PNG file of {} bytes", file_size));
  if (head.compare(8, 8, kIhdr) != 0) ThrowFileError(path, "broken PNG file: the first chunk is not a 13-byte IHDR");
  in.seekg(static_cast<std::streamoff>(file_size - tail.size()));
  in.read(tail.data(), static_cast<std::streamsize>(tail.size()));
  if (in.gcount() != static_cast<std::streamsize>(tail.size()) || tail != kIend)
    ThrowFileError(path, "truncated PNG file: it does not end with a complete IEND chunk");
}

// The OpenImageIO reader of `path`'s extension ("png" for .png and .PNG, "openexr" for .exr), "" if there is no
// extension or OpenImageIO has no reader for it. From OpenImageIO's own table ("openexr:exr,sxr;png:png;..."),
// built once.
std::string ReaderOfExtension(const fs::path& path) {
  static const std::unordered_map<std::string, std::string> readers = [] {
    std::unordered_map<std::string, std::string> table;
    for (const std::string& entry : OIIO::Strutil::splits(OIIO::get_string_attribute("extension_list"), ";")) {
      const auto colon = entry.find(':');
      if (colon == std::string::npos) continue;
      for (const std::string& extension : OIIO::Strutil::splits(entry.substr(colon + 1), ","))
        table.emplace(extension, entry.substr(0, colon));
    }
    return table;
  }();
  std::string extension = path.extension().string();
  if (extension.size() < 2) return {};
  extension = OIIO::Strutil::lower(extension.substr(1));
  const auto found = readers.find(extension);
  return found == readers.end() ? std::string() : found->second;
}

// Opened with the reader of the extension only. ImageInput::open(path), and create(path) as well, try every
// other reader OpenImageIO has (about 30) when that one rejects the file: slow on every corrupt file (it starved
// the fuzz targets under ASan; docs/hardening.md), a message from whichever reader failed last,
// and a file with the wrong extension read as whatever format happens to accept it.
std::unique_ptr<OIIO::ImageInput> Open(const fs::path& path) {
  CheckInputFile(path, "image file");
  const std::string reader = ReaderOfExtension(path);
  if (reader.empty()) {
    const std::string extension = path.extension().string();
    ThrowFileError(path, extension.size() < 2
                             ? std::string("image file without an extension, which chooses the image reader")
                             : fmt::format("no image reader for the extension '{}'", extension));
  }
  if (reader == "openexr") CheckExrHeader(path);
  if (reader == "png") CheckPngStructure(path);
  // create() with a format name, not a file name: it then opens nothing and tries nothing else.
  auto input = OIIO::ImageInput::create(reader);
  if (!input) ThrowFileError(path, fmt::format("no OpenImageIO {} reader: {}", reader, OIIO::geterror()));
  OIIO::ImageSpec spec;
  if (!input->open(path.string(), spec)) {
    const std::string format = OIIO::Strutil::upper(path.extension().string().substr(1));
    ThrowFileError(path, fmt::format("cannot read image as {} (the format of its extension): {}", format,
                                     internal::TakeOiioError(*input)));
  }
  return input;
}

// Where a CV_32F image first holds NaN or Inf, as "pixel (x, y) is V" (with "channel C at " before it for more
// than one channel); "" if nowhere.
std::string FirstNonFinite(const cv::Mat& image) {
  const int channels = image.channels();
  for (int y = 0; y < image.rows; ++y) {
    const float* row = image.ptr<float>(y);
    for (int i = 0; i < image.cols * channels; ++i)
      if (!std::isfinite(row[i]))
        return fmt::format("{}pixel ({}, {}) is {}", channels == 1 ? "" : fmt::format("channel {} at ", i % channels),
                           i / channels, y, row[i]);
  }
  return {};
}

int CvDepth(OIIO::TypeDesc format) {
  if (format == OIIO::TypeDesc::UINT8) return CV_8U;
  if (format == OIIO::TypeDesc::UINT16) return CV_16U;
  return CV_32F;
}

OIIO::TypeDesc OiioType(int depth) {
  switch (depth) {
    case CV_8U: return OIIO::TypeDesc::UINT8;
    case CV_16U: return OIIO::TypeDesc::UINT16;
    case CV_32F: return OIIO::TypeDesc::FLOAT;
    default: return OIIO::TypeDesc::UNKNOWN;
  }
}

// Little-endian integers of an OpenEXR header.
std::uint32_t Le32(const std::string& bytes, std::size_t at) {
  const auto byte = [&](std::size_t i) { return std::uint32_t{static_cast<unsigned char>(bytes[at + i])}; };
  return byte(0) | byte(1) << 8 | byte(2) << 16 | byte(3) << 24;
}

// What CheckExrHeader needs of one header: the parts that size OpenEXR's allocations.
struct ExrLayout {
  std::int64_t width = 0, height = 0;  // the data window, 0 if absent
  std::int64_t bytes_per_pixel = 0;    // the channels' sizes summed
  int compression = -1;                // Imf::Compression, -1 if absent
  std::int64_t tile_width = 0, tile_height = 0;  // 0 for scanline parts
};

// OpenEXR allocates its line or tile buffers and the chunk offset table from the header, before reading any
// pixel, so a small file with a huge data window costs memory and time (found by fuzzing; docs/hardening.md).
// Bounded here by the image size ReadImage accepts and by the file, which must hold an 8-byte offset per chunk.
void CheckExrLayout(const fs::path& path, const ExrLayout& layout, std::uint64_t file_size) {
  if (layout.width < 1 || layout.height < 1)
    ThrowFileError(path, fmt::format("OpenEXR data window {}x{} is empty or missing", layout.width, layout.height));
  // A side beyond 65536: OpenEXR clears line buffers of 16 lines of the window's width before any size check of
  // ours, so a tiny file declaring a very wide window costs hundreds of MB (found by fuzzing; docs/hardening.md).
  if (layout.width > kMaxExrSide || layout.height > kMaxExrSide)
    ThrowFileError(path, fmt::format("OpenEXR data window {}x{} has a side beyond {} pixels (corrupt header?)",
                                     layout.width, layout.height, kMaxExrSide));
  const auto bytes = static_cast<std::uint64_t>(layout.width) * static_cast<std::uint64_t>(layout.height);
  if (layout.bytes_per_pixel < 1 || bytes > kMaxImageBytes / static_cast<std::uint64_t>(layout.bytes_per_pixel))
    ThrowFileError(path, fmt::format("OpenEXR header declares {}x{} pixels of {} bytes, more than the {} bytes "
                                     "hdrslam reads, or no channel (corrupt header?)",
                                     layout.width, layout.height, layout.bytes_per_pixel, kMaxImageBytes));
  std::int64_t chunks = 0;
  if (layout.tile_width > 0) {
    const auto tile = static_cast<std::uint64_t>(layout.tile_width) * static_cast<std::uint64_t>(layout.tile_height);
    if (tile > kMaxImageBytes / static_cast<std::uint64_t>(layout.bytes_per_pixel))
      ThrowFileError(path, fmt::format("OpenEXR tiles of {}x{} pixels of {} bytes, more than the {} bytes hdrslam "
                                       "reads (corrupt header?)",
                                       layout.tile_width, layout.tile_height, layout.bytes_per_pixel, kMaxImageBytes));
    chunks = ((layout.width + layout.tile_width - 1) / layout.tile_width) *
             ((layout.height + layout.tile_height - 1) / layout.tile_height);
  } else {
    // Scanlines per chunk of each Imf::Compression (NONE RLE ZIPS ZIP PIZ PXR24 B44 B44A DWAA DWAB).
    constexpr int kLines[] = {1, 1, 1, 16, 32, 16, 32, 32, 32, 256};
    if (layout.compression < 0 || layout.compression >= static_cast<int>(std::size(kLines)))
      ThrowFileError(path, fmt::format("OpenEXR compression {} missing or unknown", layout.compression));
    chunks = (layout.height + kLines[layout.compression] - 1) / kLines[layout.compression];
  }
  if (static_cast<std::uint64_t>(chunks) * 8 > file_size)
    ThrowFileError(path, fmt::format("OpenEXR header declares {} chunks, whose offsets alone need more than the "
                                     "file's {} bytes (truncated, or corrupt header)",
                                     chunks, file_size));
}

// The pixels of an opened image, in the file's own type.
cv::Mat Decode(const fs::path& path, OIIO::ImageInput& input) {
  const OIIO::ImageSpec& spec = input.spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels < 1 || spec.nchannels > 4)
    ThrowFileError(path, fmt::format("unsupported image layout {}x{}x{}", spec.width, spec.height, spec.nchannels));
  const int depth = CvDepth(spec.format);
  // The header's size is checked before the pixels are allocated: a corrupt or hostile header must not make us
  // ask for terabytes (found by fuzzing). 1 GiB is far beyond any frame or map hdrslam works with.
  const std::uint64_t bytes = static_cast<std::uint64_t>(spec.width) * static_cast<std::uint64_t>(spec.height) *
                              static_cast<std::uint64_t>(spec.nchannels) * CV_ELEM_SIZE1(depth);
  if (bytes > kMaxImageBytes)
    ThrowFileError(path, fmt::format("image header declares {}x{}x{} pixels ({} bytes), more than the {} bytes "
                                     "hdrslam reads (corrupt header?)",
                                     spec.width, spec.height, spec.nchannels, bytes, kMaxImageBytes));
  cv::Mat image(spec.height, spec.width, CV_MAKETYPE(depth, spec.nchannels));
  // Scanline files row by row into the image: read_image() goes through a 64 MB scratch buffer per call
  // (OpenImageIO 2.4's read_scanlines chunk), whatever the image size. Tiled files take read_image().
  bool ok = true;
  if (spec.tile_width == 0) {
    for (int y = 0; y < spec.height && ok; ++y)
      ok = input.read_scanline(spec.y + y, spec.z, OiioType(depth), image.ptr(y));
  } else {
    ok = input.read_image(0, 0, 0, spec.nchannels, OiioType(depth), image.data);
  }
  if (!ok) ThrowFileError(path, "corrupt or truncated image: " + internal::TakeOiioError(input));
  input.close();
  return image;
}

// The header's size against `expected`, before a pixel is decoded; false (and *found set) if they differ.
bool HasSize(const OIIO::ImageInput& input, cv::Size expected, cv::Size* found) {
  const cv::Size size(input.spec().width, input.spec().height);
  if (size == expected) return true;
  if (found) *found = size;
  return false;
}

cv::Mat ToRgb8(const fs::path& path, const cv::Mat& image) {
  if (image.depth() != CV_8U)
    ThrowFileError(path, fmt::format("expected 8 bits per channel, found {}", image.elemSize1() * 8));
  if (image.channels() == 3) return image;
  cv::Mat rgb(image.rows, image.cols, CV_8UC3);
  const int from_alpha[] = {0, 0, 1, 1, 2, 2};
  const int from_grey[] = {0, 0, 0, 1, 0, 2};
  cv::mixChannels(&image, 1, &rgb, 1, image.channels() >= 3 ? from_alpha : from_grey, 3);
  return rgb;
}

}  // namespace

void CheckExrHeader(const fs::path& path) {
  std::uint64_t file_size = 0;
  std::ifstream in = OpenImageFile(path, &file_size);
  std::string start(8, '\0');
  in.read(start.data(), 8);
  if (in.gcount() != 8 || start.compare(0, 4, "\x76\x2f\x31\x01") != 0)
    ThrowFileError(path, "not an OpenEXR file (no magic number)");
  // The version field's flags (OpenEXR's file layout): bit 9 single-part tiled, bit 10 long attribute names,
  // bit 11 deep data, bit 12 multi-part.
  const std::uint32_t version = Le32(start, 4);
  const std::size_t max_name = (version & 0x400) != 0 ? 255 : 31;
  const bool multi_part = (version & 0x1000) != 0, deep = (version & 0x800) != 0;
  // A NUL-terminated attribute name or type name; "" is the end of a header.
  const auto read_name = [&](const char* what) {
    std::string name;
    for (int c = in.get(); c != 0; c = in.get()) {
      if (c == std::char_traits<char>::eof())
        ThrowFileError(path, fmt::format("OpenEXR header cut short in an attribute {}", what));
      name.push_back(static_cast<char>(c));
      if (name.size() > max_name)
        ThrowFileError(path, fmt::format("OpenEXR attribute {} longer than {} bytes", what, max_name));
    }
    return name;
  };
  // One header for a single-part file; for a multi-part one, headers up to an empty one.
  int attributes = 0;
  do {
    attributes = 0;
    ExrLayout layout;
    for (std::string name = read_name("name"); !name.empty(); name = read_name("name"), ++attributes) {
      const std::string type = read_name("type");
      std::string size_bytes(4, '\0');
      in.read(size_bytes.data(), 4);
      const auto position = static_cast<std::int64_t>(in.tellg());
      if (in.gcount() != 4 || position < 0)
        ThrowFileError(path, fmt::format("OpenEXR header cut short in the size of attribute '{}'", name));
      const auto size = static_cast<std::int32_t>(Le32(size_bytes, 0));
      const std::uint64_t left = file_size - static_cast<std::uint64_t>(position);
      if (size < 0 || static_cast<std::uint64_t>(size) > left)
        ThrowFileError(path, fmt::format("OpenEXR attribute '{}' ({}) declares {} bytes, more than the {} left in "
                                         "the file (corrupt header?)",
                                         name, type, size, left));
      // The attributes that size OpenEXR's buffers are read; the others skipped.
      const bool wanted = (name == "dataWindow" && type == "box2i" && size == 16) ||
                          (name == "compression" && type == "compression" && size == 1) ||
                          (name == "tiles" && type == "tiledesc" && size == 9) ||
                          (name == "channels" && type == "chlist" && size <= 65536);
      if (!wanted) {
        in.seekg(size, std::ios::cur);
        continue;
      }
      std::string value(static_cast<std::size_t>(size), '\0');
      in.read(value.data(), size);
      if (name == "dataWindow") {  // xmin ymin xmax ymax, int32; in 64 bits, as corners are any int32
        const auto corner = [&](int i) { return std::int64_t{static_cast<std::int32_t>(Le32(value, 4 * i))}; };
        layout.width = corner(2) - corner(0) + 1;
        layout.height = corner(3) - corner(1) + 1;
      } else if (name == "compression") {
        layout.compression = static_cast<unsigned char>(value[0]);
      } else if (name == "tiles") {
        layout.tile_width = Le32(value, 0);
        layout.tile_height = Le32(value, 4);
        if (layout.tile_width < 1 || layout.tile_height < 1)
          ThrowFileError(path, fmt::format("OpenEXR tiles of {}x{}", layout.tile_width, layout.tile_height));
      } else {  // channels: name NUL, int32 pixel type (0 uint, 1 half, 2 float), 12 more bytes; then NUL
        layout.bytes_per_pixel = 0;
        for (std::size_t at = 0; at < value.size() && value[at] != '\0';) {
          at = value.find('\0', at);
          if (at == std::string::npos || at + 17 > value.size())
            ThrowFileError(path, "OpenEXR channel list cut short");
          layout.bytes_per_pixel += Le32(value, at + 1) == 1 ? 2 : 4;
          at += 17;
        }
      }
    }
    // Deep parts size their buffers from per-pixel sample counts, which hdrslam never reads; OpenEXR rejects
    // them when it comes to the pixels.
    if (attributes > 0 && !deep) CheckExrLayout(path, layout, file_size);
  } while (multi_part && attributes > 0);
}

ImageInfo ReadImageInfo(const fs::path& path) {
  auto input = Open(path);
  const OIIO::ImageSpec& spec = input->spec();
  ImageInfo info{spec.width, spec.height, spec.nchannels, static_cast<int>(spec.format.size() * 8)};
  input->close();
  return info;
}

ExposureMetadata ReadExposureMetadata(const fs::path& path) {
  auto input = Open(path);
  const OIIO::ImageSpec& spec = input->spec();
  ExposureMetadata metadata;
  metadata.info = {spec.width, spec.height, spec.nchannels, static_cast<int>(spec.format.size() * 8)};
  const auto positive = [&](const char* name) -> std::optional<double> {
    const OIIO::ParamValue* value = spec.find_attribute(name);
    if (!value) return std::nullopt;
    const double number = value->get_float(0.0f);
    return std::isfinite(number) && number > 0.0 ? std::optional<double>(number) : std::nullopt;
  };
  metadata.exposure_time_s = positive("ExposureTime");
  metadata.f_number = positive("FNumber");
  // EXIF 2.3 renamed ISOSpeedRatings to PhotographicSensitivity (same tag, 0x8827); OpenImageIO 2.4 reads it so.
  metadata.iso = positive("Exif:ISOSpeedRatings");
  if (!metadata.iso) metadata.iso = positive("Exif:PhotographicSensitivity");
  input->close();
  return metadata;
}

cv::Mat ReadImage(const fs::path& path) { return Decode(path, *Open(path)); }

cv::Mat ReadImageOfSize(const fs::path& path, cv::Size expected, cv::Size* found) {
  const auto input = Open(path);
  return HasSize(*input, expected, found) ? Decode(path, *input) : cv::Mat();
}

cv::Mat ReadRgb8(const fs::path& path) { return ToRgb8(path, ReadImage(path)); }

cv::Mat ReadRgb8OfSize(const fs::path& path, cv::Size expected, cv::Size* found) {
  const cv::Mat image = ReadImageOfSize(path, expected, found);
  return image.empty() ? image : ToRgb8(path, image);
}

void WriteImage(const fs::path& path, const cv::Mat& image) {
  HDRSLAM_CHECK(!image.empty(), "{}: refusing to write an empty image", path.string());
  const OIIO::TypeDesc type = OiioType(image.depth());
  HDRSLAM_CHECK(type != OIIO::TypeDesc::UNKNOWN, "{}: unsupported pixel type", path.string());
  cv::Mat contiguous = image.isContinuous() ? image : image.clone();
  WriteFileAtomic(path, [&](const fs::path& temp) {
    auto output = OIIO::ImageOutput::create(path.string());
    if (!output) ThrowFileError(path, "no image writer for this extension: " + OIIO::geterror());
    OIIO::ImageSpec spec(image.cols, image.rows, image.channels(), type);
    // zlib level 3 instead of 6: about twice as fast for a few percent more bytes, which matters when a capture
    // writes two PNGs per frame.
    spec.attribute("png:compressionLevel", 3);
    // Encoded into memory, then written with checked writes: OIIO's PNG writer does not report a failed write,
    // so a full disk gave a truncated PNG and success (tests/tools/bad_input_test.cc, the disk_full cases).
    std::vector<unsigned char> bytes;
    OIIO::Filesystem::IOVecOutput memory(bytes);
    const bool in_memory = output->supports("ioproxy") && output->set_ioproxy(&memory);
    if (!output->open(temp.string(), spec) || !output->write_image(type, contiguous.data) || !output->close())
      ThrowFileError(path, "cannot write image: " + output->geterror());
    if (!in_memory) return;
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    file.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    file.close();
    if (!file) ThrowFileError(path, "write error (disk full?)");
  });
}

void WriteExrChannels(const fs::path& path, const std::vector<ExrChannel>& channels,
                      const std::vector<std::pair<std::string, std::string>>& attributes) {
  HDRSLAM_CHECK(!channels.empty(), "{}: an EXR needs at least one channel", path.string());
  const cv::Size size = channels.front().plane.size();
  for (const ExrChannel& channel : channels)
    HDRSLAM_CHECK(channel.plane.type() == CV_32F && channel.plane.size() == size && !size.empty(),
                  "{}: EXR channel '{}' must be a non-empty CV_32F plane of the first one's size", path.string(),
                  channel.name);
  const int n = static_cast<int>(channels.size());
  // Finite values only, and a half channel holding a value beyond half's range (which would become +-Inf: the
  // confidence of an ordinary model reached 1e5) is stored as float in this file instead.
  std::vector<bool> half(channels.size());
  for (int c = 0; c < n; ++c) {
    const ExrChannel& channel = channels[c];
    if (const std::string where = FirstNonFinite(channel.plane); !where.empty())
      ThrowFileError(path, fmt::format("refusing to write a non-finite value: EXR channel '{}', {}", channel.name,
                                       where));
    double largest = 0.0;
    cv::minMaxLoc(cv::abs(channel.plane), nullptr, &largest);
    half[c] = channel.half && largest <= kMaxHalf;
  }
  std::vector<float> pixels(static_cast<std::size_t>(size.area()) * n);
  for (int c = 0; c < n; ++c)
    for (int y = 0; y < size.height; ++y) {
      const float* row = channels[c].plane.ptr<float>(y);
      float* out = &pixels[static_cast<std::size_t>(y) * size.width * n + c];
      for (int x = 0; x < size.width; ++x) out[static_cast<std::size_t>(x) * n] = row[x];
    }
  WriteFileAtomic(path, [&](const fs::path& temp) {
    auto output = OIIO::ImageOutput::create("openexr");
    if (!output) ThrowFileError(path, "no OpenEXR writer: " + OIIO::geterror());
    OIIO::ImageSpec spec(size.width, size.height, n, OIIO::TypeDesc::FLOAT);
    spec.channelnames.clear();
    spec.channelformats.clear();
    for (int c = 0; c < n; ++c) {
      spec.channelnames.push_back(channels[c].name);
      spec.channelformats.push_back(half[c] ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT);
      if (channels[c].name == "Z") spec.z_channel = c;
    }
    spec.attribute("compression", "zip");
    for (const auto& [key, value] : attributes) spec.attribute(key, value);
    // OpenImageIO stamps the file with a capture date (capDate); ours is SOURCE_DATE_EPOCH's when set, so that
    // the same render can give the same bytes (docs/hardening.md, "Determinism").
    spec.attribute("DateTime", FormatProvenanceTime("%Y:%m:%d %H:%M:%S"));
    if (!output->open(temp.string(), spec) || !output->write_image(OIIO::TypeDesc::FLOAT, pixels.data()) ||
        !output->close())
      ThrowFileError(path, "cannot write EXR: " + output->geterror());
  });
}

}  // namespace hdrslam
