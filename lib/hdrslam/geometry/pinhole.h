// Pinhole camera with OpenCV's 5-parameter lens distortion (k1 k2 p1 p2 k3): projection of camera-frame
// points to raw (distorted) pixels and back-projection of raw pixels with depth. Vignetting and the CRF are
// properties of raw sensor pixels, so radiometric code projects into raw images instead of undistorting them.
#pragma once

#include <array>
#include <optional>

#include <Eigen/Core>

namespace hdrslam {

class PinholeCamera {
 public:
  PinholeCamera(double fx, double fy, double cx, double cy,
                std::optional<std::array<double, 5>> distortion = std::nullopt);

  // Raw pixel (u, v) of a camera-frame point with z > 0 (x right, y down, z forward).
  Eigen::Vector2d Project(const Eigen::Vector3d& point_camera) const;
  // Camera-frame point at depth z (metres along the optical axis) seen at raw pixel (u, v).
  Eigen::Vector3d Backproject(double u, double v, double z) const;

  // Distortion of normalised image coordinates (x/z, y/z), and its inverse (fixed-point iteration).
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalised) const;
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted) const;
  bool has_distortion() const { return distortion_.has_value(); }

 private:
  double fx_, fy_, cx_, cy_;
  std::optional<std::array<double, 5>> distortion_;
};

}  // namespace hdrslam
