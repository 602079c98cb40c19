// Rigid transforms (geometry/rigid.h): the se(3) exponential, the nearest rotation, LookAt and scene-file poses.
#include "hdrslam/geometry/rigid.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

// se(3) exponential: xi = (upsilon, omega), translation first.
Eigen::Isometry3d Exp(const Eigen::Matrix<double, 6, 1>& xi) {
  const Eigen::Vector3d upsilon = xi.head<3>(), omega = xi.tail<3>();
  const double theta = omega.norm();
  Eigen::Matrix3d omega_hat;
  omega_hat << 0, -omega.z(), omega.y(), omega.z(), 0, -omega.x(), -omega.y(), omega.x(), 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d v = Eigen::Matrix3d::Identity();
  if (theta < 1e-8) {
    rotation += omega_hat;
    v += 0.5 * omega_hat;
  } else {
    rotation = Eigen::AngleAxisd(theta, omega / theta).toRotationMatrix();
    const double theta2 = theta * theta;
    v += (1.0 - std::cos(theta)) / theta2 * omega_hat + (theta - std::sin(theta)) / (theta2 * theta) * omega_hat * omega_hat;
  }
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = rotation;
  out.translation() = v * upsilon;
  return out;
}

// The rigid transform nearest to `pose` (its linear part projected onto SO(3) by the polar decomposition).
// TrackFrame composes its start, prediction_from_frame = P^-1 G, with Isometry3d's inverse (the transpose), and
// its result is P (P^-1 G): where the caller feeds the last result back as both P and G (the pipeline does, every
// frame), a non-rigid part S of that pose returns as P^T P ~ I + 2S and the result carries ~3S. Left alone,
// rounding error tripled frame after frame and scaled the pose by ~1e-4 (mm at 3 m) after ~30 frames, then
// tracking diverged within 3 frames.
Eigen::Isometry3d Rigid(const Eigen::Isometry3d& pose) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(pose.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  if ((u * svd.matrixV().transpose()).determinant() < 0.0) u.col(2) = -u.col(2);
  Eigen::Isometry3d rigid = Eigen::Isometry3d::Identity();
  rigid.linear() = u * svd.matrixV().transpose();
  rigid.translation() = pose.translation();
  return rigid;
}

Eigen::Isometry3d LookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  HDRSLAM_CHECK(position.allFinite() && target.allFinite() && up.allFinite(),
                "LookAt: position, target and up must be finite");
  const Eigen::Vector3d forward_raw = target - position;
  HDRSLAM_CHECK(forward_raw.norm() > 1e-12, "LookAt: target must differ from position");
  const Eigen::Vector3d z = forward_raw.normalized();
  Eigen::Vector3d x = z.cross(up);
  if (x.norm() < 1e-9 * std::max(1.0, up.norm())) {
    // Up parallel to the view (or zero): use the world axis least aligned with the view as up instead.
    Eigen::Index axis = 0;
    z.cwiseAbs().minCoeff(&axis);
    x = z.cross(Eigen::Vector3d::Unit(axis));
  }
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // down, since x = forward x up
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  world_from_camera.linear().col(0) = x;
  world_from_camera.linear().col(1) = y;
  world_from_camera.linear().col(2) = z;
  world_from_camera.translation() = position;
  return world_from_camera;
}

Eigen::Isometry3d PoseFromEulerDeg(const Eigen::Vector3d& position, const Eigen::Vector3d& rotation_deg) {
  const Eigen::Vector3d r = rotation_deg * (kPi / 180.0);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = (Eigen::AngleAxisd(r.z(), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(r.y(), Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(r.x(), Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  pose.translation() = position;
  return pose;
}

}  // namespace hdrslam
