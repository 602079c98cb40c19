// TEMPORARY (branch fusion): a stand-in for BuildPredictionPyramid so that PredictView links and can be tested
// before helper `tracking`'s version lands; drop this file on merge in favour of theirs.
#include <cmath>
#include <limits>

#include "hdrslam/slam/prediction.h"

namespace hdrslam {

void BuildPredictionPyramid(ModelPrediction* prediction) {
  for (int l = 1; l < kPyramidLevels; ++l) {
    const PredictedLevel& fine = prediction->levels[l - 1];
    PredictedLevel& coarse = prediction->levels[l];
    coarse.intrinsics = fine.intrinsics.Downsampled();
    const int w = fine.vertex.cols / 2, h = fine.vertex.rows / 2;
    coarse.vertex.create(h, w, CV_32FC3);
    coarse.normal.create(h, w, CV_32FC3);
    coarse.intensity.create(h, w, CV_32F);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        cv::Vec3f v_sum(0, 0, 0), n_sum(0, 0, 0);
        float i_sum = 0, first_z = 0;
        int count = 0, i_count = 0;
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) {
            const cv::Vec3f v = fine.vertex.at<cv::Vec3f>(2 * y + dy, 2 * x + dx);
            if (!(v[2] > 0)) continue;
            if (count == 0) first_z = v[2];
            if (std::abs(v[2] - first_z) > 0.05f * first_z) continue;
            v_sum += v;
            n_sum += fine.normal.at<cv::Vec3f>(2 * y + dy, 2 * x + dx);
            ++count;
            const float i = fine.intensity.at<float>(2 * y + dy, 2 * x + dx);
            if (std::isfinite(i)) i_sum += i, ++i_count;
          }
        const double n_norm = cv::norm(n_sum);
        coarse.vertex.at<cv::Vec3f>(y, x) = count ? v_sum / count : cv::Vec3f(0, 0, 0);
        coarse.normal.at<cv::Vec3f>(y, x) = count && n_norm > 0 ? n_sum / n_norm : cv::Vec3f(0, 0, 0);
        coarse.intensity.at<float>(y, x) = i_count ? i_sum / i_count : std::numeric_limits<float>::quiet_NaN();
      }
  }
}

}  // namespace hdrslam
