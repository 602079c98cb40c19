// A bracketed directory as a camera: each Grab returns the next view, at the recorded exposure nearest (in
// log space) to the request, so controllers and the recorder can be exercised on real or rendered brackets.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "hdrslam/capture/sources.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

// Reads an image the directory listed; a file that vanished since ReadBracketed checked it is named.
cv::Mat ReadListedImage(const fs::path& path, bool depth, const CameraInfo& camera) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    ThrowFileError(path, "image file not found (it was there when the directory was read)");
  // The size is compared with the header before any pixel is decoded.
  const cv::Size size(camera.width, camera.height);
  cv::Size found;
  cv::Mat image = depth ? ReadImageOfSize(path, size, &found) : ReadRgb8OfSize(path, size, &found);
  if (image.empty())
    ThrowFileError(path, fmt::format("image is {}x{}, the camera (camera.yaml) is {}x{}", found.width, found.height,
                                     camera.width, camera.height));
  if (depth && image.type() != CV_16UC1)
    ThrowFileError(path, fmt::format("expected a 16-bit single-channel depth image, found {} channel(s) of {} bits",
                                     image.channels(), image.elemSize1() * 8));
  return image;
}

class BracketedSource final : public FrameSource {
 public:
  explicit BracketedSource(const BracketedSourceOptions& options) {
    SequenceReadOptions read_options;
    read_options.camera_preset = options.camera_preset;
    sequence_ = ReadBracketed(options.directory, read_options);
    info_.description = "bracketed " + sequence_.directory.string();
    info_.camera = sequence_.camera;
    info_.exposure_control = true;
    info_.min_exposure_ms = std::numeric_limits<double>::infinity();
    info_.max_exposure_ms = 0.0;
    info_.min_gain = info_.max_gain = 1.0;
    for (const BracketedFrame& frame : sequence_.frames) {
      info_.min_exposure_ms = std::min(info_.min_exposure_ms, frame.shots.front().exposure_ms);
      info_.max_exposure_ms = std::max(info_.max_exposure_ms, frame.shots.back().exposure_ms);
      info_.has_depth = info_.has_depth || frame.depth.has_value();
      info_.has_poses = info_.has_poses || frame.world_from_camera.has_value();
    }
    info_.num_frames = static_cast<int>(sequence_.frames.size());
    if (sequence_.frames.size() >= 2) {
      const double span_s = sequence_.frames.back().timestamp - sequence_.frames.front().timestamp;
      info_.frame_rate_hz = static_cast<double>(sequence_.frames.size() - 1) / span_s;
    }
  }

  const SourceInfo& info() const override { return info_; }

  bool Grab(const ExposureRequest& request, CapturedFrame* frame) override {
    if (next_ >= sequence_.frames.size()) return false;
    const BracketedFrame& view = sequence_.frames[next_++];
    // Gain is 1 here, so the request's effective exposure is what a shot must match.
    const double wanted = std::log(request.exposure_ms * request.gain);
    const BracketedShot* best = &view.shots.front();
    for (const BracketedShot& shot : view.shots)
      if (std::abs(std::log(shot.exposure_ms) - wanted) < std::abs(std::log(best->exposure_ms) - wanted)) best = &shot;
    spdlog::debug("bracketed {:.6f}: requested {:.4g} ms x {:.4g}, using the {:.4g} ms shot {}", view.timestamp,
                  request.exposure_ms, request.gain, best->exposure_ms, best->rgb.filename().string());
    *frame = CapturedFrame();
    frame->timestamp = view.timestamp;
    frame->rgb = ReadListedImage(best->rgb, false, info_.camera);
    if (view.depth) frame->depth = ReadListedImage(*view.depth, true, info_.camera);
    frame->exposure_ms = best->exposure_ms;
    frame->gain = 1.0;
    frame->requested = request;
    frame->world_from_camera = view.world_from_camera;
    return true;
  }

  std::vector<std::filesystem::path> files() const override {
    std::vector<std::filesystem::path> files = {sequence_.directory};
    for (const BracketedFrame& frame : sequence_.frames) {
      for (const BracketedShot& shot : frame.shots) files.push_back(shot.rgb);
      if (frame.depth) files.push_back(*frame.depth);
    }
    return files;
  }

 private:
  BracketedSequence sequence_;
  SourceInfo info_;
  std::size_t next_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> MakeBracketedSource(const BracketedSourceOptions& options) {
  return std::make_unique<BracketedSource>(options);
}

}  // namespace hdrslam
