// Request clamping, shared by every source and the recorder, so "clamped" means the same everywhere.
#include "hdrslam/capture/source.h"

#include <algorithm>
#include <cmath>

#include "hdrslam/util/error.h"

namespace hdrslam {

ExposureRequest ClampRequest(const ExposureRequest& request, const SourceInfo& info, bool* clamped) {
  HDRSLAM_CHECK(std::isfinite(request.exposure_ms) && request.exposure_ms > 0.0,
                "exposure request: exposure_ms must be finite and > 0 (got {})", request.exposure_ms);
  HDRSLAM_CHECK(std::isfinite(request.gain) && request.gain > 0.0,
                "exposure request: gain must be finite and > 0 (got {})", request.gain);
  ExposureRequest result;
  result.exposure_ms = std::clamp(request.exposure_ms, info.min_exposure_ms, info.max_exposure_ms);
  result.gain = std::clamp(request.gain, info.min_gain, info.max_gain);
  if (clamped) *clamped = result.exposure_ms != request.exposure_ms || result.gain != request.gain;
  return result;
}

}  // namespace hdrslam
