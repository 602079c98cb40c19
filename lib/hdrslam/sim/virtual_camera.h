// A virtual RGB-D camera over a synthetic scene: the image formation of eq. (1) run forward. Per pixel
// x = gain * t_ms * V(u) * L(u) (scene.h units), shot + read noise (electrons, seeded), the response curve,
// 8-bit quantisation with saturation at both ends; optional motion blur over the exposure interval; depth
// with axial noise growing with depth squared, quantisation, and holes at grazing angles and out of range.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>
#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/sim/scene.h"

namespace hdrslam {

// The forward response y = f_c(x) the sensor applies: an analytic model, or a measured inverse response
// (CRF file) inverted by interpolation between levels, x then in the file's units (U = 1 at valid_max).
class SensorResponse {
 public:
  static SensorResponse FromModel(const CameraResponseModel& model);
  static SensorResponse FromInverse(const InverseResponse& inverse);
  double Forward(int channel, double x) const;  // x >= 0 -> y in [0, 1] (times 255 = level before rounding)
  // The true CRF as a file would hold it (normalised to 1 at valid_max, like every CRF file).
  InverseResponse ToInverseResponse() const;
  // x of a channel that maps to level `level` (for choosing exposures): Forward(c, x) = level / 255. The level
  // is clamped to [0, 255]; +inf where an unbounded model never reaches it (255 on an s-curve).
  double ExposureForLevel(int channel, double level) const;

 private:
  std::optional<CameraResponseModel> model_;
  std::optional<InverseResponse> inverse_;
};

struct SensorNoiseOptions {
  bool enabled = true;
  double electrons_at_unit = 2000.0;  // electrons collected at x = 1 with gain 1 (shot noise ~ sqrt)
  double read_noise_electrons = 4.0;  // Gaussian, before the gain
  bool Check() const;
};

// Kinect-like structured-light depth (Nguyen et al. 2012: sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 m).
struct DepthNoiseOptions {
  bool enabled = true;  // false: the exact depth, quantised (no noise, dropouts, range or angle holes)
  double min_range_m = 0.4;           // closer: hole
  double max_range_m = 5.0;           // farther: hole
  double sigma_base_m = 0.0012;       // axial noise sigma(z) = base + quadratic * (z - offset)^2
  double sigma_quadratic_per_m = 0.0019;
  double sigma_offset_m = 0.4;
  double max_incidence_deg = 75.0;    // angle between the viewing ray and the normal above this: hole
  double dropout_probability = 0.002; // random isolated holes
  bool Check() const;
};

struct ExposureLimits {
  double min_exposure_ms = 0.05;
  double max_exposure_ms = 100.0;
  double min_gain = 1.0;
  double max_gain = 8.0;
  bool Check() const;
};

struct MotionBlurOptions {
  bool enabled = false;
  double subframe_ms = 4.0;  // one render per this much exposure time ...
  int max_subframes = 8;     // ... at most this many, averaged in linear radiance
  bool Check() const;
};

// A span in which the sensor delivers nothing (a hand over the lens, a stalled link), for tracking-loss tests:
// colour and depth all zero for shots whose timestamp t satisfies start <= t - path start < start + duration;
// the shot still reports its exposure, gain and true pose.
struct Blackout {
  double start_s = 0.0;     // seconds after the path's first keyframe
  double duration_s = 0.0;  // seconds, > 0
  bool Contains(double seconds_after_start) const {
    return seconds_after_start >= start_s && seconds_after_start < start_s + duration_s;
  }
};

struct VirtualCameraOptions {
  CameraInfo camera;  // intrinsics, distortion, depth_scale of the depth PNGs
  ExposureLimits limits;
  SensorNoiseOptions noise;
  DepthNoiseOptions depth;
  MotionBlurOptions motion_blur;
  RenderOptions render;
  std::vector<Blackout> blackouts;  // none by default
  std::uint64_t seed = 1;  // noise of a shot depends on (seed, timestamp, exposure), not on call order
  bool Check() const;
};

struct VirtualShot {
  double timestamp = 0.0;    // middle of the exposure, seconds
  double exposure_ms = 0.0;  // actually used (the request clamped to the limits)
  double gain = 1.0;         // actually used
  cv::Mat rgb;               // CV_8UC3, RGB
  cv::Mat depth;             // CV_16U, camera.depth_scale units, 0 = no measurement
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();  // at `timestamp`
  RenderedView truth;        // the noise-free render at `timestamp` (radiance before vignetting)
};

class VirtualCamera {
 public:
  VirtualCamera(std::shared_ptr<const Scene> scene, Trajectory path, SensorResponse response,
                VignettingMap vignetting, VirtualCameraOptions options);

  // Renders and exposes one frame; exposure and gain outside the limits are clamped (and logged).
  VirtualShot Capture(double timestamp, double exposure_ms, double gain = 1.0) const;

  const Scene& scene() const { return *scene_; }
  const Trajectory& path() const { return path_; }
  const SensorResponse& response() const { return response_; }
  const VignettingMap& vignetting() const { return vignetting_; }
  const VirtualCameraOptions& options() const { return options_; }

 private:
  std::shared_ptr<const Scene> scene_;
  Trajectory path_;
  SensorResponse response_;
  VignettingMap vignetting_;
  VirtualCameraOptions options_;
  ViewRenderer renderer_;
};

// The sensor alone (no rendering), for tests and the other simulators: radiance CV_32FC3 (map scale) seen
// with the given exposure and gain -> CV_8UC3 RGB levels.
// An empty vignetting map means none. Rows run in parallel on `num_threads` (0 = all cores); the result
// does not depend on the thread count.
cv::Mat FormColourImage(const cv::Mat& radiance, double exposure_ms, double gain, const SensorResponse& response,
                        const VignettingMap& vignetting, const SensorNoiseOptions& noise, std::uint64_t seed,
                        int num_threads = 0);
// Depth sensor alone: the render's depth and normals -> CV_16U in depth_scale units.
cv::Mat FormDepthImage(const RenderedView& view, const CameraInfo& camera, const DepthNoiseOptions& noise,
                       std::uint64_t seed, int num_threads = 0);
// The axial noise sigma of DepthNoiseOptions at depth z (metres).
double DepthSigma(const DepthNoiseOptions& noise, double depth_m);

// The seed of one shot's noise stream (splitmix64 of the inputs): the same (seed, timestamp, exposure_ms,
// stream) always gives the same noise, whatever was captured before. Streams: 0 colour, 1 depth.
std::uint64_t ShotSeed(std::uint64_t seed, double timestamp, double exposure_ms, int stream);

}  // namespace hdrslam
