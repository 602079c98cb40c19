// Calibration errors against ground truth. A response is known only up to one scale per channel, so each
// channel of the candidate is scaled by the least-squares factor onto the truth before comparing.
#pragma once

#include <algorithm>
#include <array>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"

namespace hdrslam {

struct CrfError {
  std::array<double, 3> max_relative{};  // max |s U_c - U_true| over the levels, / (U_true(hi) - U_true(lo))
  std::array<double, 3> rms_relative{};  // RMS of the same
  std::array<double, 3> scale{};         // fitted per-channel scale s
  int lo = 0, hi = 0;                    // the levels compared, inclusive
  double worst() const { return std::max({max_relative[0], max_relative[1], max_relative[2]}); }
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

// Compares tables of linear inverse response values over levels [lo, hi] (inclusive).
CrfError CompareInverseResponse(const InverseResponse::Table& candidate, const InverseResponse::Table& truth,
                                int lo = 5, int hi = 250);
// Two responses over the levels both call valid: [max(valid_min), min(valid_max)]; throws hdrslam::Error when
// fewer than 2 levels are valid in both.
CrfError CompareInverseResponse(const InverseResponse& candidate, const InverseResponse& truth);

// Vignetting maps are normalised to maximum 1 (docs/formats.md), so no scale is fitted.
struct VignettingError {
  std::array<double, 3> rms_relative{};  // per-pixel RMS of (candidate - truth) / truth
  std::array<double, 3> max_relative{};  // max |candidate - truth| / truth
  std::array<double, 3> rms_absolute{};  // per-pixel RMS of candidate - truth (factors in (0, 1])
  int width = 0, height = 0;
  cv::Mat relative;                      // CV_32FC3 (candidate - truth) / truth, for a heat map
  double worst_rms() const { return std::max({rms_relative[0], rms_relative[1], rms_relative[2]}); }
  std::string BriefReport() const;
  nlohmann::json ToJson() const;  // all but the map
};

// Throws hdrslam::Error unless both maps have the same size.
VignettingError CompareVignetting(const VignettingMap& candidate, const VignettingMap& truth);

}  // namespace hdrslam
