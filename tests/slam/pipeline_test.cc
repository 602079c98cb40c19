// DenseSlam on short simulated office sequences (320x240, hand-held path): tracking stays within a centimetre of
// the truth, the map-aware controller moves off saturation, unknown exposures are estimated, a frame from
// elsewhere is rejected and not fused, and the LDR baseline averages raw levels.
#include "hdrslam/slam/pipeline.h"

#include <cmath>

#include <gtest/gtest.h>

#include "support/test_support.h"

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/sim/virtual_camera.h"

namespace hdrslam {
namespace {

constexpr int kFrames = 24;
constexpr double kFps = 30.0;

std::unique_ptr<VirtualCamera> MakeCamera() {
  SyntheticSourceOptions options;
  options.scene = "office";
  options.camera.camera = testing::ScaledCamera(320, 240);
  options.path.kind = PathKind::kHandheld;
  options.path.duration_s = 2.0;
  options.path.seed = 5;
  options.camera.seed = 5;
  options.scene_options.cache_texel_m = 0.02;  // coarser baked lighting: faster set-up, same geometry
  return MakeVirtualCamera(options);
}

double TranslationError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

TEST(DenseSlam, TracksAHandheldSequenceAndTheMapControllerLeavesSaturation) {
  const auto camera = MakeCamera();
  const CameraInfo& info = camera->options().camera;
  SlamOptions options;
  options.initial_exposure_ms = 60.0;  // far too long for the office's window and lamp
  DenseSlam slam(info, camera->response().ToInverseResponse(), camera->vignetting(), options);
  double exposure = slam.next_exposure_ms();
  double max_error = 0.0;
  int decreases = 0;
  for (int i = 0; i < kFrames; ++i) {
    const VirtualShot shot = camera->Capture(i / kFps, exposure);
    if (i == 0) slam.SetFirstPose(shot.world_from_camera);
    const FrameReport report = slam.ProcessFrame(RgbdInputFromShot(shot, i, info));
    ASSERT_TRUE(report.tracking.ok) << report.BriefReport();
    ASSERT_TRUE(report.fused);
    max_error = std::max(max_error, TranslationError(report.tracking.world_from_camera, shot.world_from_camera));
    if (report.control.decision == ExposureDecision::kDecrease) ++decreases;
    exposure = slam.next_exposure_ms();  // the live loop: the controller picks the next shot's exposure
  }
  // Depth noise of 1-5 mm per pixel averages out over thousands of pixels per frame; what remains is drift
  // over 24 frames, which the issue bounds by 1 cm.
  EXPECT_LT(max_error, 0.01);
  EXPECT_GT(slam.map().size(), 10000u);
  // An overexposed start makes the controller shorten the exposure, frame after frame.
  EXPECT_GT(decreases, 3);
  EXPECT_LT(exposure, 60.0 / 1.25 / 1.25);
  const ModelPrediction& prediction = slam.prediction();
  int predicted = 0;
  for (int y = 0; y < info.height; ++y)
    for (int x = 0; x < info.width; ++x) predicted += prediction.depth.at<float>(y, x) > 0;
  EXPECT_GT(predicted, info.width * info.height / 2);
}

TEST(DenseSlam, EstimatesUnrecordedExposuresAgainstTheModel) {
  const auto camera = MakeCamera();
  const CameraInfo& info = camera->options().camera;
  DenseSlam slam(info, camera->response().ToInverseResponse(), camera->vignetting(), SlamOptions{});
  // A camera's auto exposure wandering between 6 and 14 ms; none of it is recorded.
  const double first_exposure = 8.0;
  int estimated = 0;
  for (int i = 0; i < 12; ++i) {
    const double exposure = i == 0 ? first_exposure : 10.0 + 4.0 * std::sin(0.9 * i);
    const VirtualShot shot = camera->Capture(i / kFps, exposure);
    RgbdInput input = RgbdInputFromShot(shot, i, info);
    input.exposure_ms.reset();  // not recorded
    const FrameReport report = slam.ProcessFrame(input);
    ASSERT_TRUE(report.tracking.ok) << report.BriefReport();
    ASSERT_TRUE(report.exposure_estimated);
    if (i == 0) {
      EXPECT_EQ(report.exposure_ms, 1.0);  // the first frame is the unit of the map's exposure scale
      continue;
    }
    ASSERT_TRUE(report.exposure_estimate.ok) << report.BriefReport();
    // Ratios to the first frame: a median over thousands of pixels, limited by shot noise and 8-bit rounding
    // (about 1% per pixel), and by radiance the model averaged over earlier frames.
    EXPECT_NEAR(report.exposure_ms, exposure / first_exposure, 0.03 * exposure / first_exposure) << i;
    ++estimated;
  }
  EXPECT_EQ(estimated, 11);
}

TEST(DenseSlam, RejectsAFrameFromElsewhereAndRecoversFromTheLastGoodPose) {
  const auto camera = MakeCamera();
  const CameraInfo& info = camera->options().camera;
  DenseSlam slam(info, camera->response().ToInverseResponse(), camera->vignetting(), SlamOptions{});
  for (int i = 0; i < 6; ++i) {
    const VirtualShot shot = camera->Capture(i / kFps, 8.0);
    ASSERT_TRUE(slam.ProcessFrame(RgbdInputFromShot(shot, i, info)).tracking.ok);
  }
  const std::size_t surfels = slam.map().size();
  const Eigen::Isometry3d last_good = slam.world_from_camera();
  // The next frame turned upside down (a 180 degree roll in 1/30 s): no pose near the last one explains it.
  VirtualShot flipped = camera->Capture(6 / kFps, 8.0);
  cv::flip(flipped.rgb, flipped.rgb, -1);
  cv::flip(flipped.depth, flipped.depth, -1);
  const FrameReport rejected = slam.ProcessFrame(RgbdInputFromShot(flipped, 6, info));
  EXPECT_FALSE(rejected.tracking.ok);
  EXPECT_FALSE(rejected.tracking.failure.empty());
  EXPECT_FALSE(rejected.fused);
  EXPECT_EQ(slam.map().size(), surfels);
  EXPECT_TRUE(slam.world_from_camera().isApprox(last_good));
  // The next frame on the path tracks again from the last good pose.
  const FrameReport next = slam.ProcessFrame(RgbdInputFromShot(camera->Capture(7 / kFps, 8.0), 7, info));
  EXPECT_TRUE(next.tracking.ok) << next.BriefReport();
}

TEST(DenseSlam, LdrBaselineAveragesRawLevels) {
  const auto camera = MakeCamera();
  const CameraInfo& info = camera->options().camera;
  SlamOptions options;
  options.fusion.colour = ColourMode::kLdr;
  DenseSlam slam(info, camera->response().ToInverseResponse(), camera->vignetting(), options);
  for (int i = 0; i < 4; ++i) {
    const FrameReport report = slam.ProcessFrame(RgbdInputFromShot(camera->Capture(i / kFps, 8.0 * (i + 1)), i, info));
    ASSERT_TRUE(report.tracking.ok) << report.BriefReport();
  }
  const SurfelMap& map = slam.map();
  ASSERT_GT(map.size(), 1000u);
  int saturated_levels = 0;
  for (std::size_t i = 0; i < map.size(); ++i) {
    ASSERT_TRUE(map.colour[i].valid());  // the baseline never flags saturation
    const Eigen::Vector3f c = map.colour[i].radiance();
    ASSERT_LE(c.maxCoeff(), 255.5f);  // levels, not radiance
    if (c.maxCoeff() > 250.0f) ++saturated_levels;
  }
  EXPECT_GT(saturated_levels, 0);  // clipped levels are averaged in, as ElasticFusion does
}

}  // namespace
}  // namespace hdrslam
