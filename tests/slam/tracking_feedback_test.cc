// Tracking fed its own output, as the pipeline does every frame (the last pose is both the prediction's pose and
// the next initial guess): the pose must stay a rigid transform and on the truth however many frames pass.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include <opencv2/core.hpp>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/tracking.h"

namespace hdrslam {
namespace {

// Vertex and normal maps of a render at level 0, the coarse levels by BuildPredictionPyramid (as the pipeline's).
std::array<PredictedLevel, kPyramidLevels> Levels(const Intrinsics& intrinsics, const cv::Mat& depth_m,
                                                  const cv::Mat& normal) {
  ModelPrediction maps;
  PredictedLevel& level = maps.levels[0];
  level.intrinsics = intrinsics;
  level.vertex.create(depth_m.size(), CV_32FC3);
  level.normal = normal.clone();
  level.intensity.create(depth_m.size(), CV_32F);
  level.intensity.setTo(std::numeric_limits<float>::quiet_NaN());
  for (int v = 0; v < depth_m.rows; ++v)
    for (int u = 0; u < depth_m.cols; ++u) {
      const float z = depth_m.at<float>(v, u);
      const Eigen::Vector3f p = intrinsics.Backproject(static_cast<float>(u), static_cast<float>(v), z);
      level.vertex.at<cv::Vec3f>(v, u) = z > 0.0f ? cv::Vec3f(p.x(), p.y(), p.z()) : cv::Vec3f(0, 0, 0);
      if (!(z > 0.0f)) level.normal.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
    }
  BuildPredictionPyramid(&maps);
  return maps.levels;
}

// |R^T R - I|, max over entries: how far a pose's linear part is from a rotation.
double NonRigidity(const Eigen::Isometry3d& pose) {
  return (pose.linear().transpose() * pose.linear() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
}

TEST(TrackingFeedback, ThePoseStaysRigidWhenEachResultIsTheNextPredictionsPose) {
  const CameraInfo camera = testing::ScaledCamera(160, 120);
  const Intrinsics intrinsics{camera.width, camera.height, static_cast<float>(camera.fx),
                              static_cast<float>(camera.fy), static_cast<float>(camera.cx),
                              static_cast<float>(camera.cy)};
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.05;
  const Scene scene(BuiltinScene("office"), scene_options);
  const ViewRenderer renderer(camera);
  const CameraPathHint& hint = scene.description().path;
  const Eigen::Isometry3d truth = LookAt(hint.start, hint.look_at, hint.up);

  // The camera stands still at `truth`; every frame has new Kinect-like depth noise (fixed seeds).
  const RenderedView view = renderer.Render(scene, truth);
  const DepthNoiseOptions noise;
  cv::RNG rng(11);
  TrackingOptions options;
  options.use_photometric = false;
  Eigen::Isometry3d pose = truth;
  RenderedView predicted;
  // Rounding alone seeded the bug: a non-rigid part of the pose tripled per frame (1e-16 -> 1e-4 in ~30 frames,
  // then the tracking diverged); 45 frames leave no doubt (3^45 ~ 3e21).
  for (int k = 0; k < 45; ++k) {
    // The prediction: the exact surface seen from the last estimate, made at that pose.
    renderer.Render(scene, pose, &predicted);
    ModelPrediction prediction;
    prediction.world_from_camera = pose;
    prediction.levels = Levels(intrinsics, predicted.depth_m, predicted.normal);
    prediction.depth = predicted.depth_m;
    cv::Mat depth = view.depth_m.clone();
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u)
        if (float& z = depth.at<float>(v, u); z > 0.0f) z += static_cast<float>(rng.gaussian(DepthSigma(noise, z)));
    Frame frame;
    const auto levels = Levels(intrinsics, depth, view.normal);
    for (int l = 0; l < kPyramidLevels; ++l) {
      frame.levels[l].intrinsics = levels[l].intrinsics;
      frame.levels[l].vertex = levels[l].vertex;
      frame.levels[l].normal = levels[l].normal;
      frame.levels[l].intensity = levels[l].intensity;
      cv::extractChannel(levels[l].vertex, frame.levels[l].depth, 2);
    }
    const TrackingResult result = TrackFrame(frame, prediction, pose, options);
    SCOPED_TRACE(::testing::Message() << "frame " << k << ": " << result.BriefReport());
    ASSERT_TRUE(result.ok) << result.failure;
    pose = result.world_from_camera;
    // A rotation to rounding (a product of a few dozen rotations: ~1e-15).
    ASSERT_LT(NonRigidity(pose), 1e-12);
    // Each frame is an independent estimate against the exact surface: the depth noise (13 mm RMS along the
    // normals here, 19k points at 160x120) moves the ICP optimum by 0.2-1.8 mm (measured over these 45 frames),
    // and it must not grow; with the non-rigid part tripling per frame it passed 1.7 mm at frame 26, x3 after.
    ASSERT_LT((pose.translation() - truth.translation()).norm(), 3e-3);
    ASSERT_LT(Eigen::AngleAxisd(truth.linear().transpose() * pose.linear()).angle() * 180.0 / M_PI, 0.1);
  }
}

}  // namespace
}  // namespace hdrslam
