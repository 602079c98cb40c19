// Image files of any format OpenImageIO reads, as cv::Mat in RGB channel order (never OpenCV's BGR).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace hdrslam {

struct ImageInfo {
  int width = 0;
  int height = 0;
  int channels = 0;
  int bits = 0;  // per channel: 8, 16, 32 (float)
};

// Header only (no pixels). Throws hdrslam::Error naming the file if it is missing or not an image.
ImageInfo ReadImageInfo(const std::filesystem::path& path);

// What an image's metadata says of its exposure (EXIF through OpenImageIO: ExposureTime, FNumber,
// Exif:ISOSpeedRatings, alias Exif:PhotographicSensitivity), read with the header only; absent where the file has no such tag or a non-positive one.
struct ExposureMetadata {
  ImageInfo info;
  std::optional<double> exposure_time_s;  // seconds
  std::optional<double> f_number;         // N
  std::optional<double> iso;              // ISO speed
};
ExposureMetadata ReadExposureMetadata(const std::filesystem::path& path);

// Pixels in the file's own type: CV_8U, CV_16U or CV_32F with 1..4 channels.
cv::Mat ReadImage(const std::filesystem::path& path);

// An 8-bit colour image as CV_8UC3 (RGB); alpha is dropped, grey is replicated to three channels.
// Throws if the file is not 8 bits per channel.
cv::Mat ReadRgb8(const std::filesystem::path& path);

// As ReadImage / ReadRgb8 for an image that must be `expected` in size (a camera's frame, the rest of a stack):
// the header's size is compared before any pixel is decoded, and on a mismatch an empty Mat is returned with
// *found (if not null) set to the header's size, so that a small file declaring a huge size is never decoded
// whole only to be skipped as the wrong size (docs/hardening.md).
cv::Mat ReadImageOfSize(const std::filesystem::path& path, cv::Size expected, cv::Size* found);
cv::Mat ReadRgb8OfSize(const std::filesystem::path& path, cv::Size expected, cv::Size* found);

// Walks the attributes of an OpenEXR file's header(s) and throws hdrslam::Error naming the file if one declares
// more bytes than the file holds, or the header is cut short. OpenEXR 3.1 allocates an attribute of unknown
// type at the size its header declares before reading it: a 500-byte file declaring 1.7 GB (found by fuzzing).
// ReadImage does this for .exr files; the vignetting reader before it opens an OpenEXR map.
void CheckExrHeader(const std::filesystem::path& path);

// Writes CV_8U / CV_16U / CV_32F with 1, 3 or 4 channels (RGB[A]); the format follows the extension.
// Atomic: the file appears complete or not at all. Writes NaN and Inf as they are (the tests' hostile inputs).
void WriteImage(const std::filesystem::path& path, const cv::Mat& image);

// One named channel of a multi-channel OpenEXR: a CV_32F plane, stored as half or float.
struct ExrChannel {
  std::string name;  // e.g. "R", "Z", "normal.X" (a layer "normal" with channel "X")
  cv::Mat plane;     // CV_32F, the same size for every channel
  bool half = false;
};

// Writes the channels in this order into one OpenEXR (zip compression) with string header attributes; the
// channel named "Z", if any, is marked as the depth channel. Atomic. A channel holding NaN or Inf is refused,
// naming it and the pixel; a `half` channel with a value beyond half's range (|v| > 65504, which half would
// store as Inf) is stored as float in that file instead.
void WriteExrChannels(const std::filesystem::path& path, const std::vector<ExrChannel>& channels,
                      const std::vector<std::pair<std::string, std::string>>& attributes = {});

}  // namespace hdrslam
