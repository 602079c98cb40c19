// Rigid transforms used across modules: the se(3) exponential and the projection back onto SE(3) that tracking
// needs, and the two ways poses are written by hand (a camera looking at a point, a scene file's Euler angles).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hdrslam {

// se(3) exponential: xi = (upsilon, omega), translation first.
Eigen::Isometry3d Exp(const Eigen::Matrix<double, 6, 1>& xi);

// The rigid transform nearest to `pose` (its linear part projected onto SO(3) by the polar decomposition).
Eigen::Isometry3d Rigid(const Eigen::Isometry3d& pose);

// The camera (x right, y down, z forward) at `position` looking at `target` with world `up`.
Eigen::Isometry3d LookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

// The pose of a scene file: rotation_deg = XYZ Euler angles in degrees, applied about the fixed x, then y,
// then z axes (R = Rz * Ry * Rx), then the translation.
Eigen::Isometry3d PoseFromEulerDeg(const Eigen::Vector3d& position, const Eigen::Vector3d& rotation_deg);

}  // namespace hdrslam
