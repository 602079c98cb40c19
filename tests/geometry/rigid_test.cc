// The rigid-transform helpers every module builds poses with: LookAt must put the target on the optical axis
// without roll, scene-file Euler angles must compose as documented, and the se(3) exponential and the projection
// onto SE(3) must give rotations.
#include "hdrslam/geometry/rigid.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <numbers>
#include <utility>
#include <vector>

#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;

// ------------------------------------------------------------------------------------------ LookAt
TEST(LookAt, TargetOnTheOpticalAxisAndImageYDown) {
  const Eigen::Vector3d up(0, 0, 1);
  for (const auto& [position, target] : std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>{
           {{0, -2, 1}, {0, 0, 1}}, {{1, 1, 2}, {-1, 0.5, 0}}, {{3, -1, 0.2}, {0, 0, 1.5}}, {{0, 0, 0}, {-1, 0, 0}}}) {
    const Eigen::Isometry3d world_from_camera = LookAt(position, target, up);
    const Eigen::Matrix3d r = world_from_camera.linear();
    EXPECT_NEAR((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    const Eigen::Vector3d target_camera = world_from_camera.inverse() * target;
    EXPECT_NEAR(target_camera.x(), 0.0, 1e-12);
    EXPECT_NEAR(target_camera.y(), 0.0, 1e-12);
    EXPECT_NEAR(target_camera.z(), (target - position).norm(), 1e-12);
    // World up points to negative image y and has no image-x component (no roll).
    const Eigen::Vector3d up_camera = r.transpose() * up;
    EXPECT_LT(up_camera.y(), 0.0);
    EXPECT_NEAR(up_camera.x(), 0.0, 1e-12);
  }
}

TEST(LookAt, UpParallelToTheViewStillGivesARotation) {
  for (const Eigen::Vector3d& target : {Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(0, 0, -5)}) {
    const Eigen::Isometry3d world_from_camera = LookAt({0, 0, 0}, target, {0, 0, 1});
    const Eigen::Matrix3d r = world_from_camera.linear();
    ASSERT_TRUE(r.allFinite());
    EXPECT_NEAR((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    EXPECT_NEAR((r.col(2) - target.normalized()).norm(), 0.0, 1e-12);
  }
  EXPECT_THAT(ErrorOf([] { LookAt({1, 2, 3}, {1, 2, 3}, {0, 0, 1}); }), HasSubstr("differ"));
}

// ------------------------------------------------------------------------------------------ PoseFromEulerDeg
TEST(PoseFromEulerDeg, AppliesXThenYThenZAboutFixedAxesThenTranslates) {
  const Eigen::Isometry3d pose = PoseFromEulerDeg({1, 2, 3}, {90, 0, 90});
  // x first: +y -> +z; then z: +z stays.
  EXPECT_NEAR((pose.linear() * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  // x leaves +x, then z turns it to +y.
  EXPECT_NEAR((pose.linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_EQ(pose.translation(), Eigen::Vector3d(1, 2, 3));
}

// ------------------------------------------------------------------------------------------ Exp, Rigid
TEST(Exp, IsTheIdentityAtZeroAndARotationAboutOmega) {
  EXPECT_TRUE(Exp(Eigen::Matrix<double, 6, 1>::Zero()).isApprox(Eigen::Isometry3d::Identity()));
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0, 0, 0, 0, 0, std::numbers::pi / 2;
  const Eigen::Isometry3d turn = Exp(xi);
  EXPECT_NEAR((turn.linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(turn.translation().norm(), 0.0, 1e-12);
  // A pure translation moves by upsilon.
  xi << 0.1, -0.2, 0.3, 0, 0, 0;
  EXPECT_NEAR((Exp(xi).translation() - Eigen::Vector3d(0.1, -0.2, 0.3)).norm(), 0.0, 1e-15);
}

TEST(Rigid, KeepsARotationAndProjectsAScaledOneBack) {
  const Eigen::Isometry3d pose = PoseFromEulerDeg({0.5, -1, 2}, {10, 20, 30});
  EXPECT_TRUE(Rigid(pose).isApprox(pose, 1e-12));
  Eigen::Isometry3d scaled = pose;
  scaled.linear() *= 1.0 + 1e-4;
  const Eigen::Isometry3d rigid = Rigid(scaled);
  EXPECT_NEAR((rigid.linear().transpose() * rigid.linear() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((rigid.linear() - pose.linear()).norm(), 0.0, 1e-12);
  EXPECT_EQ(rigid.translation(), pose.translation());
}

}  // namespace
}  // namespace hdrslam
