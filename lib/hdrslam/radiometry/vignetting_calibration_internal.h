// What the flat-field and the scene vignetting calibrations share (radiometry/vignetting_calibration.h):
// linearisation tables, robust means, hole filling, normalisation and the per-channel summaries. Internal to
// radiometry/ (vignetting_calibration.cc, vignetting_flat_field.cc, vignetting_scene.cc).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <ceres/ceres.h>
#include <opencv2/core.hpp>

#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting_calibration.h"

namespace hdrslam::vignetting_internal {

constexpr float kInvalid = -1.0f;

// U_c(level) for valid levels, kInvalid for under- and overexposed ones (excluded everywhere).
using LinearTable = std::array<std::array<float, 256>, 3>;
LinearTable MakeLinearTable(const InverseResponse& crf);

// Mean after dropping `trim` of the values at each end.
double TrimmedMean(std::vector<double>& values, double trim);
// Robust location of `values` (ratios near m): median, then Cauchy IRLS with scale `scale` (relative).
double IrlsMean(std::vector<double>& values, double median, double scale, int iterations);
// Fills pixels of `plane` where `valid` is 0 with the mean of valid 4-neighbours, growing inwards.
void FillHoles(cv::Mat& plane, cv::Mat& valid);
// Divides each channel by the maximum of its lightly smoothed copy (so single noisy pixels do not set the
// scale) and clamps to (0, 1].
cv::Mat NormalizeMap(const std::vector<cv::Mat>& planes, double sigma_px);
// Per-channel minimum, maximum and corner mean of a map.
void Summarise(const cv::Mat& map, std::array<ChannelSummary, 3>& channels);
// The radial model of each channel, when options.enabled.
void FitRadialModels(const cv::Mat& map, const RadialModelOptions& options, std::array<ChannelSummary, 3>& channels);
// RMS of the residual blocks `ids` without their loss, times `sigma`.
double ResidualRms(ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& ids, double sigma);
// Solves one channel's problem with `options` and `ordering`, logs the summary under `mode`, and records the
// termination, the residual RMS of `ids` (ResidualRms) and their count in `channel`. Returns "" on success, else
// the failure message ("channel R: solver failed: ...").
std::string SolveChannel(ceres::Problem& problem, ceres::Solver::Options options,
                         std::shared_ptr<ceres::ParameterBlockOrdering> ordering,
                         const std::vector<ceres::ResidualBlockId>& ids, double sigma, const char* mode, int c,
                         ChannelSummary& channel);
// Throws naming the first source whose size differs from the first one's.
void CheckFrameSizes(const std::vector<cv::Size>& sizes, const std::vector<std::string>& sources);
// "list.txt:12: image.png" for an image named by a list file, else the image's path.
std::string StackLocation(const ExposureStack& stack, const StackImage& image);

}  // namespace hdrslam::vignetting_internal
