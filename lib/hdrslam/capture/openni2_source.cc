// A real RGB-D camera (Asus Xtion / PrimeSense) through OpenNI2: depth registered to colour and frame-synced,
// auto exposure and white balance off, exposure and gain set per frame and read back as the values used.
// Built only with HDRSLAM_HAVE_OPENNI2; otherwise the factory says so.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>

#include "hdrslam/capture/sources.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

#ifdef HDRSLAM_HAVE_OPENNI2
#include <OpenNI.h>
#endif

namespace hdrslam {

bool OpenNI2SourceOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GT(OpenNI2SourceOptions, width, 0);
  HDRSLAM_CHECK_OPTION_GT(OpenNI2SourceOptions, height, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OpenNI2SourceOptions, fps, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OpenNI2SourceOptions, exposure_units_per_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OpenNI2SourceOptions, gain_units_per_unity, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OpenNI2SourceOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_GE(OpenNI2SourceOptions, max_exposure_ms, min_exposure_ms);
  HDRSLAM_CHECK_OPTION_FINITE_GE(OpenNI2SourceOptions, max_gain, 1);
  HDRSLAM_CHECK_OPTION_GT(OpenNI2SourceOptions, timeout_ms, 0);
  return true;
}

#ifdef HDRSLAM_HAVE_OPENNI2
namespace {

std::string DeviceName(const OpenNI2SourceOptions& options) {
  return options.uri.empty() ? std::string("openni2 (first device)") : "openni2:" + options.uri;
}

// Every OpenNI call's status goes through here: a failure is an error naming the device and the step.
void Require(openni::Status status, const std::string& device, const char* what) {
  if (status == openni::STATUS_OK) return;
  std::string detail = openni::OpenNI::getExtendedError();  // OpenNI pads it with tabs and newlines
  const auto first = detail.find_first_not_of(" \t\r\n");
  detail = first == std::string::npos
               ? std::string("no details")
               : detail.substr(first, detail.find_last_not_of(" \t\r\n") - first + 1);
  throw Error(fmt::format("{}: {} failed: {}", device, what, detail));
}

double WallClockSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// OpenNI::initialize / shutdown are reference counted; this holds one reference for the source's lifetime.
struct OpenNIRuntime {
  explicit OpenNIRuntime(const std::string& device) {
    Require(openni::OpenNI::initialize(), device, "OpenNI::initialize");
  }
  ~OpenNIRuntime() { openni::OpenNI::shutdown(); }
};

class OpenNI2Source final : public FrameSource {
 public:
  explicit OpenNI2Source(const OpenNI2SourceOptions& options)
      : options_(options), name_(DeviceName(options)), runtime_(name_) {
    Require(device_.open(options_.uri.empty() ? openni::ANY_DEVICE : options_.uri.c_str()), name_, "Device::open");
    Require(colour_.create(device_, openni::SENSOR_COLOR), name_, "creating the colour stream");
    Require(depth_.create(device_, openni::SENSOR_DEPTH), name_, "creating the depth stream");
    SetMode(colour_, openni::PIXEL_FORMAT_RGB888, "colour");
    SetMode(depth_, openni::PIXEL_FORMAT_DEPTH_1_MM, "depth");
    Require(colour_.setMirroringEnabled(false), name_, "switching colour mirroring off");
    Require(depth_.setMirroringEnabled(false), name_, "switching depth mirroring off");
    Require(device_.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR), name_,
            "registering depth to colour");
    Require(device_.setDepthColorSyncEnabled(true), name_, "enabling depth/colour frame sync");
    Require(colour_.start(), name_, "starting the colour stream");
    Require(depth_.start(), name_, "starting the depth stream");
    openni::CameraSettings* settings = colour_.getCameraSettings();
    if (settings == nullptr || !settings->isValid())
      throw Error(fmt::format("{}: the colour stream has no camera settings (no exposure control)", name_));
    Require(settings->setAutoExposureEnabled(false), name_, "switching auto exposure off");
    Require(settings->setAutoWhiteBalanceEnabled(false), name_, "switching auto white balance off");

    const openni::VideoMode mode = colour_.getVideoMode();
    info_.description = fmt::format("{} {} {}x{}@{}", name_, device_.getDeviceInfo().getName(),
                                    mode.getResolutionX(), mode.getResolutionY(), mode.getFps());
    info_.camera.width = mode.getResolutionX();
    info_.camera.height = mode.getResolutionY();
    // Pinhole intrinsics from the colour stream's fields of view (radians); depth is registered to colour.
    info_.camera.fx = 0.5 * info_.camera.width / std::tan(0.5 * colour_.getHorizontalFieldOfView());
    info_.camera.fy = 0.5 * info_.camera.height / std::tan(0.5 * colour_.getVerticalFieldOfView());
    info_.camera.cx = 0.5 * (info_.camera.width - 1);
    info_.camera.cy = 0.5 * (info_.camera.height - 1);
    info_.camera.depth_scale = 1000.0;  // PIXEL_FORMAT_DEPTH_1_MM
    info_.has_depth = true;
    info_.has_poses = false;
    info_.exposure_control = true;
    info_.min_exposure_ms = options_.min_exposure_ms;
    info_.max_exposure_ms = options_.max_exposure_ms;
    info_.min_gain = 1.0;
    info_.max_gain = options_.max_gain;
    info_.frame_rate_hz = mode.getFps();
  }

  ~OpenNI2Source() override {
    depth_.stop();
    colour_.stop();
    depth_.destroy();
    colour_.destroy();
    device_.close();
  }

  const SourceInfo& info() const override { return info_; }

  bool Grab(const ExposureRequest& request, CapturedFrame* frame) override {
    const ExposureRequest clamped = ClampRequest(request, info_);
    openni::CameraSettings* settings = colour_.getCameraSettings();
    const int exposure = static_cast<int>(std::lround(clamped.exposure_ms * options_.exposure_units_per_ms));
    const int gain = static_cast<int>(std::lround(clamped.gain * options_.gain_units_per_unity));
    if (exposure != last_exposure_) {
      // Some PS1080 firmwares ignore a manual exposure equal to the one they think is set (ros openni2_camera
      // issue #51): the first time, set a neighbouring value before the wanted one.
      if (last_exposure_ < 0) Require(settings->setExposure(exposure + 1), name_, "CameraSettings::setExposure");
      Require(settings->setExposure(exposure), name_, "CameraSettings::setExposure");
      last_exposure_ = exposure;
    }
    if (gain != last_gain_) {
      Require(settings->setGain(gain), name_, "CameraSettings::setGain");
      last_gain_ = gain;
    }
    openni::VideoFrameRef colour_frame, depth_frame;
    ReadFrame(colour_, &colour_frame, "colour");
    ReadFrame(depth_, &depth_frame, "depth");

    *frame = CapturedFrame();
    frame->timestamp = WallClockSeconds();
    frame->rgb = CopyPixels(colour_frame, CV_8UC3);
    frame->depth = CopyPixels(depth_frame, CV_16UC1);
    frame->exposure_ms = settings->getExposure() / options_.exposure_units_per_ms;
    frame->gain = settings->getGain() / options_.gain_units_per_unity;
    if (!(frame->exposure_ms > 0.0) || !(frame->gain > 0.0))
      throw Error(fmt::format("{}: the camera reports exposure {} and gain {} (driver units); cannot record them",
                              name_, settings->getExposure(), settings->getGain()));
    frame->requested = request;
    return true;
  }

 private:
  void SetMode(openni::VideoStream& stream, openni::PixelFormat format, const char* what) {
    openni::VideoMode mode;
    mode.setResolution(options_.width, options_.height);
    mode.setFps(static_cast<int>(std::lround(options_.fps)));
    mode.setPixelFormat(format);
    Require(stream.setVideoMode(mode), name_,
            fmt::format("setting the {} mode {}x{}@{}", what, options_.width, options_.height, options_.fps).c_str());
  }

  void ReadFrame(openni::VideoStream& stream, openni::VideoFrameRef* out, const char* what) {
    openni::VideoStream* streams[] = {&stream};
    int ready = -1;
    Require(openni::OpenNI::waitForAnyStream(streams, 1, &ready, options_.timeout_ms), name_,
            fmt::format("waiting for a {} frame ({} ms)", what, options_.timeout_ms).c_str());
    Require(stream.readFrame(out), name_, fmt::format("reading a {} frame", what).c_str());
    if (!out->isValid()) throw Error(fmt::format("{}: invalid {} frame", name_, what));
  }

  cv::Mat CopyPixels(const openni::VideoFrameRef& source, int type) const {
    const cv::Mat view(source.getHeight(), source.getWidth(), type, const_cast<void*>(source.getData()),
                       static_cast<std::size_t>(source.getStrideInBytes()));
    if (view.cols != info_.camera.width || view.rows != info_.camera.height)
      throw Error(fmt::format("{}: frame of {}x{}, expected {}x{}", name_, view.cols, view.rows, info_.camera.width,
                              info_.camera.height));
    return view.clone();  // RGB888 is already in RGB order
  }

  OpenNI2SourceOptions options_;
  std::string name_;
  OpenNIRuntime runtime_;
  openni::Device device_;
  openni::VideoStream colour_, depth_;
  SourceInfo info_;
  int last_exposure_ = -1, last_gain_ = -1;
};

}  // namespace

bool HaveOpenNI2() { return true; }

std::unique_ptr<FrameSource> MakeOpenNI2Source(const OpenNI2SourceOptions& options) {
  options.Check();
  return std::make_unique<OpenNI2Source>(options);
}

#else

bool HaveOpenNI2() { return false; }

std::unique_ptr<FrameSource> MakeOpenNI2Source(const OpenNI2SourceOptions& options) {
  options.Check();
  throw Error(
      "openni2 source: hdrslam was built without OpenNI2 (install libopenni2-dev and reconfigure with "
      "-DHDRSLAM_WITH_OPENNI2=AUTO or ON)");
}

#endif

}  // namespace hdrslam
