// A colour-only camera through cv::VideoCapture (V4L2 webcams): manual exposure in the backend's units,
// auto exposure and auto white balance switched off, the exposure the driver reports back recorded as used.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "hdrslam/capture/sources.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

// V4L2's CAP_PROP_AUTO_EXPOSURE values (V4L2_EXPOSURE_MANUAL = 1, APERTURE_PRIORITY = 3).
constexpr double kV4l2ManualExposure = 1.0;

double WallClockSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

class OpenCVSource final : public FrameSource {
 public:
  explicit OpenCVSource(const OpenCVSourceOptions& options) : options_(options) {
    options_.Check();
    name_ = fmt::format("opencv:{}", options_.index);
    if (!capture_.open(options_.index, cv::CAP_ANY) || !capture_.isOpened())
      throw Error(fmt::format("{}: cannot open video device {} (no camera with that index, or it is busy)", name_,
                              options_.index));
    capture_.set(cv::CAP_PROP_FRAME_WIDTH, options_.width);
    capture_.set(cv::CAP_PROP_FRAME_HEIGHT, options_.height);
    if (!capture_.set(cv::CAP_PROP_AUTO_EXPOSURE, kV4l2ManualExposure))
      spdlog::warn("{}: the backend refused to switch auto exposure off", name_);
    if (!capture_.set(cv::CAP_PROP_AUTO_WB, 0.0))
      spdlog::warn("{}: the backend refused to switch auto white balance off", name_);
    const int width = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
    const int height = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
    info_.description = fmt::format("{} {} {}x{}", name_, capture_.getBackendName(), width, height);
    info_.camera.width = width > 0 ? width : options_.width;
    info_.camera.height = height > 0 ? height : options_.height;
    // Nominal intrinsics (a 60 degree horizontal field of view); calibrate the camera for real use.
    info_.camera.fx = info_.camera.fy = 0.5 * info_.camera.width / std::tan(M_PI / 6.0);
    info_.camera.cx = 0.5 * (info_.camera.width - 1);
    info_.camera.cy = 0.5 * (info_.camera.height - 1);
    info_.has_depth = false;
    info_.has_poses = false;
    info_.min_exposure_ms = options_.min_exposure_ms;
    info_.max_exposure_ms = options_.max_exposure_ms;
    info_.min_gain = 1.0;
    info_.max_gain = options_.gain_units_per_unity > 0.0 ? options_.max_gain : 1.0;
    const double fps = capture_.get(cv::CAP_PROP_FPS);
    if (fps > 0.0) info_.frame_rate_hz = fps;
  }

  const SourceInfo& info() const override { return info_; }

  bool Grab(const ExposureRequest& request, CapturedFrame* frame) override {
    const ExposureRequest clamped = ClampRequest(request, info_);
    if (clamped.exposure_ms != last_.exposure_ms) {
      if (!capture_.set(cv::CAP_PROP_EXPOSURE, clamped.exposure_ms * options_.exposure_units_per_ms))
        spdlog::debug("{}: setting CAP_PROP_EXPOSURE failed", name_);
      last_.exposure_ms = clamped.exposure_ms;
    }
    if (options_.gain_units_per_unity > 0.0 && clamped.gain != last_.gain) {
      if (!capture_.set(cv::CAP_PROP_GAIN, clamped.gain * options_.gain_units_per_unity))
        spdlog::debug("{}: setting CAP_PROP_GAIN failed", name_);
      last_.gain = clamped.gain;
    }
    cv::Mat bgr;
    if (!capture_.read(bgr) || bgr.empty()) throw Error(fmt::format("{}: cannot read a frame from the device", name_));
    *frame = CapturedFrame();
    frame->timestamp = WallClockSeconds();
    if (bgr.type() == CV_8UC1) {
      cv::cvtColor(bgr, frame->rgb, cv::COLOR_GRAY2RGB);
    } else if (bgr.type() == CV_8UC3) {
      cv::cvtColor(bgr, frame->rgb, cv::COLOR_BGR2RGB);
    } else {
      throw Error(fmt::format("{}: unsupported frame type {} (expected 8-bit colour)", name_, bgr.type()));
    }
    // What the driver says it uses; a backend that cannot report it (0 or negative) is taken at its word.
    const double reported = capture_.get(cv::CAP_PROP_EXPOSURE) / options_.exposure_units_per_ms;
    if (reported > 0.0) {
      frame->exposure_ms = reported;
    } else {
      if (!warned_no_readback_)
        spdlog::warn("{}: the backend does not report the exposure; recording the requested one", name_);
      warned_no_readback_ = true;
      frame->exposure_ms = clamped.exposure_ms;
    }
    frame->gain = 1.0;
    if (options_.gain_units_per_unity > 0.0) {
      const double gain = capture_.get(cv::CAP_PROP_GAIN) / options_.gain_units_per_unity;
      frame->gain = gain > 0.0 ? gain : clamped.gain;
    }
    frame->requested = request;
    return true;
  }

 private:
  OpenCVSourceOptions options_;
  std::string name_;
  cv::VideoCapture capture_;
  SourceInfo info_;
  ExposureRequest last_{-1.0, -1.0};
  bool warned_no_readback_ = false;
};

}  // namespace

bool OpenCVSourceOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(OpenCVSourceOptions, index, 0);
  HDRSLAM_CHECK_OPTION_GT(OpenCVSourceOptions, width, 0);
  HDRSLAM_CHECK_OPTION_GT(OpenCVSourceOptions, height, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OpenCVSourceOptions, exposure_units_per_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OpenCVSourceOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_GE(OpenCVSourceOptions, max_exposure_ms, min_exposure_ms);
  HDRSLAM_CHECK_OPTION_FINITE_GE(OpenCVSourceOptions, gain_units_per_unity, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(OpenCVSourceOptions, max_gain, 1);
  return true;
}

std::unique_ptr<FrameSource> MakeOpenCVSource(const OpenCVSourceOptions& options) {
  return std::make_unique<OpenCVSource>(options);
}

}  // namespace hdrslam
