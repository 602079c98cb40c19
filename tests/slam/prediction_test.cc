// View prediction: a fused plane splatted back reproduces the rendered depth, normal and radiance with no holes,
// also from a moved pose; the saturation map follows eq. (5); the stable/recent rule, the z-buffer, the disc
// shape, back faces, determinism; and the super-sampled index map of fusion.
#include "hdrslam/slam/prediction.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/slam/fusion.h"
#include "slam/surfel_test_frames.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

using testing::FrameFromView;
using testing::IntrinsicsOf;
using testing::SmallCamera;

constexpr double kPi = 3.14159265358979;
const double kQuant = LogCode16::MaxRelativeError();

Surfel Disc(const Eigen::Vector3f& position, float radius, float weight, std::uint32_t last_seen) {
  Surfel s;
  s.position = position;
  s.normal = {0, 0, -1};  // facing a camera at the origin looking along +z
  s.radius = radius;
  s.weight = weight;
  s.last_seen = last_seen;
  s.colour = HdrColour::Valid({1.0f, 2.0f, 4.0f}, 1.0);
  return s;
}

TEST(PredictView, AFusedPlaneIsPredictedAsRenderedWithoutHolesAlsoFromAMovedPose) {
  const double tilt_deg = 30.0;
  const Scene scene(testing::PlaneScene(1.0, tilt_deg), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const Intrinsics intrinsics = IntrinsicsOf(camera);
  const ViewRenderer renderer(camera);
  const RenderedView view = renderer.Render(scene, Eigen::Isometry3d::Identity());
  SurfelMap map;
  FuseFrame(FrameFromView(view, camera), Eigen::Isometry3d::Identity(), 0, {}, &map);  // noise-free

  ModelPrediction prediction;
  PredictView(map, Eigen::Isometry3d::Identity(), intrinsics, 1, {}, &prediction);
  EXPECT_EQ(prediction.surfels_in_view, static_cast<int>(map.size()));
  for (int v = 2; v < camera.height - 2; ++v)
    for (int u = 2; u < camera.width - 2; ++u) {
      const float truth = view.depth_m.at<float>(v, u);
      ASSERT_NEAR(prediction.depth.at<float>(v, u), truth, 1e-4 * truth) << u << "," << v;
      const cv::Vec3f p = prediction.levels[0].vertex.at<cv::Vec3f>(v, u);
      EXPECT_NEAR(p[0], (u - camera.cx) / camera.fx * truth, 1e-4);
      EXPECT_NEAR(p[2], truth, 1e-4);
      const cv::Vec3f n = prediction.levels[0].normal.at<cv::Vec3f>(v, u), n_truth = view.normal.at<cv::Vec3f>(v, u);
      EXPECT_GT(n.dot(n_truth), std::cos(0.1 * kPi / 180));
      // Each pixel shows the surfel made from it (the nearest disc centre on the same surface).
      const int s = prediction.surfel.at<int>(v, u);
      ASSERT_GE(s, 0);
      const cv::Vec3f l = prediction.radiance.at<cv::Vec3f>(v, u), l_truth = view.radiance.at<cv::Vec3f>(v, u);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(l[c], l_truth[c], 1.01 * kQuant * l_truth[c]);
      const float luminance = 0.2126f * l[0] + 0.7152f * l[1] + 0.0722f * l[2];
      EXPECT_NEAR(prediction.levels[0].intensity.at<float>(v, u), std::log2(luminance), 1e-5);
      EXPECT_EQ(prediction.saturation.at<float>(v, u), 0.0f);
    }
  EXPECT_TRUE(prediction.world_from_camera.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(prediction.levels[1].vertex.cols, camera.width / 2);  // the pyramid is built

  // A moved pose: every pixel whose true surface point the fused view saw (away from its border) is covered,
  // at the true depth (the discs lie in the true plane) and with the colour of a neighbouring surfel.
  const Eigen::Isometry3d moved = Eigen::Translation3d(0.03, -0.02, 0.05) *
                                  Eigen::AngleAxisd(2.0 * kPi / 180, Eigen::Vector3d(0.3, 1.0, 0.2).normalized());
  const RenderedView moved_view = renderer.Render(scene, moved);
  PredictView(map, moved, intrinsics, 1, {}, &prediction);
  int checked = 0;
  std::vector<double> radiance_errors;
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const float depth = moved_view.depth_m.at<float>(v, u);
      const Eigen::Vector3d world = moved * Eigen::Vector3d((u - camera.cx) / camera.fx * depth,
                                                            (v - camera.cy) / camera.fy * depth, depth);
      const double u0 = camera.fx * world.x() / world.z() + camera.cx, v0 = camera.fy * world.y() / world.z() + camera.cy;
      if (!(u0 >= 3 && v0 >= 3 && u0 <= camera.width - 4 && v0 <= camera.height - 4)) continue;
      ++checked;
      ASSERT_NEAR(prediction.depth.at<float>(v, u), depth, 1e-4 * depth) << "hole or wrong depth at " << u << "," << v;
      const cv::Vec3f l = prediction.radiance.at<cv::Vec3f>(v, u), l_truth = moved_view.radiance.at<cv::Vec3f>(v, u);
      radiance_errors.push_back(std::abs(l[1] / l_truth[1] - 1.0));
    }
  EXPECT_GT(checked, camera.width * camera.height / 2);
  std::nth_element(radiance_errors.begin(), radiance_errors.begin() + radiance_errors.size() / 2,
                   radiance_errors.end());
  EXPECT_LT(radiance_errors[radiance_errors.size() / 2], 0.01);  // texture of 0.2 m, surfels 1 cm apart
}

TEST(PredictView, SaturationMapIsTheShortestExposureWhereOverAndMinusTheLongestWhereUnder) {
  const Scene scene(testing::PlaneScene(1.0, 0.0), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(80, 60);
  const RenderedView view = ViewRenderer(camera).Render(scene, Eigen::Isometry3d::Identity());
  SurfelMap map;
  // Left third always over, middle third always under, right third valid; frames at 4 ms then 2 ms.
  const double exposures[] = {4.0, 2.0};
  for (int f = 0; f < 2; ++f) {
    Frame frame = FrameFromView(view, camera, {}, exposures[f], f);
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < 2 * camera.width / 3; ++u) {
        frame.state.at<std::uint8_t>(v, u) =
            static_cast<std::uint8_t>(u < camera.width / 3 ? ColourState::kOver : ColourState::kUnder);
        frame.radiance.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
        frame.colour_weight.at<float>(v, u) = 0;
      }
    FuseFrame(frame, Eigen::Isometry3d::Identity(), f, {}, &map);
  }
  ModelPrediction prediction;
  PredictView(map, Eigen::Isometry3d::Identity(), IntrinsicsOf(camera), 2, {}, &prediction);
  for (int v = 2; v < camera.height - 2; ++v)
    for (int u = 2; u < camera.width - 2; ++u) {
      const float s = prediction.saturation.at<float>(v, u);
      const cv::Vec3f l = prediction.radiance.at<cv::Vec3f>(v, u);
      const float intensity = prediction.levels[0].intensity.at<float>(v, u);
      if (u < camera.width / 3) {  // over at 4 and 2 ms: +2 (the shortest)
        EXPECT_NEAR(s, 2.0, 2.0 * 1.01 * kQuant) << u << "," << v;
      } else if (u < 2 * camera.width / 3) {  // under at 4 and 2 ms: -4 (the longest)
        EXPECT_NEAR(s, -4.0, 4.0 * 1.01 * kQuant) << u << "," << v;
      } else {
        EXPECT_EQ(s, 0.0f);
        EXPECT_GT(l[1], 0.0f);
        EXPECT_TRUE(std::isfinite(intensity));
        continue;
      }
      EXPECT_EQ(l, cv::Vec3f(0, 0, 0));
      EXPECT_TRUE(std::isnan(intensity));
    }
}

TEST(PredictView, DrawsStableOrRecentSurfelsOnly) {
  const CameraInfo camera = SmallCamera(80, 60);
  SurfelMap map;
  map.Add(Disc({-0.3f, 0.0f, 1.0f}, 0.05f, 20.0f, 0));  // stable, old
  map.Add(Disc({0.0f, 0.0f, 1.0f}, 0.05f, 1.0f, 95));   // unstable, recent
  map.Add(Disc({0.3f, 0.0f, 1.0f}, 0.05f, 1.0f, 90));   // unstable, old
  PredictionOptions options;  // stable_weight 2, recent_frames 5
  ModelPrediction prediction;
  PredictView(map, Eigen::Isometry3d::Identity(), IntrinsicsOf(camera), 100, options, &prediction);
  EXPECT_EQ(prediction.surfels_in_view, 2);
  auto at = [&](float x) {
    return prediction.surfel.at<int>(static_cast<int>(camera.cy),
                                     static_cast<int>(std::lround(camera.fx * x + camera.cx)));
  };
  EXPECT_EQ(at(-0.3f), 0);
  EXPECT_EQ(at(0.0f), 1);
  EXPECT_EQ(at(0.3f), -1);
  EXPECT_EQ(prediction.depth.at<float>(static_cast<int>(camera.cy), static_cast<int>(camera.fx * 0.3 + camera.cx)), 0.0f);
}

TEST(PredictView, DiscsAreZBufferedAndCoverExactlyTheirRadius) {
  const CameraInfo camera = SmallCamera(80, 60);
  const Intrinsics k = IntrinsicsOf(camera);
  SurfelMap map;
  map.Add(Disc({0.0f, 0.0f, 1.2f}, 0.2f, 20.0f, 0));   // far, large
  map.Add(Disc({0.05f, 0.0f, 1.0f}, 0.1f, 20.0f, 0));  // near, small, in front of the far one
  Surfel back = Disc({-0.05f, 0.0f, 0.8f}, 0.1f, 20.0f, 0);
  back.normal = {0, 0, 1};  // faces away from the camera: not drawn
  map.Add(back);
  ModelPrediction prediction;
  PredictView(map, Eigen::Isometry3d::Identity(), k, 0, {}, &prediction);
  EXPECT_EQ(prediction.surfels_in_view, 2);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const double xn = (u - k.cx) / k.fx, yn = (v - k.cy) / k.fy;
      // Fronto-parallel discs: the ray meets disc i's plane at z_i, inside it iff within its radius there.
      const double near_r2 = std::pow(xn * 1.0 - 0.05, 2) + std::pow(yn * 1.0, 2);
      const double far_r2 = std::pow(xn * 1.2, 2) + std::pow(yn * 1.2, 2);
      if (std::abs(std::sqrt(near_r2) - 0.1) < 1e-4 || std::abs(std::sqrt(far_r2) - 0.2) < 1e-4) continue;
      const int expected = near_r2 < 0.01 ? 1 : far_r2 < 0.04 ? 0 : -1;
      ASSERT_EQ(prediction.surfel.at<int>(v, u), expected) << u << "," << v;
      const float depth = expected == 1 ? 1.0f : expected == 0 ? 1.2f : 0.0f;
      EXPECT_NEAR(prediction.depth.at<float>(v, u), depth, 1e-6);
      if (expected >= 0) {
        EXPECT_EQ(prediction.levels[0].normal.at<cv::Vec3f>(v, u), cv::Vec3f(0, 0, -1));
      }
    }
}

TEST(PredictView, IsIdenticalWhateverTheThreadCountAndReusesItsBuffers) {
  const Scene scene(BuiltinScene("office"), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const SceneDescription& d = scene.description();
  const Eigen::Isometry3d pose = LookAt(d.path.start, d.path.look_at, d.path.up);
  SurfelMap map;
  FuseFrame(FrameFromView(ViewRenderer(camera).Render(scene, pose), camera, {0.001, 0.01, 3}), pose, 0, {}, &map);
  const Eigen::Isometry3d moved = pose * Eigen::Translation3d(0.02, 0.01, 0.03);
  PredictionOptions options;
  options.num_threads = 1;
  ModelPrediction one, many;
  PredictView(map, moved, IntrinsicsOf(camera), 1, options, &one);
  EXPECT_GT(cv::countNonZero(one.depth), camera.width * camera.height * 0.9);
  for (const int threads : {2, 3, 7}) {
    options.num_threads = threads;
    PredictView(map, moved, IntrinsicsOf(camera), 1, options, &many);
    const uchar* depth_data = many.depth.data;
    EXPECT_EQ(cv::norm(one.depth, many.depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::countNonZero(one.surfel != many.surfel), 0);
    EXPECT_EQ(std::memcmp(one.radiance.data, many.radiance.data, one.radiance.total() * one.radiance.elemSize()), 0);
    EXPECT_EQ(cv::norm(one.levels[0].normal, many.levels[0].normal, cv::NORM_INF), 0.0);
    PredictView(map, moved, IntrinsicsOf(camera), 1, options, &many);
    EXPECT_EQ(many.depth.data, depth_data);  // the same buffer, refilled
  }
}

TEST(PredictView, AnEmptyMapPredictsAnEmptyView) {
  const CameraInfo camera = SmallCamera(40, 30);
  ModelPrediction prediction;
  PredictView(SurfelMap(), Eigen::Isometry3d::Identity(), IntrinsicsOf(camera), 0, {}, &prediction);
  EXPECT_EQ(prediction.surfels_in_view, 0);
  EXPECT_EQ(cv::countNonZero(prediction.depth), 0);
  EXPECT_EQ(cv::countNonZero(prediction.surfel >= 0), 0);
  EXPECT_EQ(cv::countNonZero(prediction.saturation), 0);
  EXPECT_EQ(cv::countNonZero(prediction.levels[0].intensity == prediction.levels[0].intensity), 0);  // all NaN
}

TEST(RenderIndexMap, ProjectsEverySurfelToItsSuperSampledCellNearestFirst) {
  const CameraInfo camera = SmallCamera(40, 30);
  const Intrinsics k = IntrinsicsOf(camera);
  SurfelMap map;
  map.Add(Disc({0.1f, 0.05f, 1.0f}, 0.01f, 0.1f, 0));     // 0
  map.Add(Disc({0.1f, 0.05f, 0.8f}, 0.01f, 0.1f, 0));     // 1: another ray
  map.Add(Disc({0.2f, 0.1f, 2.0f}, 0.01f, 0.1f, 0));      // 2: same ray as 0, behind it: loses the cell
  map.Add(Disc({0.0f, 0.0f, -1.0f}, 0.01f, 0.1f, 0));     // 3: behind the camera
  map.Add(Disc({-0.2f, 0.0f, 5.0f}, 0.01f, 0.1f, 0));     // 4: beyond max depth below
  map.Add(Disc({-0.2f, -0.1f, 1.5f}, 0.01f, 0.1f, 0));    // 5
  cv::Mat index;
  RenderIndexMap(map, Eigen::Isometry3d::Identity(), k, 4, 4.0f, &index);
  ASSERT_EQ(index.rows, 4 * camera.height);
  ASSERT_EQ(index.cols, 4 * camera.width);
  const Intrinsics fine = k.Scaled(4);
  auto cell = [&](int i) {
    const Eigen::Vector2f p = fine.Project(map.Get(i).position);
    return cv::Point(static_cast<int>(std::floor(p.x() + 0.5f)), static_cast<int>(std::floor(p.y() + 0.5f)));
  };
  EXPECT_EQ(index.at<int>(cell(0)), 0);
  EXPECT_EQ(index.at<int>(cell(1)), 1);
  EXPECT_EQ(cell(2), cell(0));
  EXPECT_EQ(index.at<int>(cell(5)), 5);
  EXPECT_EQ(cv::countNonZero(index >= 0), 3);  // 0, 1, 5; not 2 (hidden), 3 (behind), 4 (too far)
}

TEST(PredictionOptions, CheckNamesTheField) {
  PredictionOptions options;
  EXPECT_TRUE(options.Check());
  options.recent_frames = -1;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("recent_frames"), std::string::npos);
  options = {};
  options.max_depth_m = 0;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("max_depth_m"), std::string::npos);
  options = {};
  options.same_surface_depth_fraction = 0.7f;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("same_surface_depth_fraction"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
