// Images with the EXIF exposure tags a camera writes (ExposureTime, FNumber, Exif:ISOSpeedRatings), written by
// OpenImageIO itself, as the stack readers' metadata path (io/stack_input.h) meets them. Header-only: a test that
// includes it links OpenImageIO (tests/CMakeLists.txt).
#pragma once

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>
#include <opencv2/core.hpp>

#include "hdrslam/sim/calibration_stack.h"

namespace hdrslam::testing {

struct ExifTags {
  std::optional<double> exposure_time_s, f_number, iso;
};

// `image` CV_8UC3 or CV_16UC3 (RGB) as a TIFF (or whatever the extension says) with `tags`. OpenImageIO 2.4's
// TIFF writer keeps ExposureTime and FNumber but drops the ISO tag; its JPEG writer keeps all three.
inline void WriteExifImage(const std::filesystem::path& path, const cv::Mat& image, const ExifTags& tags) {
  const OIIO::TypeDesc type = image.depth() == CV_16U ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8;
  OIIO::ImageSpec spec(image.cols, image.rows, image.channels(), type);
  if (tags.exposure_time_s) spec.attribute("ExposureTime", static_cast<float>(*tags.exposure_time_s));
  if (tags.f_number) spec.attribute("FNumber", static_cast<float>(*tags.f_number));
  if (tags.iso) spec.attribute("Exif:ISOSpeedRatings", static_cast<int>(*tags.iso));
  auto output = OIIO::ImageOutput::create(path.string());
  const cv::Mat contiguous = image.isContinuous() ? image : image.clone();
  if (!output || !output->open(path.string(), spec) || !output->write_image(type, contiguous.data) ||
      !output->close())
    throw std::runtime_error("cannot write " + path.string());
}

// The simulated stack as img_NN.tif with ExposureTime = exposure / 1000 s at f/8, ISO 100; returns the paths.
inline std::vector<std::filesystem::path> WriteExifStack(const SimulatedStack& stack,
                                                         const std::filesystem::path& directory) {
  std::filesystem::create_directories(directory);
  std::vector<std::filesystem::path> paths;
  for (std::size_t k = 0; k < stack.images.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "img_%02zu.tif", k);
    paths.push_back(directory / name);
    WriteExifImage(paths.back(), stack.images[k], {stack.exposures_ms[k] / 1000.0, 8.0, 100.0});
  }
  return paths;
}

}  // namespace hdrslam::testing
