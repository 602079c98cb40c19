// ATE / RPE: timestamp association, closed-form rigid alignment, error statistics.
#include "hdrslam/eval/trajectory_metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/SVD>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {

bool TrajectoryMetricsOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GE(TrajectoryMetricsOptions, max_time_difference_s, 0);
  HDRSLAM_CHECK_OPTION_FINITE(TrajectoryMetricsOptions, time_offset_s);
  HDRSLAM_CHECK_OPTION_FINITE_GE(TrajectoryMetricsOptions, rpe_delta_s, 0);
  HDRSLAM_CHECK_OPTION_GE(TrajectoryMetricsOptions, rpe_delta_frames, 1);
  return true;
}

ErrorStatistics ErrorStatistics::Of(std::vector<double> errors) {
  ErrorStatistics s;
  s.count = errors.size();
  if (errors.empty()) return s;
  double sum = 0.0, sum2 = 0.0;
  for (double e : errors) {
    sum += e;
    sum2 += e * e;
    s.max = std::max(s.max, e);
  }
  s.mean = sum / errors.size();
  s.rmse = std::sqrt(sum2 / errors.size());
  s.median = Median(std::move(errors));
  return s;
}

nlohmann::json ErrorStatistics::ToJson() const {
  return {{"count", count}, {"rmse", rmse}, {"mean", mean}, {"median", median}, {"max", max}};
}

nlohmann::json TrajectoryMetrics::ToJson() const {
  nlohmann::json transform = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) transform.push_back(truth_from_estimate.matrix()(r, c));
  return {{"estimated", num_estimated}, {"truth", num_truth},     {"associated", num_associated},
          {"ok", ok()},                 {"truth_from_estimate", transform}, {"ate_m", ate_m.ToJson()},
          {"rpe_m", rpe_m.ToJson()},    {"rpe_deg", rpe_deg.ToJson()}};
}

std::string TrajectoryMetrics::BriefReport() const {
  return fmt::format(
      "{} of {} estimated poses associated with {} true: ATE RMSE {:.2f} mm (mean {:.2f}, median {:.2f}, max {:.2f}); "
      "RPE RMSE {:.2f} mm, {:.3f} deg",
      num_associated, num_estimated, num_truth, 1e3 * ate_m.rmse, 1e3 * ate_m.mean, 1e3 * ate_m.median,
      1e3 * ate_m.max, 1e3 * rpe_m.rmse, rpe_deg.rmse);
}

std::vector<std::pair<std::size_t, std::size_t>> AssociateByTimestamp(const std::vector<StampedPose>& estimate,
                                                                      const std::vector<StampedPose>& truth,
                                                                      double max_time_difference_s,
                                                                      double time_offset_s) {
  // Truth sorted by time (indices), so the candidates of each estimate are a binary-searched range.
  std::vector<std::size_t> order(truth.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return truth[a].timestamp < truth[b].timestamp; });
  struct Candidate {
    double difference;
    std::size_t e, t;
  };
  std::vector<Candidate> candidates;
  for (std::size_t e = 0; e < estimate.size(); ++e) {
    const double time = estimate[e].timestamp + time_offset_s;
    auto first = std::lower_bound(order.begin(), order.end(), time - max_time_difference_s,
                                  [&](std::size_t t, double value) { return truth[t].timestamp < value; });
    for (auto it = first; it != order.end() && truth[*it].timestamp <= time + max_time_difference_s; ++it)
      candidates.push_back({std::abs(truth[*it].timestamp - time), e, *it});
  }
  // Closest pairs first; ties by index so the result does not depend on the sort's stability.
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    if (a.difference != b.difference) return a.difference < b.difference;
    return a.e != b.e ? a.e < b.e : a.t < b.t;
  });
  std::vector<char> used_e(estimate.size(), 0), used_t(truth.size(), 0);
  std::vector<std::pair<std::size_t, std::size_t>> matches;
  for (const Candidate& c : candidates) {
    if (used_e[c.e] || used_t[c.t]) continue;
    used_e[c.e] = used_t[c.t] = 1;
    matches.emplace_back(c.e, c.t);
  }
  std::sort(matches.begin(), matches.end(), [&](const auto& a, const auto& b) {
    return estimate[a.first].timestamp < estimate[b.first].timestamp;
  });
  return matches;
}

Eigen::Isometry3d AlignRigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst) {
  HDRSLAM_CHECK(src.size() == dst.size() && src.size() >= 3, "AlignRigid: needs >= 3 point pairs, got {} and {}",
                src.size(), dst.size());
  const double n = static_cast<double>(src.size());
  Eigen::Vector3d mean_src = Eigen::Vector3d::Zero(), mean_dst = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) {
    mean_src += src[i];
    mean_dst += dst[i];
  }
  mean_src /= n;
  mean_dst /= n;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // sum (dst - mean)(src - mean)^T
  for (std::size_t i = 0; i < src.size(); ++i) covariance += (dst[i] - mean_dst) * (src[i] - mean_src).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  // R = U S V^T with S = diag(1, 1, det(U V^T)): the nearest rotation, never a reflection (Umeyama's fix).
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) s(2, 2) = -1.0;
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  transform.linear() = svd.matrixU() * s * svd.matrixV().transpose();
  transform.translation() = mean_dst - transform.linear() * mean_src;
  return transform;
}

TrajectoryMetrics EvaluateTrajectory(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& truth,
                                     const TrajectoryMetricsOptions& options) {
  options.Check();
  TrajectoryMetrics m;
  m.num_estimated = estimate.size();
  m.num_truth = truth.size();
  const auto matches = AssociateByTimestamp(estimate, truth, options.max_time_difference_s, options.time_offset_s);
  m.num_associated = matches.size();
  if (matches.empty()) return m;

  std::vector<Eigen::Vector3d> estimated_positions, true_positions;
  for (const auto& [e, t] : matches) {
    estimated_positions.push_back(estimate[e].world_from_camera.translation());
    true_positions.push_back(truth[t].world_from_camera.translation());
  }
  if (m.ok()) {
    m.truth_from_estimate = AlignRigid(estimated_positions, true_positions);
  } else {  // too few pairs for a rotation: align the translation only
    m.truth_from_estimate.translation() = true_positions.front() - estimated_positions.front();
  }
  m.ate_errors_m.reserve(matches.size());
  for (std::size_t i = 0; i < matches.size(); ++i)
    m.ate_errors_m.push_back((true_positions[i] - m.truth_from_estimate * estimated_positions[i]).norm());
  m.ate_m = ErrorStatistics::Of(m.ate_errors_m);

  // RPE (TUM): E_i = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), j = i + delta frames or the pose nearest t_i + delta seconds;
  // independent of the world alignment.
  std::vector<double> times(matches.size());
  for (std::size_t i = 0; i < matches.size(); ++i) times[i] = estimate[matches[i].first].timestamp;
  auto partner = [&](std::size_t i) -> std::size_t {  // matches.size(): none
    if (options.rpe_delta_s <= 0.0) {
      const std::size_t j = i + static_cast<std::size_t>(options.rpe_delta_frames);
      return j < matches.size() ? j : matches.size();
    }
    const double target = times[i] + options.rpe_delta_s;
    std::size_t j = static_cast<std::size_t>(std::lower_bound(times.begin(), times.end(), target) - times.begin());
    if (j == matches.size() || (j > i + 1 && target - times[j - 1] < times[j] - target)) --j;
    if (j <= i || std::abs(times[j] - target) > options.max_time_difference_s) return matches.size();
    return j;
  };
  for (std::size_t i = 0; i < matches.size(); ++i) {
    const std::size_t j = partner(i);
    if (j == matches.size()) continue;
    const Eigen::Isometry3d true_motion =
        truth[matches[i].second].world_from_camera.inverse() * truth[matches[j].second].world_from_camera;
    const Eigen::Isometry3d estimated_motion =
        estimate[matches[i].first].world_from_camera.inverse() * estimate[matches[j].first].world_from_camera;
    const Eigen::Isometry3d error = true_motion.inverse() * estimated_motion;
    m.rpe_errors_m.push_back(error.translation().norm());
    // The angle of the rotation via its quaternion (acos of the trace loses precision near 0).
    m.rpe_errors_deg.push_back(Eigen::AngleAxisd(Eigen::Quaterniond(error.linear())).angle() * 180.0 / M_PI);
  }
  m.rpe_m = ErrorStatistics::Of(m.rpe_errors_m);
  m.rpe_deg = ErrorStatistics::Of(m.rpe_errors_deg);
  m.matches = matches;
  return m;
}

}  // namespace hdrslam
