// Exposure controllers: each frame they look at what the camera returned and choose the next request.
// `fixed` and `auto` (an emulation of a camera's built-in auto exposure) live here; the paper's map-aware
// controller (eq. 6) implements the same interface in the SLAM module.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "hdrslam/capture/source.h"

namespace hdrslam {

class ExposureController {
 public:
  virtual ~ExposureController() = default;
  virtual std::string name() const = 0;
  // The request for the first frame.
  virtual ExposureRequest Initial(const SourceInfo& source) = 0;
  // The request for the frame after `frame` (which carries the exposure actually used).
  virtual ExposureRequest Next(const CapturedFrame& frame, const SourceInfo& source) = 0;
};

struct FixedControllerOptions {
  double exposure_ms = 10.0;
  double gain = 1.0;
  bool Check() const;
};

enum class MeteringMode { kMean, kMedian };
const char* ToString(MeteringMode mode);
MeteringMode MeteringModeFromString(const std::string& name);

// A camera's auto exposure: meter the frame (mean or median of the green level, optionally without the 1-pixel border),
// and move the exposure toward the value that would put the metric at the target, by a damped step in log
// exposure (real cameras converge over several frames and do not react to small changes). Exposure is
// preferred over gain: gain rises only once the exposure reaches max_exposure_ms.
struct AutoControllerOptions {
  double target_level = 110.0;    // 8-bit level the metric is steered to
  MeteringMode metering = MeteringMode::kMean;
  double damping = 0.5;           // fraction of the log-exposure correction applied per frame, (0, 1]
  double dead_band = 0.04;        // |log(target / metric)| below this: no change
  double max_step = 1.0;          // |log step| per frame at most (a factor e)
  double initial_exposure_ms = 10.0;
  double max_exposure_ms = 33.0;  // cap below the source's limit (motion blur), like real cameras
  bool ignore_border = true;      // meter without the outermost 1-pixel ring (often dark or garbage on sensors)
  bool Check() const;
};

// A fixed exposure schedule, cycled frame by frame (e.g. 5, 20, 80 ms: the alternating exposures HDR video
// cameras use, and a controller-free baseline for the map-aware controller).
struct ScheduleControllerOptions {
  std::vector<double> exposures_ms = {5.0, 20.0, 80.0};
  double gain = 1.0;
  bool Check() const;
};

std::unique_ptr<ExposureController> MakeFixedController(const FixedControllerOptions& options);
std::unique_ptr<ExposureController> MakeScheduleController(const ScheduleControllerOptions& options);
std::unique_ptr<ExposureController> MakeAutoController(const AutoControllerOptions& options);

}  // namespace hdrslam
