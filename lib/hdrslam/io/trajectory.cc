// TUM trajectories: the ground-truth and estimate format every RGB-D evaluation tool understands.
#include "hdrslam/io/trajectory.h"

#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "hdrslam/io/text_table.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;

namespace {
constexpr const char* kLayout = "timestamp tx ty tz qx qy qz qw";
constexpr double kQuaternionNormTolerance = 1e-3;
}  // namespace

std::vector<StampedPose> ReadTumTrajectory(const fs::path& path) {
  TextTable table = ReadTextTable(path);
  DropTornLastRow(table, 8);
  std::vector<StampedPose> poses;
  poses.reserve(table.rows.size());
  for (const TextRow& row : table.rows) {
    if (row.fields.size() != 8)
      table.Fail(row, fmt::format("expected '{}', found {} field(s)", kLayout, row.fields.size()));
    StampedPose pose;
    pose.timestamp = table.Double(row, 0, "timestamp");
    const Eigen::Vector3d translation(table.Double(row, 1, "tx"), table.Double(row, 2, "ty"),
                                      table.Double(row, 3, "tz"));
    // Eigen's constructor takes (w, x, y, z); the file stores x y z w.
    Eigen::Quaterniond rotation(table.Double(row, 7, "qw"), table.Double(row, 4, "qx"), table.Double(row, 5, "qy"),
                                table.Double(row, 6, "qz"));
    const double norm = rotation.norm();
    if (std::abs(norm - 1.0) > kQuaternionNormTolerance)
      table.Fail(row, fmt::format("quaternion norm {} is not 1 (tolerance {})", norm, kQuaternionNormTolerance));
    rotation.normalize();
    if (!poses.empty() && !(pose.timestamp > poses.back().timestamp))
      table.Fail(row, fmt::format("timestamp {:.6f} is not greater than the previous one ({:.6f})", pose.timestamp,
                                  poses.back().timestamp));
    pose.world_from_camera = Eigen::Isometry3d::Identity();
    pose.world_from_camera.linear() = rotation.toRotationMatrix();
    pose.world_from_camera.translation() = translation;
    poses.push_back(pose);
  }
  return poses;
}

std::optional<Eigen::Isometry3d> TumPose(const double values[7]) {
  const Eigen::Vector3d translation(values[0], values[1], values[2]);
  const Eigen::Quaterniond rotation(values[6], values[3], values[4], values[5]);
  if (!translation.allFinite() || !rotation.coeffs().allFinite() ||
      std::abs(rotation.norm() - 1.0) > kQuaternionNormTolerance)
    return std::nullopt;
  return Eigen::Isometry3d(Eigen::Translation3d(translation) * rotation.normalized());
}

void WriteTumTrajectory(const fs::path& path, const std::vector<StampedPose>& poses) {
  std::string text = fmt::format("# {}\n# camera-to-world, camera axes x right, y down, z forward\n", kLayout);
  double previous = -INFINITY;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const StampedPose& pose = poses[i];
    const std::string stamp = fmt::format("{:.6f}", pose.timestamp);
    const double written = std::stod(stamp);
    if (!std::isfinite(pose.timestamp) || !(written > previous))
      ThrowFileError(path, fmt::format("refusing to write: pose {} has timestamp {} not increasing (at 1 us "
                                       "resolution) after the previous one",
                                       i, stamp));
    previous = written;
    const Eigen::Vector3d t = pose.world_from_camera.translation();
    const Eigen::Quaterniond q(pose.world_from_camera.rotation());
    if (!t.allFinite() || !q.coeffs().allFinite())
      ThrowFileError(path, fmt::format("refusing to write: pose {} is not finite", i));
    text += fmt::format("{} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}\n", stamp, t.x(), t.y(), t.z(), q.x(),
                        q.y(), q.z(), q.w());
  }
  WriteTextFileAtomic(path, text);
}

std::optional<StampedPose> NearestPose(const std::vector<StampedPose>& poses, double timestamp,
                                       double max_difference_s) {
  // Poses are sorted by timestamp (the reader enforces it); look at the two neighbours of `timestamp`.
  const auto after = std::lower_bound(poses.begin(), poses.end(), timestamp,
                                      [](const StampedPose& p, double t) { return p.timestamp < t; });
  const StampedPose* best = nullptr;
  double best_difference = INFINITY;
  if (after != poses.end()) {
    best = &*after;
    best_difference = after->timestamp - timestamp;
  }
  if (after != poses.begin()) {
    const auto before = std::prev(after);
    if (timestamp - before->timestamp <= best_difference) {
      best = &*before;
      best_difference = timestamp - before->timestamp;
    }
  }
  if (best == nullptr || best_difference > max_difference_s) return std::nullopt;
  return *best;
}

}  // namespace hdrslam
