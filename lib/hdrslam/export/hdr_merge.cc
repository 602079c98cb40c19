#include "hdrslam/export/hdr_merge.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/slam/hdr_colour.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/util/progress.h"

namespace hdrslam {

namespace {

// The Preprocessor of an ideal pinhole camera of the images' size: its rectification and weights are the
// ones fusion sees; depth plays no part here.
Preprocessor StackPreprocessor(cv::Size size, const InverseResponse& crf, const VignettingMap& vignetting,
                               const HdrMergeOptions& options) {
  CameraInfo camera;
  camera.width = size.width;
  camera.height = size.height;
  camera.fx = camera.fy = 525.0;
  camera.cx = 0.5 * (size.width - 1);
  camera.cy = 0.5 * (size.height - 1);
  return Preprocessor(camera, crf, vignetting, options.preprocess);
}

// Eq. (2) of one image of the stack: radiance, colour states and weights.
Frame ProcessStackImage(const Preprocessor& preprocessor, const cv::Mat& image, double exposure_ms, int index) {
  RgbdInput input;
  input.index = index;
  input.rgb = image;
  input.depth = cv::Mat(image.size(), CV_16U, cv::Scalar(0));
  input.exposure_ms = exposure_ms;
  return preprocessor.Process(input);
}

struct StackFiles {
  std::vector<cv::Mat> images;
  std::vector<double> exposures_ms;
  InverseResponse crf;
  VignettingMap vignetting;
};

StackFiles ReadStackFiles(const std::filesystem::path& stack_path, const std::filesystem::path& crf_path,
                          const std::filesystem::path& vignetting_path) {
  StackFiles files;
  files.crf = ReadInverseResponse(crf_path);
  const ExposureStack stack = ReadExposureStack(stack_path);
  files.images = LoadStackImages(stack);
  for (const StackImage& image : stack.images) files.exposures_ms.push_back(image.exposure_ms);
  if (!vignetting_path.empty() && !files.images.empty())
    files.vignetting = ReadVignetting(vignetting_path, files.images[0].size());
  return files;
}

double NthValue(std::vector<float> values, double percent) {  // nearest rank; 0 for none
  if (values.empty()) return 0.0;
  const std::size_t rank = std::min(values.size() - 1,
                                    static_cast<std::size_t>(std::max(1.0, std::ceil(percent / 100.0 * values.size()))) - 1);
  std::nth_element(values.begin(), values.begin() + rank, values.end());
  return values[rank];
}

}  // namespace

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
  const Preprocessor preprocessor = StackPreprocessor(size, crf, vignetting, options);

  cv::Mat sum(size, CV_64FC3, cv::Scalar::all(0)), weights(size, CV_64F, cv::Scalar(0));
  std::vector<HdrColour> invalid(static_cast<std::size_t>(size.area()));  // eq. (4) bounds of never-valid pixels
  Progress progress("merge", images.size(), "images");
  for (std::size_t i = 0; i < images.size(); ++i) {
    HDRSLAM_CHECK(images[i].size() == size, "MergeExposureStack: image {} is {}x{}, the first {}x{}", i,
                  images[i].cols, images[i].rows, size.width, size.height);
    const Frame frame = ProcessStackImage(preprocessor, images[i], exposures_ms[i], static_cast<int>(i));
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
  const StackFiles files = ReadStackFiles(stack_path, crf_path, vignetting_path);
  try {
    return MergeExposureStack(files.images, files.exposures_ms, files.crf, files.vignetting, options);
  } catch (const Error& e) {
    ThrowFileError(stack_path, e.what());
  }
}

std::string StackConsistencyResult::BriefReport() const {
  return fmt::format("{} exposure pairs, {} pixels valid in both: relative difference median {:.2f}%, p90 {:.2f}%; "
                     "median ratios within {:.2f}% of 1",
                     pairs.size(), pixels, 100.0 * median, 100.0 * p90, 100.0 * worst_ratio_deviation);
}

nlohmann::json StackConsistencyResult::ToJson() const {
  nlohmann::json json = {{"pixels", pixels}, {"median", median}, {"p90", p90},
                         {"worst_ratio_deviation", worst_ratio_deviation}, {"pairs", nlohmann::json::array()}};
  for (const ExposurePairConsistency& p : pairs)
    json["pairs"].push_back({{"exposure_ms", p.exposure_ms}, {"next_exposure_ms", p.next_exposure_ms},
                             {"pixels", p.pixels}, {"median_ratio", p.median_ratio}, {"median", p.median},
                             {"p90", p.p90}});
  return json;
}

StackConsistencyResult ExposureStackConsistency(const std::vector<cv::Mat>& images,
                                                const std::vector<double>& exposures_ms, const InverseResponse& crf,
                                                const VignettingMap& vignetting, const HdrMergeOptions& options) {
  options.Check();
  HDRSLAM_CHECK(images.size() >= 2 && images.size() == exposures_ms.size(),
                "ExposureStackConsistency: need one exposure per image and at least two images (got {} and {})",
                images.size(), exposures_ms.size());
  const cv::Size size = images.front().size();
  for (std::size_t i = 0; i < images.size(); ++i)
    HDRSLAM_CHECK(images[i].size() == size, "ExposureStackConsistency: image {} is {}x{}, the first {}x{}", i,
                  images[i].cols, images[i].rows, size.width, size.height);
  const Preprocessor preprocessor = StackPreprocessor(size, crf, vignetting, options);
  std::vector<std::size_t> order(images.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return exposures_ms[a] < exposures_ms[b]; });

  StackConsistencyResult result;
  Progress progress("consistency", images.size(), "images");
  Frame previous = ProcessStackImage(preprocessor, images[order[0]], exposures_ms[order[0]], 0);
  progress.Step();
  for (std::size_t k = 1; k < order.size(); ++k) {
    Frame next = ProcessStackImage(preprocessor, images[order[k]], exposures_ms[order[k]], static_cast<int>(k));
    ExposurePairConsistency pair;
    pair.exposure_ms = exposures_ms[order[k - 1]];
    pair.next_exposure_ms = exposures_ms[order[k]];
    std::vector<float> differences, ratios[3];
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        const auto valid = static_cast<std::uint8_t>(ColourState::kValid);
        if (previous.state.at<std::uint8_t>(y, x) != valid || next.state.at<std::uint8_t>(y, x) != valid) continue;
        const cv::Vec3f a = previous.radiance.at<cv::Vec3f>(y, x), b = next.radiance.at<cv::Vec3f>(y, x);
        float worst = 0.0f;
        for (int c = 0; c < 3; ++c) {
          if (!(a[c] > 0.0f && b[c] > 0.0f)) continue;
          ratios[c].push_back(b[c] / a[c]);
          worst = std::max(worst, std::abs(b[c] - a[c]) / (0.5f * (a[c] + b[c])));
        }
        differences.push_back(worst);
      }
    pair.pixels = differences.size();
    pair.median = NthValue(differences, 50.0);
    pair.p90 = NthValue(differences, 90.0);
    for (int c = 0; c < 3; ++c) {
      pair.median_ratio[c] = ratios[c].empty() ? 1.0 : NthValue(ratios[c], 50.0);
      result.worst_ratio_deviation = std::max(result.worst_ratio_deviation, std::abs(pair.median_ratio[c] - 1.0));
    }
    result.differences.insert(result.differences.end(), differences.begin(), differences.end());
    result.pairs.push_back(pair);
    previous = std::move(next);
    progress.Step();
  }
  progress.Done();
  result.pixels = result.differences.size();
  result.median = NthValue(result.differences, 50.0);
  result.p90 = NthValue(result.differences, 90.0);
  return result;
}

StackConsistencyResult ExposureStackConsistencyFiles(const std::filesystem::path& stack_path,
                                                     const std::filesystem::path& crf_path,
                                                     const std::filesystem::path& vignetting_path,
                                                     const HdrMergeOptions& options) {
  const StackFiles files = ReadStackFiles(stack_path, crf_path, vignetting_path);
  try {
    return ExposureStackConsistency(files.images, files.exposures_ms, files.crf, files.vignetting, options);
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

HdrMergeResult MergeExposureStackToExr(const std::filesystem::path& stack, const std::filesystem::path& crf,
                                       const std::filesystem::path& vignetting, const std::filesystem::path& output,
                                       bool overwrite) {
  std::vector<std::filesystem::path> inputs = {stack, crf, vignetting};
  for (const StackImage& image : ReadExposureStack(stack).images) inputs.push_back(image.path);
  CheckOutputPath(output);  // first: a device or FIFO is named as such, with or without overwrite
  CheckNotAnInput(output, inputs, OutputKind::kFile);
  CheckOverwrite(output, overwrite);
  const HdrMergeResult result = MergeExposureStackFiles(stack, crf, vignetting);
  WriteHdrMergeExr(output, result);
  return result;
}

}  // namespace hdrslam
