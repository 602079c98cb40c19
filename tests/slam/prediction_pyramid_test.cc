// The coarse prediction levels tracking runs on: 2x2 blocks averaged over one surface only, NaN intensity and
// empty pixels left out, intrinsics following the pixel centres.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "hdrslam/slam/prediction.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

ModelPrediction EmptyPrediction(int width, int height) {
  ModelPrediction prediction;
  PredictedLevel& level = prediction.levels[0];
  level.intrinsics = {width, height, 100.0f, 110.0f, (width - 1) / 2.0f, (height - 1) / 2.0f};
  level.vertex = cv::Mat(height, width, CV_32FC3, cv::Scalar(0, 0, 0));
  level.normal = cv::Mat(height, width, CV_32FC3, cv::Scalar(0, 0, 0));
  level.intensity = cv::Mat(height, width, CV_32F, cv::Scalar(kNaN));
  return prediction;
}

void SetPixel(ModelPrediction* prediction, int x, int y, const cv::Vec3f& vertex, const cv::Vec3f& normal,
              float intensity) {
  PredictedLevel& level = prediction->levels[0];
  level.vertex.at<cv::Vec3f>(y, x) = vertex;
  level.normal.at<cv::Vec3f>(y, x) = normal;
  level.intensity.at<float>(y, x) = intensity;
}

TEST(BuildPredictionPyramid, AveragesEachBlockOverTheSurfaceOfItsFirstValidPixel) {
  ModelPrediction prediction = EmptyPrediction(8, 4);
  const cv::Vec3f up(0, 0, -1);
  // Block (0, 0): four pixels on one surface, one of them saturated (NaN intensity).
  SetPixel(&prediction, 0, 0, {0.0f, 0.0f, 1.00f}, up, 1.0f);
  SetPixel(&prediction, 1, 0, {0.1f, 0.0f, 1.02f}, up, 2.0f);
  SetPixel(&prediction, 0, 1, {0.0f, 0.1f, 0.98f}, up, kNaN);
  SetPixel(&prediction, 1, 1, {0.1f, 0.1f, 1.04f}, up, 3.0f);
  // Block (1, 0): a depth edge; the first valid pixel (raster order) is the far one at (3, 0).
  SetPixel(&prediction, 3, 0, {0.3f, 0.0f, 2.0f}, cv::Vec3f(0.6f, 0, -0.8f), 4.0f);
  SetPixel(&prediction, 2, 1, {0.2f, 0.1f, 1.0f}, up, 9.0f);     // 50% nearer: another surface, left out
  SetPixel(&prediction, 3, 1, {0.3f, 0.1f, 2.05f}, up, 6.0f);    // 2.5%: same surface
  // Block (2, 0): a single valid pixel whose colour is saturated.
  SetPixel(&prediction, 5, 1, {0.5f, 0.1f, 1.5f}, up, kNaN);
  // Block (3, 0) stays empty.
  BuildPredictionPyramid(&prediction);

  const PredictedLevel& level1 = prediction.levels[1];
  ASSERT_EQ(level1.vertex.cols, 4);
  ASSERT_EQ(level1.vertex.rows, 2);
  EXPECT_FLOAT_EQ(level1.intrinsics.fx, 50.0f);
  EXPECT_FLOAT_EQ(level1.intrinsics.cx, (3.5f + 0.5f) / 2 - 0.5f);

  const cv::Vec3f v0 = level1.vertex.at<cv::Vec3f>(0, 0);
  EXPECT_NEAR(v0[0], 0.05f, 1e-6);
  EXPECT_NEAR(v0[2], 1.01f, 1e-6);
  EXPECT_NEAR(level1.intensity.at<float>(0, 0), 2.0f, 1e-6);  // (1 + 2 + 3) / 3: the NaN is left out
  EXPECT_NEAR(level1.normal.at<cv::Vec3f>(0, 0)[2], -1.0f, 1e-6);

  const cv::Vec3f v1 = level1.vertex.at<cv::Vec3f>(0, 1);
  EXPECT_NEAR(v1[2], 2.025f, 1e-6);
  EXPECT_NEAR(v1[1], 0.05f, 1e-6);
  EXPECT_NEAR(level1.intensity.at<float>(0, 1), 5.0f, 1e-6);  // (4 + 6) / 2, without the near pixel's 9
  const cv::Vec3f n1 = level1.normal.at<cv::Vec3f>(0, 1);
  EXPECT_NEAR(cv::norm(n1), 1.0, 1e-6);  // renormalised mean of (0.6, 0, -0.8) and (0, 0, -1)
  EXPECT_NEAR(n1[0], 0.6f / std::sqrt(0.36f + 1.8f * 1.8f), 1e-6);

  EXPECT_NEAR(level1.vertex.at<cv::Vec3f>(0, 2)[2], 1.5f, 1e-6);
  EXPECT_TRUE(std::isnan(level1.intensity.at<float>(0, 2)));

  EXPECT_EQ(level1.vertex.at<cv::Vec3f>(0, 3), cv::Vec3f(0, 0, 0));
  EXPECT_EQ(level1.normal.at<cv::Vec3f>(0, 3), cv::Vec3f(0, 0, 0));
  EXPECT_TRUE(std::isnan(level1.intensity.at<float>(0, 3)));

  // Level 2 is built from level 1 by the same rule.
  const PredictedLevel& level2 = prediction.levels[2];
  ASSERT_EQ(level2.vertex.cols, 2);
  ASSERT_EQ(level2.vertex.rows, 1);
  EXPECT_FLOAT_EQ(level2.intrinsics.fx, 25.0f);
  // Level 1's block (0..1, 0..1): (0, 0) at z 1.01 is first; (1, 0) at z 2.025 is another surface
  // and row 1 is empty.
  EXPECT_NEAR(level2.vertex.at<cv::Vec3f>(0, 0)[2], 1.01f, 1e-6);
  EXPECT_NEAR(level2.intensity.at<float>(0, 0), 2.0f, 1e-6);
}

TEST(BuildPredictionPyramid, ReusesBuffersAndRejectsAMissingBase) {
  ModelPrediction prediction = EmptyPrediction(16, 12);
  BuildPredictionPyramid(&prediction);
  const uchar* level1_data = prediction.levels[1].vertex.data;
  const uchar* level2_data = prediction.levels[2].intensity.data;
  BuildPredictionPyramid(&prediction);
  EXPECT_EQ(prediction.levels[1].vertex.data, level1_data);
  EXPECT_EQ(prediction.levels[2].intensity.data, level2_data);

  ModelPrediction missing;
  EXPECT_NE(testing::ErrorOf([&] { BuildPredictionPyramid(&missing); }).find("level 0"), std::string::npos);
  ModelPrediction wrong = EmptyPrediction(16, 12);
  wrong.levels[0].intensity = cv::Mat(12, 16, CV_8U);
  EXPECT_NE(testing::ErrorOf([&] { BuildPredictionPyramid(&wrong); }).find("intensity"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
