// Frame-to-model tracking on rendered views of the simulator's scenes: the prediction is the exact surface and
// log radiance seen from pose A, the frame what a camera at pose B sees; tracking from A must find B.
#include "hdrslam/slam/tracking.h"

#include <cmath>
#include <limits>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/rectify.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

CameraInfo SmallCamera() { return testing::ScaledCamera(320, 240); }

Intrinsics IntrinsicsOf(const CameraInfo& camera) {
  return {camera.width, camera.height, static_cast<float>(camera.fx), static_cast<float>(camera.fy),
          static_cast<float>(camera.cx), static_cast<float>(camera.cy)};
}

// log2 of the Rec. 709 luminance; NaN where there is no (valid) radiance.
float Log2Luminance(const cv::Vec3f& radiance) {
  const float y = 0.2126f * radiance[0] + 0.7152f * radiance[1] + 0.0722f * radiance[2];
  return y > 0.0f ? std::log2(y) : kNaN;
}

// Level 0 from depth, the render's normals and log luminance; the coarse levels by BuildPredictionPyramid, so
// frames and predictions share one downsampling rule.
std::array<PredictedLevel, kPyramidLevels> Pyramid(const Intrinsics& intrinsics, const cv::Mat& depth_m,
                                                   const cv::Mat& normal, const cv::Mat& intensity) {
  ModelPrediction maps;
  PredictedLevel& level = maps.levels[0];
  level.intrinsics = intrinsics;
  level.vertex.create(depth_m.size(), CV_32FC3);
  level.normal = normal.clone();
  level.intensity = intensity.clone();
  for (int v = 0; v < depth_m.rows; ++v)
    for (int u = 0; u < depth_m.cols; ++u) {
      const float z = depth_m.at<float>(v, u);
      const Eigen::Vector3f p = intrinsics.Backproject(static_cast<float>(u), static_cast<float>(v), z);
      level.vertex.at<cv::Vec3f>(v, u) = z > 0.0f ? cv::Vec3f(p.x(), p.y(), p.z()) : cv::Vec3f(0, 0, 0);
      if (!(z > 0.0f)) {
        level.normal.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
        level.intensity.at<float>(v, u) = kNaN;
      }
    }
  BuildPredictionPyramid(&maps);
  return maps.levels;
}

cv::Mat LogLuminanceOf(const cv::Mat& radiance) {
  cv::Mat intensity(radiance.size(), CV_32F);
  for (int v = 0; v < radiance.rows; ++v)
    for (int u = 0; u < radiance.cols; ++u) intensity.at<float>(v, u) = Log2Luminance(radiance.at<cv::Vec3f>(v, u));
  return intensity;
}

ModelPrediction PredictionOf(const Intrinsics& intrinsics, const RenderedView& view, const cv::Mat& intensity,
                             const Eigen::Isometry3d& world_from_camera) {
  ModelPrediction prediction;
  prediction.world_from_camera = world_from_camera;
  prediction.levels = Pyramid(intrinsics, view.depth_m, view.normal, intensity);
  prediction.depth = view.depth_m.clone();
  return prediction;
}

Frame FrameOf(const Intrinsics& intrinsics, const cv::Mat& depth_m, const cv::Mat& normal,
              const cv::Mat& intensity) {
  Frame frame;
  const auto levels = Pyramid(intrinsics, depth_m, normal, intensity);
  for (int l = 0; l < kPyramidLevels; ++l) {
    FrameLevel& level = frame.levels[l];
    level.intrinsics = levels[l].intrinsics;
    level.vertex = levels[l].vertex;
    level.normal = levels[l].normal;
    level.intensity = levels[l].intensity;
    cv::extractChannel(level.vertex, level.depth, 2);
  }
  return frame;
}

// Kinect-like axial noise (DepthNoiseOptions' model, sigma ~ 1.3 mm at 1 m, 4 mm at 2 m), fixed seed.
cv::Mat NoisyDepth(const cv::Mat& depth_m, std::uint64_t seed) {
  cv::RNG rng(seed);
  const DepthNoiseOptions noise;
  cv::Mat noisy = depth_m.clone();
  for (int v = 0; v < noisy.rows; ++v)
    for (int u = 0; u < noisy.cols; ++u) {
      float& z = noisy.at<float>(v, u);
      if (z > 0.0f) z += static_cast<float>(rng.gaussian(DepthSigma(noise, z)));
    }
  return noisy;
}

Eigen::Isometry3d Motion(const Eigen::Vector3d& translation_m, const Eigen::Vector3d& axis, double angle_deg) {
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.linear() = Eigen::AngleAxisd(angle_deg * kPi / 180.0, axis.normalized()).toRotationMatrix();
  motion.translation() = translation_m;
  return motion;
}

struct PoseError {
  double translation_m, rotation_deg;
};
PoseError ErrorOf(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  const Eigen::Isometry3d delta = truth.inverse() * estimate;
  return {delta.translation().norm(), Eigen::AngleAxisd(delta.linear()).angle() * 180.0 / kPi};
}

// The office, rendered once per test program (the bake takes most of the time).
class OfficeTracking : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SceneOptions options;
    options.cache_texel_m = 0.03;
    scene_ = std::make_shared<const Scene>(BuiltinScene("office"), options);
  }
  static void TearDownTestSuite() { scene_.reset(); }

  Eigen::Isometry3d HintPose() const {
    const CameraPathHint& hint = scene_->description().path;
    return LookAt(hint.start, hint.look_at, hint.up);
  }
  RenderedView Render(const Eigen::Isometry3d& world_from_camera) const {
    return renderer_.Render(*scene_, world_from_camera);
  }

  static std::shared_ptr<const Scene> scene_;
  const CameraInfo camera_ = SmallCamera();
  const Intrinsics intrinsics_ = IntrinsicsOf(camera_);
  const ViewRenderer renderer_{camera_};
};
std::shared_ptr<const Scene> OfficeTracking::scene_;

TEST_F(OfficeTracking, RecoversSmallMotionsFromExactInput) {
  const Eigen::Isometry3d world_from_a = HintPose();
  const RenderedView view_a = Render(world_from_a);
  const ModelPrediction prediction = PredictionOf(intrinsics_, view_a, LogLuminanceOf(view_a.radiance), world_from_a);
  const Eigen::Isometry3d motions[] = {
      Motion({0.03, 0.0, 0.0}, {0, 1, 0}, 0.0),
      Motion({0.02, 0.01, -0.02}, {0, 1, 0}, 2.0),
      Motion({-0.01, 0.02, 0.03}, {1, 1, 1}, 3.0),
  };
  for (const bool photometric : {true, false}) {
    for (const Eigen::Isometry3d& motion : motions) {
      const Eigen::Isometry3d world_from_b = world_from_a * motion;
      const RenderedView view_b = Render(world_from_b);
      const Frame frame = FrameOf(intrinsics_, view_b.depth_m, view_b.normal, LogLuminanceOf(view_b.radiance));
      TrackingOptions options;
      options.use_photometric = photometric;
      const TrackingResult result = TrackFrame(frame, prediction, world_from_a, options);
      const PoseError error = ErrorOf(result.world_from_camera, world_from_b);
      SCOPED_TRACE(result.BriefReport());
      EXPECT_TRUE(result.ok) << result.failure;
      // Exact geometry: ICP alone is only limited by the association to the nearest predicted pixel at object
      // edges (a few um here). The photometric term adds the office's sub-pixel detail (4 mm marks on paper,
      // 1 cm fabric noise; a pixel spans 4-11 mm at 1-3 m, one ray each, so aliased): alone it is biased by up
      // to ~3.5 mm; weighted with ICP, 0.1-0.8 mm for these motions.
      EXPECT_LT(error.translation_m, photometric ? 1.5e-3 : 5e-5);
      EXPECT_LT(error.rotation_deg, photometric ? 0.1 : 0.005);
      EXPECT_GT(result.inlier_ratio, 0.7);
      EXPECT_LT(result.icp_rmse_m, 1e-3);
      if (photometric) {
        EXPECT_GT(result.photometric_inliers, result.icp_inliers / 2);
      } else {
        EXPECT_EQ(result.photometric_inliers, 0);
      }
    }
  }
}

TEST_F(OfficeTracking, RecoversAMotionFromNoisyDepth) {
  const Eigen::Isometry3d world_from_a = HintPose();
  const RenderedView view_a = Render(world_from_a);
  const ModelPrediction prediction = PredictionOf(intrinsics_, view_a, LogLuminanceOf(view_a.radiance), world_from_a);
  const Eigen::Isometry3d world_from_b = world_from_a * Motion({0.02, -0.01, 0.02}, {1, -2, 0.5}, 2.0);
  const RenderedView view_b = Render(world_from_b);
  const Frame frame =
      FrameOf(intrinsics_, NoisyDepth(view_b.depth_m, 7), view_b.normal, LogLuminanceOf(view_b.radiance));
  const TrackingResult result = TrackFrame(frame, prediction, world_from_a, {});
  const PoseError error = ErrorOf(result.world_from_camera, world_from_b);
  SCOPED_TRACE(result.BriefReport());
  EXPECT_TRUE(result.ok) << result.failure;
  // Zero-mean noise of 1-14 mm on ~70k points moves the ICP optimum by a few tenths of a mm (measured 0.3-0.5
  // over seeds); the photometric term sees the noise only through the warp (a 14 mm depth error at 3 m moves a
  // warped pixel by ~0.01 px for this motion) but brings its own bias on the office's aliased detail, ~1.7 mm
  // for this motion without noise (1.5-2.1 mm with noise over seeds).
  EXPECT_LT(error.translation_m, 3e-3);
  EXPECT_LT(error.rotation_deg, 0.1);
  // The point-to-plane residual is now the frame's depth noise (the prediction is exact), its component along
  // the normal: at most the RMS of sigma(z) over the frame (1.2 mm at 0.4 m to 14 mm at 3 m), and not much less.
  const DepthNoiseOptions noise;
  double sigma2 = 0.0;
  int pixels = 0;
  for (int v = 0; v < view_b.depth_m.rows; ++v)
    for (int u = 0; u < view_b.depth_m.cols; ++u)
      if (const float z = view_b.depth_m.at<float>(v, u); z > 0) sigma2 += std::pow(DepthSigma(noise, z), 2), ++pixels;
  const double rms_sigma_m = std::sqrt(sigma2 / pixels);
  EXPECT_GT(result.icp_rmse_m, 0.3 * rms_sigma_m);
  EXPECT_LT(result.icp_rmse_m, 1.05 * rms_sigma_m);
}

TEST_F(OfficeTracking, AlignsFramesAtAFourTimesLongerExposure) {
  // 8-bit images through the sensor model (shot and read noise), rectified by eq. (2) with the true CRF: the
  // log radiance of both exposures agrees up to noise; what saturates at the longer exposure is NaN.
  const SensorResponse response = SensorResponse::FromModel(BuiltinResponseModel("srgb"));  // clips at x = 4
  const InverseResponse crf = response.ToInverseResponse();
  const SensorNoiseOptions noise;
  struct Counts {
    int over = 0, under = 0;
  };
  const auto rectified_intensity = [&](const RenderedView& view, double exposure_ms, std::uint64_t seed,
                                       Counts* counts) {
    const cv::Mat rgb = FormColourImage(view.radiance, exposure_ms, 1.0, response, {}, noise, seed);
    const RectifiedFrame rectified = RectifyFrame(rgb, exposure_ms, 1.0, crf, {});
    for (int v = 0; v < rgb.rows; ++v)
      for (int u = 0; u < rgb.cols; ++u) {
        const auto state = static_cast<ColourState>(rectified.state.at<std::uint8_t>(v, u));
        counts->over += state == ColourState::kOver;
        counts->under += state == ColourState::kUnder;
      }
    return LogLuminanceOf(rectified.radiance);  // radiance 0 where not valid -> NaN
  };
  const Eigen::Isometry3d world_from_a = HintPose();
  const RenderedView view_a = Render(world_from_a);
  Counts counts_a, counts_b;
  const ModelPrediction prediction =
      PredictionOf(intrinsics_, view_a, rectified_intensity(view_a, 10.0, 11, &counts_a), world_from_a);
  const Eigen::Isometry3d world_from_b = world_from_a * Motion({-0.02, 0.01, 0.02}, {0, 1, 0.3}, 2.0);
  const RenderedView view_b = Render(world_from_b);
  const Frame frame =
      FrameOf(intrinsics_, view_b.depth_m, view_b.normal, rectified_intensity(view_b, 40.0, 12, &counts_b));
  // The two exposures saturate different parts of the view: more overexposed at 40 ms (white
  // paper, the lamp), more underexposed at 10 ms.
  EXPECT_GT(counts_b.over, counts_a.over + 200);
  EXPECT_GT(counts_a.under, counts_b.under);

  const TrackingResult result = TrackFrame(frame, prediction, world_from_a, {});
  const PoseError error = ErrorOf(result.world_from_camera, world_from_b);
  SCOPED_TRACE(result.BriefReport());
  EXPECT_TRUE(result.ok) << result.failure;
  EXPECT_LT(error.translation_m, 1.5e-3);
  EXPECT_LT(error.rotation_deg, 0.1);
  // Exposure-normalised: 4x exposure is 2 stops in raw log intensity, beyond max_photometric_residual (1 stop),
  // yet the residuals are at the level of sensor noise and most pixels are photometric inliers.
  EXPECT_LT(result.photometric_rmse, 0.1);
  EXPECT_GT(result.photometric_inliers, result.icp_inliers / 2);
}

// The whole sensor model and the pipeline's own preprocessing: noisy 8-bit colour through a CRF, Kinect-like
// depth (axial noise, quantisation, holes), bilateral filtering and normals from the filtered depth. The
// prediction is frame A's own maps (frame-to-frame, as after the map's first frame), frame B is exposed 4x
// longer.
TEST_F(OfficeTracking, TracksPreprocessedSensorFramesAtAFourTimesLongerExposure) {
  const SensorResponse response = SensorResponse::FromModel(BuiltinResponseModel("srgb"));
  const Eigen::Isometry3d world_from_a = HintPose();
  const Eigen::Isometry3d world_from_b = world_from_a * Motion({0.02, 0.01, -0.015}, {1, 2, 0}, 1.5);
  const auto capture = [&](const Eigen::Isometry3d& world_from_camera, double exposure_ms) {
    VirtualCameraOptions options;
    options.camera = camera_;
    options.seed = 3;
    const VirtualCamera virtual_camera(scene_, Trajectory(std::vector<StampedPose>{{0.0, world_from_camera}}), response, VignettingMap(),
                                       options);
    const VirtualShot shot = virtual_camera.Capture(0.0, exposure_ms);
    RgbdInput input;
    input.rgb = shot.rgb;
    input.depth = shot.depth;
    input.depth_scale = camera_.depth_scale;
    input.exposure_ms = shot.exposure_ms;
    return input;
  };
  const Preprocessor preprocessor(camera_, response.ToInverseResponse(), VignettingMap());
  const Frame frame_a = preprocessor.Process(capture(world_from_a, 10.0));
  const Frame frame_b = preprocessor.Process(capture(world_from_b, 40.0));
  ModelPrediction prediction;
  prediction.world_from_camera = world_from_a;
  prediction.levels[0].intrinsics = frame_a.levels[0].intrinsics;
  prediction.levels[0].vertex = frame_a.levels[0].vertex;
  prediction.levels[0].normal = frame_a.levels[0].normal;
  prediction.levels[0].intensity = frame_a.levels[0].intensity;
  BuildPredictionPyramid(&prediction);

  const TrackingResult result = TrackFrame(frame_b, prediction, world_from_a, {});
  const PoseError error = ErrorOf(result.world_from_camera, world_from_b);
  SCOPED_TRACE(result.BriefReport());
  EXPECT_TRUE(result.ok) << result.failure;
  // Both frames carry depth noise now: a few mm. With normals over 2 pixels, under half the pixels passed ICP's
  // 20 degree gate; over 3 (the default since the normal-gate change, docs/reconstruct.md) about 90% do. (ICP
  // alone drifted by ~9 cm on this pair along a direction the noisy geometry hardly constrains; the photometric
  // term pins it, so it must hold on most of the pixels ICP uses.)
  EXPECT_LT(error.translation_m, 4e-3);
  EXPECT_LT(error.rotation_deg, 0.2);
  EXPECT_LT(result.photometric_rmse, 0.2);  // 2 stops apart in raw levels
  EXPECT_GT(result.photometric_inliers, 0.8 * result.icp_inliers);
}

TEST_F(OfficeTracking, SaturatedRegionsOfThePredictionDoNotHurt) {
  const Eigen::Isometry3d world_from_a = HintPose();
  const RenderedView view_a = Render(world_from_a);
  cv::Mat intensity = LogLuminanceOf(view_a.radiance);
  // The left third saturated, and 40 random blobs of 12x12 pixels elsewhere (saturation comes in regions).
  intensity.colRange(0, intensity.cols / 3).setTo(cv::Scalar(kNaN));
  cv::RNG rng(5);
  for (int blob = 0; blob < 40; ++blob) {
    const int u = rng.uniform(intensity.cols / 3, intensity.cols - 12), v = rng.uniform(0, intensity.rows - 12);
    intensity(cv::Rect(u, v, 12, 12)).setTo(cv::Scalar(kNaN));
  }
  const ModelPrediction prediction = PredictionOf(intrinsics_, view_a, intensity, world_from_a);
  const Eigen::Isometry3d world_from_b = world_from_a * Motion({0.02, 0.02, -0.01}, {1, 0, 1}, 2.0);
  const RenderedView view_b = Render(world_from_b);
  const Frame frame = FrameOf(intrinsics_, view_b.depth_m, view_b.normal, LogLuminanceOf(view_b.radiance));
  const TrackingResult result = TrackFrame(frame, prediction, world_from_a, {});
  const PoseError error = ErrorOf(result.world_from_camera, world_from_b);
  SCOPED_TRACE(result.BriefReport());
  EXPECT_TRUE(result.ok) << result.failure;
  EXPECT_TRUE(std::isfinite(result.photometric_rmse));
  EXPECT_LT(error.translation_m, 1e-3);
  EXPECT_LT(error.rotation_deg, 0.05);
  // Only pixels whose neighbourhood (smoothing, gradient, bilinear) is valid take part: under 2/3 of the frame.
  EXPECT_GT(result.photometric_inliers, result.icp_inliers / 4);
  EXPECT_LT(result.photometric_inliers, result.icp_inliers * 2 / 3);
}

TEST_F(OfficeTracking, TheResultDoesNotDependOnTheThreadCount) {
  const Eigen::Isometry3d world_from_a = HintPose();
  const RenderedView view_a = Render(world_from_a);
  const ModelPrediction prediction = PredictionOf(intrinsics_, view_a, LogLuminanceOf(view_a.radiance), world_from_a);
  const RenderedView view_b = Render(world_from_a * Motion({0.01, 0.02, 0.0}, {0, 0, 1}, 1.0));
  const Frame frame = FrameOf(intrinsics_, view_b.depth_m, view_b.normal, LogLuminanceOf(view_b.radiance));
  TrackingOptions options;
  options.num_threads = 1;
  const TrackingResult one = TrackFrame(frame, prediction, world_from_a, options);
  options.num_threads = 3;
  const TrackingResult three = TrackFrame(frame, prediction, world_from_a, options);
  EXPECT_TRUE(one.ok);
  EXPECT_EQ(one.world_from_camera.matrix(), three.world_from_camera.matrix());  // bit for bit
  EXPECT_EQ(one.icp_inliers, three.icp_inliers);
  EXPECT_EQ(one.icp_rmse_m, three.icp_rmse_m);
}

TEST_F(OfficeTracking, FailsOnAnEmptyPredictionAndOnAnotherView) {
  const Eigen::Isometry3d world_from_a = HintPose();
  const RenderedView view_a = Render(world_from_a);
  const Frame frame_a = FrameOf(intrinsics_, view_a.depth_m, view_a.normal, LogLuminanceOf(view_a.radiance));

  const TrackingResult empty = TrackFrame(frame_a, ModelPrediction{}, world_from_a, {});
  EXPECT_FALSE(empty.ok);
  EXPECT_EQ(empty.failure, "empty prediction");
  EXPECT_TRUE(empty.world_from_camera.isApprox(world_from_a));
  EXPECT_NE(empty.BriefReport().find("FAILED (empty prediction)"), std::string::npos);
  // A prediction of the right size with nothing in it (the map is empty) is empty too.
  ModelPrediction nothing = PredictionOf(intrinsics_, view_a, LogLuminanceOf(view_a.radiance), world_from_a);
  nothing.levels[0].vertex.setTo(cv::Scalar::all(0));
  EXPECT_EQ(TrackFrame(frame_a, nothing, world_from_a, {}).failure, "empty prediction");

  // The camera turned round (a different part of the office), tracked against the prediction at A.
  const ModelPrediction prediction = PredictionOf(intrinsics_, view_a, LogLuminanceOf(view_a.radiance), world_from_a);
  const CameraPathHint& hint = scene_->description().path;
  const Eigen::Isometry3d world_from_other =
      LookAt(hint.start, hint.start - (hint.look_at - hint.start) + Eigen::Vector3d(0.3, 0.0, 0.0), hint.up);
  const RenderedView view_other = Render(world_from_other);
  const Frame other = FrameOf(intrinsics_, view_other.depth_m, view_other.normal, LogLuminanceOf(view_other.radiance));
  const TrackingResult lost = TrackFrame(other, prediction, world_from_a, {});
  EXPECT_FALSE(lost.ok);
  EXPECT_FALSE(lost.failure.empty());
  EXPECT_NE(lost.BriefReport().find(lost.failure), std::string::npos);

  // A frame without depth.
  Frame no_depth = frame_a;
  for (FrameLevel& level : no_depth.levels) level.vertex.setTo(cv::Scalar::all(0));
  EXPECT_EQ(TrackFrame(no_depth, prediction, world_from_a, {}).failure, "no depth in the frame");
}

// A textured wall seen head-on: geometry constrains only depth and two tilts, the texture the rest.
TEST(Tracking, ThePhotometricTermFixesWhatICPCannotOnATexturedPlane) {
  SceneDescription description;
  description.name = "textured-wall";
  Shape wall;
  wall.name = "wall";
  wall.kind = ShapeKind::kPlane;
  wall.world_from_object = PoseFromEulerDeg({0.0, 0.0, 1.2}, {90.0, 0.0, 0.0});
  wall.size = {4.0, 3.0, 0.0};
  wall.material.albedo = {0.7, 0.6, 0.5};
  wall.material.texture.kind = TextureKind::kNoise;
  wall.material.texture.scale_m = 0.06;
  wall.material.texture.contrast = 0.7;
  wall.material.texture.seed = 3;
  description.shapes.push_back(wall);
  description.ambient = {1.0, 1.0, 1.0};
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.05;
  const Scene scene(description, scene_options);
  const CameraInfo camera = SmallCamera();
  const Intrinsics intrinsics = IntrinsicsOf(camera);
  const ViewRenderer renderer(camera);

  const Eigen::Isometry3d world_from_a = LookAt({0.0, -1.0, 1.2}, {0.0, 0.0, 1.2}, {0.0, 0.0, 1.0});
  const RenderedView view_a = renderer.Render(scene, world_from_a);
  const ModelPrediction prediction = PredictionOf(intrinsics, view_a, LogLuminanceOf(view_a.radiance), world_from_a);
  // 3 cm and 2 cm along the wall and 1 degree about the optical axis: all invisible to point-to-plane ICP.
  const Eigen::Isometry3d world_from_b = world_from_a * Motion({0.03, -0.02, 0.0}, {0, 0, 1}, 1.0);
  const RenderedView view_b = renderer.Render(scene, world_from_b);
  const Frame frame = FrameOf(intrinsics, view_b.depth_m, view_b.normal, LogLuminanceOf(view_b.radiance));

  TrackingOptions icp_only;
  icp_only.use_photometric = false;
  const TrackingResult geometric = TrackFrame(frame, prediction, world_from_a, icp_only);
  SCOPED_TRACE(geometric.BriefReport());
  EXPECT_FALSE(geometric.ok);
  EXPECT_NE(geometric.failure.find("degenerate"), std::string::npos);
  // The unconstrained directions kept the initial guess: the in-plane shift (3.6 cm) is still there.
  EXPECT_GT(ErrorOf(geometric.world_from_camera, world_from_b).translation_m, 0.03);

  const TrackingResult combined = TrackFrame(frame, prediction, world_from_a, {});
  const PoseError error = ErrorOf(combined.world_from_camera, world_from_b);
  SCOPED_TRACE(combined.BriefReport());
  EXPECT_TRUE(combined.ok) << combined.failure;
  EXPECT_LT(error.translation_m, 1e-3);
  EXPECT_LT(error.rotation_deg, 0.05);
}

TEST(TrackingOptions, CheckNamesTheField) {
  TrackingOptions options;
  EXPECT_TRUE(options.Check());
  options.iterations[1] = -1;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("iterations[1]"), std::string::npos);
  options = {};
  options.max_normal_angle_deg = 90.0;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("max_normal_angle_deg"), std::string::npos);
  options = {};
  options.max_photometric_residual = 0.0;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("max_photometric_residual"), std::string::npos);
  options = {};
  options.min_inlier_ratio = 1.5;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("min_inlier_ratio"), std::string::npos);
}

TEST(TrackFrame, RejectsAPredictionWithoutItsCoarseLevels) {
  const Intrinsics intrinsics{32, 24, 30.0f, 30.0f, 15.5f, 11.5f};
  cv::Mat depth(24, 32, CV_32F, cv::Scalar(1.0f));
  cv::Mat normal(24, 32, CV_32FC3, cv::Scalar(0, 0, -1));
  cv::Mat intensity(24, 32, CV_32F, cv::Scalar(0.0f));
  const Frame frame = FrameOf(intrinsics, depth, normal, intensity);
  ModelPrediction prediction;
  prediction.levels[0].intrinsics = intrinsics;
  prediction.levels[0].vertex = frame.levels[0].vertex.clone();
  prediction.levels[0].normal = normal.clone();
  prediction.levels[0].intensity = intensity.clone();
  EXPECT_NE(testing::ErrorOf([&] { TrackFrame(frame, prediction, Eigen::Isometry3d::Identity(), {}); })
                .find("BuildPredictionPyramid"),
            std::string::npos);
}

}  // namespace
}  // namespace hdrslam
