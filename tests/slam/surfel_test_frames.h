// Frames for the surfel map tests, made by hand from a rendered view (independent of the Preprocessor): noisy
// depth backprojected to vertices, normals from the vertex map, the renderer's radiance (the ground truth, since
// scene radiance is view independent) with optional relative noise, every colour valid with confidence 1.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

#include <opencv2/core.hpp>

#include "hdrslam/io/camera.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/slam/frame.h"

namespace hdrslam::testing {

// TUM-like intrinsics scaled to a small image.
inline CameraInfo SmallCamera(int width, int height) {
  CameraInfo camera;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = 525.0 * width / 640.0;
  camera.cx = 0.5 * (width - 1);
  camera.cy = 0.5 * (height - 1);
  return camera;
}

inline Intrinsics IntrinsicsOf(const CameraInfo& camera) {
  return {camera.width, camera.height, static_cast<float>(camera.fx), static_cast<float>(camera.fy),
          static_cast<float>(camera.cx), static_cast<float>(camera.cy)};
}

struct FrameNoise {
  double depth_m = 0.0;            // standard deviation of additive depth noise
  double radiance_relative = 0.0;  // standard deviation of multiplicative radiance noise
  std::uint64_t seed = 1;
};

// Normals by central differences over +-2 pixels of the vertex map (facing the camera), 0 near borders,
// holes and depth jumps.
inline cv::Mat NormalsOfVertices(const cv::Mat& vertex) {
  cv::Mat normal(vertex.size(), CV_32FC3, cv::Scalar::all(0));
  const int r = 2;
  for (int v = r; v < vertex.rows - r; ++v)
    for (int u = r; u < vertex.cols - r; ++u) {
      const cv::Vec3f c = vertex.at<cv::Vec3f>(v, u);
      const cv::Vec3f left = vertex.at<cv::Vec3f>(v, u - r), right = vertex.at<cv::Vec3f>(v, u + r);
      const cv::Vec3f up = vertex.at<cv::Vec3f>(v - r, u), down = vertex.at<cv::Vec3f>(v + r, u);
      bool ok = c[2] > 0;
      for (const cv::Vec3f& p : {left, right, up, down}) ok = ok && p[2] > 0 && std::abs(p[2] - c[2]) < 0.05f * c[2];
      if (!ok) continue;
      cv::Vec3f n = (right - left).cross(down - up);
      const float norm = static_cast<float>(cv::norm(n));
      if (!(norm > 0)) continue;
      n /= norm;
      if (n.dot(c) > 0) n = -n;
      normal.at<cv::Vec3f>(v, u) = n;
    }
  return normal;
}

inline Frame FrameFromView(const RenderedView& view, const CameraInfo& camera, const FrameNoise& noise = {},
                           double exposure_ms = 10.0, int index = 0) {
  std::mt19937_64 rng(noise.seed);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  Frame frame;
  frame.index = index;
  frame.exposure_ms = exposure_ms;
  FrameLevel& level = frame.levels[0];
  level.intrinsics = IntrinsicsOf(camera);
  const int w = camera.width, h = camera.height;
  level.depth = cv::Mat(h, w, CV_32F, cv::Scalar(0));
  level.vertex = cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0));
  frame.radiance = cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0));
  frame.state = cv::Mat(h, w, CV_8U, cv::Scalar(0));  // ColourState::kValid
  frame.colour_weight = cv::Mat(h, w, CV_32F, cv::Scalar(1));
  frame.rgb = cv::Mat(h, w, CV_8UC3, cv::Scalar::all(128));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float truth = view.depth_m.at<float>(v, u);
      if (!(truth > 0)) continue;
      const float depth = truth + static_cast<float>(noise.depth_m) * gauss(rng);
      level.depth.at<float>(v, u) = depth;
      level.vertex.at<cv::Vec3f>(v, u) = cv::Vec3f(static_cast<float>((u - camera.cx) / camera.fx * depth),
                                                   static_cast<float>((v - camera.cy) / camera.fy * depth), depth);
      const float scale = 1.0f + static_cast<float>(noise.radiance_relative) * gauss(rng);
      frame.radiance.at<cv::Vec3f>(v, u) = view.radiance.at<cv::Vec3f>(v, u) * scale;
    }
  level.normal = NormalsOfVertices(level.vertex);
  return frame;
}

}  // namespace hdrslam::testing

namespace hdrslam::testing {

// A textured plane (4 m x 3 m, so it fills a small camera's view) at `distance_m` on the camera's optical axis,
// turned by `tilt_deg` about the camera's y axis; lit by uniform ambient light only, so its radiance is the
// albedo x texture x ambient / pi and needs no bake of shadows. The camera is the identity pose.
inline SceneDescription PlaneScene(double distance_m, double tilt_deg) {
  Shape plane;
  plane.name = "plane";
  plane.kind = ShapeKind::kPlane;
  plane.size = {4.0, 3.0, 0.0};
  plane.world_from_object = Eigen::Translation3d(0.0, 0.0, distance_m) *
                            Eigen::AngleAxisd(tilt_deg * 3.14159265358979 / 180.0, Eigen::Vector3d::UnitY());
  plane.material.albedo = {0.6, 0.5, 0.4};
  plane.material.texture.kind = TextureKind::kNoise;
  plane.material.texture.scale_m = 0.2;
  plane.material.texture.contrast = 0.5;
  SceneDescription scene;
  scene.name = "plane";
  scene.shapes.push_back(plane);
  scene.ambient = {2.0, 2.0, 2.0};
  return scene;
}

inline SceneOptions CoarseSceneOptions() {
  SceneOptions options;
  options.cache_texel_m = 0.05;
  return options;
}

}  // namespace hdrslam::testing
