#include "hdrslam/slam/exposure_estimation.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <fmt/format.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

inline float Luminance(const cv::Vec3f& rgb) { return 0.2126f * rgb[0] + 0.7152f * rgb[1] + 0.0722f * rgb[2]; }

using WeightedValue = std::pair<float, float>;  // (value, weight), weight > 0

}  // namespace

bool ExposureEstimationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(ExposureEstimationOptions, min_pixels, 1);
  HDRSLAM_CHECK_OPTION_GT(ExposureEstimationOptions, max_depth_difference_m, 0);
  HDRSLAM_CHECK_OPTION_GT(ExposureEstimationOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_GT(ExposureEstimationOptions, max_exposure_ms, min_exposure_ms);
  return true;
}

std::string ExposureEstimate::BriefReport() const {
  if (!ok) return fmt::format("no exposure estimate ({} pixels)", pixels);
  return fmt::format("estimated exposure {:.4g} ms from {} pixels (spread {:.3f} stops)", exposure_ms, pixels, spread);
}

// The estimate's buffers, reused from frame to frame by ExposureEstimator.
struct ExposureEstimator::Workspace {
  std::vector<std::vector<WeightedValue>> parts;  // per row chunk
  std::vector<WeightedValue> log_ratios, deviations;
};

namespace {

// EstimateExposure with `options` checked.
ExposureEstimate Estimate(const Frame& frame, const Eigen::Isometry3d& world_from_camera,
                          const ModelPrediction& prediction, const ExposureEstimationOptions& options,
                          ExposureEstimator::Workspace* workspace) {
  ExposureEstimate estimate;
  const PredictedLevel& predicted = prediction.levels[0];
  if (predicted.vertex.empty() || prediction.radiance.empty()) return estimate;
  const Eigen::Isometry3f predicted_from_frame =
      (prediction.world_from_camera.inverse() * world_from_camera).cast<float>();
  const Intrinsics& k = predicted.intrinsics;
  const FrameLevel& level = frame.levels[0];
  // Every second pixel in both directions is plenty for a single scalar. The rows in parallel chunks (a fixed
  // split by sampled row), each chunk's pairs in row order, then the chunks in order: the same list, in the same
  // order, for any thread count.
  const int sampled_rows = (level.vertex.rows + 1) / 2;
  const std::size_t chunks = std::min<std::size_t>(static_cast<std::size_t>(sampled_rows), 8);
  std::vector<std::vector<WeightedValue>>& parts = workspace->parts;
  parts.resize(chunks);
  ParallelFor(0, chunks, [&](std::size_t c) {
    std::vector<WeightedValue>& out = parts[c];
    out.clear();
    const int first = static_cast<int>(sampled_rows * c / chunks), last = static_cast<int>(sampled_rows * (c + 1) / chunks);
    for (int y = 2 * first; y < 2 * last; y += 2) {
      const cv::Vec3f* vertex = level.vertex.ptr<cv::Vec3f>(y);
      const cv::Vec3f* radiance = frame.radiance.ptr<cv::Vec3f>(y);
      const float* weight = frame.colour_weight.ptr<float>(y);
      for (int x = 0; x < level.vertex.cols; x += 2) {
        if (vertex[x][2] <= 0.0f || weight[x] <= 0.0f) continue;
        const float observed = Luminance(radiance[x]);
        if (!(observed > 0.0f)) continue;
        const Eigen::Vector3f p = predicted_from_frame * Eigen::Vector3f(vertex[x][0], vertex[x][1], vertex[x][2]);
        if (p.z() <= 0.0f) continue;
        const Eigen::Vector2f uv = k.Project(p);
        if (!k.Contains(uv.x(), uv.y())) continue;
        const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
        const float z_model = predicted.vertex.at<cv::Vec3f>(v, u)[2];
        if (z_model <= 0.0f || std::abs(z_model - p.z()) > options.max_depth_difference_m) continue;
        const float model = Luminance(prediction.radiance.at<cv::Vec3f>(v, u));
        if (!(model > 0.0f)) continue;
        // Observed at unit exposure: L1 = U / (g V) = t L, so t = L1 / L_model.
        out.push_back({std::log2(observed / model), weight[x]});
      }
    }
  });
  std::vector<WeightedValue>& log_ratios = workspace->log_ratios;
  log_ratios.clear();
  for (const auto& part : parts) log_ratios.insert(log_ratios.end(), part.begin(), part.end());
  estimate.pixels = static_cast<int>(log_ratios.size());
  if (estimate.pixels < options.min_pixels) return estimate;
  // Every weight is > 0 (zero-weight pixels are skipped above), so neither weighted median is util's NaN.
  const auto median = static_cast<float>(WeightedMedian(log_ratios));
  std::vector<WeightedValue>& deviations = workspace->deviations;
  deviations.resize(log_ratios.size());
  for (std::size_t i = 0; i < log_ratios.size(); ++i)
    deviations[i] = {std::abs(log_ratios[i].first - median), log_ratios[i].second};
  estimate.spread = static_cast<float>(WeightedMedian(deviations));
  estimate.exposure_ms = std::exp2(static_cast<double>(median));
  estimate.ok = estimate.exposure_ms >= options.min_exposure_ms && estimate.exposure_ms <= options.max_exposure_ms;
  return estimate;
}

}  // namespace

ExposureEstimate EstimateExposure(const Frame& frame, const Eigen::Isometry3d& world_from_camera,
                                  const ModelPrediction& prediction, const ExposureEstimationOptions& options) {
  options.Check();
  ExposureEstimator::Workspace workspace;
  return Estimate(frame, world_from_camera, prediction, options, &workspace);
}

ExposureEstimator::ExposureEstimator(const ExposureEstimationOptions& options)
    : options_(options), workspace_(std::make_unique<Workspace>()) {
  options_.Check();
}

ExposureEstimator::~ExposureEstimator() = default;
ExposureEstimator::ExposureEstimator(ExposureEstimator&&) noexcept = default;
ExposureEstimator& ExposureEstimator::operator=(ExposureEstimator&&) noexcept = default;

ExposureEstimate ExposureEstimator::EstimateAndApply(const Eigen::Isometry3d& world_from_camera,
                                                     const ModelPrediction& prediction, bool first_frame,
                                                     Frame* frame) {
  if (first_frame) return {true, 1.0, 0, 0.0};  // the unit of the map's exposure scale
  const ExposureEstimate estimate = Estimate(*frame, world_from_camera, prediction, options_, workspace_.get());
  if (estimate.ok) {
    ApplyExposure(estimate.exposure_ms, frame);
    last_exposure_ms_ = estimate.exposure_ms;
  } else {
    ApplyExposure(last_exposure_ms_, frame);  // the previous frame's, so the map keeps growing
  }
  return estimate;
}

ExposureEstimate ExposureEstimator::Reestimate(const Eigen::Isometry3d& world_from_camera,
                                               const ModelPrediction& prediction, Frame* frame) {
  ExposureEstimate estimate = Estimate(*frame, world_from_camera, prediction, options_, workspace_.get());
  estimate.exposure_ms *= frame->exposure_ms;
  estimate.ok = estimate.ok && estimate.exposure_ms >= options_.min_exposure_ms &&
                estimate.exposure_ms <= options_.max_exposure_ms;
  if (estimate.ok) {
    ApplyExposure(estimate.exposure_ms, frame);
    last_exposure_ms_ = estimate.exposure_ms;
  }
  return estimate;
}

void ApplyExposure(double exposure_ms, Frame* frame) {
  HDRSLAM_CHECK(std::isfinite(exposure_ms) && exposure_ms > 0.0, "exposure {} ms must be > 0", exposure_ms);
  const double factor = exposure_ms / frame->exposure_ms;  // relative to what the frame was rectified with
  const float log_factor = static_cast<float>(std::log2(factor));
  // The same element-wise OpenCV operations as on the whole images, on bands of rows in parallel (each element
  // computed alike wherever the bands fall).
  const int rows = frame->radiance.rows;
  const std::size_t bands = std::min<std::size_t>(static_cast<std::size_t>(std::max(rows, 1)), 8);
  ParallelFor(0, bands, [&](std::size_t b) {
    const auto band = [&](const cv::Mat& m) {
      return m.rowRange(static_cast<int>(m.rows * b / bands), static_cast<int>(m.rows * (b + 1) / bands));
    };
    cv::Mat radiance = band(frame->radiance), weight = band(frame->colour_weight);
    radiance *= 1.0 / factor;
    weight *= factor * factor;
    for (FrameLevel& level : frame->levels) {
      cv::Mat intensity = band(level.intensity);
      intensity -= log_factor;  // NaN stays NaN
    }
  });
  frame->exposure_ms = exposure_ms;
}

}  // namespace hdrslam
