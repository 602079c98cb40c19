// The ray-cast renderer against analytic geometry (planes, spheres, lens distortion), against the scene's
// ground truth lookup, the office's radiance span, and determinism across thread counts.
#include "hdrslam/sim/render.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

SceneDescription OneShape(const Shape& shape) {
  SceneDescription scene;
  scene.shapes.push_back(shape);
  scene.ambient = {0.1, 0.1, 0.1};
  return scene;
}

Shape Wall(double distance) {
  Shape wall;
  wall.name = "wall";
  wall.kind = ShapeKind::kPlane;
  wall.size = {20.0, 20.0, 0.0};
  wall.world_from_object.translation() = Eigen::Vector3d(0.3, -0.2, distance);
  return wall;
}

TEST(Render, FrontoParallelPlaneHasItsDistanceAsDepthWithAndWithoutDistortion) {
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.2;
  const Scene scene(OneShape(Wall(2.5)), scene_options);
  for (const char* preset : {"fr3", "fr1"}) {  // fr1 has strong radial distortion
    SCOPED_TRACE(preset);
    const CameraInfo camera = TumCameraPreset(preset);
    const ViewRenderer renderer(camera);
    const RenderedView view = renderer.Render(scene, Eigen::Isometry3d::Identity());
    double worst = 0.0;
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u) {
        ASSERT_EQ(view.surface_id.at<int>(v, u), 0);
        worst = std::max(worst, std::abs(view.depth_m.at<float>(v, u) - 2.5));
        const cv::Vec3f n = view.normal.at<cv::Vec3f>(v, u);
        ASSERT_NEAR(n[2], -1.0f, 1e-6f);
      }
    EXPECT_LT(worst, 2e-6);  // float output
    // The pixel sees the point the camera model projects there: Backproject(u, v, depth) lies on the plane.
    const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
    const Eigen::Vector2d corner = pinhole.Project(pinhole.Backproject(5, 7, 2.5));
    EXPECT_NEAR(corner.x(), 5.0, 1e-6);
    EXPECT_NEAR(corner.y(), 7.0, 1e-6);
  }
}

TEST(Render, SphereSilhouetteAndDepthFollowTheFormula) {
  Shape ball;
  ball.name = "ball";
  ball.kind = ShapeKind::kSphere;
  ball.radius = 0.4;
  const Eigen::Vector3d centre(0.2, 0.1, 3.0);
  ball.world_from_object.translation() = centre;
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.05;
  const Scene scene(OneShape(ball), scene_options);
  CameraInfo camera;
  camera.width = 320, camera.height = 240, camera.fx = camera.fy = 300, camera.cx = 160, camera.cy = 120;
  const ViewRenderer renderer(camera);
  const RenderedView view = renderer.Render(scene, Eigen::Isometry3d::Identity());
  int inside = 0;
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d d = Eigen::Vector3d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1).normalized();
      const double along = d.dot(centre);
      const double miss2 = centre.squaredNorm() - along * along;  // squared distance of the ray to the centre
      if (std::abs(std::sqrt(miss2) - ball.radius) < 1e-4) continue;  // on the silhouette itself
      const bool hit = miss2 < ball.radius * ball.radius;
      ASSERT_EQ(view.surface_id.at<int>(v, u), hit ? 0 : -1) << u << " " << v;
      if (!hit) {
        EXPECT_EQ(view.depth_m.at<float>(v, u), 0.0f);
        continue;
      }
      ++inside;
      const double t = along - std::sqrt(ball.radius * ball.radius - miss2);
      EXPECT_NEAR(view.depth_m.at<float>(v, u), t * d.z(), 2e-6);
      const Eigen::Vector3d n = (t * d - centre).normalized();
      const cv::Vec3f rendered = view.normal.at<cv::Vec3f>(v, u);
      EXPECT_NEAR(rendered[0], n.x(), 1e-5);
      EXPECT_NEAR(rendered[2], n.z(), 1e-5);
    }
  const double expected_area = 3.14159265 * std::pow(300 * 0.4 / 3.0, 2);  // roughly (the sphere is off-axis)
  EXPECT_NEAR(inside, expected_area, 0.05 * expected_area);
}

Eigen::Isometry3d HintPose(const SceneDescription& scene) {
  return LookAt(scene.path.start, scene.path.look_at, scene.path.up);
}

TEST(Render, PixelRadianceIsTheGroundTruthOfTheBackProjectedPoint) {
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.03;
  const Scene scene(BuiltinScene("office"), scene_options);
  const CameraInfo camera = TumCameraPreset("fr1");
  const ViewRenderer renderer(camera);
  const Eigen::Isometry3d world_from_camera = HintPose(scene.description());
  const RenderedView view = renderer.Render(scene, world_from_camera);
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  std::vector<Eigen::Vector3d> points;
  std::vector<cv::Point> pixels;
  for (int v = 1; v < camera.height; v += 4)
    for (int u = 2; u < camera.width; u += 4) {
      const float depth = view.depth_m.at<float>(v, u);
      if (depth <= 0.0f) continue;
      points.push_back(world_from_camera * pinhole.Backproject(u, v, depth));
      pixels.emplace_back(u, v);
    }
  const std::vector<Eigen::Vector3d> truth = scene.RadianceAt(points, 1e-3);
  int same = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const cv::Vec3f l = view.radiance.at<cv::Vec3f>(pixels[i]);
    const bool ok = (Eigen::Vector3d(l[0], l[1], l[2]) - truth[i]).norm() <= 1e-4 * truth[i].norm() + 1e-9;
    same += ok;
  }
  // The back-projected point carries float depth (~1e-7 m), so a pixel on an edge between two surfaces or on
  // a texture boundary may find the neighbour; anything else must agree.
  EXPECT_GT(points.size(), 18000u);
  EXPECT_GE(same, 0.998 * points.size());
}

TEST(Render, OfficeRadianceSpansMoreThanTenThousandToOne) {
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.02;
  const Scene scene(BuiltinScene("office"), scene_options);
  const ViewRenderer renderer(CameraInfo{});
  const RenderedView view = renderer.Render(scene, HintPose(scene.description()));
  std::vector<float> green;
  std::vector<int> seen(scene.num_surfaces(), 0);
  for (int v = 0; v < view.radiance.rows; ++v)
    for (int u = 0; u < view.radiance.cols; ++u) {
      const int id = view.surface_id.at<int>(v, u);
      if (id < 0) continue;
      green.push_back(view.radiance.at<cv::Vec3f>(v, u)[1]);
      ++seen[id];
    }
  std::sort(green.begin(), green.end());
  const double low = green[green.size() / 1000], high = green[green.size() * 999 / 1000];
  EXPECT_GE(high / low, 1e4) << low << " " << high;
  // The hint's view holds the desk, the window and the lamp.
  auto pixels_of = [&](const std::string& name) {
    for (int id = 0; id < scene.num_surfaces(); ++id)
      if (scene.surface_name(id) == name) return seen[id];
    return -1;
  };
  EXPECT_GT(pixels_of("window"), 2000);
  EXPECT_GT(pixels_of("lamp_bulb"), 10);
  EXPECT_GT(pixels_of("desk_top"), 2000);
  EXPECT_GT(pixels_of("paper_0"), 200);
  EXPECT_GT(pixels_of("keyboard"), 200);
}

TEST(Render, DeterministicWhateverTheThreadCountAndReusesBuffers) {
  SceneOptions one_thread, three_threads;
  one_thread.cache_texel_m = three_threads.cache_texel_m = 0.04;
  one_thread.num_threads = 1;
  three_threads.num_threads = 3;
  const SceneDescription description = BuiltinScene("cavity");
  const Scene a(description, one_thread), b(description, three_threads);
  RenderOptions serial, parallel;
  serial.num_threads = 1;
  parallel.num_threads = 3;
  CameraInfo camera;
  camera.width = 160, camera.height = 120, camera.fx = camera.fy = 130, camera.cx = 79.5, camera.cy = 59.5;
  const Eigen::Isometry3d pose = HintPose(description);
  const RenderedView first = ViewRenderer(camera, serial).Render(a, pose);
  RenderedView second = ViewRenderer(camera, parallel).Render(b, pose);
  for (const auto& [x, y] : {std::pair(first.depth_m, second.depth_m), std::pair(first.normal, second.normal),
                             std::pair(first.radiance, second.radiance), std::pair(first.surface_id, second.surface_id)})
    EXPECT_EQ(cv::norm(x, y, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::countNonZero(first.surface_id >= 0), 0.99 * camera.width * camera.height);
  const void* data = second.radiance.data;
  ViewRenderer(camera, parallel).Render(b, pose, &second);
  EXPECT_EQ(second.radiance.data, data);
  EXPECT_EQ(cv::norm(first.radiance, second.radiance, cv::NORM_INF), 0.0);
  RenderOptions bad;
  bad.max_distance_m = -1;
  EXPECT_THAT(testing::ErrorOf([&] { ViewRenderer(camera, bad); }), ::testing::HasSubstr("max_distance_m"));
}

}  // namespace
}  // namespace hdrslam
