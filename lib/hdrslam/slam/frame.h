// Preprocessing of one RGB-D frame (section 4.1): lens undistortion, radiometric rectification (eq. 2) with the
// per-pixel colour state, the radiometric confidence of every valid pixel, depth filtering, and a 3-level pyramid
// of vertex, normal and intensity maps for tracking.
#pragma once

#include <array>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "hdrslam/geometry/intrinsics.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"

namespace hdrslam {

inline constexpr int kPyramidLevels = 3;

// One pyramid level of a frame (level 0 is full resolution).
struct FrameLevel {
  Intrinsics intrinsics;
  cv::Mat depth;      // CV_32F metres along the optical axis, bilaterally filtered; 0 = no depth
  cv::Mat vertex;     // CV_32FC3 camera-frame points (metres); z = 0 where there is no depth
  cv::Mat normal;     // CV_32FC3 unit normals facing the camera; (0, 0, 0) where unknown
  cv::Mat intensity;  // CV_32F photometric-term input: log2 luminance of the rectified radiance; NaN where the
                      // colour is not valid (saturated), so saturated pixels never enter the photometric term
};

// What the camera delivered for one frame (any reader: sequence directory, TUM, .klg, a live source).
struct RgbdInput {
  int index = 0;            // frame number in the sequence
  double timestamp = 0.0;   // seconds
  cv::Mat rgb;              // CV_8UC3, RGB, raw (distorted) image
  cv::Mat depth;            // CV_16U in depth_scale units per metre, registered to rgb; 0 = none
  double depth_scale = 5000.0;
  std::optional<double> exposure_ms;  // unknown for auto-exposure recordings
  double gain = 1.0;
};

struct Frame {
  int index = 0;
  double timestamp = 0.0;
  double exposure_ms = 1.0;     // the exposure used for rectification (1 when unknown: radiance up to a scale)
  double gain = 1.0;
  bool exposure_known = true;
  std::array<FrameLevel, kPyramidLevels> levels;
  // Full resolution, undistorted:
  cv::Mat rgb;            // CV_8UC3 raw levels (the LDR baseline averages these)
  cv::Mat radiance;       // CV_32FC3 linear radiance at map scale (eq. 2); 0 where the state is not valid
  cv::Mat state;          // CV_8U ColourState (hdr_colour.h)
  cv::Mat colour_weight;  // CV_32F radiometric confidence of the radiance (inverse variance); 0 where not valid

  const Intrinsics& intrinsics() const { return levels[0].intrinsics; }
};

struct PreprocessOptions {
  float min_depth_m = 0.3f;              // depth outside [min, max] is dropped
  float max_depth_m = 4.0f;
  int bilateral_diameter = 5;            // pixels; the depth filter used for vertex and normal maps
  float bilateral_sigma_depth_m = 0.03f;
  float bilateral_sigma_pixels = 4.5f;
  float max_depth_jump = 0.05f;          // relative depth step per pixel beyond which no normal is formed
  // Level-0 normals from differences over this many pixels (coarser levels: 1): per-pixel depth noise of a few
  // mm at 3 m makes one-pixel differences too noisy for the ICP normal gate. 3 rather than 2: fusion makes fewer
  // duplicate surfels from noisy normals, which gives cleaner colour and tracking (docs/reconstruct.md, "Normal
  // gate").
  int normal_baseline_px = 3;
  // Sensor noise model of the radiometric confidence (Kirk and Andersen 2006): the variance of a level I is
  // read_noise^2 + shot_noise * U(I) / U(valid_max) * 255 (in squared levels), propagated through U.
  float read_noise_levels = 1.0f;
  float shot_noise_levels = 0.5f;
  // false: the LDR baseline (ElasticFusion's colour): no eq. (2), `radiance` holds the raw 8-bit levels as
  // floats, every pixel is valid with confidence 1, and the intensity is the log2 luminance of the levels.
  bool rectify = true;
  int num_threads = 0;                   // 0 = all cores
  bool Check() const;
};

// Built once per sequence: undistortion maps, the vignetting map in undistorted geometry, the CRF.
class Preprocessor {
 public:
  // Throws hdrslam::Error if the CRF or vignetting does not fit the camera (wrong size).
  Preprocessor(const CameraInfo& camera, const InverseResponse& crf, const VignettingMap& vignetting,
               const PreprocessOptions& options = {});
  // The constructor's checks alone (camera, options, vignetting size, a size the pyramid can halve), without
  // building the remap tables: throws hdrslam::Error with the constructor's message.
  static void CheckInputs(const CameraInfo& camera, const VignettingMap& vignetting, const PreprocessOptions& options);
  // Throws hdrslam::Error if the images do not match the camera's size or type.
  Frame Process(const RgbdInput& input) const;
  const Intrinsics& intrinsics() const { return intrinsics_; }
  const InverseResponse& crf() const { return crf_; }

 private:
  CameraInfo camera_;
  Intrinsics intrinsics_;
  InverseResponse crf_;
  VignettingMap vignetting_;           // in undistorted geometry; empty = none
  cv::Mat undistort_x_, undistort_y_;  // CV_32F remap tables (undistorted pixel -> raw pixel); empty without distortion
  PreprocessOptions options_;
  std::array<std::array<float, 256>, 3> weight_lut_{};  // inverse variance of U per channel and level
  float weight_reference_ = 1.0f;
};

}  // namespace hdrslam
