#include "hdrslam/export/hdr_merge.h"

#include <algorithm>
#include <limits>

#include "hdrslam/io/calibration_files.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/slam/hdr_colour.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/progress.h"

namespace hdrslam {

bool HdrMergeOptions::Check() const { return preprocess.Check(); }

std::string HdrMergeResult::BriefReport() const {
  return fmt::format("{} images merged; {:.1f}% of the pixels valid", images, 100.0 * valid_fraction);
}

HdrMergeResult MergeExposureStack(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const InverseResponse& crf, const VignettingMap& vignetting,
                                  const HdrMergeOptions& options) {
  options.Check();
  HDRSLAM_CHECK(!images.empty() && images.size() == exposures_ms.size(),
                "MergeExposureStack: need one exposure per image and at least one image (got {} and {})",
                images.size(), exposures_ms.size());
  const cv::Size size = images.front().size();
  // The Preprocessor of an ideal pinhole camera of the images' size: its rectification and weights are the
  // ones fusion sees; depth plays no part here.
  CameraInfo camera;
  camera.width = size.width;
  camera.height = size.height;
  camera.fx = camera.fy = 525.0;
  camera.cx = 0.5 * (size.width - 1);
  camera.cy = 0.5 * (size.height - 1);
  const Preprocessor preprocessor(camera, crf, vignetting, options.preprocess);
  const cv::Mat no_depth(size, CV_16U, cv::Scalar(0));

  cv::Mat sum(size, CV_64FC3, cv::Scalar::all(0)), weights(size, CV_64F, cv::Scalar(0));
  std::vector<HdrColour> invalid(static_cast<std::size_t>(size.area()));  // eq. (4) bounds of never-valid pixels
  Progress progress("merge", images.size(), "images");
  for (std::size_t i = 0; i < images.size(); ++i) {
    HDRSLAM_CHECK(images[i].size() == size, "MergeExposureStack: image {} is {}x{}, the first {}x{}", i,
                  images[i].cols, images[i].rows, size.width, size.height);
    RgbdInput input;
    input.index = static_cast<int>(i);
    input.rgb = images[i];
    input.depth = no_depth;
    input.exposure_ms = exposures_ms[i];
    const Frame frame = preprocessor.Process(input);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        const auto state = static_cast<ColourState>(frame.state.at<std::uint8_t>(y, x));
        if (state != ColourState::kValid) {  // eq. (4) as fusion does it, for the saturation channel
          FuseColour({state, {}, 1.0, exposures_ms[i]}, &invalid[static_cast<std::size_t>(y) * size.width + x]);
          continue;
        }
        const double w = frame.colour_weight.at<float>(y, x);
        const cv::Vec3f l = frame.radiance.at<cv::Vec3f>(y, x);
        sum.at<cv::Vec3d>(y, x) += cv::Vec3d(w * l[0], w * l[1], w * l[2]);
        weights.at<double>(y, x) += w;
      }
    progress.Step();
  }
  progress.Done();

  HdrMergeResult result;
  result.images = static_cast<int>(images.size());
  result.radiance = cv::Mat(size, CV_32FC3, cv::Scalar::all(0));
  result.confidence = cv::Mat(size, CV_32F, cv::Scalar(0));
  result.saturation = cv::Mat(size, CV_32F, cv::Scalar(0));
  std::size_t valid = 0;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double w = weights.at<double>(y, x);
      if (w > 0.0) {
        const cv::Vec3d l = sum.at<cv::Vec3d>(y, x) / w;
        result.radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>(l[0]), static_cast<float>(l[1]),
                                                        static_cast<float>(l[2]));
        result.confidence.at<float>(y, x) = static_cast<float>(w);
        ++valid;
      } else {
        result.saturation.at<float>(y, x) =
            static_cast<float>(Saturation(invalid[static_cast<std::size_t>(y) * size.width + x]));
      }
    }
  result.valid_fraction = static_cast<double>(valid) / size.area();
  return result;
}

HdrMergeResult MergeExposureStackFiles(const std::filesystem::path& stack_path, const std::filesystem::path& crf_path,
                                       const std::filesystem::path& vignetting_path, const HdrMergeOptions& options) {
  const InverseResponse crf = ReadInverseResponse(crf_path);
  const ExposureStack stack = ReadExposureStack(stack_path);
  const std::vector<cv::Mat> images = LoadStackImages(stack);
  std::vector<double> exposures;
  for (const StackImage& image : stack.images) exposures.push_back(image.exposure_ms);
  VignettingMap vignetting;
  if (!vignetting_path.empty() && !images.empty()) vignetting = ReadVignetting(vignetting_path, images[0].size());
  try {
    return MergeExposureStack(images, exposures, crf, vignetting, options);
  } catch (const Error& e) {
    ThrowFileError(stack_path, e.what());
  }
}

void WriteHdrMergeExr(const std::filesystem::path& path, const HdrMergeResult& merge) {
  std::vector<cv::Mat> rgb;
  cv::split(merge.radiance, rgb);
  WriteExrChannels(path, {{"R", rgb[0]}, {"G", rgb[1]}, {"B", rgb[2]}, {"confidence", merge.confidence},
                          {"saturation", merge.saturation}},
                   {{"hdrslam:merge", merge.BriefReport()}});
}

}  // namespace hdrslam
