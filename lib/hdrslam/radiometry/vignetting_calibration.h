// Vignetting calibration: the per-pixel attenuation map V(u) of eq. (1), from flat-field frames (a uniform
// surface under non-uniform, moving lighting) or from a posed RGB-D sequence of a static scene, both
// linearised with a known CRF (eq. (2)).
//
// Flat field: obs_k(u) = U(I_k(u)) / t_k = a_k (1 + b_k.u) V(u) per channel, a_k the frame's light level and b_k
// its linear lighting gradient (moving with the camera). A linear tilt of V is degenerate with the mean of
// the b_k, so the fit assumes mean_k(b_k) = 0: turn the camera (about its axis, or move around the sheet) so the
// gradient points in all directions over the frames; the residual tilt is the true gradients' mean. The joint
// Ceres fit runs on cells (8x8 px: 300k pixels x N frames unknowns per pixel would not fit a Schur solve
// comfortably and gain nothing, since the frame terms have 3 parameters); per-pixel V follows in closed form.
// Scene: log(U(I)/(t gain)) = log L_p + log V(u) for surface points p seen at several image positions, log V
// on a bilinear node grid with a second-difference prior, V's maximum fixed to 1.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <ceres/ceres.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam {

// ---------------------------------------------------------------------------------------------- inputs
struct FlatFieldFrame {
  cv::Mat rgb;             // CV_8UC3, RGB
  double exposure_ms = 0;  // > 0
  std::string source;      // file (and line) for messages
};

struct SceneFrame {
  cv::Mat rgb;                  // CV_8UC3, RGB
  cv::Mat depth_m;              // CV_32F metres, 0 = no depth; same size as rgb
  double exposure_ms = 0;       // > 0
  double gain = 1.0;            // linear sensor gain (exposure.txt)
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  std::string source;
};

// Reads a flat-field set: a list file (`path exposure_ms`) or a sequence directory (rgb.txt +
// exposure.txt). Everything is validated before pixels are read: missing or unreadable files, images of a
// different size than the first, non-positive exposures. Throws hdrslam::Error naming the file (and line).
std::vector<FlatFieldFrame> LoadFlatFieldFrames(const std::filesystem::path& list_or_directory);

// Reads a sequence directory for scene mode: every frame needs depth, a pose (groundtruth.txt) and an
// exposure (exposure.txt), all images the camera's size. `frame_stride` keeps every n-th frame.
// Throws hdrslam::Error naming the file (and line).
std::vector<SceneFrame> LoadSceneFrames(const std::filesystem::path& directory, CameraInfo* camera,
                                        int frame_stride = 1);

// The files a calibration reads from `input` (flat field: each listed frame; scene: every frame's colour and depth
// and camera.yaml's crf), from the list or the sequence's index alone, no pixels read: what no output may replace.
// Throws hdrslam::Error naming the file, as the loaders do (scene: `input` must be a sequence directory).
std::vector<std::filesystem::path> VignettingInputFiles(const std::filesystem::path& input, bool flat_field);

// --------------------------------------------------------------------------------------------- options
struct RadialModelOptions {
  bool enabled = true;    // also fit V(r) = s (1 + k1 r^2 + k2 r^4 + k3 r^6) for comparison
  int sample_step_px = 4; // fit to every n-th pixel of the map
  bool Check() const;
};

struct FlatFieldCalibrationOptions {
  int cell_size_px = 8;               // side of the cells of the joint Ceres fit, pixels
  double min_valid_fraction = 0.5;    // a cell counts in a frame if at least this share of its pixels is valid
  int min_frames_per_cell = 3;        // cells seen (unsaturated) in fewer frames are left out of the fit
  double cell_trim_fraction = 0.1;    // trimmed mean per cell: share dropped at each end
  bool fit_gradient = true;           // per-frame linear lighting gradient (else gain only)
  double noise_sigma = 0.01;          // expected relative noise of a cell mean (log units)
  double loss_scale = 3.0;            // Cauchy loss scale, in units of noise_sigma
  double gauge_weight = 1e3;          // weight of the gauge residual mean(log a) = mean(b) = 0
  int irls_iterations = 4;            // per-pixel robust mean: reweighting passes (Cauchy)
  double irls_scale = 2.385;          // Cauchy constant on the per-pixel noise estimate (95% efficiency)
  double normalize_sigma_px = 8.0;    // the map is divided by the maximum of its Gaussian-smoothed copy (pixels)
  int min_frames = 3;                 // fewer input frames are an error
  RadialModelOptions radial;
  ceres::Solver::Options solver = DefaultSolverOptions();
  bool Check() const;  // throws hdrslam::Error naming the field

  static ceres::Solver::Options DefaultSolverOptions();
};

struct SceneCalibrationOptions {
  int grid_spacing_px = 16;             // spacing of the log V nodes (bilinear in between), pixels
  int sample_step_px = 6;               // keyframe pixels sampled on this grid
  int keyframe_stride = 2;              // every n-th frame is a keyframe that seeds surface points
  int max_points = 20000;               // cap on surface points (evenly thinned)
  int max_observations_per_point = 40;  // a point is looked up in at most this many frames (evenly spread), so
                                        // that long sequences cost time and memory like short ones
  int min_observations = 3;             // a point needs this many frames (keyframe included)
  double min_position_spread_px = 8.0;  // ... seen at image positions at least this far apart
  double max_relative_gradient = 0.15;  // skip textured spots: |grad I| / I per pixel above this
  double depth_tolerance = 0.03;        // occlusion check: |z_pred - z_meas| <= tolerance * z
  int border_px = 2;                    // projections closer to the border are dropped
  double noise_sigma = 0.02;            // expected relative noise of one observation (log units)
  double loss_scale = 3.0;              // Cauchy loss scale, in units of noise_sigma
  double curvature_sigma = 4.0;         // smoothness: expected |d^2 log V / dx^2|, x normalised by the longer side
  RadialModelOptions radial;
  ceres::Solver::Options solver = FlatFieldCalibrationOptions::DefaultSolverOptions();
  bool Check() const;
};

// --------------------------------------------------------------------------------------------- results
struct RadialModel {
  double scale = 1, cx = 0, cy = 0, k1 = 0, k2 = 0, k3 = 0;  // centre in pixels, r by the half-diagonal
  double rms_difference = 0;  // RMS of (V_model - V_map) / V_map over the map
  cv::Mat Render(int width, int height) const;  // CV_32F, not normalised
};

struct ChannelSummary {
  double min = 0, max = 0;           // of the final map
  double corner_mean = 0;            // mean of the four corners
  double residual_rms = 0;           // RMS of the fit residuals (log units), after the robust fit
  int num_residuals = 0;
  int unobserved_pixels = 0;         // pixels filled from the coarse model (no valid sample)
  double gradient_rms = 0;           // flat field: RMS |b_k| of the frames (relative change per image side)
  double gradient_isotropy = 0;      // flat field: min/max eigenvalue of the b_k scatter (0 = one direction)
  double gauge_tilt_bound = 0;       // flat field: std. error of mean(b_k) had the directions been random, i.e.
                                     // the tilt of V the gauge may leave (evenly turned frames do far better)
  ceres::TerminationType termination = ceres::FAILURE;
  std::optional<RadialModel> radial;
};

struct FlatFieldFrameTerms {
  std::array<double, 3> gain{};        // a_k per channel (relative to the mean)
  std::array<double, 3> gradient_x{};  // bx_k per channel, relative change across the longer side
  std::array<double, 3> gradient_y{};
  int saturated_values = 0;  // channel values outside the CRF's valid range (a pixel counts up to 3 times)
};

struct VignettingCalibrationResult {
  bool ok = false;
  std::string message;       // why not ok, or notes
  std::string mode;          // "flat-field" | "scene"
  cv::Mat map;               // CV_32FC3 RGB, values in (0, 1], maximum 1
  std::array<ChannelSummary, 3> channels;
  std::vector<FlatFieldFrameTerms> frames;  // flat field only
  int num_frames = 0;
  int num_cells_or_points = 0;  // flat field: cells in the fit; scene: surface points
  double solve_seconds = 0, total_seconds = 0;
  std::string gauge;  // the gauge assumption, in words

  std::string BriefReport() const;
  nlohmann::json ToJson() const;  // the --report document (docs/formats.md)
};

// ----------------------------------------------------------------------------------------- calibrations
// Flat field: per-frame gain and gradient terms plus a cell-level V fitted jointly (robust, Ceres), then
// per-pixel V as the IRLS mean over the frames of U(I) / (t a_k (1 + b_k.u)). Throws hdrslam::Error for
// inconsistent inputs (sizes, exposures, fewer than options.min_frames frames).
VignettingCalibrationResult CalibrateVignettingFlatField(const std::vector<FlatFieldFrame>& frames,
                                                         const InverseResponse& crf,
                                                         const FlatFieldCalibrationOptions& options = {});

// Scene: surface points from keyframes (depth + pose), their observations in the other frames, jointly
// log radiance per point and log V on a bilinear grid with a second-difference prior.
VignettingCalibrationResult CalibrateVignettingFromScene(const std::vector<SceneFrame>& frames,
                                                         const CameraInfo& camera, const InverseResponse& crf,
                                                         const SceneCalibrationOptions& options = {});

// The naive baseline of the benchmark: per-pixel mean of U(I) / t divided by the frame's mean, no gradient
// terms, normalised to maximum 1.
cv::Mat NaiveFlatFieldMap(const std::vector<FlatFieldFrame>& frames, const InverseResponse& crf);

// Fits the radial polynomial to one channel (CV_32F) of a map.
RadialModel FitRadialModel(const cv::Mat& plane, const RadialModelOptions& options);

// RMS of (estimate - truth) / truth per channel, over all pixels (CV_32FC3 both).
std::array<double, 3> RmsRelativeError(const cv::Mat& estimate, const cv::Mat& truth);

}  // namespace hdrslam
