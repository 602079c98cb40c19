// ATE and RPE on synthetic trajectories: a rigidly moved copy of the truth has zero error, Gaussian position
// noise of sigma gives ATE RMSE ~ sigma sqrt(3) (within the sample's tolerance), association by timestamp.
#include "hdrslam/eval/trajectory_metrics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/test_support.h"

namespace hdrslam {
namespace {

// A smooth looping path (metres, seconds) with a turning camera, at 30 Hz.
std::vector<StampedPose> TruthPath(int n, double start_time = 100.0) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < n; ++i) {
    const double t = i / 30.0;
    StampedPose p;
    p.timestamp = start_time + t;
    p.world_from_camera.translation() =
        Eigen::Vector3d(1.5 * std::cos(0.3 * t), 0.8 * std::sin(0.5 * t), 0.2 * std::sin(0.9 * t));
    p.world_from_camera.linear() = (Eigen::AngleAxisd(0.4 * t, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(0.2 * std::sin(t), Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
    poses.push_back(p);
  }
  return poses;
}

Eigen::Isometry3d SomeRigidTransform() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(4.0, -2.0, 0.7);
  return t;
}

TEST(TrajectoryMetrics, RigidlyMovedTruthHasZeroError) {
  const std::vector<StampedPose> truth = TruthPath(600);
  std::vector<StampedPose> estimate = truth;
  const Eigen::Isometry3d other_world_from_world = SomeRigidTransform();
  for (auto& p : estimate) p.world_from_camera = other_world_from_world * p.world_from_camera;
  const TrajectoryMetrics m = EvaluateTrajectory(estimate, truth);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m.num_associated, 600u);
  EXPECT_LT(m.ate_m.rmse, 1e-9);
  EXPECT_LT(m.ate_m.max, 1e-9);
  EXPECT_LT(m.rpe_m.max, 1e-9);
  EXPECT_LT(m.rpe_deg.max, 1e-6);
  // The alignment recovered is the inverse of the transform applied.
  EXPECT_TRUE(m.truth_from_estimate.isApprox(other_world_from_world.inverse(), 1e-9));
  EXPECT_THAT(m.BriefReport(), ::testing::HasSubstr("ATE RMSE 0.00 mm"));
}

TEST(TrajectoryMetrics, GaussianNoiseGivesSigmaSqrt3) {
  const int n = 3000;
  const double sigma = 0.01;  // metres, per axis
  const std::vector<StampedPose> truth = TruthPath(n);
  std::vector<StampedPose> estimate = truth;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, sigma);
  const Eigen::Isometry3d other_world_from_world = SomeRigidTransform();
  for (auto& p : estimate) {
    p.world_from_camera.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    p.world_from_camera = other_world_from_world * p.world_from_camera;
  }
  const TrajectoryMetrics m = EvaluateTrajectory(estimate, truth);
  ASSERT_EQ(m.num_associated, static_cast<std::size_t>(n));
  // |e|^2 / sigma^2 ~ chi^2(3): E = 3, Var = 6, so RMSE^2 / (3 sigma^2) has std sqrt(6 / n) / 3 and RMSE's
  // relative std is half of that, sqrt(1 / (6 n)) = 0.75% for n = 3000. The fit removes 6 of the 3n degrees of
  // freedom (E[RMSE^2] = sigma^2 (3n - 6) / n), a -0.1% bias. Tolerance: 4 standard deviations.
  const double expected = sigma * std::sqrt(3.0) * std::sqrt((3.0 * n - 6.0) / (3.0 * n));
  const double tolerance = 4.0 * expected * std::sqrt(1.0 / (6.0 * n));
  EXPECT_NEAR(m.ate_m.rmse, expected, tolerance);
  // The mean of a chi(3) variable is 2 sqrt(2 / pi) sigma = 1.596 sigma (relative std sqrt(3 - 8/pi)/1.596/sqrt(n)).
  const double expected_mean = 2.0 * std::sqrt(2.0 / M_PI) * sigma;
  EXPECT_NEAR(m.ate_m.mean, expected_mean, 4.0 * sigma * std::sqrt(3.0 - 8.0 / M_PI) / std::sqrt(n) + 0.002 * sigma);
  EXPECT_GT(m.ate_m.max, m.ate_m.median);
  EXPECT_GT(m.ate_m.median, 0.0);
  // RPE per frame: the difference of two independent noises, |e| ~ sqrt(2) sigma chi(3), RMSE sqrt(6) sigma
  // (the rotation of a pose does not change, so the translational RPE is the noise difference in the camera frame).
  EXPECT_NEAR(m.rpe_m.rmse, sigma * std::sqrt(6.0), 4.0 * sigma * std::sqrt(6.0) * std::sqrt(1.0 / (6.0 * n)) * 1.5);
  EXPECT_LT(m.rpe_deg.max, 1e-6);
}

TEST(TrajectoryMetrics, AssociationByTimestampWithinTheWindow) {
  const std::vector<StampedPose> truth = TruthPath(300);  // 30 Hz
  // An estimate at 15 Hz, with stamps 4 ms late, and one far frame that has no partner.
  std::vector<StampedPose> estimate;
  for (std::size_t i = 0; i < truth.size(); i += 2) {
    StampedPose p = truth[i];
    p.timestamp += 0.004;
    estimate.push_back(p);
  }
  StampedPose lonely = truth.back();
  lonely.timestamp += 1.0;
  estimate.push_back(lonely);
  const auto matches = AssociateByTimestamp(estimate, truth, 0.02);
  ASSERT_EQ(matches.size(), 150u);
  for (std::size_t k = 0; k < matches.size(); ++k) {
    EXPECT_EQ(matches[k].first, k);
    EXPECT_EQ(matches[k].second, 2 * k);  // the nearest truth, not the one 29 ms away
  }
  const TrajectoryMetrics m = EvaluateTrajectory(estimate, truth);
  EXPECT_EQ(m.num_associated, 150u);
  EXPECT_EQ(m.num_estimated, 151u);
  EXPECT_LT(m.ate_m.rmse, 1e-9);
  // With a time offset that undoes the lateness, the window can be tight.
  TrajectoryMetricsOptions options;
  options.max_time_difference_s = 0.001;
  EXPECT_EQ(EvaluateTrajectory(estimate, truth, options).num_associated, 0u);
  options.time_offset_s = -0.004;
  EXPECT_EQ(EvaluateTrajectory(estimate, truth, options).num_associated, 150u);
  // Each truth pose is used once: two estimates at the same stamp get one partner.
  std::vector<StampedPose> doubled = {truth[10], truth[10]};
  doubled[1].timestamp += 1e-4;
  EXPECT_EQ(AssociateByTimestamp(doubled, truth, 0.02).size(), 1u);  // only truth[10] is within 20 ms
  const auto wide = AssociateByTimestamp(doubled, truth, 0.04);     // the second then takes truth[11]
  ASSERT_EQ(wide.size(), 2u);
  EXPECT_EQ(wide[0].second, 10u);
  EXPECT_EQ(wide[1].second, 11u);
}

TEST(TrajectoryMetrics, RpeSeesADriftThatAteAlignsAway) {
  // A constant rotational drift of 0.01 deg per frame about the camera's z axis.
  const std::vector<StampedPose> truth = TruthPath(200);
  std::vector<StampedPose> estimate = truth;
  const double drift_deg = 0.01;
  Eigen::Isometry3d accumulated = Eigen::Isometry3d::Identity();
  for (std::size_t i = 1; i < estimate.size(); ++i) {
    Eigen::Isometry3d step = truth[i - 1].world_from_camera.inverse() * truth[i].world_from_camera;
    step.linear() = step.linear() * Eigen::AngleAxisd(drift_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    accumulated = (i == 1 ? truth[0].world_from_camera : accumulated) * step;
    estimate[i].world_from_camera = accumulated;
  }
  TrajectoryMetricsOptions options;
  const TrajectoryMetrics m = EvaluateTrajectory(estimate, truth, options);
  EXPECT_NEAR(m.rpe_deg.median, drift_deg, 1e-6);
  EXPECT_NEAR(m.rpe_deg.max, drift_deg, 1e-6);
  options.rpe_delta_frames = 10;
  const TrajectoryMetrics ten_frames = EvaluateTrajectory(estimate, truth, options);
  EXPECT_NEAR(ten_frames.rpe_deg.median, 10 * drift_deg, 0.3 * drift_deg);
  EXPECT_EQ(ten_frames.rpe_deg.count, 190u);
  // The same interval in seconds (10 frames at 30 Hz) pairs the same poses.
  options.rpe_delta_s = 10.0 / 30.0;
  const TrajectoryMetrics third_second = EvaluateTrajectory(estimate, truth, options);
  EXPECT_EQ(third_second.rpe_deg.count, 190u);
  EXPECT_DOUBLE_EQ(third_second.rpe_deg.median, ten_frames.rpe_deg.median);
  EXPECT_DOUBLE_EQ(third_second.rpe_m.rmse, ten_frames.rpe_m.rmse);
  // A gap of 1 s in the estimate: the pairs across it are skipped, not matched to poses 1 s too late.
  std::vector<StampedPose> gapped;
  for (std::size_t i = 0; i < estimate.size(); ++i)
    if (i < 100 || i >= 130) gapped.push_back(estimate[i]);
  EXPECT_EQ(EvaluateTrajectory(gapped, truth, options).rpe_deg.count, 190u - 40u);
  options.rpe_delta_s = -1.0;
  EXPECT_THAT(testing::ErrorOf([&] { EvaluateTrajectory(estimate, truth, options); }),
              ::testing::HasSubstr("rpe_delta_s"));
  options.rpe_delta_s = 0.0;
  options.rpe_delta_frames = 0;
  EXPECT_THAT(testing::ErrorOf([&] { EvaluateTrajectory(estimate, truth, options); }),
              ::testing::HasSubstr("rpe_delta_frames"));
}

TEST(TrajectoryMetrics, TooFewPairsIsNotOk) {
  const std::vector<StampedPose> truth = TruthPath(2);
  const TrajectoryMetrics m = EvaluateTrajectory(truth, truth);
  EXPECT_FALSE(m.ok());
  EXPECT_EQ(m.num_associated, 2u);
  EXPECT_LT(m.ate_m.rmse, 1e-12);
  EXPECT_FALSE(EvaluateTrajectory({}, truth).ok());
}

}  // namespace
}  // namespace hdrslam
