// Eq. (2) on frames from the simulator's sensor model: rectified radiance equals the truth up to the CRF's
// per-channel scale and the rounding to a level; saturated pixels are flagged, not averaged.
#include "hdrslam/slam/rectify.h"

#include <gtest/gtest.h>

#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/sim/simulated_outputs.h"
#include "hdrslam/sim/virtual_camera.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

TEST(RectifyFrame, RecoversTheSensorsRadianceAndFlagsSaturation) {
  const int width = 64, height = 48;
  // Radiance spanning 1e9:1 along x, so one exposure under- and overexposes parts of the frame.
  cv::Mat radiance(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float l = static_cast<float>(std::pow(10.0, -8.0 + 9.0 * x / (width - 1)));
      radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(l, 0.8f * l, 0.6f * l);
    }
  const SensorResponse response = SensorResponse::FromModel(BuiltinResponseModel("gamma-knee"));
  const VignettingMap vignetting(MakeVignettingMap(width, height, VignettingShape{}));
  SensorNoiseOptions noise;
  noise.enabled = false;  // the rounding to levels is the only error left
  const double exposure_ms = 10.0, gain = 2.0;
  const cv::Mat rgb = FormColourImage(radiance, exposure_ms, gain, response, vignetting, noise, 1);
  const InverseResponse crf = response.ToInverseResponse();
  const auto scale = RadianceScale(response);

  const RectifiedFrame frame = RectifyFrame(rgb, exposure_ms, gain, crf, vignetting);
  int valid = 0, under = 0, over = 0;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const cv::Vec3b levels = rgb.at<cv::Vec3b>(y, x);
      const auto state = static_cast<ColourState>(frame.state.at<std::uint8_t>(y, x));
      ASSERT_EQ(state, ClassifyColour(levels, crf));
      if (state == ColourState::kUnder) ++under;
      if (state == ColourState::kOver) ++over;
      if (state != ColourState::kValid) {
        EXPECT_EQ(frame.radiance.at<cv::Vec3f>(y, x), cv::Vec3f(0, 0, 0));
        continue;
      }
      ++valid;
      for (int c = 0; c < 3; ++c) {
        const double truth = radiance.at<cv::Vec3f>(y, x)[c];
        const double l = scale[c] * frame.radiance.at<cv::Vec3f>(y, x)[c];
        // Rounding: the sensor's x lies where round(255 f(x)) = level, between the response's half-level
        // points; eq. (2) returns U(level) = f^-1(level / 255) inside that interval.
        const int level = levels[c];
        const double x_rect = response.ExposureForLevel(c, level);
        const double half = std::max(response.ExposureForLevel(c, level + 0.5) - x_rect,
                                     x_rect - response.ExposureForLevel(c, level - 0.5));
        const double to_radiance = exposure_ms * gain * vignetting.at(x, y, c);
        EXPECT_NEAR(l, truth, half / to_radiance * (1 + 1e-4) + 1e-6 * truth) << x << "," << y << " c" << c;
      }
    }
  EXPECT_GT(valid, 0);
  EXPECT_GT(under, 0);
  EXPECT_GT(over, 0);
}

TEST(ClassifyColour, ValidOnlyWhenAllChannelsAreInRange) {
  const InverseResponse crf = InverseResponse::Srgb();  // valid levels 1..254
  EXPECT_EQ(ClassifyColour({1, 128, 254}, crf), ColourState::kValid);
  EXPECT_EQ(ClassifyColour({0, 128, 200}, crf), ColourState::kUnder);
  EXPECT_EQ(ClassifyColour({255, 128, 200}, crf), ColourState::kOver);
  EXPECT_EQ(ClassifyColour({0, 255, 0}, crf), ColourState::kOver);  // over wins when both happen
}

TEST(RectifyFrame, RejectsMismatchedInputs) {
  const cv::Mat rgb(8, 8, CV_8UC3, cv::Scalar(100, 100, 100));
  const InverseResponse crf = InverseResponse::Srgb();
  EXPECT_NE(testing::ErrorOf([&] { RectifyFrame(rgb, 10, 1, crf, VignettingMap::Uniform(4, 4)); }).find("4x4"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { RectifyFrame(rgb, 0, 1, crf, {}); }).find("must be > 0"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { RectifyFrame(cv::Mat(8, 8, CV_8UC1), 1, 1, crf, {}); }).find("8-bit RGB"),
            std::string::npos);
}

}  // namespace
}  // namespace hdrslam
