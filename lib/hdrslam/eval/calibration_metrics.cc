#include "hdrslam/eval/calibration_metrics.h"

#include <algorithm>
#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"

namespace hdrslam {

CrfError CompareInverseResponse(const InverseResponse::Table& candidate, const InverseResponse::Table& truth, int lo,
                                int hi) {
  HDRSLAM_CHECK(lo >= 0 && hi < InverseResponse::kLevels && lo < hi, "crf error: bad level range [{}, {}]", lo, hi);
  CrfError error;
  for (int c = 0; c < 3; ++c) {
    double cross = 0.0, norm = 0.0;
    for (int i = lo; i <= hi; ++i) {
      cross += candidate[c][i] * truth[c][i];
      norm += candidate[c][i] * candidate[c][i];
    }
    const double scale = norm > 0.0 ? cross / norm : 0.0;
    const double range = truth[c][hi] - truth[c][lo];
    double worst = 0.0, sum = 0.0;
    for (int i = lo; i <= hi; ++i) {
      const double e = std::abs(scale * candidate[c][i] - truth[c][i]) / range;
      worst = std::max(worst, e);
      sum += e * e;
    }
    error.scale[c] = scale;
    error.max_relative[c] = worst;
    error.rms_relative[c] = std::sqrt(sum / (hi - lo + 1));
  }
  return error;
}

std::string CrfError::BriefReport() const {
  return fmt::format("max error R {:.3f}% G {:.3f}% B {:.3f}% of range (RMS {:.3f}% {:.3f}% {:.3f}%)",
                     100 * max_relative[0], 100 * max_relative[1], 100 * max_relative[2], 100 * rms_relative[0],
                     100 * rms_relative[1], 100 * rms_relative[2]);
}

}  // namespace hdrslam
