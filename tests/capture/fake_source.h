// A FrameSource for the capture tests: a fixed pattern seen by a linear camera, level = round(level_per_ms *
// P(x, y) * exposure_ms * gain) clamped to [0, 255], with limits, optional depth, poses, an end and a stop hook.
#pragma once

#include <atomic>
#include <cmath>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "hdrslam/capture/source.h"

namespace hdrslam::testing {

class FakeSource : public FrameSource {
 public:
  struct Options {
    int width = 32, height = 24;
    double level_per_ms = 5.0;          // level of a P = 1 pixel per ms of exposure at gain 1
    double min_exposure_ms = 0.1, max_exposure_ms = 100.0, min_gain = 1.0, max_gain = 1.0;
    bool depth = false, poses = false;
    std::optional<int> num_frames;      // finite source
    std::atomic<bool>* stop = nullptr;  // set during the Grab of frame `stop_at` (0-based)
    int stop_at = -1;
  };

  explicit FakeSource(const Options& options) : options_(options) {
    info_.description = "fake";
    info_.camera.width = options.width;
    info_.camera.height = options.height;
    info_.camera.fx = info_.camera.fy = 30.0;
    info_.camera.cx = 0.5 * (options.width - 1);
    info_.camera.cy = 0.5 * (options.height - 1);
    info_.camera.depth_scale = 1000.0;
    info_.has_depth = options.depth;
    info_.has_poses = options.poses;
    info_.min_exposure_ms = options.min_exposure_ms;
    info_.max_exposure_ms = options.max_exposure_ms;
    info_.min_gain = options.min_gain;
    info_.max_gain = options.max_gain;
    info_.num_frames = options.num_frames;
  }

  // Relative radiance of pixel (x, y): a ramp from 0.3 to 1.
  double Pattern(int x, int y) const {
    return 0.3 + 0.7 * static_cast<double>(x + y) / static_cast<double>(options_.width + options_.height - 2);
  }

  void set_level_per_ms(double value) { options_.level_per_ms = value; }
  const SourceInfo& info() const override { return info_; }
  const std::vector<ExposureRequest>& received() const { return received_; }
  int grabs() const { return static_cast<int>(received_.size()); }

  bool Grab(const ExposureRequest& request, CapturedFrame* frame) override {
    if (options_.num_frames && grabs() >= *options_.num_frames) return false;
    const int index = grabs();
    received_.push_back(request);
    const ExposureRequest used = ClampRequest(request, info_);
    *frame = CapturedFrame();
    frame->timestamp = 1000.0 + index / 30.0;
    frame->rgb.create(options_.height, options_.width, CV_8UC3);
    for (int y = 0; y < options_.height; ++y)
      for (int x = 0; x < options_.width; ++x) {
        const double level = std::round(options_.level_per_ms * Pattern(x, y) * used.exposure_ms * used.gain);
        const auto v = static_cast<unsigned char>(std::clamp(level, 0.0, 255.0));
        frame->rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
      }
    if (options_.depth) {
      frame->depth.create(options_.height, options_.width, CV_16UC1);
      for (int y = 0; y < options_.height; ++y)
        for (int x = 0; x < options_.width; ++x) frame->depth.at<std::uint16_t>(y, x) = 1500 + x + index;
    }
    if (options_.poses) {
      Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
      pose.translation() = Eigen::Vector3d(0.01 * index, 0.5, -0.25);
      pose.linear() = Eigen::AngleAxisd(0.02 * index, Eigen::Vector3d::UnitY()).toRotationMatrix();
      frame->world_from_camera = pose;
    }
    frame->exposure_ms = used.exposure_ms;
    frame->gain = used.gain;
    frame->requested = request;
    if (options_.stop != nullptr && index == options_.stop_at) options_.stop->store(true);
    return true;
  }

 private:
  Options options_;
  SourceInfo info_;
  std::vector<ExposureRequest> received_;
};

// Mean green level of a frame (all pixels).
inline double MeanGreen(const cv::Mat& rgb) { return cv::mean(rgb)[1]; }

}  // namespace hdrslam::testing
