// Camera trajectories for the simulator: continuous-time interpolation of keyframe poses (TUM files or the
// built-in paths), and built-in hand-held-like paths (smooth motion with small jitter) inside a scene.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hdrslam/io/trajectory.h"
#include "hdrslam/sim/scene.h"

namespace hdrslam {

// Poses at any time: linear interpolation of positions, slerp of rotations, clamped at the ends.
class Trajectory {
 public:
  // At least one pose, timestamps strictly increasing, finite; throws hdrslam::Error otherwise.
  explicit Trajectory(std::vector<StampedPose> keyframes);
  Eigen::Isometry3d At(double timestamp) const;  // world_from_camera
  double start_time() const { return keyframes_.front().timestamp; }
  double end_time() const { return keyframes_.back().timestamp; }
  const std::vector<StampedPose>& keyframes() const { return keyframes_; }

 private:
  std::vector<StampedPose> keyframes_;
};

enum class PathKind {
  kStatic,    // the start pose, looking at the hint's look_at (calibration stacks)
  kHandheld,  // a slow wander around the start position, keeping look_at in view, with hand jitter
  kOrbit,     // an arc around look_at at the start's distance and height, with hand jitter
  kPan,       // standing at the start, panning left and right across look_at, with hand jitter
  kCircuit,   // a loop: the camera walks a circle of radius_m through the start, facing outward, turning a full
              // 360 degrees per lap (angular_speed_deg_s), so each lap comes back over the first view
};
const char* ToString(PathKind kind);
PathKind PathKindFromString(const std::string& name);  // throws hdrslam::Error listing the names

struct PathOptions {
  PathKind kind = PathKind::kHandheld;
  double start_time_s = 0.0;       // timestamp of the first keyframe
  double duration_s = 10.0;
  double keyframe_rate_hz = 100.0;  // sampling of the generated keyframes (interpolated in between)
  double speed_m_s = 0.15;         // mean translational speed of the smooth part
  double angular_speed_deg_s = 15.0;  // mean rotational speed of the smooth part (orbit, pan)
  double pan_amplitude_deg = 25.0;    // pan: yaw swings this far either side of look_at
  double jitter_m = 0.002;          // hand jitter, RMS position (band-limited, a few Hz)
  double jitter_deg = 0.3;          // hand jitter, RMS rotation
  // A whip pan (a perturbation for tracking tests): a fast yaw about world up, out by whip_angle_deg and back,
  // yaw(tau) = A (1 - cos(2 pi tau / D)) / 2 over tau in [0, D] from whip_start_s (seconds after the path's
  // start), D = whip_duration_s; the rest of the path is unchanged. Mean yaw rate 2A/D, peak pi A/D (90 deg
  // over 0.5 s: 360 deg/s mean, 565 deg/s peak). whip_duration_s = 0: none.
  double whip_start_s = 0.0;
  double whip_duration_s = 0.0;
  double whip_angle_deg = 90.0;     // signed: positive turns left (counter-clockwise about up)
  std::uint64_t seed = 1;
  bool Check() const;  // throws hdrslam::Error naming the field
};

// A built-in path in the scene's free space, from its CameraPathHint.
Trajectory MakeCameraPath(const CameraPathHint& hint, const PathOptions& options);

// Frames a camera running at `rate_hz` takes along `path` (the first at its start time, none after its end).
int FramesAlong(const Trajectory& path, double rate_hz);

}  // namespace hdrslam
