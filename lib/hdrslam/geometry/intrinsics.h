// Pinhole intrinsics of an undistorted image and of its pyramid levels: the SLAM kernels run on undistorted
// images (preprocessing removes lens distortion once), in single precision.
#pragma once

#include <Eigen/Core>

namespace hdrslam {

struct Intrinsics {
  int width = 0, height = 0;  // pixels
  float fx = 0, fy = 0, cx = 0, cy = 0;  // pixels; (0, 0) is the centre of the top-left pixel

  // Half resolution (2x2 pixel blocks): pixel centres move, so cx' = (cx + 0.5) / 2 - 0.5.
  Intrinsics Downsampled() const {
    return {width / 2, height / 2, fx / 2, fy / 2, (cx + 0.5f) / 2 - 0.5f, (cy + 0.5f) / 2 - 0.5f};
  }
  // `factor` times the resolution (the super-sampled index map of fusion).
  Intrinsics Scaled(int factor) const {
    const float f = static_cast<float>(factor);
    return {width * factor, height * factor, fx * f, fy * f, (cx + 0.5f) * f - 0.5f, (cy + 0.5f) * f - 0.5f};
  }
  Eigen::Vector2f Project(const Eigen::Vector3f& p) const { return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy}; }
  Eigen::Vector3f Backproject(float u, float v, float z) const {
    return {(u - cx) / fx * z, (v - cy) / fy * z, z};
  }
  bool Contains(float u, float v) const { return u > -0.5f && v > -0.5f && u < width - 0.5f && v < height - 0.5f; }
};

}  // namespace hdrslam
