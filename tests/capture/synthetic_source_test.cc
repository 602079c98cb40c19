// The simulator's ground truth reproduces itself through the capture path: frames recorded from the synthetic
// source, linearised with the true CRF and vignetting written beside them (eq. 2), give back the scene's radiance
// within the injected noise; poses and the auto-exposure loop behave as documented.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

#include "hdrslam/capture/recorder.h"
#include "hdrslam/capture/sources.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/simulated_outputs.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::ErrorOf;
using testing::ReadText;
using testing::TempDir;

// A quarter-resolution camera keeps the tests fast; the intrinsics scale with it.
SyntheticSourceOptions SmallOffice() {
  SyntheticSourceOptions options;
  CameraInfo& camera = options.camera.camera;
  camera.width = 160;
  camera.height = 120;
  camera.fx = camera.fy = 525.0 / 4;
  camera.cx = 79.5;
  camera.cy = 59.5;
  options.path.duration_s = 1.0;
  options.frame_rate_hz = 10.0;
  options.scene_options.cache_texel_m = 0.02;
  return options;
}

TEST(SyntheticSource, RecordedFramesCarryTruthThatLinearisesBack) {
  TempDir dir;
  const SyntheticSourceOptions options = SmallOffice();
  auto source = MakeSyntheticSource(options);
  ASSERT_EQ(source->info().num_frames.value(), 11);
  FixedControllerOptions fixed;
  fixed.exposure_ms = 8.0;
  auto controller = MakeFixedController(fixed);
  const RecordResult result = RecordSequence(*source, *controller, dir / "seq");
  EXPECT_EQ(result.frames, 11);

  const Sequence sequence = ReadSequence(dir / "seq");
  ASSERT_EQ(sequence.frames.size(), 11u);
  EXPECT_TRUE(sequence.has_exposures);
  EXPECT_TRUE(sequence.has_groundtruth);
  ASSERT_TRUE(sequence.camera.crf && sequence.camera.vignetting);
  const InverseResponse crf = ReadInverseResponse(*sequence.camera.crf);
  const VignettingMap vignetting = ReadVignetting(*sequence.camera.vignetting);
  const auto truth = nlohmann::json::parse(ReadText(dir / "seq" / "truth" / "truth.json"));
  const std::vector<double> scale = truth["radiance_scale"];
  ASSERT_EQ(scale.size(), 3u);

  // The same shot again from the virtual camera (noise depends on seed, time and exposure only).
  const auto camera = MakeVirtualCamera(options);
  const SequenceFrame& frame = sequence.frames[5];
  const VirtualShot shot = camera->Capture(frame.timestamp, frame.exposure->exposure_ms, frame.exposure->gain);
  const cv::Mat rgb = ReadRgb8(frame.rgb);
  ASSERT_EQ(cv::norm(rgb, shot.rgb, cv::NORM_INF), 0.0) << "recorded frame differs from a re-capture";
  EXPECT_TRUE(frame.world_from_camera->isApprox(shot.world_from_camera, 1e-6));

  // Eq. (2) with the true files: L = s_c U(I) / (t g V) against the rendered radiance, each error in units of
  // the sigma the sensor model predicts for that pixel: shot noise sqrt(e) and read noise r in electrons
  // (e = x * electrons_at_unit), and rounding to a level (width of one level in x, / sqrt(12)).
  const SensorNoiseOptions& noise = options.camera.noise;
  const double t = frame.exposure->exposure_ms;
  std::vector<double> z;
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const int level = rgb.at<cv::Vec3b>(y, x)[c];
        const double truth_l = shot.truth.radiance.at<cv::Vec3f>(y, x)[c];
        if (level < 20 || level > 235 || truth_l <= 0) continue;
        const double v = vignetting.at(x, y, c);
        const double l = scale[c] * crf(c, level) / (t * v);
        const double x_true = t * v * truth_l;
        const double electrons = x_true * noise.electrons_at_unit;
        const double shot_sigma = std::sqrt(electrons + noise.read_noise_electrons * noise.read_noise_electrons) /
                                  noise.electrons_at_unit;
        const double step = 0.5 * scale[c] * (crf(c, level + 1) - crf(c, level - 1));
        const double sigma = std::hypot(shot_sigma, step / std::sqrt(12.0));
        z.push_back(std::abs(l * t * v - x_true) / sigma);
      }
  ASSERT_GT(z.size(), 10000u);
  std::sort(z.begin(), z.end());
  // |N(0,1)|: median 0.674, 95th percentile 1.96; with > 10^4 samples their sampling error is ~1-2%, the margin
  // covers the non-Gaussian rounding term.
  EXPECT_NEAR(z[z.size() / 2], 0.674, 0.674 * 0.1);
  EXPECT_NEAR(z[z.size() * 95 / 100], 1.96, 1.96 * 0.1);
}

TEST(SyntheticSource, AutoExposureSettlesOnTheTarget) {
  TempDir dir;
  SyntheticSourceOptions options = SmallOffice();
  options.path.kind = PathKind::kStatic;
  options.path.duration_s = 3.0;  // 31 frames: the damped loop needs about ten
  auto source = MakeSyntheticSource(options);
  AutoControllerOptions automatic;
  automatic.initial_exposure_ms = 0.5;  // far too dark at first
  auto controller = MakeAutoController(automatic);
  RecordSequence(*source, *controller, dir / "seq");
  const Sequence sequence = ReadSequence(dir / "seq");
  const cv::Mat last = ReadRgb8(sequence.frames.back().rgb);
  std::vector<cv::Mat> planes;
  cv::split(last, planes);
  EXPECT_NEAR(cv::mean(planes[1])[0], automatic.target_level, automatic.target_level * 0.1);
  EXPECT_GT(sequence.frames.back().exposure->exposure_ms, 4 * automatic.initial_exposure_ms);
}

// Mean squared horizontal gradient of the green channel: motion blur lowers it.
double Sharpness(const cv::Mat& rgb) {
  double sum = 0.0;
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 1; x < rgb.cols; ++x) {
      const double d = rgb.at<cv::Vec3b>(y, x)[1] - rgb.at<cv::Vec3b>(y, x - 1)[1];
      sum += d * d;
    }
  return sum / (rgb.rows * (rgb.cols - 1.0));
}

TEST(VirtualCamera, MotionBlurGrowsWithExposureAndVanishesWhenStill) {
  SyntheticSourceOptions options = SmallOffice();
  options.camera.noise.enabled = false;  // compare the optics only
  options.path.kind = PathKind::kPan;
  options.path.angular_speed_deg_s = 40.0;
  options.camera.motion_blur.enabled = true;
  const auto blurred = MakeVirtualCamera(options);
  options.camera.motion_blur.enabled = false;
  const auto sharp = MakeVirtualCamera(options);
  // Equal exposure x time at 4 ms and 32 ms: only the blur differs (one sub-frame per 4 ms, up to 8).
  const double t = 0.5;
  const cv::Mat sharp_long = sharp->Capture(t, 32.0).rgb;
  const cv::Mat blurred_short = blurred->Capture(t, 4.0).rgb;
  const cv::Mat blurred_long = blurred->Capture(t, 32.0).rgb;
  EXPECT_EQ(cv::norm(blurred_short, sharp->Capture(t, 4.0).rgb, cv::NORM_INF), 0.0);  // one sub-frame: no blur
  // 40 deg/s for 32 ms is 1.3 deg, about 3 px at f = 131 px: a clear loss of sharpness.
  EXPECT_LT(Sharpness(blurred_long), 0.85 * Sharpness(sharp_long));

  options.path.kind = PathKind::kStatic;
  options.camera.motion_blur.enabled = true;
  const auto still_blurred = MakeVirtualCamera(options);
  options.camera.motion_blur.enabled = false;
  const auto still = MakeVirtualCamera(options);
  EXPECT_LE(cv::norm(still_blurred->Capture(t, 32.0).rgb, still->Capture(t, 32.0).rgb, cv::NORM_INF), 1.0);
}

TEST(SyntheticSource, SpecsAndBadInputs) {
  TempDir dir;
  SyntheticSourceOptions options = SmallOffice();
  EXPECT_NE(ErrorOf([&] { OpenSource("warp:1", options); }).find("unknown kind 'warp'"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { OpenSource("opencv:x", options); }).find("non-negative integer"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { OpenSource("synthetic:", options); }).find("nothing after"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { OpenSource("synthetic:no-such-scene", options); }).find("no-such-scene"),
            std::string::npos);
  EXPECT_EQ(OpenSource("synthetic:cavity", options)->info().has_poses, true);
  options.response = "not-a-curve";
  EXPECT_NE(ErrorOf([&] { MakeSyntheticSource(options); }).find("not-a-curve"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
