// TUM trajectory files: `timestamp tx ty tz qx qy qz qw` lines, camera-to-world (x right, y down, z forward).
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include <Eigen/Geometry>

namespace hdrslam {

struct StampedPose {
  double timestamp = 0.0;  // seconds
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
};

// Throws hdrslam::Error naming file and line for malformed lines, NaN, non-unit quaternions (|q| off by > 1e-3),
// and timestamps that are not strictly increasing. Quaternions are normalised.
std::vector<StampedPose> ReadTumTrajectory(const std::filesystem::path& path);
// One TUM pose from its seven numbers `tx ty tz qx qy qz qw` (camera-to-world); none unless all are finite and
// the quaternion is a unit one within the reader's tolerance (1e-3). The quaternion is normalised.
std::optional<Eigen::Isometry3d> TumPose(const double values[7]);

void WriteTumTrajectory(const std::filesystem::path& path, const std::vector<StampedPose>& poses);

// The pose whose timestamp is nearest to `timestamp`, if within `max_difference_s`.
std::optional<StampedPose> NearestPose(const std::vector<StampedPose>& poses, double timestamp,
                                       double max_difference_s);

}  // namespace hdrslam
