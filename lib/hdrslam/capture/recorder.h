// The capture loop: frames from a source, each exposure chosen by a controller, written as a sequence
// directory (docs/formats.md) frame by frame: every image atomically, then its index lines appended and
// flushed, so an interrupted capture leaves a valid, shorter sequence. Also the calibration captures: CRF
// exposure stacks (static camera, exposure sweep) and flat-field sets.
#pragma once

#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "hdrslam/capture/controller.h"
#include "hdrslam/capture/source.h"
#include "hdrslam/util/interrupt.h"  // InstallInterruptFlag, for RecordOptions::stop

namespace hdrslam {

struct RecordOptions {
  int max_frames = 0;                 // 0 = until the source ends (or the stop flag)
  bool write_depth = true;            // when the source has depth
  const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT) to end after the current frame
  bool Check() const;
};

struct RecordResult {
  int frames = 0;
  int clamped_requests = 0;   // requests outside the source's limits
  bool interrupted = false;   // ended by the stop flag
  double mean_exposure_ms = 0.0, min_exposure_ms = 0.0, max_exposure_ms = 0.0;
  double seconds = 0.0;
  std::string BriefReport() const;
};

// Records into `directory` (created; must not already hold a sequence: rgb.txt present is an error).
// Writes camera.yaml first, then per frame rgb/<ts>.png, depth/<ts>.png, and appends rgb.txt, depth.txt,
// exposure.txt, groundtruth.txt (when the source has poses) and capture_log.txt (requested vs used).
RecordResult RecordSequence(FrameSource& source, ExposureController& controller,
                            const std::filesystem::path& directory, const RecordOptions& options = {});

enum class StackKind { kCrf, kFlatField };

struct StackCaptureOptions {
  StackKind kind = StackKind::kCrf;
  double min_exposure_ms = 0.1;   // CRF: the sweep's ends (geometric steps), clamped to the source's limits
  double max_exposure_ms = 100.0;
  int steps = 24;                 // CRF: exposure steps
  int frames_per_step = 1;        // frames recorded per step (CRF) / flat-field frames in all (flat field)
  int settle_frames = 1;          // frames grabbed and dropped after each exposure change (real cameras lag)
  double flat_target_level = 200.0;  // flat field: the exposure is chosen so the brightest 1% reach this
  const std::atomic<bool>* stop = nullptr;
  bool Check() const;
  // How long a source at `frame_rate_hz` must run for the whole capture, seconds (the synthetic source's path):
  // CRF, every step's settling and recorded frames and one more; flat field, the exposure search (at most 16
  // settle-and-measure rounds) and then the frames.
  double DurationS(double frame_rate_hz) const;
};

// Writes a sequence directory (rgb.txt + exposure.txt + camera.yaml), which hdrslam-calibrate-crf and
// hdrslam-calibrate-vignetting read as a stack / flat-field set.
RecordResult RecordStack(FrameSource& source, const std::filesystem::path& directory,
                         const StackCaptureOptions& options);

}  // namespace hdrslam
