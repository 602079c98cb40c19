// VirtualCamera: one shot is a render at the middle of the exposure (averaged over sub-frame renders across
// the exposure interval when motion blur is on), then the colour and depth sensor models of virtual_camera.cc.
#include <algorithm>
#include <cmath>

#include <spdlog/spdlog.h>

#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

VirtualCamera::VirtualCamera(std::shared_ptr<const Scene> scene, Trajectory path, SensorResponse response,
                             VignettingMap vignetting, VirtualCameraOptions options)
    : scene_(std::move(scene)),
      path_(std::move(path)),
      response_(std::move(response)),
      vignetting_(std::move(vignetting)),
      options_(std::move(options)),
      renderer_(options_.camera, options_.render) {
  options_.Check();
  HDRSLAM_CHECK(scene_ != nullptr, "VirtualCamera needs a scene");
  if (vignetting_.empty()) vignetting_ = VignettingMap::Uniform(options_.camera.width, options_.camera.height);
  HDRSLAM_CHECK(vignetting_.width() == options_.camera.width && vignetting_.height() == options_.camera.height,
                "vignetting map is {}x{} but the camera is {}x{}", vignetting_.width(), vignetting_.height(),
                options_.camera.width, options_.camera.height);
}

VirtualShot VirtualCamera::Capture(double timestamp, double exposure_ms, double gain) const {
  HDRSLAM_CHECK(std::isfinite(timestamp) && std::isfinite(exposure_ms) && std::isfinite(gain),
                "exposure request must be finite (t = {}, exposure {} ms, gain {})", timestamp, exposure_ms, gain);
  const ExposureLimits& limits = options_.limits;
  VirtualShot shot;
  shot.timestamp = timestamp;
  shot.exposure_ms = std::clamp(exposure_ms, limits.min_exposure_ms, limits.max_exposure_ms);
  shot.gain = std::clamp(gain, limits.min_gain, limits.max_gain);
  if (shot.exposure_ms != exposure_ms || shot.gain != gain)
    spdlog::debug("virtual camera: request {:.4g} ms x{:.3g} clamped to {:.4g} ms x{:.3g}", exposure_ms, gain,
                  shot.exposure_ms, shot.gain);
  shot.world_from_camera = path_.At(timestamp);
  renderer_.Render(*scene_, shot.world_from_camera, &shot.truth);
  const double since_start = timestamp - path_.start_time();
  for (const Blackout& blackout : options_.blackouts)
    if (blackout.Contains(since_start)) {
      // Nothing reaches the sensor: no colour, no depth (the truth render stays, for the ground truth).
      shot.rgb = cv::Mat::zeros(options_.camera.height, options_.camera.width, CV_8UC3);
      shot.depth = cv::Mat::zeros(options_.camera.height, options_.camera.width, CV_16U);
      return shot;
    }

  // Motion blur: the sensor integrates radiance over [t - e/2, t + e/2]; depth is the sensor's own
  // (short) exposure at t.
  cv::Mat radiance = shot.truth.radiance;
  const MotionBlurOptions& blur = options_.motion_blur;
  const int subframes =
      blur.enabled ? std::clamp(static_cast<int>(std::ceil(shot.exposure_ms / blur.subframe_ms)), 1, blur.max_subframes)
                   : 1;
  if (subframes > 1) {
    cv::Mat sum = cv::Mat::zeros(radiance.size(), CV_32FC3);
    RenderedView sub;
    const double exposure_s = shot.exposure_ms * 1e-3;
    for (int k = 0; k < subframes; ++k) {
      const double t = timestamp + ((k + 0.5) / subframes - 0.5) * exposure_s;
      renderer_.Render(*scene_, path_.At(t), &sub);
      sum += sub.radiance;
    }
    radiance = sum / static_cast<double>(subframes);
  }
  shot.rgb = FormColourImage(radiance, shot.exposure_ms, shot.gain, response_, vignetting_, options_.noise,
                             ShotSeed(options_.seed, timestamp, shot.exposure_ms, 0));
  shot.depth = FormDepthImage(shot.truth, options_.camera, options_.depth,
                              ShotSeed(options_.seed, timestamp, 0.0, 1));
  return shot;
}

}  // namespace hdrslam
