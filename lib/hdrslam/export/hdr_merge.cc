#include "hdrslam/export/hdr_merge.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include <spdlog/spdlog.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/slam/hdr_colour.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/statistics.h"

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

// util/statistics.h's nearest-rank Percentile, 0 for no values (the report prints a number, not NaN).
double PercentileOrZero(const std::vector<float>& values, double percent) {
  return values.empty() ? 0.0 : Percentile(values, percent);
}


// The robust pass of the merge. Per pixel and channel the median m of the usable observations' radiance, one vote
// each: the weights grow with the exposure time squared, so a weighted median would be the longest valid exposure's
// value, and a moving object that darkens a pixel in a long exposure would win. An observation's residual l - m has
// the variance 1/w of the observation plus that of m, (pi/2) sum_j (1/w_j) / n^2 for a median of n (the weights are
// inverse variances up to one common factor). The residual over its standard deviation is scaled by 1.4826 MAD over
// the stack's pixels with >= 3 observations, per channel and band of 16 levels of the observation (the weights'
// noise model is a model: the bands calibrate it to the stack, as the CRF acceptance does), or per channel where a
// band has fewer than kMinBandResiduals. The bands' scales are clamped to [s, 3 s] of the channel's s.
constexpr int kBands = 16;
constexpr std::size_t kMinBandResiduals = 100;

struct RobustMerge {
  cv::Mat median;           // CV_32FC3
  cv::Mat median_variance;  // CV_32F, in 1/w units
  std::array<std::array<double, kBands>, 3> sigma{};
  double sigmas = 0.0;  // 0: nothing is an outlier
  bool IsOutlier(const cv::Vec3f& l, const cv::Vec3b& level, int y, int x, double w) const {
    if (sigmas <= 0.0) return false;
    const cv::Vec3f m = median.at<cv::Vec3f>(y, x);
    const double deviation = std::sqrt(1.0 / w + median_variance.at<float>(y, x));
    for (int c = 0; c < 3; ++c)
      if (std::abs(l[c] - m[c]) > sigmas * sigma[c][level[c] * kBands / 256] * deviation) return true;
    return false;
  }
};

RobustMerge RobustReference(const std::vector<cv::Mat>& images, const std::vector<cv::Mat>& radiance,
                            const std::vector<cv::Mat>& weight, double sigmas) {
  const cv::Size size = images.front().size();
  RobustMerge robust;
  robust.sigmas = sigmas;
  robust.median = cv::Mat(size, CV_32FC3, cv::Scalar::all(0));
  robust.median_variance = cv::Mat(size, CV_32F, cv::Scalar(0));
  std::array<std::array<std::vector<float>, kBands>, 3> residuals;
  std::vector<float> values, inverse_weights;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      inverse_weights.clear();
      for (std::size_t i = 0; i < radiance.size(); ++i) {
        const float w = weight[i].at<float>(y, x);
        if (w > 0.0f) inverse_weights.push_back(1.0f / w);
      }
      const std::size_t n = inverse_weights.size();
      if (n == 0) continue;
      double sum = 0.0;
      for (const float v : inverse_weights) sum += v;
      const double median_variance = 0.5 * std::numbers::pi * sum / static_cast<double>(n * n);
      robust.median_variance.at<float>(y, x) = static_cast<float>(median_variance);
      cv::Vec3f& m = robust.median.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        values.clear();
        for (std::size_t i = 0; i < radiance.size(); ++i)
          if (weight[i].at<float>(y, x) > 0.0f) values.push_back(radiance[i].at<cv::Vec3f>(y, x)[c]);
        std::sort(values.begin(), values.end());
        m[c] = n % 2 ? values[n / 2] : 0.5f * (values[n / 2 - 1] + values[n / 2]);
      }
      if (n < 3) continue;
      for (std::size_t i = 0, k = 0; i < radiance.size(); ++i) {
        if (weight[i].at<float>(y, x) <= 0.0f) continue;
        const double deviation = std::sqrt(inverse_weights[k++] + median_variance);
        const cv::Vec3f l = radiance[i].at<cv::Vec3f>(y, x);
        const cv::Vec3b level = images[i].at<cv::Vec3b>(y, x);
        for (int c = 0; c < 3; ++c)
          residuals[c][level[c] * kBands / 256].push_back(static_cast<float>(std::abs(l[c] - m[c]) / deviation));
      }
    }
  for (int c = 0; c < 3; ++c) {
    std::vector<float> all;
    for (const auto& band : residuals[c]) all.insert(all.end(), band.begin(), band.end());
    // A stack without noise (every residual 0) would give sigma 0 and reject any disagreement at all; the floor is
    // far below any camera's noise.
    const double channel = std::max(all.empty() ? 0.0 : 1.4826 * Percentile(all, 50.0), 1e-6);
    // A band's scale is clamped to [s, 3 s] of the channel's s, as the CRF acceptance clamps its bands: a band that
    // fill of one level dominates in part of the stack must not wave every outlier of that band through.
    for (int b = 0; b < kBands; ++b)
      robust.sigma[c][b] = residuals[c][b].size() < kMinBandResiduals
                               ? channel
                               : std::clamp(1.4826 * Percentile(residuals[c][b], 50.0), channel, 3.0 * channel);
  }
  return robust;
}
}  // namespace

bool HdrMergeOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(HdrMergeOptions, constant_tolerance, -1, 255, "-1 = keep constant pixels");
  HDRSLAM_CHECK_OPTION_GE(HdrMergeOptions, outlier_sigmas, 0.0, "0 = keep every observation");
  return preprocess.Check();
}

std::string HdrMergeResult::BriefReport() const {
  return fmt::format("{} images merged; {:.1f}% of the pixels valid, {:.1f}% left out as constant across the stack, "
                     "{:.2f}% of the valid observations as outliers{}",
                     images, 100.0 * valid_fraction, 100.0 * constant_fraction, 100.0 * outlier_fraction,
                     alignment ? fmt::format(" (aligned, shifts up to {} px)", alignment->max_shift_px) : "");
}

HdrMergeResult MergeExposureStack(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const InverseResponse& crf, const VignettingMap& vignetting,
                                  const HdrMergeOptions& options, const std::vector<cv::Mat>& covered) {
  options.Check();
  HDRSLAM_CHECK(!images.empty() && images.size() == exposures_ms.size(),
                "MergeExposureStack: need one exposure per image and at least one image (got {} and {})",
                images.size(), exposures_ms.size());
  HDRSLAM_CHECK(covered.empty() || covered.size() == images.size(),
                "MergeExposureStack: need one coverage mask per image (got {} for {} images)", covered.size(),
                images.size());
  const cv::Size size = images.front().size();
  for (std::size_t i = 0; i < images.size(); ++i)
    HDRSLAM_CHECK(images[i].size() == size && (covered.empty() || covered[i].size() == size),
                  "MergeExposureStack: image {} (or its mask) is {}x{}, the first {}x{}", i, images[i].cols,
                  images[i].rows, size.width, size.height);
  const Preprocessor preprocessor = StackPreprocessor(size, crf, vignetting, options);
  const cv::Mat constant = ConstantStackPixels(images, exposures_ms, options.constant_tolerance);

  // Eq. (2) per image, kept for the robust pass: radiance and weight of the usable observations (weight 0 for the
  // others), and eq. (4)'s bounds of the invalid ones for the saturation channel.
  const std::size_t num_pixels = static_cast<std::size_t>(size.area());
  std::vector<cv::Mat> radiance(images.size()), weight(images.size());
  std::vector<HdrColour> invalid(num_pixels);
  Progress progress("merge", images.size(), "images");
  for (std::size_t i = 0; i < images.size(); ++i) {
    Frame frame = ProcessStackImage(preprocessor, images[i], exposures_ms[i], static_cast<int>(i));
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        float& w = frame.colour_weight.at<float>(y, x);
        if (!covered.empty() && covered[i].at<std::uint8_t>(y, x) == 0) {
          w = 0.0f;  // the image has no observation of this pixel
          continue;
        }
        const auto state = static_cast<ColourState>(frame.state.at<std::uint8_t>(y, x));
        if (state != ColourState::kValid) {  // eq. (4) as fusion does it, for the saturation channel
          FuseColour({state, {}, 1.0, exposures_ms[i]}, &invalid[static_cast<std::size_t>(y) * size.width + x]);
          w = 0.0f;
          continue;
        }
        const cv::Vec3f l = frame.radiance.at<cv::Vec3f>(y, x);
        const bool finite = std::isfinite(w) && std::isfinite(l[0]) && std::isfinite(l[1]) && std::isfinite(l[2]);
        if (constant.at<std::uint8_t>(y, x) || !finite || !(w > 0.0f)) w = 0.0f;
      }
    radiance[i] = std::move(frame.radiance);
    weight[i] = std::move(frame.colour_weight);
    progress.Step();
  }
  progress.Done();

  HdrMergeResult result;
  result.images = static_cast<int>(images.size());
  result.radiance = cv::Mat(size, CV_32FC3, cv::Scalar::all(0));
  result.confidence = cv::Mat(size, CV_32F, cv::Scalar(0));
  result.saturation = cv::Mat(size, CV_32F, cv::Scalar(0));
  result.valid = cv::Mat(size, CV_8UC1, cv::Scalar(0));
  result.constant_fraction = static_cast<double>(cv::countNonZero(constant)) / size.area();
  const RobustMerge robust = RobustReference(images, radiance, weight, options.outlier_sigmas);
  for (int c = 0; c < 3; ++c)
    result.robust_sigma = std::max(result.robust_sigma, *std::max_element(robust.sigma[c].begin(), robust.sigma[c].end()));
  std::size_t valid = 0, observations = 0, outliers = 0;
  std::vector<std::uint8_t> rejected(images.size());
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      // Eq. (3) over the inliers; a pixel whose every observation is flagged (two that disagree: the median lies
      // between them) keeps them all.
      std::size_t usable = 0, flagged = 0;
      for (std::size_t i = 0; i < images.size(); ++i) {
        const double w = weight[i].at<float>(y, x);
        rejected[i] = 0;
        if (w <= 0.0) continue;
        ++usable;
        rejected[i] = robust.IsOutlier(radiance[i].at<cv::Vec3f>(y, x), images[i].at<cv::Vec3b>(y, x), y, x, w);
        flagged += rejected[i];
      }
      if (flagged == usable) std::fill(rejected.begin(), rejected.end(), 0), flagged = 0;
      observations += usable;
      outliers += flagged;
      cv::Vec3d sum(0, 0, 0);
      double weights = 0.0;
      for (std::size_t i = 0; i < images.size(); ++i) {
        const double w = weight[i].at<float>(y, x);
        if (w <= 0.0 || rejected[i]) continue;
        const cv::Vec3f l = radiance[i].at<cv::Vec3f>(y, x);
        sum += cv::Vec3d(w * l[0], w * l[1], w * l[2]);
        weights += w;
      }
      if (weights > 0.0 && std::isfinite(weights)) {
        const cv::Vec3d l = sum / weights;
        result.radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>(l[0]), static_cast<float>(l[1]),
                                                        static_cast<float>(l[2]));
        result.confidence.at<float>(y, x) = static_cast<float>(weights);
        result.valid.at<std::uint8_t>(y, x) = 255;
        ++valid;
      } else {
        result.saturation.at<float>(y, x) =
            static_cast<float>(Saturation(invalid[static_cast<std::size_t>(y) * size.width + x]));
      }
    }
  result.valid_fraction = static_cast<double>(valid) / size.area();
  result.outlier_fraction = observations ? static_cast<double>(outliers) / observations : 0.0;
  return result;
}

HdrMergeResult MergeExposureStackFiles(const ExposureStack& stack, const HdrMergeFiles& files,
                                       const HdrMergeOptions& options) {
  const InverseResponse crf = ReadInverseResponse(files.crf);
  LoadedStack loaded = LoadStack(stack);
  const VignettingMap vignetting =
      files.vignetting.empty() ? VignettingMap() : ReadVignetting(files.vignetting, loaded.images.front().size());
  return RethrowNamingFile(
      stack.source,
      [&] {
        std::vector<cv::Mat> covered;
        std::optional<StackAlignment> alignment;
        if (files.align) {
          alignment = AlignExposureStack(loaded.images, loaded.exposures_ms, files.alignment);
          spdlog::info("{}", alignment->BriefReport());
          loaded.images = ShiftOntoReference(loaded.images, *alignment, &covered);
        }
        HdrMergeResult result = MergeExposureStack(loaded.images, loaded.exposures_ms, crf, vignetting, options, covered);
        result.alignment = alignment;
        return result;
      },
      FileNaming::kEveryError);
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
    pair.median = PercentileOrZero(differences, 50.0);
    pair.p90 = PercentileOrZero(differences, 90.0);
    for (int c = 0; c < 3; ++c) {
      pair.median_ratio[c] = ratios[c].empty() ? 1.0 : PercentileOrZero(ratios[c], 50.0);
      result.worst_ratio_deviation = std::max(result.worst_ratio_deviation, std::abs(pair.median_ratio[c] - 1.0));
    }
    result.differences.insert(result.differences.end(), differences.begin(), differences.end());
    result.pairs.push_back(pair);
    previous = std::move(next);
    progress.Step();
  }
  progress.Done();
  result.pixels = result.differences.size();
  result.median = PercentileOrZero(result.differences, 50.0);
  result.p90 = PercentileOrZero(result.differences, 90.0);
  return result;
}

StackConsistencyResult ExposureStackConsistencyFiles(const std::filesystem::path& stack_path,
                                                     const std::filesystem::path& crf_path,
                                                     const std::filesystem::path& vignetting_path,
                                                     const HdrMergeOptions& options) {
  const StackFiles files = ReadStackFiles(stack_path, crf_path, vignetting_path);
  return RethrowNamingFile(
      stack_path,
      [&] { return ExposureStackConsistency(files.images, files.exposures_ms, files.crf, files.vignetting, options); },
      FileNaming::kEveryError);
}

void WriteHdrMergeExr(const std::filesystem::path& path, const HdrMergeResult& merge) {
  std::vector<cv::Mat> rgb;
  cv::split(merge.radiance, rgb);
  cv::Mat valid;
  merge.valid.convertTo(valid, CV_32F, 1.0 / 255.0);
  WriteExrChannels(path, {{"R", rgb[0]}, {"G", rgb[1]}, {"B", rgb[2]}, {"confidence", merge.confidence},
                          {"saturation", merge.saturation}, {"valid", valid, /*half=*/true}},
                   {{"hdrslam:merge", merge.BriefReport()}});
}

HdrMergeResult MergeExposureStackToExr(const HdrMergeFiles& files, std::istream& in, const HdrMergeOptions& options) {
  const ExposureStack stack = ReadStackInput(files.input, in);
  std::vector<std::filesystem::path> inputs = {files.crf, files.vignetting};
  for (const std::filesystem::path& path : files.input.paths) inputs.push_back(path);
  for (const StackImage& image : stack.images) inputs.push_back(image.path);
  CheckOutputPath(files.output);  // first: a device or FIFO is named as such, with or without overwrite
  CheckNotAnInput(files.output, inputs, OutputKind::kFile);
  CheckOverwrite(files.output, files.overwrite);
  const HdrMergeResult result = MergeExposureStackFiles(stack, files, options);
  WriteHdrMergeExr(files.output, result);
  return result;
}

}  // namespace hdrslam
