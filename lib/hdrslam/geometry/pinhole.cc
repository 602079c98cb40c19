#include "hdrslam/geometry/pinhole.h"

#include "hdrslam/util/error.h"

namespace hdrslam {

PinholeCamera::PinholeCamera(double fx, double fy, double cx, double cy,
                             std::optional<std::array<double, 5>> distortion)
    : fx_(fx), fy_(fy), cx_(cx), cy_(cy), distortion_(distortion) {
  HDRSLAM_CHECK(fx > 0 && fy > 0, "pinhole camera: focal lengths must be > 0 (got {}, {})", fx, fy);
  if (distortion_ && *distortion_ == std::array<double, 5>{}) distortion_.reset();
}

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& n) const {
  if (!distortion_) return n;
  const auto& [k1, k2, p1, p2, k3] = *distortion_;
  const double x = n.x(), y = n.y(), r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

Eigen::Vector2d PinholeCamera::Undistort(const Eigen::Vector2d& d) const {
  if (!distortion_) return d;
  // Fixed point n = d - (Distort(n) - n); converges for the moderate distortion of RGB-D cameras.
  Eigen::Vector2d n = d;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d step = d - Distort(n);
    n += step;
    if (step.squaredNorm() < 1e-24) break;
  }
  return n;
}

Eigen::Vector2d PinholeCamera::Project(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d d = Distort({p.x() / p.z(), p.y() / p.z()});
  return {fx_ * d.x() + cx_, fy_ * d.y() + cy_};
}

Eigen::Vector3d PinholeCamera::Backproject(double u, double v, double z) const {
  const Eigen::Vector2d n = Undistort({(u - cx_) / fx_, (v - cy_) / fy_});
  return {n.x() * z, n.y() * z, z};
}

}  // namespace hdrslam
