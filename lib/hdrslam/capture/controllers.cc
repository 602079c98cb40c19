// The fixed controller and an emulation of a camera's built-in auto exposure (meter, damped log step,
// exposure before gain), the baselines the paper's map-aware controller is compared with.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "hdrslam/capture/controller.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

// A metric at or above this level means the frame is (nearly) saturated: its true brightness is unknown,
// so the correction is at least a halving.
constexpr double kSaturatedMetric = 250.0;

class FixedController final : public ExposureController {
 public:
  explicit FixedController(const FixedControllerOptions& options) : options_(options) { options_.Check(); }
  std::string name() const override { return "fixed"; }
  ExposureRequest Initial(const SourceInfo&) override { return {options_.exposure_ms, options_.gain}; }
  ExposureRequest Next(const CapturedFrame&, const SourceInfo&) override {
    return {options_.exposure_ms, options_.gain};
  }

 private:
  FixedControllerOptions options_;
};

class ScheduleController final : public ExposureController {
 public:
  explicit ScheduleController(const ScheduleControllerOptions& options) : options_(options) { options_.Check(); }
  std::string name() const override { return "schedule"; }
  ExposureRequest Initial(const SourceInfo&) override {
    next_ = 0;
    return Take();
  }
  ExposureRequest Next(const CapturedFrame&, const SourceInfo&) override { return Take(); }

 private:
  ExposureRequest Take() {
    const ExposureRequest request{options_.exposures_ms[next_], options_.gain};
    next_ = (next_ + 1) % options_.exposures_ms.size();
    return request;
  }
  ScheduleControllerOptions options_;
  std::size_t next_ = 0;
};

// Mean or median green level of `rgb` (CV_8UC3), optionally without the outermost pixel ring.
double MeterGreen(const cv::Mat& rgb, MeteringMode mode, bool ignore_border) {
  HDRSLAM_CHECK(!rgb.empty() && rgb.type() == CV_8UC3, "auto exposure: expected a CV_8UC3 frame");
  const int border = ignore_border && rgb.rows > 2 && rgb.cols > 2 ? 1 : 0;
  std::array<std::uint64_t, 256> histogram{};
  for (int y = border; y < rgb.rows - border; ++y) {
    const cv::Vec3b* row = rgb.ptr<cv::Vec3b>(y);
    for (int x = border; x < rgb.cols - border; ++x) ++histogram[row[x][1]];
  }
  std::uint64_t count = 0;
  double sum = 0.0;
  for (int level = 0; level < 256; ++level) {
    count += histogram[level];
    sum += static_cast<double>(level) * static_cast<double>(histogram[level]);
  }
  if (mode == MeteringMode::kMean) return sum / static_cast<double>(count);
  const std::uint64_t half = (count + 1) / 2;
  std::uint64_t cumulative = 0;
  for (int level = 0; level < 256; ++level) {
    cumulative += histogram[level];
    if (cumulative >= half) return level;
  }
  return 255.0;
}

class AutoController final : public ExposureController {
 public:
  explicit AutoController(const AutoControllerOptions& options) : options_(options) { options_.Check(); }
  std::string name() const override { return "auto"; }

  ExposureRequest Initial(const SourceInfo& source) override {
    return {std::clamp(options_.initial_exposure_ms, source.min_exposure_ms, ExposureCap(source)), source.min_gain};
  }

  ExposureRequest Next(const CapturedFrame& frame, const SourceInfo& source) override {
    const double metric = std::max(1.0, MeterGreen(frame.rgb, options_.metering, options_.ignore_border));
    const double correction = std::log(options_.target_level / metric);  // log exposure, for a linear camera
    // Start from what the camera used, not from what was asked: the request may have been clamped.
    const double used_ms = frame.exposure_ms > 0.0 ? frame.exposure_ms : frame.requested.exposure_ms;
    const double used_gain = frame.gain > 0.0 ? frame.gain : frame.requested.gain;
    double log_step = 0.0;
    if (std::abs(correction) >= options_.dead_band)
      log_step = std::clamp(options_.damping * correction, -options_.max_step, options_.max_step);
    if (metric >= kSaturatedMetric) log_step = std::min(log_step, -std::log(2.0));
    const double total = used_ms * used_gain * std::exp(log_step);  // exposure x gain, ms
    // Exposure first up to the cap, then gain; going down, gain drops first because exposure stays at the cap
    // until the gain is back at its minimum.
    const double cap_ms = ExposureCap(source);
    const double gain = std::clamp(total / cap_ms, source.min_gain, source.max_gain);
    const double exposure_ms = std::clamp(total / gain, source.min_exposure_ms, cap_ms);
    spdlog::trace("auto exposure: metric {:.1f} target {:.1f} step {:+.3f} -> {:.3f} ms x {:.3f}", metric,
                  options_.target_level, log_step, exposure_ms, gain);
    return {exposure_ms, gain};
  }

 private:
  double ExposureCap(const SourceInfo& source) const {
    return std::max(source.min_exposure_ms, std::min(options_.max_exposure_ms, source.max_exposure_ms));
  }

  AutoControllerOptions options_;
};

}  // namespace

constexpr EnumName<MeteringMode> kMeteringModeNames[] = {{MeteringMode::kMean, "mean"},
                                                          {MeteringMode::kMedian, "median"}};

const char* ToString(MeteringMode mode) { return ToName(mode, kMeteringModeNames, "unknown"); }

MeteringMode MeteringModeFromString(const std::string& name) {
  return FromName(name, kMeteringModeNames, "metering mode", {"expected ", " or "});
}

bool FixedControllerOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(FixedControllerOptions, exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(FixedControllerOptions, gain, 0);
  return true;
}

bool AutoControllerOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(AutoControllerOptions, target_level, 1, 254);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(AutoControllerOptions, damping, 0, 1);
  HDRSLAM_CHECK_OPTION_FINITE_GE(AutoControllerOptions, dead_band, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(AutoControllerOptions, max_step, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(AutoControllerOptions, initial_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(AutoControllerOptions, max_exposure_ms, 0);
  return true;
}

bool ScheduleControllerOptions::Check() const {
  HDRSLAM_CHECK(!exposures_ms.empty(), "ScheduleControllerOptions.exposures_ms is empty");
  for (double e : exposures_ms)
    HDRSLAM_CHECK(std::isfinite(e) && e > 0.0, "ScheduleControllerOptions.exposures_ms: {} must be > 0", e);
  HDRSLAM_CHECK_OPTION_FINITE_GT(ScheduleControllerOptions, gain, 0);
  return true;
}

std::unique_ptr<ExposureController> MakeScheduleController(const ScheduleControllerOptions& options) {
  return std::make_unique<ScheduleController>(options);
}

std::unique_ptr<ExposureController> MakeFixedController(const FixedControllerOptions& options) {
  return std::make_unique<FixedController>(options);
}

std::unique_ptr<ExposureController> MakeAutoController(const AutoControllerOptions& options) {
  return std::make_unique<AutoController>(options);
}

}  // namespace hdrslam
