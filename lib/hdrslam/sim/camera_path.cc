// Camera paths: interpolation of keyframes, and the built-in hand-held-like paths, all smooth random functions
// (sums of a few seeded sinusoids) so that a seed gives the same path on every machine.
#include "hdrslam/sim/camera_path.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <random>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/seeds.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

// A smooth random function R -> R^3: each axis a sum of sinusoids, |value_a(t)| <= bound_a for all t.
class SinusoidSum {
 public:
  SinusoidSum(std::mt19937_64& rng, int terms, double min_frequency, double max_frequency,
              const Eigen::Vector3d& bound) {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (int a = 0; a < 3; ++a) {
      double total = 0.0;
      for (int k = 0; k < terms; ++k) {
        // Every term consumes the same three numbers whatever the bound, so streams stay aligned.
        Term term;
        term.amplitude = 0.5 + 0.5 * unit(rng);
        term.angular_frequency = 2.0 * std::numbers::pi * (min_frequency + (max_frequency - min_frequency) * unit(rng));
        term.phase = 2.0 * std::numbers::pi * unit(rng);
        total += term.amplitude;
        axes_[a].push_back(term);
      }
      for (Term& term : axes_[a]) term.amplitude *= bound[a] / total;
    }
  }

  Eigen::Vector3d operator()(double t) const {
    Eigen::Vector3d value;
    for (int a = 0; a < 3; ++a) {
      value[a] = 0.0;
      for (const Term& term : axes_[a]) value[a] += term.amplitude * std::sin(term.angular_frequency * t + term.phase);
    }
    return value;
  }

  Eigen::Vector3d Derivative(double t) const {
    Eigen::Vector3d value;
    for (int a = 0; a < 3; ++a) {
      value[a] = 0.0;
      for (const Term& term : axes_[a])
        value[a] += term.amplitude * term.angular_frequency * std::cos(term.angular_frequency * t + term.phase);
    }
    return value;
  }

 private:
  struct Term {
    double amplitude = 0.0;
    double angular_frequency = 0.0;  // rad per unit of the argument
    double phase = 0.0;
  };
  std::array<std::vector<Term>, 3> axes_;
};

// Hand jitter at the keyframe times: zero mean, RMS norm exactly `rms` (over the keyframes), band 1-5 Hz.
std::vector<Eigen::Vector3d> Jitter(std::mt19937_64& rng, const std::vector<double>& times, double rms) {
  const SinusoidSum shake(rng, 6, 1.0, 5.0, Eigen::Vector3d::Ones());
  std::vector<Eigen::Vector3d> jitter(times.size(), Eigen::Vector3d::Zero());
  if (times.size() < 2 || rms <= 0.0) return jitter;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < times.size(); ++i) mean += jitter[i] = shake(times[i]);
  mean /= static_cast<double>(times.size());
  double sum_sq = 0.0;
  for (auto& j : jitter) sum_sq += (j -= mean).squaredNorm();
  const double scale = sum_sq > 0.0 ? rms / std::sqrt(sum_sq / static_cast<double>(times.size())) : 0.0;
  for (auto& j : jitter) j *= scale;
  return jitter;
}

// The argument span T such that the curve `offset` (metres) has arc length `length_m` over [0, T].
double ArgumentForArcLength(const SinusoidSum& offset, double length_m) {
  constexpr double kStep = 0.01;          // the curve's frequencies are <= 0.2 per unit: 500 steps a cycle
  constexpr long kMaxSteps = 20'000'000;  // a tiny radius with a long fast path: refuse instead of spinning
  double arc = 0.0, previous = offset.Derivative(0.0).norm();
  for (long step = 1; step <= kMaxSteps; ++step) {
    const double current = offset.Derivative(step * kStep).norm();
    const double piece = 0.5 * (previous + current) * kStep;
    if (arc + piece >= length_m) return (step - 1 + (piece > 0.0 ? (length_m - arc) / piece : 0.0)) * kStep;
    arc += piece;
    previous = current;
  }
  throw Error(fmt::format("handheld path: radius_m is too small for speed_m_s x duration_s = {} m", length_m));
}

void CheckHint(const CameraPathHint& hint) {
  HDRSLAM_CHECK(hint.look_at.allFinite() && hint.start.allFinite() && hint.up.allFinite(),
                "camera path hint: look_at, start and up must be finite");
  HDRSLAM_CHECK((hint.look_at - hint.start).norm() > 1e-6, "camera path hint: start must differ from look_at");
  HDRSLAM_CHECK(hint.up.norm() > 1e-9, "camera path hint: up must not be zero");
  HDRSLAM_CHECK(std::isfinite(hint.radius_m) && hint.radius_m >= 0.0,
                "camera path hint: radius_m must be finite and >= 0 (got {})", hint.radius_m);
}

}  // namespace

// ------------------------------------------------------------------------------------------ Trajectory
Trajectory::Trajectory(std::vector<StampedPose> keyframes) : keyframes_(std::move(keyframes)) {
  HDRSLAM_CHECK(!keyframes_.empty(), "trajectory: needs at least one pose");
  for (std::size_t i = 0; i < keyframes_.size(); ++i) {
    const StampedPose& pose = keyframes_[i];
    HDRSLAM_CHECK(std::isfinite(pose.timestamp), "trajectory: pose {} has a non-finite timestamp", i);
    HDRSLAM_CHECK(pose.world_from_camera.matrix().allFinite(), "trajectory: pose {} (t = {}) is not finite", i,
                  pose.timestamp);
    const Eigen::Matrix3d rotation = pose.world_from_camera.linear();
    HDRSLAM_CHECK((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm() < 1e-6 &&
                      rotation.determinant() > 0.0,
                  "trajectory: pose {} (t = {}) has no proper rotation", i, pose.timestamp);
    if (i > 0)
      HDRSLAM_CHECK(pose.timestamp > keyframes_[i - 1].timestamp,
                    "trajectory: timestamps must be strictly increasing (pose {} at {} s after {} s)", i,
                    pose.timestamp, keyframes_[i - 1].timestamp);
  }
}

Eigen::Isometry3d Trajectory::At(double timestamp) const {
  HDRSLAM_CHECK(std::isfinite(timestamp), "trajectory: timestamp must be finite (got {})", timestamp);
  if (timestamp <= keyframes_.front().timestamp) return keyframes_.front().world_from_camera;
  if (timestamp >= keyframes_.back().timestamp) return keyframes_.back().world_from_camera;
  const auto after = std::upper_bound(keyframes_.begin(), keyframes_.end(), timestamp,
                                      [](double t, const StampedPose& pose) { return t < pose.timestamp; });
  const StampedPose& a = *(after - 1);
  const StampedPose& b = *after;
  const double s = (timestamp - a.timestamp) / (b.timestamp - a.timestamp);
  const Eigen::Quaterniond qa(a.world_from_camera.linear()), qb(b.world_from_camera.linear());
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = qa.slerp(s, qb).normalized().toRotationMatrix();
  pose.translation() = (1.0 - s) * a.world_from_camera.translation() + s * b.world_from_camera.translation();
  return pose;
}

// ------------------------------------------------------------------------------------------ paths
constexpr EnumName<PathKind> kPathKindNames[] = {{PathKind::kStatic, "static"},
                                                  {PathKind::kHandheld, "handheld"},
                                                  {PathKind::kOrbit, "orbit"},
                                                  {PathKind::kPan, "pan"},
                                                  {PathKind::kCircuit, "circuit"}};

const char* ToString(PathKind kind) { return ToName(kind, kPathKindNames); }

PathKind PathKindFromString(const std::string& name) {
  return FromName(name, kPathKindNames, "camera path", {"expected ", ", "});
}

bool PathOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE(PathOptions, start_time_s);
  HDRSLAM_CHECK_OPTION_FINITE_GE(PathOptions, duration_s, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(PathOptions, keyframe_rate_hz, 0);
  HDRSLAM_CHECK(duration_s * keyframe_rate_hz <= 1e7,
                "PathOptions.duration_s = {} x keyframe_rate_hz = {} must be <= 1e7 keyframes", duration_s,
                keyframe_rate_hz);
  HDRSLAM_CHECK_OPTION_FINITE_GE(PathOptions, speed_m_s, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(PathOptions, angular_speed_deg_s, 0);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(PathOptions, pan_amplitude_deg, 0, 80);
  HDRSLAM_CHECK_OPTION_FINITE_GE(PathOptions, jitter_m, 0);
  HDRSLAM_CHECK_OPTION_IN(PathOptions, jitter_deg, 0, 10);
  HDRSLAM_CHECK_OPTION_FINITE_GE(PathOptions, whip_duration_s, 0);
  if (whip_duration_s > 0.0) {
    HDRSLAM_CHECK(std::isfinite(whip_start_s) && whip_start_s >= 0.0 && whip_start_s + whip_duration_s <= duration_s,
                  "PathOptions.whip_start_s = {}: the whip pan [{}, {}] s must lie within the path's [0, {}] s",
                  whip_start_s, whip_start_s, whip_start_s + whip_duration_s, duration_s);
    HDRSLAM_CHECK_OPTION_IN(PathOptions, whip_angle_deg, -180, 180);
    // The yaw profile is sampled by the keyframes: fewer than 8 over it would cut its corners.
    HDRSLAM_CHECK(whip_duration_s * keyframe_rate_hz >= 8.0,
                  "PathOptions.whip_duration_s = {} is too short for keyframe_rate_hz = {} (needs >= 8 keyframes)",
                  whip_duration_s, keyframe_rate_hz);
  }
  return true;
}

Trajectory MakeCameraPath(const CameraPathHint& hint, const PathOptions& options) {
  options.Check();
  CheckHint(hint);

  // Keyframe times: evenly spaced, the last exactly at the end.
  const double samples = std::ceil(options.duration_s * options.keyframe_rate_hz - 1e-9);
  const std::size_t intervals =
      options.duration_s > 0.0 ? std::max<std::size_t>(1, static_cast<std::size_t>(samples)) : 0;
  std::vector<double> times(intervals + 1);  // relative to start_time_s
  for (std::size_t i = 0; i <= intervals; ++i)
    times[i] = intervals == 0 ? 0.0 : options.duration_s * static_cast<double>(i) / static_cast<double>(intervals);

  // Independent streams: the smooth part does not change when the jitter does.
  std::mt19937_64 smooth_rng(MixSeed(options.seed, 1));
  std::mt19937_64 jitter_rng(MixSeed(options.seed, 2));
  const bool jittered = options.kind != PathKind::kStatic;
  const std::vector<Eigen::Vector3d> position_jitter = Jitter(jitter_rng, times, jittered ? options.jitter_m : 0.0);
  const std::vector<Eigen::Vector3d> rotation_jitter =
      Jitter(jitter_rng, times, jittered ? options.jitter_deg * kRadPerDeg : 0.0);

  const Eigen::Vector3d up = hint.up.normalized();
  const double distance = (hint.look_at - hint.start).norm();
  const Eigen::Isometry3d start_pose = LookAt(hint.start, hint.look_at, up);
  const double direction = std::uniform_int_distribution<int>(0, 1)(smooth_rng) == 0 ? 1.0 : -1.0;

  // Poses of the smooth part, before jitter.
  std::vector<Eigen::Isometry3d> smooth(times.size(), start_pose);
  switch (options.kind) {
    case PathKind::kStatic: break;

    case PathKind::kHandheld: {
      // Wander inside a ball around the start that keeps clear of look_at and leaves room for the jitter
      // (the same ball whatever the jitter, so that jitter is an independent addition).
      const double radius = 0.9 * std::min(hint.radius_m, 0.5 * distance);
      // Offsets in the start camera's frame: mostly sideways, less up-down and towards the target. The path
      // starts at the start (offset(0) subtracted), so each axis is bounded by half its share of the radius.
      const Eigen::Vector3d shape(0.8, 0.45, 0.4);
      const SinusoidSum offset(smooth_rng, 3, 0.05, 0.2, shape * (0.5 * radius / shape.norm()));
      const Eigen::Vector3d origin = offset(0.0);
      // The aim point wanders a little around look_at (a person looks about), up to ~5 degrees.
      const SinusoidSum aim(smooth_rng, 3, 0.05, 0.2, Eigen::Vector3d(0.08, 0.05, 0.0) * distance);
      // Time scale so that the mean speed over the path is speed_m_s.
      const double length_m = options.speed_m_s * options.duration_s;
      const double time_scale =
          radius > 1e-9 && length_m > 0.0 ? ArgumentForArcLength(offset, length_m) / options.duration_s : 0.0;
      const Eigen::Matrix3d axes = start_pose.linear();
      for (std::size_t i = 0; i < times.size(); ++i) {
        const double argument = time_scale * times[i];
        const Eigen::Vector3d position = hint.start + axes * (offset(argument) - origin);
        smooth[i] = LookAt(position, hint.look_at + axes * aim(argument), up);
      }
      break;
    }

    case PathKind::kOrbit: {
      const Eigen::Vector3d from_centre = hint.start - hint.look_at;
      const double height = from_centre.dot(up);
      const Eigen::Vector3d horizontal = from_centre - height * up;
      HDRSLAM_CHECK(horizontal.norm() > 1e-3,
                    "orbit path: start must not lie (almost) straight above or below look_at");
      // Slow breathing of the orbit radius and height, 10% of the hint's wander radius.
      const SinusoidSum breathing(smooth_rng, 3, 0.05, 0.2, Eigen::Vector3d::Constant(0.1 * hint.radius_m));
      const double angular_speed = direction * options.angular_speed_deg_s * kRadPerDeg;
      for (std::size_t i = 0; i < times.size(); ++i) {
        const Eigen::Vector3d wobble = breathing(times[i]);
        const Eigen::Vector3d radial = Eigen::AngleAxisd(angular_speed * times[i], up) * horizontal;
        const Eigen::Vector3d position =
            hint.look_at + radial * (1.0 + wobble.x() / radial.norm()) + (height + wobble.y()) * up;
        smooth[i] = LookAt(position, hint.look_at, up);
      }
      break;
    }

    case PathKind::kCircuit: {
      // Heading phi(t) = phi0 + w t about world up, phi0 the start's view of look_at; the camera at
      // start + r (h(phi) - h(phi0)) with h the horizontal unit vector at heading phi, looking along h(phi) with
      // the start's pitch: a circle through the start, centred behind it, each lap a full turn of the view.
      const Eigen::Vector3d forward = hint.look_at - hint.start;
      const Eigen::Vector3d level = forward - forward.dot(up) * up;
      HDRSLAM_CHECK(level.norm() > 1e-3, "circuit path: look_at must not lie (almost) straight above or below start");
      const double angular_speed = direction * options.angular_speed_deg_s * kRadPerDeg;
      for (std::size_t i = 0; i < times.size(); ++i) {
        const Eigen::AngleAxisd turn(angular_speed * times[i], up);
        const Eigen::Vector3d heading = turn * level.normalized();
        const Eigen::Vector3d position = hint.start + hint.radius_m * (heading - level.normalized());
        smooth[i] = LookAt(position, position + turn * forward, up);
      }
      break;
    }

    case PathKind::kPan: {
      // Yaw A sin(2 pi f t) about world up: the mean of |yaw rate| over quarter periods is 4 A f.
      const double amplitude = options.pan_amplitude_deg * kRadPerDeg;
      const double frequency_hz = options.angular_speed_deg_s / (4.0 * options.pan_amplitude_deg);
      const double pitch_phase = std::uniform_real_distribution<double>(0.0, 2.0 * std::numbers::pi)(smooth_rng);
      for (std::size_t i = 0; i < times.size(); ++i) {
        const double phase = 2.0 * std::numbers::pi * frequency_hz * times[i];
        const double yaw = direction * amplitude * std::sin(phase);
        const double pitch = 0.1 * amplitude * std::sin(0.43 * phase + pitch_phase);
        smooth[i].linear() = Eigen::AngleAxisd(yaw, up).toRotationMatrix() * start_pose.linear() *
                             Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix();
      }
      break;
    }
  }

  // The whip pan turns the smooth part's view about world up (the camera stays where it is).
  if (options.whip_duration_s > 0.0) {
    const double angle = options.whip_angle_deg * kRadPerDeg;
    for (std::size_t i = 0; i < times.size(); ++i) {
      const double tau = (times[i] - options.whip_start_s) / options.whip_duration_s;
      if (tau <= 0.0 || tau >= 1.0) continue;
      const double yaw = 0.5 * angle * (1.0 - std::cos(2.0 * std::numbers::pi * tau));
      smooth[i].linear() = Eigen::AngleAxisd(yaw, up).toRotationMatrix() * smooth[i].linear();
    }
  }

  std::vector<StampedPose> keyframes(times.size());
  for (std::size_t i = 0; i < times.size(); ++i) {
    keyframes[i].timestamp = options.start_time_s + times[i];
    Eigen::Isometry3d pose = smooth[i];
    pose.translation() += position_jitter[i];
    if (options.kind == PathKind::kHandheld) {
      // Jitter larger than a tenth of the radius could leave the ball: pull such poses back onto it.
      const Eigen::Vector3d offset = pose.translation() - hint.start;
      if (offset.norm() > hint.radius_m) pose.translation() = hint.start + offset * (hint.radius_m / offset.norm());
    }
    const double angle = rotation_jitter[i].norm();
    if (angle > 0.0)
      pose.linear() = pose.linear() * Eigen::AngleAxisd(angle, rotation_jitter[i] / angle).toRotationMatrix();
    keyframes[i].world_from_camera = pose;
  }
  return Trajectory(std::move(keyframes));
}

int FramesAlong(const Trajectory& path, double rate_hz) {
  HDRSLAM_CHECK(std::isfinite(rate_hz) && rate_hz > 0.0, "frame rate {} must be finite and > 0", rate_hz);
  return static_cast<int>(std::floor((path.end_time() - path.start_time()) * rate_hz + 1e-9)) + 1;
}

}  // namespace hdrslam
