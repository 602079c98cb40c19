// Ray-cast rendering of a Scene from a pinhole camera (with lens distortion): per pixel depth, normal,
// radiance and surface id. One ray per pixel through the pixel centre of the raw (distorted) image, so the
// rendered radiance at pixel u is exactly Scene::Radiance of the surface point that pixel sees.
#pragma once

#include <opencv2/core.hpp>
#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"
#include "hdrslam/sim/scene.h"

namespace hdrslam {

struct RenderedView {
  cv::Mat depth_m;     // CV_32F: z along the optical axis, metres; 0 = no surface
  cv::Mat normal;      // CV_32FC3: unit surface normal in the camera frame (facing the camera); 0 = no surface
  cv::Mat radiance;    // CV_32FC3: RGB radiance, map scale (scene.h); 0 = no surface
  cv::Mat surface_id;  // CV_32S: Scene surface id, -1 = no surface
};

struct RenderOptions {
  int num_threads = 0;  // 0 = all hardware threads; rows are split among them
  double max_distance_m = 100.0;
  bool Check() const;
};

// Precomputes the unit ray direction of every pixel (camera frame) once; Render() is then one Intersect and
// one Radiance per pixel.
class ViewRenderer {
 public:
  explicit ViewRenderer(const CameraInfo& camera, const RenderOptions& options = {});
  const CameraInfo& camera() const { return camera_; }

  // Renders into `view`, reusing its buffers when they have the right size (no per-frame allocation).
  void Render(const Scene& scene, const Eigen::Isometry3d& world_from_camera, RenderedView* view) const;
  RenderedView Render(const Scene& scene, const Eigen::Isometry3d& world_from_camera) const;

 private:
  CameraInfo camera_;
  RenderOptions options_;
  cv::Mat ray_dirs_;  // CV_32FC3 unit directions, camera frame
  cv::Mat ray_z_;     // CV_32F: z component of each direction (depth = distance * z)
};

}  // namespace hdrslam
