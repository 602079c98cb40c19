// Tonemap operators on images whose statistics are known by construction.
#include "hdrslam/export/tonemap.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hdrslam/radiometry/display.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

// Grey radiance with a fixed-seed +-20% texture: the left half at `dark`, the right at `bright`.
cv::Mat TwoHalves(double dark, double bright, int width = 96, int height = 48) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> texture(0.8f, 1.2f);
  cv::Mat radiance(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      radiance.at<cv::Vec3f>(y, x) = cv::Vec3f::all(static_cast<float>(x < width / 2 ? dark : bright) * texture(rng));
  return radiance;
}

// Coefficient of variation of the linear (sRGB-decoded) green channel over columns [x0, x1); 0 for black.
double LinearVariation(const cv::Mat& image, int x0, int x1) {
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = x0; x < x1; ++x) {
      const double v = image.at<cv::Vec3b>(y, x)[1] / 255.0;
      const double linear = v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
      sum += linear, sum2 += linear * linear, ++n;
    }
  const double mean = sum / n;
  return mean > 0.0 ? std::sqrt(std::max(sum2 / n - mean * mean, 0.0)) / mean : 0.0;
}

TEST(Tonemap, ExposureMapsThePercentileToWhite) {
  std::vector<double> luminance;
  for (int i = 1; i <= 100; ++i) luminance.push_back(i);  // the 99th percentile is 99
  TonemapOptions options;
  const GlobalTonemap tonemap(luminance, options);
  EXPECT_DOUBLE_EQ(tonemap.scale(), 1.0 / 99.0);
  EXPECT_EQ(tonemap(Eigen::Vector3f::Constant(99.0f)), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(tonemap(Eigen::Vector3f::Constant(200.0f)), cv::Vec3b(255, 255, 255));
  // Half of white is sRGB 188 (0.5^(1/2.4) x 1.055 - 0.055 = 0.7354).
  EXPECT_EQ(tonemap(Eigen::Vector3f::Constant(49.5f))[1], 188);
  options.exposure_stops = -1.0;  // one stop darker: 99 is then half of white
  std::vector<double> again(luminance);
  EXPECT_EQ(GlobalTonemap(again, options)(Eigen::Vector3f::Constant(99.0f))[0], 188);
}

TEST(Tonemap, ReinhardMapsWhitePointToOneAndCompressesMonotonically) {
  std::vector<double> luminance;
  for (int i = 0; i < 1000; ++i) luminance.push_back(std::pow(10.0, -2.0 + 6.0 * i / 999.0));  // 1e-2 .. 1e4
  TonemapOptions options;
  options.op = TonemapOperator::kReinhard;
  std::vector<double> copy(luminance);
  const GlobalTonemap tonemap(copy, options);
  const double white = 1.0 / PercentileScale(luminance, 99.0);
  EXPECT_EQ(tonemap(Eigen::Vector3f::Constant(static_cast<float>(white)))[1], 255);
  int previous = -1;
  for (double l = 1e-2; l < white; l *= 1.5) {
    const int code = tonemap(Eigen::Vector3f::Constant(static_cast<float>(l)))[1];
    EXPECT_GE(code, previous) << l;
    previous = code;
  }
  // Six decades fit: a radiance 1e3 below white is still above black, unlike a plain exposure.
  EXPECT_GT(tonemap(Eigen::Vector3f::Constant(static_cast<float>(white * 1e-3)))[1], 10);
  options.op = TonemapOperator::kExposure;
  std::vector<double> copy2(luminance);
  EXPECT_LT(GlobalTonemap(copy2, options)(Eigen::Vector3f::Constant(static_cast<float>(white * 1e-3)))[1], 4);
}

TEST(Tonemap, LocalOperatorKeepsTextureInBothHalvesOfA1e4Scene) {
  const cv::Mat radiance = TwoHalves(0.01, 100.0);
  const cv::Mat valid(radiance.size(), CV_8U, cv::Scalar(1));
  TonemapOptions options;
  const cv::Mat exposure = TonemapImage(radiance, valid, options);
  options.op = TonemapOperator::kLocal;
  const cv::Mat local = TonemapImage(radiance, valid, options);
  const int w = radiance.cols, margin = 12;  // away from the edge, where the base layer steps
  // The texture is U(0.8, 1.2): coefficient of variation 0.115. A global exposure loses it in the dark half
  // (1e-4 of white: sRGB code 0) ...
  EXPECT_LT(LinearVariation(exposure, 0, w / 2 - margin), 0.01);
  // ... the local operator keeps it there, and in the bright half, where the top half of the texture clips
  // at white (what is left: 0.068).
  EXPECT_GT(LinearVariation(local, 0, w / 2 - margin), 0.08);
  EXPECT_GT(LinearVariation(local, w / 2 + margin, w), 0.04);
  // The order of the halves is kept, their 1e4 ratio compressed to local_contrast (20): sRGB 63 for the dark half.
  const double dark = cv::mean(local(cv::Rect(0, 0, w / 2 - margin, radiance.rows)))[1];
  const double bright = cv::mean(local(cv::Rect(w / 2 + margin, 0, w / 2 - margin, radiance.rows)))[1];
  EXPECT_LT(dark, bright);
  EXPECT_GT(dark, 40.0);
}

TEST(Tonemap, InvalidPixelsStayBlackAndOptionsAreChecked) {
  cv::Mat radiance = TwoHalves(1.0, 1.0, 8, 4);
  cv::Mat valid(radiance.size(), CV_8U, cv::Scalar(1));
  valid.at<std::uint8_t>(1, 1) = 0;
  for (TonemapOperator op : {TonemapOperator::kExposure, TonemapOperator::kReinhard, TonemapOperator::kLocal}) {
    TonemapOptions options;
    options.op = op;
    EXPECT_EQ(TonemapImage(radiance, valid, options).at<cv::Vec3b>(1, 1), cv::Vec3b(0, 0, 0)) << ToString(op);
    EXPECT_EQ(TonemapOperatorFromString(ToString(op)), op);
  }
  TonemapOptions bad;
  bad.percentile = 0.0;
  EXPECT_NE(testing::ErrorOf([&] { bad.Check(); }).find("TonemapOptions.percentile"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([] { TonemapOperatorFromString("drago"); }).find("drago"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
