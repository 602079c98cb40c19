// The coarse levels of a model prediction, so that tracking can run coarse to fine against the model: 2x2
// blocks averaged only over pixels on the same surface (depths within 5%), never across depth edges.
#include <cmath>
#include <limits>

#include "hdrslam/slam/prediction.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

// Relative depth difference within which the pixels of a block count as one surface.
constexpr float kMaxRelativeDepthStep = 0.05f;

void Downsample(const PredictedLevel& fine, PredictedLevel* coarse) {
  coarse->intrinsics = fine.intrinsics.Downsampled();
  const int width = coarse->intrinsics.width, height = coarse->intrinsics.height;
  coarse->vertex.create(height, width, CV_32FC3);
  coarse->normal.create(height, width, CV_32FC3);
  coarse->intensity.create(height, width, CV_32F);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const cv::Vec3f* vertex_rows[2] = {fine.vertex.ptr<cv::Vec3f>(2 * y), fine.vertex.ptr<cv::Vec3f>(2 * y + 1)};
    const cv::Vec3f* normal_rows[2] = {fine.normal.ptr<cv::Vec3f>(2 * y), fine.normal.ptr<cv::Vec3f>(2 * y + 1)};
    const float* intensity_rows[2] = {fine.intensity.ptr<float>(2 * y), fine.intensity.ptr<float>(2 * y + 1)};
    cv::Vec3f* vertex_out = coarse->vertex.ptr<cv::Vec3f>(y);
    cv::Vec3f* normal_out = coarse->normal.ptr<cv::Vec3f>(y);
    float* intensity_out = coarse->intensity.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      // The block's pixels in raster order; the first with a vertex sets the reference depth.
      float reference_z = 0.0f;
      cv::Vec3f vertex_sum(0, 0, 0), normal_sum(0, 0, 0);
      int vertices = 0;
      float intensity_sum = 0.0f;
      int intensities = 0;
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const int fx = 2 * x + dx;
          const cv::Vec3f& v = vertex_rows[dy][fx];
          if (v[2] <= 0.0f) continue;
          if (reference_z == 0.0f) reference_z = v[2];
          if (std::abs(v[2] - reference_z) > kMaxRelativeDepthStep * reference_z) continue;
          vertex_sum += v;
          normal_sum += normal_rows[dy][fx];
          ++vertices;
          const float i = intensity_rows[dy][fx];
          if (!std::isnan(i)) {
            intensity_sum += i;
            ++intensities;
          }
        }
      if (vertices == 0) {
        vertex_out[x] = cv::Vec3f(0, 0, 0);
        normal_out[x] = cv::Vec3f(0, 0, 0);
        intensity_out[x] = nan;
        continue;
      }
      vertex_out[x] = vertex_sum * (1.0f / vertices);
      // Pixels without a normal contribute 0, so the sum's direction is the mean of the known normals.
      const float norm = static_cast<float>(cv::norm(normal_sum));
      normal_out[x] = norm > 0.0f ? normal_sum * (1.0f / norm) : cv::Vec3f(0, 0, 0);
      intensity_out[x] = intensities > 0 ? intensity_sum / intensities : nan;
    }
  });
}

}  // namespace

void BuildPredictionPyramid(ModelPrediction* prediction) {
  HDRSLAM_CHECK(prediction != nullptr, "BuildPredictionPyramid: no prediction given");
  const PredictedLevel& base = prediction->levels[0];
  const Intrinsics& k = base.intrinsics;
  HDRSLAM_CHECK(k.width > 0 && k.height > 0, "BuildPredictionPyramid: level 0 has no intrinsics ({}x{})", k.width,
                k.height);
  HDRSLAM_CHECK(base.vertex.type() == CV_32FC3 && base.vertex.cols == k.width && base.vertex.rows == k.height,
                "BuildPredictionPyramid: level 0 vertex map must be CV_32FC3 {}x{}", k.width, k.height);
  HDRSLAM_CHECK(base.normal.type() == CV_32FC3 && base.normal.size() == base.vertex.size(),
                "BuildPredictionPyramid: level 0 normal map must be CV_32FC3 {}x{}", k.width, k.height);
  HDRSLAM_CHECK(base.intensity.type() == CV_32F && base.intensity.size() == base.vertex.size(),
                "BuildPredictionPyramid: level 0 intensity map must be CV_32F {}x{}", k.width, k.height);
  for (int level = 1; level < kPyramidLevels; ++level)
    Downsample(prediction->levels[level - 1], &prediction->levels[level]);
}

}  // namespace hdrslam
