// TUM trajectories: the docs/formats.md example, a seeded round trip, nearest-pose lookup and bad input.
#include "hdrslam/io/trajectory.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ListFiles;
using testing::ErrorOf;
using testing::Loc;
using testing::TempDir;
using testing::WriteText;

// Verbatim from docs/formats.md, section groundtruth.txt.
constexpr const char* kDocExample = R"(# timestamp tx ty tz qx qy qz qw
1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248
1305031102.211214 1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189
)";

TEST(TumTrajectory, ParsesTheDocumentedExample) {
  TempDir dir;
  WriteText(dir / "groundtruth.txt", kDocExample);
  const auto poses = ReadTumTrajectory(dir / "groundtruth.txt");
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_DOUBLE_EQ(poses[0].timestamp, 1305031102.175304);
  EXPECT_DOUBLE_EQ(poses[1].timestamp, 1305031102.211214);
  EXPECT_TRUE(poses[0].world_from_camera.translation().isApprox(Eigen::Vector3d(1.3405, 0.6266, 1.6575)));
  // The file's quaternion (x y z w), normalised.
  const Eigen::Quaterniond expected = Eigen::Quaterniond(-0.3248, 0.6574, 0.6126, -0.2949).normalized();
  const Eigen::Quaterniond q(poses[0].world_from_camera.rotation());
  EXPECT_NEAR(std::abs(q.dot(expected)), 1.0, 1e-12);
  // camera-to-world: the camera origin sits at the translation.
  EXPECT_TRUE((poses[0].world_from_camera * Eigen::Vector3d::Zero()).isApprox(Eigen::Vector3d(1.3405, 0.6266, 1.6575)));
  // The rotation is orthonormal after normalisation.
  const Eigen::Matrix3d r = poses[1].world_from_camera.linear();
  EXPECT_TRUE((r * r.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-12));
}

TEST(TumTrajectory, OnePoseFromItsSevenNumbersAsTheReaderReadsIt) {
  TempDir dir;
  WriteText(dir / "groundtruth.txt", kDocExample);
  const auto poses = ReadTumTrajectory(dir / "groundtruth.txt");
  const double numbers[7] = {1.3405, 0.6266, 1.6575, 0.6574, 0.6126, -0.2949, -0.3248};
  const std::optional<Eigen::Isometry3d> pose = TumPose(numbers);
  ASSERT_TRUE(pose);
  EXPECT_TRUE(pose->isApprox(poses[0].world_from_camera, 1e-12));
  double off_unit[7] = {0, 0, 0, 0, 0, 0, 1.01};  // |q| = 1.01, beyond the 1e-3 tolerance
  EXPECT_FALSE(TumPose(off_unit));
  off_unit[6] = 1.0005;  // within it, normalised
  ASSERT_TRUE(TumPose(off_unit));
  EXPECT_TRUE(TumPose(off_unit)->linear().isApprox(Eigen::Matrix3d::Identity(), 1e-12));
  double not_finite[7] = {0, std::nan(""), 0, 0, 0, 0, 1};
  EXPECT_FALSE(TumPose(not_finite));
}

TEST(TumTrajectory, SeededRoundTrip) {
  TempDir dir;
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> uniform(-3.0, 3.0);
  std::vector<StampedPose> poses;
  double t = 1000.0;
  for (int i = 0; i < 50; ++i) {
    StampedPose pose;
    t += 0.01 + 0.02 * (uniform(rng) + 3.0) / 6.0;
    pose.timestamp = std::round(t * 1e6) / 1e6;
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(uniform(rng), uniform(rng), uniform(rng), uniform(rng)).normalized();
    pose.world_from_camera.linear() = q.toRotationMatrix();
    pose.world_from_camera.translation() = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    poses.push_back(pose);
  }
  WriteTumTrajectory(dir / "traj.txt", poses);
  const auto back = ReadTumTrajectory(dir / "traj.txt");
  ASSERT_EQ(back.size(), poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    EXPECT_NEAR(back[i].timestamp, poses[i].timestamp, 1e-7);
    EXPECT_TRUE(back[i].world_from_camera.translation().isApprox(poses[i].world_from_camera.translation(), 1e-8));
    EXPECT_TRUE(back[i].world_from_camera.linear().isApprox(poses[i].world_from_camera.linear(), 1e-8));
  }
}

TEST(TumTrajectory, RejectsBadLinesNamingFileAndLine) {
  TempDir dir;
  const fs::path file = dir / "gt.txt";
  const std::string good = "1.0 0 0 0 0 0 0 1\n";

  WriteText(file, "# header\n" + good + "2.0 0 nan 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadTumTrajectory(file); }), HasSubstr(Loc(file, 3)));

  WriteText(file, good + "2.0 0 0 0 0 0 0 1.1\n");
  std::string message = ErrorOf([&] { ReadTumTrajectory(file); });
  EXPECT_THAT(message, HasSubstr(Loc(file, 2)));
  EXPECT_THAT(message, HasSubstr("quaternion"));

  WriteText(file, good + "1.0 0 0 0 0 0 0 1\n");
  message = ErrorOf([&] { ReadTumTrajectory(file); });
  EXPECT_THAT(message, HasSubstr(Loc(file, 2)));
  EXPECT_THAT(message, HasSubstr("not greater"));

  WriteText(file, good + "3.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadTumTrajectory(file); }), HasSubstr(Loc(file, 3)));

  WriteText(file, good + "2.0 0 0 0 0 0 1\n");  // 7 fields, terminated: not torn, an error
  EXPECT_THAT(ErrorOf([&] { ReadTumTrajectory(file); }), HasSubstr(Loc(file, 2)));

  WriteText(file, good + "2.0 0 0 0 0 0 0 1 9\n");
  EXPECT_THAT(ErrorOf([&] { ReadTumTrajectory(file); }), HasSubstr(Loc(file, 2)));

  EXPECT_THAT(ErrorOf([&] { ReadTumTrajectory(dir / "missing.txt"); }), HasSubstr("missing.txt"));
}

TEST(TumTrajectory, DropsTornLastLine) {
  TempDir dir;
  const fs::path file = dir / "gt.txt";
  WriteText(file, "1.0 0 0 0 0 0 0 1\n2.0 1 2 3 0 0 0 1\n3.0 0.5 0.2");
  const auto poses = ReadTumTrajectory(file);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_DOUBLE_EQ(poses[1].world_from_camera.translation().z(), 3.0);

  // An unterminated but complete last line is kept.
  WriteText(file, "1.0 0 0 0 0 0 0 1\n2.0 1 2 3 0 0 0 1");
  EXPECT_EQ(ReadTumTrajectory(file).size(), 2u);
}

TEST(TumTrajectory, WriterRefusesNonIncreasingTimestampsAndWritesNothing) {
  TempDir dir;
  std::vector<StampedPose> poses(2);
  poses[0].timestamp = 5.0;
  poses[1].timestamp = 5.0000001;  // equal at 1 us resolution
  const std::string message = ErrorOf([&] { WriteTumTrajectory(dir / "traj.txt", poses); });
  EXPECT_THAT(message, HasSubstr("traj.txt"));
  EXPECT_TRUE(ListFiles(dir.path()).empty());
}

TEST(NearestPose, PicksTheNearestWithinTheWindow) {
  std::vector<StampedPose> poses(3);
  poses[0].timestamp = 1.0;
  poses[1].timestamp = 2.0;
  poses[2].timestamp = 3.0;
  for (int i = 0; i < 3; ++i) poses[i].world_from_camera.translation().x() = i;

  auto p = NearestPose(poses, 2.4, 0.5);
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->timestamp, 2.0);
  EXPECT_DOUBLE_EQ(p->world_from_camera.translation().x(), 1.0);
  p = NearestPose(poses, 2.6, 0.5);
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->timestamp, 3.0);
  p = NearestPose(poses, 0.9, 0.5);
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->timestamp, 1.0);
  p = NearestPose(poses, 3.2, 0.5);
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->timestamp, 3.0);
  p = NearestPose(poses, 2.5, 0.5);  // a tie goes to the earlier pose
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->timestamp, 2.0);
  EXPECT_FALSE(NearestPose(poses, 3.6, 0.5).has_value());
  EXPECT_FALSE(NearestPose(poses, 2.5, 0.4).has_value());
  EXPECT_FALSE(NearestPose({}, 1.0, 10.0).has_value());
}

}  // namespace
}  // namespace hdrslam
