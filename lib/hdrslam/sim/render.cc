// The ray-cast renderer: per-pixel rays precomputed once per camera, rows rendered in parallel.
#include "hdrslam/sim/render.h"

#include <algorithm>
#include <cmath>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {

bool RenderOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(RenderOptions, num_threads, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(RenderOptions, max_distance_m, 0);
  return true;
}

ViewRenderer::ViewRenderer(const CameraInfo& camera, const RenderOptions& options)
    : camera_(camera), options_(options) {
  camera.Check();
  options.Check();
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  ray_dirs_.create(camera.height, camera.width, CV_32FC3);
  ray_z_.create(camera.height, camera.width, CV_32F);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      // The pixel centre of the raw image is (u, v) (OpenCV convention), undistorted to a normalised ray.
      const Eigen::Vector3d dir = pinhole.Backproject(u, v, 1.0).normalized();
      ray_dirs_.at<cv::Vec3f>(v, u) = cv::Vec3f(dir.x(), dir.y(), dir.z());
      ray_z_.at<float>(v, u) = static_cast<float>(dir.z());
    }
}

void ViewRenderer::Render(const Scene& scene, const Eigen::Isometry3d& world_from_camera, RenderedView* view) const {
  const int width = camera_.width, height = camera_.height;
  view->depth_m.create(height, width, CV_32F);
  view->normal.create(height, width, CV_32FC3);
  view->radiance.create(height, width, CV_32FC3);
  view->surface_id.create(height, width, CV_32S);
  const Eigen::Matrix3d rotation = world_from_camera.linear();
  const Eigen::Matrix3d camera_from_world_rotation = rotation.transpose();
  const Eigen::Vector3d origin = world_from_camera.translation();
  // Rows are dealt out round-robin (row r to worker r mod n): the top and the bottom of an image differ in
  // cost, contiguous blocks would leave one worker idle. Each pixel's value is independent of the split.
  const int workers = std::min(ResolveThreadCount(options_.num_threads), height);
  ParallelFor(
      0, workers,
      [&](std::size_t worker) {
       for (int v = static_cast<int>(worker); v < height; v += workers) {
        const cv::Vec3f* dirs = ray_dirs_.ptr<cv::Vec3f>(v);
        const float* z = ray_z_.ptr<float>(v);
        float* depth = view->depth_m.ptr<float>(v);
        cv::Vec3f* normal = view->normal.ptr<cv::Vec3f>(v);
        cv::Vec3f* radiance = view->radiance.ptr<cv::Vec3f>(v);
        int* id = view->surface_id.ptr<int>(v);
        RayHit hit;
        int previous = -1;  // the primitive the pixel to the left hit: the hint for this one (per row, so the
                            // result does not depend on how rows are split among threads)
        for (int u = 0; u < width; ++u) {
          const Eigen::Vector3d dir_world = rotation * Eigen::Vector3d(dirs[u][0], dirs[u][1], dirs[u][2]);
          const bool found = scene.Intersect(origin, dir_world.normalized(), options_.max_distance_m, &hit, previous);
          previous = hit.primitive;
          if (!found) {
            depth[u] = 0.0f;
            normal[u] = cv::Vec3f(0, 0, 0);
            radiance[u] = cv::Vec3f(0, 0, 0);
            id[u] = -1;
            continue;
          }
          depth[u] = static_cast<float>(hit.distance * z[u]);
          const Eigen::Vector3d n = camera_from_world_rotation * hit.normal;
          normal[u] = cv::Vec3f(n.x(), n.y(), n.z());
          const Eigen::Vector3d l = scene.Radiance(hit);
          radiance[u] = cv::Vec3f(l.x(), l.y(), l.z());
          id[u] = hit.surface_id;
        }
       }
      },
      workers);
}

RenderedView ViewRenderer::Render(const Scene& scene, const Eigen::Isometry3d& world_from_camera) const {
  RenderedView view;
  Render(scene, world_from_camera, &view);
  return view;
}

}  // namespace hdrslam
