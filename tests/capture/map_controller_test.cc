// The map controller's construction for a source, without argv: where its calibration comes from (given files,
// else the simulator's own response and vignetting, else the source's camera.yaml or sRGB) and what it refuses
// before anything is recorded.
#include <gtest/gtest.h>

#include "fake_source.h"
#include "hdrslam/capture/map_controller.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using testing::ErrorOf;
using testing::FakeSource;
using testing::TempDir;

SyntheticSourceOptions SmallSynthetic(const std::string& response, const std::string& vignetting) {
  SyntheticSourceOptions options;
  options.camera.camera = testing::ScaledCamera(160, 120);
  options.response = response;
  options.vignetting = vignetting;
  options.path.duration_s = 0.2;
  options.frame_rate_hz = 10.0;
  options.scene_options.cache_texel_m = 0.05;
  return options;
}

void ExpectSameCurve(const InverseResponse& actual, const InverseResponse& expected) {
  ASSERT_EQ(actual.valid_min(), expected.valid_min());
  ASSERT_EQ(actual.valid_max(), expected.valid_max());
  for (int c = 0; c < InverseResponse::kChannels; ++c)
    for (int level = 0; level < InverseResponse::kLevels; ++level)
      ASSERT_DOUBLE_EQ(actual(c, level), expected(c, level)) << "channel " << c << " level " << level;
}

TEST(MapControllerForSource, RefusesAColourOnlySourceWithTheCaptureMessage) {
  FakeSource::Options fake;
  fake.width = 32;
  fake.height = 24;
  fake.depth = false;
  const FakeSource source(fake);
  const std::string message =
      ErrorOf([&] { MapControllerOptionsForSource({}, source, {}, SyntheticSourceOptions()); });
  EXPECT_EQ(message, "--controller map needs an RGB-D source; fake has no depth");
  EXPECT_EQ(ErrorOf([&] { MakeMapControllerForSource({}, source, {}, SyntheticSourceOptions()); }), message);
}

TEST(MapControllerForSource, RefusesACameraThePipelineCannotTakeWithThePipelinesMessage) {
  FakeSource::Options fake;
  fake.width = 30;  // not divisible by 4
  fake.height = 24;
  fake.depth = true;
  const FakeSource source(fake);
  const std::string message =
      ErrorOf([&] { MapControllerOptionsForSource({}, source, {}, SyntheticSourceOptions()); });
  EXPECT_NE(message.find("must be divisible by 4"), std::string::npos) << message;
  // The rule is the pipeline's own: building it says the same.
  EXPECT_EQ(ErrorOf([&] { DenseSlam(source.info().camera, InverseResponse::Srgb(), VignettingMap()); }), message);
}

TEST(MapControllerForSource, ANonSyntheticSourceWithoutFilesRectifiesWithSrgb) {
  FakeSource::Options fake;
  fake.depth = true;
  const FakeSource source(fake);
  ASSERT_FALSE(source.info().synthetic);
  const MapControllerOptions options = MapControllerOptionsForSource({}, source, {}, SyntheticSourceOptions());
  ExpectSameCurve(options.crf, InverseResponse::Srgb());
  EXPECT_TRUE(options.vignetting.empty());
}

TEST(MapControllerForSource, ASyntheticSourceTakesTheSimulatorsResponseAndVignetting) {
  const SyntheticSourceOptions synthetic = SmallSynthetic("s-curve", "builtin");
  const auto source = MakeSyntheticSource(synthetic);
  ASSERT_TRUE(source->info().synthetic);
  MapControllerOptions requested;
  requested.gain = 2.0;
  const MapControllerOptions options = MapControllerOptionsForSource(requested, *source, {}, synthetic);
  ExpectSameCurve(options.crf, LoadSensorResponse("s-curve").ToInverseResponse());
  const VignettingMap expected = LoadSensorVignetting("builtin", 160, 120);
  ASSERT_FALSE(options.vignetting.empty());
  EXPECT_EQ(cv::norm(options.vignetting.factors(), expected.factors(), cv::NORM_INF), 0.0);
  EXPECT_EQ(options.gain, 2.0);  // the rest of the options as given
  EXPECT_NE(MakeMapControllerForSource(requested, *source, {}, synthetic), nullptr);
}

TEST(MapControllerForSource, GivenFilesWinOverTheSimulatorsOwn) {
  const TempDir dir;
  const SyntheticSourceOptions synthetic = SmallSynthetic("s-curve", "builtin");
  const auto source = MakeSyntheticSource(synthetic);
  const InverseResponse given = LoadSensorResponse("gamma-knee").ToInverseResponse();
  WriteInverseResponse(dir.path() / "crf.txt", given, {"test"});
  cv::Mat factors(120, 160, CV_32FC3, cv::Scalar(0.75, 0.75, 0.75));
  factors.at<cv::Vec3f>(0, 0) = cv::Vec3f(1.0f, 1.0f, 1.0f);  // a map's maximum is 1
  WriteVignetting(dir.path() / "vignetting.exr", VignettingMap(factors));
  const MapCalibrationFiles files{dir.path() / "crf.txt", dir.path() / "vignetting.exr"};
  const MapControllerOptions options = MapControllerOptionsForSource({}, *source, files, synthetic);
  ExpectSameCurve(options.crf, ReadInverseResponse(dir.path() / "crf.txt"));
  EXPECT_NEAR(options.vignetting.factors().at<cv::Vec3f>(60, 80)[0], 0.75, 1e-6);
}

}  // namespace
}  // namespace hdrslam
