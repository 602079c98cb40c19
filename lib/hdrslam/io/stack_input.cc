#include "hdrslam/io/stack_input.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <istream>
#include <iterator>
#include <set>

#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {

namespace fs = std::filesystem;

namespace {

std::string LowerExtension(const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

// Camera RAW files: their pixels are the sensor's linear mosaic, not an 8-bit rendering through a response curve.
const std::set<std::string>& RawExtensions() {
  static const std::set<std::string> kRaw = {".arw", ".cr2", ".cr3", ".crw", ".dng", ".erf", ".kdc", ".mrw",
                                             ".nef", ".nrw", ".orf", ".pef", ".raf", ".raw", ".rw2", ".sr2",
                                             ".srf", ".srw", ".x3f", ".3fr", ".iiq"};
  return kRaw;
}

// The images of a directory without rgb.txt: files with an image extension, sorted by name.
std::vector<fs::path> ImagesOfDirectory(const fs::path& directory) {
  std::vector<fs::path> images;
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(directory, ec))
    if (IsStackImageFile(entry.path()) && entry.is_regular_file(ec)) images.push_back(entry.path());
  if (ec) ThrowFileError(directory, "cannot list the directory: " + ec.message());
  std::sort(images.begin(), images.end());
  if (images.empty())
    ThrowFileError(directory, "neither rgb.txt (a recorded stack) nor images (.jpg, .jpeg, .png, .tif, .tiff) in "
                              "the directory");
  return images;
}

std::string Exposure(double seconds) {
  return seconds >= 1.0 || seconds <= 0.0 ? fmt::format("{:g} s", seconds) : fmt::format("1/{:g} s", 1.0 / seconds);
}

}  // namespace

bool IsStackImageFile(const fs::path& path) {
  static const std::set<std::string> kImages = {".jpg", ".jpeg", ".png", ".tif", ".tiff"};
  const std::string extension = LowerExtension(path);
  return kImages.count(extension) > 0 || RawExtensions().count(extension) > 0;
}

ExposureStack ReadStackInput(const StackInput& input, std::istream& in) {
  HDRSLAM_CHECK(!input.paths.empty(), "no exposure stack input given");
  if (input.paths.size() == 1) {
    const fs::path& path = input.paths.front();
    if (path == "-") {
      const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      return ReadExposureListText(text, kStdinName, fs::current_path(), input.unit);
    }
    CheckInputFileOrDirectory(path);
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
      if (!DescribeFileType(path / "rgb.txt").empty()) return ReadExposureStack(path, input.unit);
      return ExposureStackFromMetadata(ImagesOfDirectory(path), fs::absolute(path).lexically_normal());
    }
    if (IsStackImageFile(path))
      ThrowFileError(path, "one image is not an exposure stack: give three or more images, a list file "
                           "('path exposure_ms' lines) or a directory");
    return ReadExposureStack(path, input.unit);
  }
  for (const fs::path& path : input.paths) {
    if (path == "-") ThrowFileError(path, "'-' (a list on stdin) must be the only input");
    CheckInputFile(path, "image file");
    if (!IsStackImageFile(path))
      ThrowFileError(path, "not an image by its extension (.jpg, .jpeg, .png, .tif, .tiff): several inputs are the "
                           "images of one stack; a list file must be the only input");
  }
  if (input.paths.size() < 3)
    ThrowFileError(input.paths.front(), fmt::format("{} images: an exposure stack needs at least 3",
                                                    input.paths.size()));
  return ExposureStackFromMetadata(input.paths, fs::absolute(input.paths.front()).lexically_normal());
}

ExposureStack ExposureStackFromMetadata(const std::vector<fs::path>& images, const fs::path& source) {
  struct Tags {
    fs::path path;
    ExposureMetadata metadata;
  };
  std::vector<Tags> tags;
  for (const fs::path& path : images) {
    if (RawExtensions().count(LowerExtension(path)))
      ThrowFileError(path, "a camera RAW file is not read: develop it to an 8-bit TIFF or JPEG first "
                           "(docs/calibration.md \"Inputs\")");
    const ExposureMetadata metadata = ReadExposureMetadata(path);
    if (metadata.info.bits != 8)
      ThrowFileError(path, fmt::format("{} bits per channel: the stack is read as 8-bit images only (JPEG, PNG, "
                                       "TIFF; docs/calibration.md \"Inputs\")", metadata.info.bits));
    if (!metadata.exposure_time_s)
      ThrowFileError(path, "no ExposureTime in the image's metadata (EXIF): give the exposure times in a list "
                           "file instead ('path exposure_ms' lines, docs/formats.md)");
    tags.push_back({fs::absolute(path).lexically_normal(), metadata});
  }
  // The reference aperture and ISO: the first image's, where it has them (the first that has one otherwise).
  std::optional<double> f0, iso0;
  std::vector<std::string> no_f_number, no_iso;
  for (const Tags& t : tags) {
    if (!f0) f0 = t.metadata.f_number;
    if (!iso0) iso0 = t.metadata.iso;
    if (!t.metadata.f_number) no_f_number.push_back(t.path.filename().string());
    if (!t.metadata.iso) no_iso.push_back(t.path.filename().string());
  }
  if (!no_f_number.empty() || !no_iso.empty()) {
    std::string what;
    if (!no_f_number.empty())
      what += fmt::format("{} of {} images have no FNumber (first {})", no_f_number.size(), tags.size(),
                          no_f_number.front());
    if (!no_iso.empty())
      what += fmt::format("{}{} of {} images have no Exif:ISOSpeedRatings (first {})", what.empty() ? "" : "; ",
                          no_iso.size(), tags.size(), no_iso.front());
    spdlog::warn("{}: {}: taken as constant (the exposure is scaled by ExposureTime only for them)",
                 source.string(), what);
  }
  ExposureStack stack;
  stack.source = source;
  bool aperture_warned = false;
  for (const Tags& t : tags) {
    const double f = t.metadata.f_number.value_or(f0.value_or(1.0));
    const double iso = t.metadata.iso.value_or(iso0.value_or(100.0));
    const double ratio = f0 ? *f0 / f : 1.0;
    if (!aperture_warned && std::abs(ratio - 1.0) > 0.01) {
      spdlog::warn("{}: the aperture changes from f/{:g} ({}) to f/{:g}: exposures scaled by (N0/N)^2; depth of "
                   "field and vignetting change with it", t.path.string(), *f0, tags.front().path.filename().string(),
                   f);
      aperture_warned = true;
    }
    const double exposure_ms = *t.metadata.exposure_time_s * 1000.0 * (iso / 100.0) * ratio * ratio;
    spdlog::debug("{}: {} f/{:g} ISO {:g} -> {:.6g} ms", t.path.string(), Exposure(*t.metadata.exposure_time_s), f,
                  iso, exposure_ms);
    stack.images.push_back({t.path, exposure_ms, 0});
  }
  return stack;
}

std::string StackInputName(const StackInput& input) {
  if (input.paths.empty()) return "";
  if (input.paths.size() == 1) return input.paths.front() == "-" ? kStdinName.string() : input.paths.front().filename().string();
  return fmt::format("{} (+{} images)", input.paths.front().filename().string(), input.paths.size() - 1);
}

}  // namespace hdrslam
