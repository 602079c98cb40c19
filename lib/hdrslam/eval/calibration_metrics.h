// Calibration errors against ground truth. A response is known only up to one scale per channel, so each
// channel of the candidate is scaled by the least-squares factor onto the truth before comparing.
#pragma once

#include <algorithm>
#include <array>
#include <string>

#include "hdrslam/radiometry/response.h"

namespace hdrslam {

struct CrfError {
  std::array<double, 3> max_relative{};  // max |s U_c - U_true| over the levels, / (U_true(hi) - U_true(lo))
  std::array<double, 3> rms_relative{};  // RMS of the same
  std::array<double, 3> scale{};         // fitted per-channel scale s
  double worst() const { return std::max({max_relative[0], max_relative[1], max_relative[2]}); }
  std::string BriefReport() const;
};

// Compares tables of linear inverse response values over levels [lo, hi] (inclusive).
CrfError CompareInverseResponse(const InverseResponse::Table& candidate, const InverseResponse::Table& truth,
                                int lo = 5, int hi = 250);

}  // namespace hdrslam
