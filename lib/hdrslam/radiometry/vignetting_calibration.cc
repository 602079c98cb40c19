// The vignetting calibrations' options and reports, and the helpers the flat-field and the scene calibrations
// share (vignetting_calibration_internal.h). The calibrations themselves: vignetting_flat_field.cc and
// vignetting_scene.cc; the radial model: vignetting_radial.cc.
#include "hdrslam/radiometry/vignetting_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/imgproc.hpp>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/radiometry/vignetting_calibration_internal.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace vignetting_internal {

LinearTable MakeLinearTable(const InverseResponse& crf) {
  LinearTable table{};
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < 256; ++i)
      table[c][i] = crf.IsValidLevel(i) && crf(c, i) > 0.0 ? static_cast<float>(crf(c, i)) : kInvalid;
  return table;
}

// Mean after dropping `trim` of the values at each end.
double TrimmedMean(std::vector<double>& values, double trim) {
  std::sort(values.begin(), values.end());
  const std::size_t drop = static_cast<std::size_t>(trim * values.size());
  double sum = 0.0;
  for (std::size_t i = drop; i < values.size() - drop; ++i) sum += values[i];
  return sum / static_cast<double>(values.size() - 2 * drop);
}

// Robust location of `values` (ratios near m): median, then Cauchy IRLS with scale `scale` (relative).
double IrlsMean(std::vector<double>& values, double median, double scale, int iterations) {
  double m = median;
  for (int it = 0; it < iterations; ++it) {
    double sw = 0.0, swv = 0.0;
    for (double v : values) {
      const double r = (v - m) / (m * scale);
      const double w = 1.0 / (1.0 + r * r);
      sw += w;
      swv += w * v;
    }
    if (sw <= 0.0) break;
    m = swv / sw;
  }
  return m;
}

// Fills pixels of `plane` where `valid` is 0 with the mean of valid 4-neighbours, growing inwards.
void FillHoles(cv::Mat& plane, cv::Mat& valid) {
  for (int pass = 0; pass < plane.rows + plane.cols; ++pass) {
    cv::Mat next_valid = valid.clone();
    int remaining = 0;
    for (int y = 0; y < plane.rows; ++y)
      for (int x = 0; x < plane.cols; ++x) {
        if (valid.at<uchar>(y, x)) continue;
        double sum = 0.0;
        int n = 0;
        const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
        for (int i = 0; i < 4; ++i) {
          const int xx = x + dx[i], yy = y + dy[i];
          if (xx < 0 || yy < 0 || xx >= plane.cols || yy >= plane.rows || !valid.at<uchar>(yy, xx)) continue;
          sum += plane.at<float>(yy, xx);
          ++n;
        }
        if (n > 0) {
          plane.at<float>(y, x) = static_cast<float>(sum / n);
          next_valid.at<uchar>(y, x) = 1;
        } else {
          ++remaining;
        }
      }
    valid = next_valid;
    if (remaining == 0) return;
  }
}

// Divides each channel by the maximum of its lightly smoothed copy (so single noisy pixels do not set the
// scale) and clamps to (0, 1].
cv::Mat NormalizeMap(const std::vector<cv::Mat>& planes, double sigma_px) {
  std::vector<cv::Mat> out(3);
  for (int c = 0; c < 3; ++c) {
    cv::Mat smoothed;
    if (sigma_px > 0.0)
      cv::GaussianBlur(planes[c], smoothed, cv::Size(), sigma_px, sigma_px, cv::BORDER_REPLICATE);
    else
      smoothed = planes[c];
    double max_value = 0.0;
    cv::minMaxLoc(smoothed, nullptr, &max_value);
    HDRSLAM_CHECK(max_value > 0.0 && std::isfinite(max_value), "vignetting fit produced no positive values");
    out[c] = planes[c] / max_value;
    cv::max(out[c], VignettingMap::kMinFactor, out[c]);
    cv::min(out[c], 1.0f, out[c]);
  }
  cv::Mat map;
  cv::merge(out, map);
  return map;
}

void Summarise(const cv::Mat& map, std::array<ChannelSummary, 3>& channels) {
  std::vector<cv::Mat> planes;
  cv::split(map, planes);
  for (int c = 0; c < 3; ++c) {
    cv::minMaxLoc(planes[c], &channels[c].min, &channels[c].max);
    const int w = map.cols - 1, h = map.rows - 1;
    channels[c].corner_mean = 0.25 * (planes[c].at<float>(0, 0) + planes[c].at<float>(0, w) +
                                      planes[c].at<float>(h, 0) + planes[c].at<float>(h, w));
  }
}

void FitRadialModels(const cv::Mat& map, const RadialModelOptions& options, std::array<ChannelSummary, 3>& channels) {
  if (!options.enabled) return;
  std::vector<cv::Mat> planes;
  cv::split(map, planes);
  for (int c = 0; c < 3; ++c) channels[c].radial = FitRadialModel(planes[c], options);
}

double ResidualRms(ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& ids, double sigma) {
  if (ids.empty()) return 0.0;
  ceres::Problem::EvaluateOptions evaluate;
  evaluate.residual_blocks = ids;
  evaluate.apply_loss_function = false;
  std::vector<double> residuals;
  problem.Evaluate(evaluate, nullptr, &residuals, nullptr, nullptr);
  double sum = 0.0;
  for (double r : residuals) sum += r * r;
  return sigma * std::sqrt(sum / residuals.size());
}

std::string SolveChannel(ceres::Problem& problem, ceres::Solver::Options options,
                         std::shared_ptr<ceres::ParameterBlockOrdering> ordering,
                         const std::vector<ceres::ResidualBlockId>& ids, double sigma, const char* mode, int c,
                         ChannelSummary& channel) {
  options.linear_solver_ordering = std::move(ordering);
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  spdlog::debug("{} {}: {}", mode, ChannelName(c), summary.BriefReport());
  channel.termination = summary.termination_type;
  channel.residual_rms = ResidualRms(problem, ids, sigma);
  channel.num_residuals = static_cast<int>(ids.size());
  if (summary.termination_type != ceres::FAILURE) return "";
  return fmt::format("channel {}: solver failed: {}", ChannelName(c), summary.message);
}

void CheckFrameSizes(const std::vector<cv::Size>& sizes, const std::vector<std::string>& sources) {
  for (std::size_t k = 1; k < sizes.size(); ++k)
    HDRSLAM_CHECK(sizes[k] == sizes[0], "{}: image size {}x{} differs from {}x{} of {}", sources[k], sizes[k].width,
                  sizes[k].height, sizes[0].width, sizes[0].height, sources[0]);
}

std::string StackLocation(const ExposureStack& stack, const StackImage& image) {
  return image.line > 0 ? FormatLocation(stack.source, image.line, image.path.string()) : image.path.string();
}

}  // namespace vignetting_internal

// ------------------------------------------------------------------------------------------------ options
ceres::Solver::Options FlatFieldCalibrationOptions::DefaultSolverOptions() {
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_SCHUR;
  solver.max_num_iterations = 50;
  solver.function_tolerance = 1e-6;
  // One thread: Ceres sums residual blocks per thread in whatever order the threads claim them, so more
  // threads change the fit in its last bits from run to run (docs/hardening.md, "Determinism").
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  return solver;
}

bool RadialModelOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(RadialModelOptions, sample_step_px, 1);
  return true;
}

bool FlatFieldCalibrationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(FlatFieldCalibrationOptions, cell_size_px, 1, 256);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(FlatFieldCalibrationOptions, min_valid_fraction, 0, 1);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldCalibrationOptions, min_frames_per_cell, 1);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(FlatFieldCalibrationOptions, cell_trim_fraction, 0, 0.5);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldCalibrationOptions, noise_sigma, 0);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldCalibrationOptions, loss_scale, 0);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldCalibrationOptions, gauge_weight, 0);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldCalibrationOptions, irls_iterations, 0);
  HDRSLAM_CHECK_OPTION_GT(FlatFieldCalibrationOptions, irls_scale, 0);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldCalibrationOptions, normalize_sigma_px, 0);
  HDRSLAM_CHECK_OPTION_GE(FlatFieldCalibrationOptions, min_frames, 2);
  radial.Check();
  std::string why;
  HDRSLAM_CHECK(solver.IsValid(&why), "FlatFieldCalibrationOptions.solver: {}", why);
  return true;
}

bool SceneCalibrationOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, grid_spacing_px, 2);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, sample_step_px, 1);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, keyframe_stride, 1);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, max_points, 1);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, min_observations, 2);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, max_observations_per_point, min_observations);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, min_position_spread_px, 0);
  HDRSLAM_CHECK_OPTION_GT(SceneCalibrationOptions, max_relative_gradient, 0);
  HDRSLAM_CHECK_OPTION_IN_OPEN(SceneCalibrationOptions, depth_tolerance, 0, 1);
  HDRSLAM_CHECK_OPTION_GE(SceneCalibrationOptions, border_px, 1);
  HDRSLAM_CHECK_OPTION_GT(SceneCalibrationOptions, noise_sigma, 0);
  HDRSLAM_CHECK_OPTION_GT(SceneCalibrationOptions, loss_scale, 0);
  HDRSLAM_CHECK_OPTION_GT(SceneCalibrationOptions, curvature_sigma, 0);
  radial.Check();
  std::string why;
  HDRSLAM_CHECK(solver.IsValid(&why), "SceneCalibrationOptions.solver: {}", why);
  return true;
}

// ---------------------------------------------------------------------------------------------- reports
std::string VignettingCalibrationResult::BriefReport() const {
  if (!ok) return fmt::format("{} vignetting calibration failed: {}", mode, message);
  return fmt::format("{} vignetting: {} frames, {} {}, corners R {:.3f} G {:.3f} B {:.3f} of the maximum, "
                     "residual RMS {:.4f}/{:.4f}/{:.4f}, {:.2f} s",
                     mode, num_frames, num_cells_or_points, mode == "scene" ? "points" : "cells",
                     channels[0].corner_mean, channels[1].corner_mean, channels[2].corner_mean,
                     channels[0].residual_rms, channels[1].residual_rms, channels[2].residual_rms, total_seconds);
}

nlohmann::json VignettingCalibrationResult::ToJson() const {
  nlohmann::json report;
  report["mode"] = mode;
  report["ok"] = ok;
  report["message"] = message;
  report["gauge"] = gauge;
  report["num_frames"] = num_frames;
  report[mode == "scene" ? "num_points" : "num_cells"] = num_cells_or_points;
  report["solve_seconds"] = solve_seconds;
  report["total_seconds"] = total_seconds;
  if (!map.empty()) report["size"] = {map.cols, map.rows};
  for (int c = 0; c < 3; ++c) {
    const ChannelSummary& s = channels[c];
    nlohmann::json channel = {{"min", s.min},
                              {"max", s.max},
                              {"corner_mean", s.corner_mean},
                              {"residual_rms", s.residual_rms},
                              {"num_residuals", s.num_residuals},
                              {"unobserved_pixels", s.unobserved_pixels},
                              {"solver_termination", ceres::TerminationTypeToString(s.termination)}};
    if (mode == "flat-field") {
      channel["gradient_rms"] = s.gradient_rms;
      channel["gradient_isotropy"] = s.gradient_isotropy;
      channel["gauge_tilt_bound"] = s.gauge_tilt_bound;
    }
    if (s.radial)
      channel["radial_model"] = {{"scale", s.radial->scale}, {"centre_px", {s.radial->cx, s.radial->cy}},
                                 {"k", {s.radial->k1, s.radial->k2, s.radial->k3}},
                                 {"rms_difference", s.radial->rms_difference}};
    report["channels"][ChannelName(c)] = channel;
  }
  for (const FlatFieldFrameTerms& f : frames)
    report["frames"].push_back({{"gain", f.gain},
                                {"gradient_x", f.gradient_x},
                                {"gradient_y", f.gradient_y},
                                {"saturated_values", f.saturated_values}});
  return report;
}

std::vector<std::filesystem::path> VignettingInputFiles(const std::filesystem::path& input, bool flat_field) {
  std::vector<std::filesystem::path> files;
  if (flat_field) {
    for (const StackImage& image : ReadExposureStack(input).images) files.push_back(image.path);
    return files;
  }
  if (!std::filesystem::is_directory(input)) ThrowFileError(input, "not a sequence directory");
  SequenceReadOptions read_options;
  read_options.require_depth = true;
  const Sequence sequence = ReadSequence(input, read_options);
  for (const SequenceFrame& frame : sequence.frames) {
    files.push_back(frame.rgb);
    if (frame.depth) files.push_back(*frame.depth);
  }
  if (sequence.camera.crf) files.push_back(*sequence.camera.crf);
  return files;
}

}  // namespace hdrslam
