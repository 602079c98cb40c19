// Camera paths are the ground truth of every tracking benchmark: interpolation must be exact at keyframes,
// and the built-in paths must keep the scene in view, stay in the free space and move at the speeds asked for.
#include "hdrslam/sim/camera_path.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "hdrslam/geometry/rigid.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Isometry3d Pose(const Eigen::Vector3d& translation, double angle_rad, const Eigen::Vector3d& axis) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
  pose.translation() = translation;
  return pose;
}

double RotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

CameraPathHint Hint() {
  CameraPathHint hint;
  hint.look_at = {0.0, 0.0, 0.8};
  hint.start = {0.3, -2.0, 1.2};
  hint.up = {0.0, 0.0, 1.0};
  hint.radius_m = 0.5;
  return hint;
}

std::vector<Eigen::Vector3d> Positions(const Trajectory& path) {
  std::vector<Eigen::Vector3d> positions;
  for (const auto& k : path.keyframes()) positions.push_back(k.world_from_camera.translation());
  return positions;
}

double MeanSpeed(const Trajectory& path) {
  const auto positions = Positions(path);
  double length = 0.0;
  for (std::size_t i = 1; i < positions.size(); ++i) length += (positions[i] - positions[i - 1]).norm();
  return length / (path.end_time() - path.start_time());
}

double MeanAngularSpeedDeg(const Trajectory& path) {
  const auto& k = path.keyframes();
  double angle = 0.0;
  for (std::size_t i = 1; i < k.size(); ++i)
    angle += RotationAngle(k[i - 1].world_from_camera.linear(), k[i].world_from_camera.linear());
  return angle / kDeg / (path.end_time() - path.start_time());
}

// ------------------------------------------------------------------------------------------ Trajectory
TEST(Trajectory, ExactAtKeyframes) {
  const std::vector<StampedPose> keyframes = {{0.5, Pose({0, 0, 0}, 0.1, {0, 0, 1})},
                                              {1.0, Pose({1, 2, 3}, 0.7, {1, 1, 0})},
                                              {1.25, Pose({-1, 0.5, 2}, 2.0, {0, 1, 1})}};
  const Trajectory path(keyframes);
  EXPECT_EQ(path.start_time(), 0.5);
  EXPECT_EQ(path.end_time(), 1.25);
  for (const auto& k : keyframes) {
    const Eigen::Isometry3d pose = path.At(k.timestamp);
    EXPECT_NEAR((pose.translation() - k.world_from_camera.translation()).norm(), 0.0, 1e-12);
    EXPECT_NEAR((pose.linear() - k.world_from_camera.linear()).norm(), 0.0, 1e-12);
  }
}

TEST(Trajectory, LinearPositionAndSlerpBetweenKeyframes) {
  const Trajectory path({{0.0, Pose({0, 0, 0}, 0.0, {0, 0, 1})}, {2.0, Pose({2, -4, 6}, 90 * kDeg, {0, 0, 1})}});
  for (double t : {0.5, 1.0, 1.5}) {
    const Eigen::Isometry3d pose = path.At(t);
    EXPECT_NEAR((pose.translation() - Eigen::Vector3d(2, -4, 6) * (t / 2.0)).norm(), 0.0, 1e-12) << t;
    // Slerp: constant angular rate about the same axis.
    const Eigen::AngleAxisd rotation(pose.linear());
    EXPECT_NEAR(rotation.angle(), 90 * kDeg * t / 2.0, 1e-12) << t;
    EXPECT_NEAR(rotation.axis().z(), 1.0, 1e-12) << t;
    EXPECT_NEAR((pose.linear().transpose() * pose.linear() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  }
}

TEST(Trajectory, SlerpTakesTheShortWay) {
  // 350 degrees about z is -10 degrees: the midpoint is -5 degrees, not 175.
  const Trajectory path({{0.0, Pose({0, 0, 0}, 0.0, {0, 0, 1})}, {1.0, Pose({0, 0, 0}, 350 * kDeg, {0, 0, 1})}});
  EXPECT_NEAR(RotationAngle(path.At(0.5).linear(), Pose({0, 0, 0}, -5 * kDeg, {0, 0, 1}).linear()), 0.0, 1e-12);
}

TEST(Trajectory, ClampsOutsideItsTimeRange) {
  const Trajectory path({{1.0, Pose({1, 0, 0}, 0.2, {1, 0, 0})}, {2.0, Pose({3, 0, 0}, 0.4, {1, 0, 0})}});
  EXPECT_NEAR((path.At(-10.0).translation() - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((path.At(50.0).translation() - Eigen::Vector3d(3, 0, 0)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(Eigen::AngleAxisd(path.At(50.0).linear()).angle(), 0.4, 1e-12);
  const Trajectory single({{3.0, Pose({1, 2, 3}, 0.3, {0, 1, 0})}});
  EXPECT_NEAR((single.At(0.0).translation() - Eigen::Vector3d(1, 2, 3)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((single.At(7.0).translation() - Eigen::Vector3d(1, 2, 3)).norm(), 0.0, 1e-15);
}

TEST(Trajectory, RejectsBadKeyframes) {
  EXPECT_THAT(ErrorOf([] { Trajectory path({}); }), HasSubstr("at least one pose"));
  EXPECT_THAT(ErrorOf([] { Trajectory path({{std::nan(""), Eigen::Isometry3d::Identity()}}); }),
              HasSubstr("non-finite timestamp"));
  EXPECT_THAT(ErrorOf([] {
                Trajectory path({{1.0, Eigen::Isometry3d::Identity()}, {1.0, Eigen::Isometry3d::Identity()}});
              }),
              HasSubstr("strictly increasing"));
  EXPECT_THAT(ErrorOf([] {
                Trajectory path({{2.0, Eigen::Isometry3d::Identity()}, {1.0, Eigen::Isometry3d::Identity()}});
              }),
              HasSubstr("pose 1"));
  EXPECT_THAT(ErrorOf([] {
                Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
                bad.translation().x() = std::numeric_limits<double>::quiet_NaN();
                Trajectory path({{0.0, Eigen::Isometry3d::Identity()}, {1.0, bad}});
              }),
              HasSubstr("not finite"));
  EXPECT_THAT(ErrorOf([] {
                Eigen::Isometry3d scaled = Eigen::Isometry3d::Identity();
                scaled.linear() *= 2.0;
                Trajectory path({{0.0, scaled}});
              }),
              HasSubstr("rotation"));
  const Trajectory path({{0.0, Eigen::Isometry3d::Identity()}});
  EXPECT_THAT(ErrorOf([&] { path.At(std::nan("")); }), HasSubstr("finite"));
}

// ------------------------------------------------------------------------------------------ options
TEST(PathKind, RoundTripsAndListsTheNames) {
  for (auto kind : {PathKind::kStatic, PathKind::kHandheld, PathKind::kOrbit, PathKind::kPan, PathKind::kCircuit})
    EXPECT_EQ(PathKindFromString(ToString(kind)), kind);
  EXPECT_THAT(ErrorOf([] { PathKindFromString("spiral"); }), HasSubstr("static, handheld, orbit, pan"));
}

TEST(PathOptions, CheckNamesTheField) {
  const auto error_with = [](auto change) {
    PathOptions options;
    change(options);
    return ErrorOf([&] { options.Check(); });
  };
  EXPECT_TRUE(PathOptions{}.Check());
  EXPECT_THAT(error_with([](PathOptions& o) { o.duration_s = -1; }), HasSubstr("duration_s"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.keyframe_rate_hz = 0; }), HasSubstr("keyframe_rate_hz"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.speed_m_s = std::nan(""); }), HasSubstr("speed_m_s"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.angular_speed_deg_s = -2; }), HasSubstr("angular_speed_deg_s"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.jitter_m = -0.1; }), HasSubstr("jitter_m"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.jitter_deg = 45; }), HasSubstr("jitter_deg"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.pan_amplitude_deg = 0; }), HasSubstr("pan_amplitude_deg"));
  EXPECT_THAT(error_with([](PathOptions& o) { o.start_time_s = INFINITY; }), HasSubstr("start_time_s"));
  CameraPathHint bad = Hint();
  bad.start = bad.look_at;
  EXPECT_THAT(ErrorOf([&] { MakeCameraPath(bad, {}); }), HasSubstr("start must differ from look_at"));
}

// ------------------------------------------------------------------------------------------ built-in paths
TEST(MakeCameraPath, KeyframesCoverTheDurationAtTheRate) {
  PathOptions options;
  options.start_time_s = 100.0;
  options.duration_s = 2.0;
  options.keyframe_rate_hz = 50.0;
  const Trajectory path = MakeCameraPath(Hint(), options);
  ASSERT_EQ(path.keyframes().size(), 101u);
  EXPECT_DOUBLE_EQ(path.start_time(), 100.0);
  EXPECT_DOUBLE_EQ(path.end_time(), 102.0);
  EXPECT_NEAR(path.keyframes()[1].timestamp - 100.0, 0.02, 1e-12);
}

TEST(MakeCameraPath, StaticIsTheStartLookingAtTheTarget) {
  PathOptions options;
  options.kind = PathKind::kStatic;
  const CameraPathHint hint = Hint();
  const Trajectory path = MakeCameraPath(hint, options);
  const Eigen::Isometry3d expected = LookAt(hint.start, hint.look_at, hint.up);
  for (double t : {0.0, 3.3, 10.0}) EXPECT_NEAR((path.At(t).matrix() - expected.matrix()).norm(), 0.0, 1e-12);
}

TEST(MakeCameraPath, DeterministicForASeedAndDifferentForAnother) {
  for (auto kind : {PathKind::kHandheld, PathKind::kOrbit, PathKind::kPan, PathKind::kCircuit}) {
    SCOPED_TRACE(ToString(kind));
    PathOptions options;
    options.kind = kind;
    options.duration_s = 4.0;
    const Trajectory a = MakeCameraPath(Hint(), options);
    const Trajectory b = MakeCameraPath(Hint(), options);
    options.seed = 2;
    const Trajectory c = MakeCameraPath(Hint(), options);
    ASSERT_EQ(a.keyframes().size(), b.keyframes().size());
    double max_difference = 0.0;
    for (std::size_t i = 0; i < a.keyframes().size(); ++i) {
      EXPECT_EQ(a.keyframes()[i].world_from_camera.matrix(), b.keyframes()[i].world_from_camera.matrix());
      max_difference = std::max(max_difference, (a.keyframes()[i].world_from_camera.matrix() -
                                                 c.keyframes()[i].world_from_camera.matrix()).norm());
    }
    EXPECT_GT(max_difference, 0.01);
  }
}

TEST(MakeCameraPath, HandheldStaysWithinTheRadiusAndKeepsTheTargetInView) {
  const CameraPathHint hint = Hint();
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    PathOptions options;
    options.seed = seed;
    options.duration_s = 30.0;
    options.speed_m_s = 0.3;
    const Trajectory path = MakeCameraPath(hint, options);
    double max_offset = 0.0, max_angle = 0.0;
    for (const auto& k : path.keyframes()) {
      max_offset = std::max(max_offset, (k.world_from_camera.translation() - hint.start).norm());
      const Eigen::Vector3d target_camera = k.world_from_camera.inverse() * hint.look_at;
      ASSERT_GT(target_camera.z(), 0.0) << "seed " << seed << " t " << k.timestamp;
      max_angle = std::max(max_angle, std::acos(target_camera.normalized().z()));
    }
    EXPECT_LE(max_offset, hint.radius_m) << "seed " << seed;
    EXPECT_GT(max_offset, 0.2 * hint.radius_m) << "seed " << seed << ": the path should actually wander";
    // The aim wanders by ~5 degrees (7 seen from the nearest point, plus jitter): look_at stays well inside a
    // 60-degree field of view.
    EXPECT_LT(max_angle, 10 * kDeg) << "seed " << seed;
  }
}

TEST(MakeCameraPath, EveryKindKeepsTheTargetInFront) {
  for (auto kind : {PathKind::kStatic, PathKind::kHandheld, PathKind::kOrbit, PathKind::kPan}) {
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      PathOptions options;
      options.kind = kind;
      options.seed = seed;
      options.duration_s = 20.0;
      options.jitter_deg = 1.0;
      const Trajectory path = MakeCameraPath(Hint(), options);
      for (const auto& k : path.keyframes()) {
        const Eigen::Vector3d target_camera = k.world_from_camera.inverse() * Hint().look_at;
        ASSERT_GT(target_camera.normalized().z(), std::cos((options.pan_amplitude_deg + 5.0) * kDeg))
            << ToString(kind) << " seed " << seed << " t " << k.timestamp;
      }
    }
  }
}

TEST(MakeCameraPath, HandheldMeanSpeedMatches) {
  for (double speed : {0.05, 0.15, 0.4}) {
    PathOptions options;
    options.speed_m_s = speed;
    options.duration_s = 20.0;
    options.jitter_m = 0.0;
    options.jitter_deg = 0.0;
    EXPECT_NEAR(MeanSpeed(MakeCameraPath(Hint(), options)), speed, 0.01 * speed) << "smooth part, " << speed;
    // Jitter adds its own velocity (RMS ~ 2 pi 3 Hz x 2 mm = 4 cm/s); the total stays near the request.
    options.jitter_m = 0.002;
    options.jitter_deg = 0.3;
    EXPECT_NEAR(MeanSpeed(MakeCameraPath(Hint(), options)), speed, 0.3 * speed) << "with jitter, " << speed;
  }
}

TEST(MakeCameraPath, OrbitCirclesTheTargetAtTheAngularSpeed) {
  const CameraPathHint hint = Hint();
  PathOptions options;
  options.kind = PathKind::kOrbit;
  options.duration_s = 12.0;
  options.angular_speed_deg_s = 20.0;
  const Trajectory path = MakeCameraPath(hint, options);
  const Eigen::Vector3d start_offset = hint.start - hint.look_at;
  double total_angle = 0.0;
  Eigen::Vector2d previous(start_offset.x(), start_offset.y());
  for (const auto& k : path.keyframes()) {
    const Eigen::Vector3d offset = k.world_from_camera.translation() - hint.look_at;
    // Radius and height breathe by at most 10% of the wander radius (plus jitter).
    EXPECT_NEAR(offset.head<2>().norm(), start_offset.head<2>().norm(), 0.1 * hint.radius_m + 0.01);
    EXPECT_NEAR(offset.z(), start_offset.z(), 0.1 * hint.radius_m + 0.01);
    const Eigen::Vector2d current = offset.head<2>();
    total_angle += std::atan2(previous.x() * current.y() - previous.y() * current.x(), previous.dot(current));
    previous = current;
  }
  EXPECT_NEAR(std::abs(total_angle) / kDeg / options.duration_s, 20.0, 0.5);
}

TEST(MakeCameraPath, PanSwingsAboutTheStartAtTheAngularSpeed) {
  const CameraPathHint hint = Hint();
  PathOptions options;
  options.kind = PathKind::kPan;
  options.duration_s = 20.0;  // 2.5 periods at 15 deg/s and 25 degrees amplitude
  options.jitter_deg = 0.0;
  const Trajectory smooth = MakeCameraPath(hint, options);
  EXPECT_NEAR(MeanAngularSpeedDeg(smooth), options.angular_speed_deg_s, 0.1 * options.angular_speed_deg_s);
  double max_yaw = 0.0;
  for (const auto& k : smooth.keyframes()) {
    EXPECT_NEAR((k.world_from_camera.translation() - hint.start).norm(), 0.0, 0.02);
    const Eigen::Vector3d target_camera = k.world_from_camera.inverse() * hint.look_at;
    max_yaw = std::max(max_yaw, std::abs(std::atan2(target_camera.x(), target_camera.z())));
  }
  // Yawing about world up while looking 11 degrees down moves the target by slightly less than the yaw.
  EXPECT_NEAR(max_yaw / kDeg, options.pan_amplitude_deg, 1.5);
  options.jitter_deg = 0.3;
  EXPECT_NEAR(MeanAngularSpeedDeg(MakeCameraPath(hint, options)), options.angular_speed_deg_s,
              0.3 * options.angular_speed_deg_s);
}

// The circuit: a lap of the circle through the start turns the view once round and comes back to the start
// pose (without jitter exactly), never farther than the circle's diameter from it, looking level-outward.
TEST(MakeCameraPath, ACircuitLapComesBackToTheStart) {
  const CameraPathHint hint = Hint();
  PathOptions options;
  options.kind = PathKind::kCircuit;
  options.angular_speed_deg_s = 30.0;
  options.duration_s = 14.0;  // 420 degrees
  options.jitter_m = 0.0;
  options.jitter_deg = 0.0;
  const Trajectory path = MakeCameraPath(hint, options);
  const Eigen::Isometry3d start = LookAt(hint.start, hint.look_at, hint.up);
  EXPECT_NEAR((path.At(0.0).matrix() - start.matrix()).norm(), 0.0, 1e-9);
  EXPECT_NEAR((path.At(12.0).matrix() - start.matrix()).norm(), 0.0, 1e-6);  // one lap: 360 / 30 s
  const Eigen::Isometry3d half = path.At(6.0);
  EXPECT_NEAR((half.translation() - hint.start).norm(), 2 * hint.radius_m, 1e-6);
  EXPECT_LT(half.linear().col(2).dot(start.linear().col(2)), -0.9);  // facing the other way
  for (double t = 0; t <= 14.0; t += 0.25)
    EXPECT_LE((path.At(t).translation() - hint.start).norm(), 2 * hint.radius_m + 1e-6);
}

TEST(MakeCameraPath, JitterIsAnIndependentBandLimitedResidual) {
  for (auto kind : {PathKind::kHandheld, PathKind::kOrbit, PathKind::kPan}) {
    SCOPED_TRACE(ToString(kind));
    PathOptions options;
    options.kind = kind;
    options.duration_s = 20.0;
    options.jitter_m = 0.003;
    options.jitter_deg = 0.4;
    const Trajectory jittered = MakeCameraPath(Hint(), options);
    options.jitter_m = 0.0;
    options.jitter_deg = 0.0;
    const Trajectory smooth = MakeCameraPath(Hint(), options);
    const auto& a = jittered.keyframes();
    const auto& b = smooth.keyframes();
    ASSERT_EQ(a.size(), b.size());
    // The residual (jittered - smooth): RMS as asked; its RMS frequency from the RMS of its derivative,
    // f = rms(d residual / dt) / (2 pi rms(residual)), in the 1-5 Hz band of hand shake.
    double sum_sq = 0.0, sum_sq_rate = 0.0, sum_sq_angle = 0.0;
    const double dt = a[1].timestamp - a[0].timestamp;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const Eigen::Vector3d residual = a[i].world_from_camera.translation() - b[i].world_from_camera.translation();
      sum_sq += residual.squaredNorm();
      sum_sq_angle += std::pow(RotationAngle(a[i].world_from_camera.linear(), b[i].world_from_camera.linear()), 2);
      if (i == 0) continue;
      const Eigen::Vector3d previous =
          a[i - 1].world_from_camera.translation() - b[i - 1].world_from_camera.translation();
      sum_sq_rate += ((residual - previous) / dt).squaredNorm();
    }
    const double n = static_cast<double>(a.size());
    const double rms = std::sqrt(sum_sq / n);
    EXPECT_NEAR(rms, 0.003, 0.0003);
    EXPECT_NEAR(std::sqrt(sum_sq_angle / n) / kDeg, 0.4, 0.04);
    const double frequency_hz = std::sqrt(sum_sq_rate / (n - 1)) / (2 * std::numbers::pi * rms);
    EXPECT_GT(frequency_hz, 1.0);
    EXPECT_LT(frequency_hz, 5.0);
  }
}

TEST(MakeCameraPath, HandheldWithoutMotionIsStartPlusJitter) {
  // Speed 0: the high-pass residual about the start is the jitter alone.
  const CameraPathHint hint = Hint();
  PathOptions options;
  options.speed_m_s = 0.0;
  options.duration_s = 30.0;
  options.jitter_m = 0.002;
  const Trajectory path = MakeCameraPath(hint, options);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : Positions(path)) mean += p;
  mean /= static_cast<double>(path.keyframes().size());
  double sum_sq = 0.0;
  for (const auto& p : Positions(path)) sum_sq += (p - mean).squaredNorm();
  const double rms = std::sqrt(sum_sq / static_cast<double>(path.keyframes().size()));
  EXPECT_NEAR(rms, options.jitter_m, 0.1 * options.jitter_m);
  EXPECT_LT((mean - hint.start).norm(), 0.01 * options.jitter_m);
}

}  // namespace
}  // namespace hdrslam
