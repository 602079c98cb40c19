// Trajectory accuracy by the TUM RGB-D benchmark's definitions (Sturm et al. 2012): absolute trajectory error
// after a rigid (Horn) alignment, and relative pose error over a delta in frames or seconds. The quality bar is
// ATE RMSE <= 1 cm (docs/reconstruct.md).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "hdrslam/io/trajectory.h"

namespace hdrslam {

struct TrajectoryMetricsOptions {
  double max_time_difference_s = 0.02;  // association window (TUM's associate.py default)
  double time_offset_s = 0.0;           // added to the estimate's timestamps before associating
  int rpe_delta_frames = 1;             // RPE between associated poses i and i + delta
  // > 0: RPE over a time interval instead (TUM's --delta_unit s): pose i against the associated pose whose
  // timestamp is nearest to t_i + rpe_delta_s; pairs whose interval is off by more than max_time_difference_s
  // (gaps, the sequence's end) are skipped. Seconds; 0 = use rpe_delta_frames.
  double rpe_delta_s = 0.0;
  bool Check() const;                   // throws hdrslam::Error naming the field
};

struct ErrorStatistics {
  std::size_t count = 0;
  double rmse = 0.0, mean = 0.0, median = 0.0, max = 0.0;
  static ErrorStatistics Of(std::vector<double> errors);  // all zero for no errors
  nlohmann::json ToJson() const;  // {count, rmse, mean, median, max}
};

struct TrajectoryMetrics {
  std::size_t num_estimated = 0, num_truth = 0;
  std::size_t num_associated = 0;  // pose pairs matched by timestamp
  // p_truth ~ truth_from_estimate * p_estimate: the rigid transform (no scale) minimising the ATE.
  Eigen::Isometry3d truth_from_estimate = Eigen::Isometry3d::Identity();
  ErrorStatistics ate_m;        // |p_truth - truth_from_estimate * p_estimate| per associated pose, metres
  ErrorStatistics rpe_m;        // translational relative pose error, metres per delta (frames or seconds)
  ErrorStatistics rpe_deg;      // rotational relative pose error, degrees per delta
  std::vector<double> ate_errors_m;  // per associated pose, in estimate order
  std::vector<double> rpe_errors_m, rpe_errors_deg;  // per RPE pair, in estimate order
  std::vector<std::pair<std::size_t, std::size_t>> matches;  // (estimate, truth) indices, by estimate time
  bool ok() const { return num_associated >= 3; }  // fewer pairs cannot fix a rigid alignment
  std::string BriefReport() const;
  nlohmann::json ToJson() const;  // counts, truth_from_estimate (4x4, row major), ate_m, rpe_m, rpe_deg
};

// Associates estimate and truth by timestamp: every pair within the window, closest first, each pose used at
// most once (as TUM's associate.py); the result is sorted by estimate time. Returns index pairs.
std::vector<std::pair<std::size_t, std::size_t>> AssociateByTimestamp(const std::vector<StampedPose>& estimate,
                                                                      const std::vector<StampedPose>& truth,
                                                                      double max_time_difference_s,
                                                                      double time_offset_s = 0.0);

// The rigid transform (rotation + translation, no scale) minimising sum |dst_i - T src_i|^2: Horn's closed
// form via the SVD of the cross-covariance (Umeyama 1991, with the reflection fix). Needs >= 3 points.
Eigen::Isometry3d AlignRigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst);

// ATE and RPE of `estimate` against `truth` (both camera-to-world). Fewer than 3 associated poses is not an
// error: ok() is false and the statistics are those of what was associated.
TrajectoryMetrics EvaluateTrajectory(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& truth,
                                     const TrajectoryMetricsOptions& options = {});

}  // namespace hdrslam
