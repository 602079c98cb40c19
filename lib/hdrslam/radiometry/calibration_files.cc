// Radiometric calibration files (docs/formats.md): our text CRF and EXR vignetting map, plus importers for
// radical's binary cv::Mat files and TUM monoVO's pcalib.txt / vignette.png, so calibrations made with those
// tools can be used unchanged.
#include "hdrslam/radiometry/calibration_files.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/text_table.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

constexpr int kLevels = InverseResponse::kLevels;
constexpr int kDefaultValidMin = 1;
constexpr int kDefaultValidMax = 254;
constexpr std::uint32_t kRadicalMagic = 0xC4A1FDD9u;
constexpr unsigned char kExrMagic[4] = {0x76, 0x2f, 0x31, 0x01};
constexpr float kUnitMaxTolerance = 1e-5f;
// An EXR map whose channel maxima all lie in this window is renormalised with a warning (ReadExr).
constexpr double kRenormaliseMin = 0.99;
constexpr double kRenormaliseMax = 1.01;
// Map sizes a header may declare: checked before allocating, so that a corrupt header is an error, not an
// attempt to allocate gigabytes (found by fuzzing). 8K video is 7680x4320 = 33.2M pixels.
constexpr std::int64_t kMaxMapSide = 16384;
constexpr std::int64_t kMaxMapPixels = std::int64_t{1} << 25;

void CheckMapSize(const fs::path& path, std::int64_t width, std::int64_t height, const char* what) {
  if (width < 1 || height < 1 || width > kMaxMapSide || height > kMaxMapSide || width * height > kMaxMapPixels)
    ThrowFileError(path, fmt::format("{} declares an implausible size {}x{} (at most {} per side and {} pixels)",
                                     what, width, height, kMaxMapSide, kMaxMapPixels));
}

std::string ReadPrefix(const fs::path& path, std::size_t count) {
  CheckInputFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::string prefix(count, '\0');
  in.read(prefix.data(), static_cast<std::streamsize>(count));
  prefix.resize(static_cast<std::size_t>(in.gcount()));
  return prefix;
}

std::uint32_t LittleEndianU32(const unsigned char* bytes) {
  return static_cast<std::uint32_t>(bytes[0]) | static_cast<std::uint32_t>(bytes[1]) << 8 |
         static_cast<std::uint32_t>(bytes[2]) << 16 | static_cast<std::uint32_t>(bytes[3]) << 24;
}

bool HasRadicalMagic(const std::string& bytes, std::size_t offset = 0) {
  return bytes.size() >= offset + 4 &&
         LittleEndianU32(reinterpret_cast<const unsigned char*>(bytes.data() + offset)) == kRadicalMagic;
}

// --- radical's cv::Mat serialisation (radical/src/radical/mat_io.cpp) ------------------------------------
// uint32 magic, type (OpenCV type code), dims, rows, cols, all little-endian, then rows*cols elements,
// row-major, channels interleaved.
cv::Mat ParseRadicalMat(const fs::path& path, const std::string& bytes, std::size_t offset) {
  constexpr std::size_t kHeaderBytes = 5 * 4;
  if (bytes.size() < offset + kHeaderBytes) ThrowFileError(path, "truncated radical cv::Mat header");
  const auto* header = reinterpret_cast<const unsigned char*>(bytes.data() + offset);
  if (LittleEndianU32(header) != kRadicalMagic)
    ThrowFileError(path, fmt::format("no radical cv::Mat magic 0x{:08X} at byte {}", kRadicalMagic, offset));
  const std::uint32_t type = LittleEndianU32(header + 4);
  const std::uint32_t dims = LittleEndianU32(header + 8);
  const std::uint32_t rows = LittleEndianU32(header + 12);
  const std::uint32_t cols = LittleEndianU32(header + 16);
  if (type != CV_32FC3 && type != CV_64FC3)
    ThrowFileError(path, fmt::format("radical cv::Mat has type {} (expected CV_32FC3 = {} or CV_64FC3 = {})", type,
                                     CV_32FC3, CV_64FC3));
  if (dims > 2) ThrowFileError(path, fmt::format("radical cv::Mat has {} dimensions (expected 1 or 2)", dims));
  if (rows == 0 || cols == 0 || rows > 65536 || cols > 65536)
    ThrowFileError(path, fmt::format("radical cv::Mat has an implausible size {}x{}", cols, rows));
  // The size is checked against the bytes present before allocating: a 65536x65536 CV_32FC3 header made the reader
  // ask for 48 GiB (seen while fuzzing; tests/fuzz/regression/crf/radical_huge_header.crf).
  const std::size_t data_bytes = static_cast<std::size_t>(CV_ELEM_SIZE(type)) * rows * cols;
  const std::size_t available = bytes.size() - offset - kHeaderBytes;
  if (available < data_bytes)
    ThrowFileError(path, fmt::format("truncated radical cv::Mat: {} data bytes for {}x{}, expected {}", available, cols,
                                     rows, data_bytes));
  if (available > data_bytes)
    spdlog::warn("{}: {} trailing bytes after the radical cv::Mat ignored", path.string(), available - data_bytes);
  cv::Mat mat(static_cast<int>(rows), static_cast<int>(cols), static_cast<int>(type));
  std::memcpy(mat.data, bytes.data() + offset + kHeaderBytes, data_bytes);  // x86/ARM: little-endian as stored
  return mat;
}

std::string ReadAllBytes(const fs::path& path) {
  CheckInputFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

InverseResponse MakeResponse(const fs::path& path, const InverseResponse::Table& table, int lo, int hi) {
  const std::string problem = InverseResponse::Validate(table, lo, hi);
  if (!problem.empty()) ThrowFileError(path, problem);
  return InverseResponse(table, lo, hi).Normalized();
}

InverseResponse ReadRadicalCrf(const fs::path& path) {
  const std::string bytes = ReadAllBytes(path);
  cv::Mat mat = ParseRadicalMat(path, bytes, 0);
  if (mat.type() != CV_32FC3)
    ThrowFileError(path, fmt::format("radical .crf must be CV_32FC3 (type {}), found type {}", CV_32FC3, mat.type()));
  if (mat.total() != static_cast<std::size_t>(kLevels))
    ThrowFileError(path, fmt::format("radical .crf must have 256 elements, found {}x{}", mat.cols, mat.rows));
  InverseResponse::Table table{};
  const auto* values = mat.ptr<cv::Vec3f>();
  for (int level = 0; level < kLevels; ++level)
    for (int c = 0; c < 3; ++c) table[c][level] = values[level][2 - c];  // BGR -> RGB
  // radical stores no valid range; saturated 0 and 255 carry no information.
  return MakeResponse(path, table, kDefaultValidMin, kDefaultValidMax);
}

// Checks one row of values for NaN/Inf (done by TextTable) and monotonicity, naming the line.
std::array<double, kLevels> ParseResponseRow(const TextTable& table, const TextRow& row, const char* channel) {
  if (row.fields.size() != static_cast<std::size_t>(kLevels))
    table.Fail(row, fmt::format("row {} has {} values, expected 256", channel, row.fields.size()));
  std::array<double, kLevels> values{};
  for (int level = 0; level < kLevels; ++level) {
    values[level] = table.Double(row, static_cast<std::size_t>(level), "a response value");
    if (values[level] < 0.0) table.Fail(row, fmt::format("row {} negative at level {}", channel, level));
    if (level > 0 && values[level] < values[level - 1])
      table.Fail(row, fmt::format("row {} not non-decreasing at level {} ({} < {})", channel, level, values[level],
                                  values[level - 1]));
  }
  return values;
}

InverseResponse ReadTextResponse(const fs::path& path) {
  const TextTable table = ReadTextTable(path);
  std::vector<const TextRow*> data_rows;
  const TextRow* range_row = nullptr;
  for (const TextRow& row : table.rows) {
    if (row.fields[0] != "valid_range") {
      data_rows.push_back(&row);
      continue;
    }
    if (range_row != nullptr)
      table.Fail(row, fmt::format("second valid_range line (first on line {})", range_row->line));
    if (row.fields.size() != 3) table.Fail(row, "expected 'valid_range LO HI'");
    range_row = &row;
  }

  // TUM monoVO pcalib.txt: a single row of G^-1(0..255), no valid_range line.
  if (range_row == nullptr && data_rows.size() == 1) {
    std::array<double, kLevels> g = ParseResponseRow(table, *data_rows[0], "G^-1");
    // Like DSO's PhotometricUndistorter: shift so that level 0 maps to 0 (then scale, below).
    const double offset = g[0];
    for (double& v : g) v -= offset;
    if (!(g[kDefaultValidMax] > 0.0)) table.Fail(*data_rows[0], "pcalib row is constant");
    InverseResponse::Table rgb{};
    rgb.fill(g);
    return MakeResponse(path, rgb, kDefaultValidMin, kDefaultValidMax);
  }

  int lo = kDefaultValidMin, hi = kDefaultValidMax;
  if (range_row != nullptr) {
    lo = table.Int(*range_row, 1, "LO");
    hi = table.Int(*range_row, 2, "HI");
    if (lo < 0 || hi > 255 || lo >= hi)
      table.Fail(*range_row, fmt::format("valid_range {} {} must satisfy 0 <= LO < HI <= 255", lo, hi));
  }
  if (data_rows.size() != 3) {
    const std::string message =
        fmt::format("expected 3 rows (R, G, B) of 256 values, found {} row(s)", data_rows.size());
    if (data_rows.size() > 3) table.Fail(*data_rows[3], message);
    ThrowFileError(path, message);
  }
  InverseResponse::Table rgb{};
  for (int c = 0; c < 3; ++c) {
    rgb[c] = ParseResponseRow(table, *data_rows[c], ChannelName(c));
    if (!(rgb[c][hi] > 0.0)) table.Fail(*data_rows[c], fmt::format("row {} is zero at HI = {}", ChannelName(c), hi));
    if (!(rgb[c][hi] > rgb[c][lo]))
      table.Fail(*data_rows[c], fmt::format("row {} does not increase over the valid range [{}, {}] (U = {} at both "
                                            "ends): a constant response",
                                            ChannelName(c), lo, hi, rgb[c][lo]));
  }
  // Warned only once the rows are valid, so a file that is no CRF at all gets one message, not two.
  if (range_row == nullptr) spdlog::warn("{}: no valid_range line, assuming valid_range {} {}", path.string(), lo, hi);
  return MakeResponse(path, rgb, lo, hi);
}

// --- vignetting ---------------------------------------------------------------------------------------------

cv::Mat SwapRedBlue(const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Mat Resample(const cv::Mat& map, std::optional<cv::Size> size) {
  if (!size || map.size() == *size) return map;
  cv::Mat out;
  const bool shrinking = size->width < map.cols && size->height < map.rows;
  cv::resize(map, out, *size, 0.0, 0.0, shrinking ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

void RequireFinite(const fs::path& path, const cv::Mat& map) {
  if (!cv::checkRange(map, true, nullptr, -1e30, 1e30)) ThrowFileError(path, "vignetting map has NaN or Inf values");
}

VignettingMap FinishImported(const fs::path& path, cv::Mat rgb, std::optional<cv::Size> size) {
  RequireFinite(path, rgb);
  std::vector<cv::Mat> planes;
  cv::split(rgb, planes);
  for (int c = 0; c < 3; ++c) {
    double max_value = 0.0;
    cv::minMaxLoc(planes[c], nullptr, &max_value);
    if (!(max_value > 0.0)) ThrowFileError(path, fmt::format("vignetting channel {} has no positive value", "RGB"[c]));
  }
  return VignettingMap(VignettingMap::NormalizeToUnitMax(Resample(rgb, size)));
}

// radical's PolynomialVignettingModel<3>: V(x, y) = 1 + b1 r^2 + b2 r^4 + b3 r^6 with
// r^2 = (x - cx)^2 + (y - cy)^2 in pixels of the model's W x H image; coefficients [cx cy b1 b2 b3] per channel.
cv::Mat EvaluatePolynomial(const cv::Mat& coefficients_bgr, cv::Size model_size, cv::Size out_size) {
  cv::Mat rgb(out_size, CV_32FC3);
  const auto* k = coefficients_bgr.ptr<cv::Vec3d>();
  const double sx = static_cast<double>(model_size.width) / out_size.width;
  const double sy = static_cast<double>(model_size.height) / out_size.height;
  for (int y = 0; y < out_size.height; ++y) {
    auto* row = rgb.ptr<cv::Vec3f>(y);
    const double ym = (y + 0.5) * sy - 0.5;  // pixel centres aligned
    for (int x = 0; x < out_size.width; ++x) {
      const double xm = (x + 0.5) * sx - 0.5;
      for (int c = 0; c < 3; ++c) {
        const int b = 2 - c;  // BGR -> RGB
        const double dx = k[0][b] - xm, dy = k[1][b] - ym;
        const double r2 = dx * dx + dy * dy;
        row[x][c] = static_cast<float>(1.0 + r2 * (k[2][b] + r2 * (k[3][b] + r2 * k[4][b])));
      }
    }
  }
  return rgb;
}

VignettingMap ReadRadicalVgn(const fs::path& path, std::optional<cv::Size> size) {
  const std::string bytes = ReadAllBytes(path);
  const std::size_t newline = bytes.find('\n');
  if (newline == std::string::npos) ThrowFileError(path, "radical .vgn: no header line");
  std::istringstream header(bytes.substr(0, newline));
  std::string name;
  header >> name;
  cv::Mat mat = ParseRadicalMat(path, bytes, newline + 1);
  if (name == "NonparametricVignettingModel") {
    if (mat.type() != CV_32FC3)
      ThrowFileError(path,
                     fmt::format("nonparametric .vgn must be CV_32FC3 (type {}), found type {}", CV_32FC3, mat.type()));
    return FinishImported(path, SwapRedBlue(mat), size);
  }
  if (name == "PolynomialVignettingModel") {
    int degree = 0, width = 0, height = 0;
    if (!(header >> degree >> width >> height) || degree != 3 || width <= 0 || height <= 0)
      ThrowFileError(path, 1, "expected header 'PolynomialVignettingModel 3 W H'");
    CheckMapSize(path, width, height, "polynomial .vgn header");
    if (mat.type() != CV_64FC3 || mat.total() != 5)
      ThrowFileError(path, fmt::format("polynomial .vgn coefficients must be 5 CV_64FC3 values (type {}), found "
                                       "{}x{} of type {}",
                                       CV_64FC3, mat.cols, mat.rows, mat.type()));
    RequireFinite(path, mat);
    const cv::Size model_size(width, height);
    return FinishImported(path, EvaluatePolynomial(mat, model_size, size.value_or(model_size)), std::nullopt);
  }
  ThrowFileError(path, 1, fmt::format("unknown radical vignetting model '{}'", Excerpt(name)));
}

VignettingMap ReadGreyVignette(const fs::path& path, std::optional<cv::Size> size) {
  const cv::Mat image = ReadImage(path);
  if (image.channels() != 1)
    ThrowFileError(path, fmt::format("vignette image must have one (grey) channel, found {}", image.channels()));
  cv::Mat grey;
  image.convertTo(grey, CV_32F);
  cv::Mat rgb;
  cv::merge(std::vector<cv::Mat>{grey, grey, grey}, rgb);
  return FinishImported(path, rgb, size);
}

// Maps written by other tools rarely peak at exactly 1 (0.9998, 1.0003: float rounding, a normalisation over a
// cropped window). When every channel's maximum lies within [kRenormaliseMin, kRenormaliseMax] but some is not
// 1, each channel is divided by its maximum, with one warning naming the file; outside the window the map is
// left as it is, so the checks after this reject it with their usual message. Non-finite values are left for
// Validate to name.
void RenormaliseNearUnitMax(const fs::path& path, cv::Mat& rgb) {
  std::array<double, 3> maxima{};
  for (int y = 0; y < rgb.rows; ++y) {
    const auto* row = rgb.ptr<cv::Vec3f>(y);
    for (int x = 0; x < rgb.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        if (!std::isfinite(row[x][c])) return;
        maxima[c] = std::max(maxima[c], static_cast<double>(row[x][c]));
      }
  }
  bool exact = true;
  for (const double m : maxima) {
    if (m < kRenormaliseMin || m > kRenormaliseMax) return;
    exact = exact && m >= 1.0 - kUnitMaxTolerance && m <= 1.0 + 1e-6;  // Validate's bound
  }
  if (exact) return;
  spdlog::warn("{}: vignetting channel maxima R {} G {} B {} are not 1; renormalised (each channel divided by its "
               "maximum)",
               path.string(), maxima[0], maxima[1], maxima[2]);
  for (int y = 0; y < rgb.rows; ++y) {
    auto* row = rgb.ptr<cv::Vec3f>(y);
    for (int x = 0; x < rgb.cols; ++x)
      for (int c = 0; c < 3; ++c) row[x][c] = std::min(1.0f, static_cast<float>(row[x][c] / maxima[c]));
  }
}

VignettingMap ReadExr(const fs::path& path, std::optional<cv::Size> size) {
  CheckExrHeader(path);
  cv::Mat rgb;
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i window = file.header().dataWindow();
    // In 64 bits: the window's corners are any int32 values in a corrupt file.
    const std::int64_t wide_width = std::int64_t{window.max.x} - window.min.x + 1;
    const std::int64_t wide_height = std::int64_t{window.max.y} - window.min.y + 1;
    CheckMapSize(path, wide_width, wide_height, "OpenEXR data window");
    const int width = static_cast<int>(wide_width), height = static_cast<int>(wide_height);
    if (size && cv::Size(width, height) != *size)
      ThrowFileError(path, fmt::format("vignetting map is {}x{}, expected the colour image size {}x{}", width, height,
                                       size->width, size->height));
    for (const char* name : {"R", "G", "B"})
      if (file.header().channels().findChannel(name) == nullptr)
        ThrowFileError(path, fmt::format("OpenEXR vignetting map has no channel {}", name));
    rgb.create(height, width, CV_32FC3);
    Imf::FrameBuffer buffer;
    const std::size_t x_stride = sizeof(float) * 3;
    const std::size_t y_stride = x_stride * static_cast<std::size_t>(width);
    for (int c = 0; c < 3; ++c) {
      buffer.insert(std::string(1, "RGB"[c]),
                    Imf::Slice::Make(Imf::FLOAT, rgb.ptr<float>() + c, window, x_stride, y_stride));
    }
    file.setFrameBuffer(buffer);
    file.readPixels(window.min.y, window.max.y);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    ThrowFileError(path, std::string("cannot read OpenEXR: ") + e.what());
  }
  RenormaliseNearUnitMax(path, rgb);
  const std::string problem = VignettingMap::Validate(rgb);
  if (!problem.empty()) ThrowFileError(path, problem);
  std::vector<cv::Mat> planes;
  cv::split(rgb, planes);
  for (int c = 0; c < 3; ++c) {
    double max_value = 0.0;
    cv::minMaxLoc(planes[c], nullptr, &max_value);
    if (max_value < 1.0 - kUnitMaxTolerance)
      ThrowFileError(path, fmt::format("channel {} has maximum {}, expected 1 (maps are normalised to unit maximum; "
                                       "maxima within [{}, {}] are renormalised)",
                                       "RGB"[c], max_value, kRenormaliseMin, kRenormaliseMax));
  }
  return VignettingMap(rgb);
}

}  // namespace

InverseResponse ReadInverseResponse(const fs::path& path) {
  const std::string prefix = ReadPrefix(path, 512);
  if (HasRadicalMagic(prefix)) return ReadRadicalCrf(path);
  // A text CRF has no NUL or other control bytes; an image or other binary file given by mistake gets one
  // clear message instead of a parse error about its "rows".
  for (const unsigned char ch : prefix)
    if (ch == 0 || (ch < 32 && ch != '\n' && ch != '\r' && ch != '\t'))
      ThrowFileError(path, "not a CRF file (binary content; expected the text format of docs/formats.md or "
                           "radical's .crf)");
  return ReadTextResponse(path);
}

void WriteInverseResponse(const fs::path& path, const InverseResponse& response,
                          const std::vector<std::string>& comments) {
  WriteTextFileAtomic(path, FormatInverseResponse(response, comments));
}

std::string FormatInverseResponse(const InverseResponse& response, const std::vector<std::string>& comments) {
  const InverseResponse normalized = response.Normalized();
  std::string text;
  for (const std::string& comment : comments) {
    std::istringstream lines(comment);
    for (std::string line; std::getline(lines, line);) text += "# " + line + "\n";
    if (comment.empty()) text += "#\n";
  }
  text += "# inverse response U_c(I), I = 0..255, rows R G B, each 1 at HI\n";
  text += fmt::format("valid_range {} {}\n", normalized.valid_min(), normalized.valid_max());
  for (int c = 0; c < 3; ++c) {
    const auto& row = normalized.channel(c);
    for (int level = 0; level < kLevels; ++level) {
      text += fmt::format("{}", row[level]);  // shortest representation that reads back exactly
      text += level + 1 < kLevels ? ' ' : '\n';
    }
  }
  return text;
}

VignettingMap ReadVignetting(const fs::path& path, std::optional<cv::Size> expected_size) {
  const std::string prefix = ReadPrefix(path, 64);
  if (prefix.size() >= 4 && std::memcmp(prefix.data(), kExrMagic, 4) == 0) return ReadExr(path, expected_size);
  if (prefix.rfind("NonparametricVignettingModel", 0) == 0 || prefix.rfind("PolynomialVignettingModel", 0) == 0)
    return ReadRadicalVgn(path, expected_size);
  return ReadGreyVignette(path, expected_size);
}

void WriteVignetting(const fs::path& path, const VignettingMap& map) {
  if (map.empty()) ThrowFileError(path, "refusing to write an empty vignetting map");
  const std::string problem = VignettingMap::Validate(map.factors());
  if (!problem.empty()) ThrowFileError(path, "refusing to write: " + problem);
  std::vector<cv::Mat> planes;
  cv::split(map.factors(), planes);
  for (int c = 0; c < 3; ++c) {
    double max_value = 0.0;
    cv::minMaxLoc(planes[c], nullptr, &max_value);
    if (max_value < 1.0 - kUnitMaxTolerance)
      ThrowFileError(path, fmt::format("refusing to write: channel {} has maximum {}, expected 1 (use "
                                       "VignettingMap::NormalizeToUnitMax)",
                                       "RGB"[c], max_value));
  }
  const cv::Mat factors = map.factors().isContinuous() ? map.factors() : map.factors().clone();
  WriteFileAtomic(path, [&](const fs::path& temp) {
    try {
      Imf::Header header(factors.cols, factors.rows);
      header.compression() = Imf::ZIP_COMPRESSION;
      for (const char* name : {"R", "G", "B"}) header.channels().insert(name, Imf::Channel(Imf::FLOAT));
      Imf::OutputFile file(temp.c_str(), header);
      Imf::FrameBuffer buffer;
      const std::size_t x_stride = sizeof(float) * 3;
      const std::size_t y_stride = x_stride * static_cast<std::size_t>(factors.cols);
      // const_cast: OpenEXR's Slice takes char*, but OutputFile only reads through it.
      char* base = const_cast<char*>(reinterpret_cast<const char*>(factors.ptr<float>()));
      for (int c = 0; c < 3; ++c)
        buffer.insert(std::string(1, "RGB"[c]), Imf::Slice(Imf::FLOAT, base + c * sizeof(float), x_stride, y_stride));
      file.setFrameBuffer(buffer);
      file.writePixels(factors.rows);
    } catch (const std::exception& e) {
      ThrowFileError(path, std::string("cannot write OpenEXR: ") + e.what());
    }
  });
}

}  // namespace hdrslam
