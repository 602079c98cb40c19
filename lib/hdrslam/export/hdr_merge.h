// HDR merge of a static exposure stack (section 2.2, eq. 3): L = sum_i w_i U(I_i) / (t_i V) / sum_i w_i per
// pixel, with the radiometric confidence w that fusion weighs every observation by (the Preprocessor's inverse
// variance of eq. 2's radiance, frame.h), so a merged image and a fused model are at the same map scale.
#pragma once

#include <array>
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/io/stack_input.h"
#include "hdrslam/radiometry/exposure_stack.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/slam/frame.h"

namespace hdrslam {

struct HdrMergeOptions {
  PreprocessOptions preprocess;  // its noise model (read_noise_levels, shot_noise_levels) sets the weights
  // Pixels whose every channel stays within this many levels in every image although the exposure varies by more
  // than 4x (fill of a registered stack, clipped borders) contribute no radiance: the CRF calibration's detector and
  // default (CrfCalibrationOptions::constant_tolerance); -1 = keep them.
  int constant_tolerance = 2;
  // An observation whose radiance lies more than this many robust sigmas from the median of the pixel's
  // observations (in any channel) is left out of eq. (3): a moving object, a misregistered edge. The residual is
  // divided by its standard deviation under the weights (the observation's and the median's), and sigma is 1.4826
  // MAD of those over the stack's pixels with >= 3 valid observations. 0 = keep every observation.
  double outlier_sigmas = 6.0;
  bool Check() const;
};

struct HdrMergeResult {
  cv::Mat radiance;    // CV_32FC3 linear, map scale; 0 where no image saw the pixel validly (never NaN or Inf)
  cv::Mat confidence;  // CV_32F sum of the weights (as a surfel's c1 after fusing the stack); 0 where invalid
  cv::Mat saturation;  // CV_32F eq. (5) for pixels never valid: +shortest exposure (over), -longest (under)
  cv::Mat valid;       // CV_8UC1, 255 where `radiance` holds a merged value, 0 where it is the 0 of no observation
  int images = 0;
  double valid_fraction = 0.0;     // pixels with a valid radiance
  double constant_fraction = 0.0;  // pixels left out as constant across the stack
  double outlier_fraction = 0.0;   // valid observations left out as outliers
  double robust_sigma = 0.0;       // the outliers' scale (largest channel's): the noise model's sigma is 1
  std::optional<StackAlignment> alignment;  // when the stack was registered first
  std::string BriefReport() const;
};

// `images` CV_8UC3 RGB of one size, `exposures_ms` > 0 one per image; `vignetting` empty or the image size.
// `covered`, if not empty, one CV_8UC1 mask per image: 0 marks pixels the image has no observation of (the border a
// registration shift brought in).
HdrMergeResult MergeExposureStack(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const InverseResponse& crf, const VignettingMap& vignetting,
                                  const HdrMergeOptions& options = {}, const std::vector<cv::Mat>& covered = {});

// The files of `hdrslam-export merge`: an exposure stack input (io/stack_input.h: a list file, a list on stdin,
// a directory, or >= 3 images with EXIF exposure), a CRF file, an optional vignetting map (empty path: none) and
// the output EXR.
struct HdrMergeFiles {
  StackInput input;
  std::filesystem::path crf, vignetting, output;
  bool overwrite = false;
  bool align = false;  // register a hand-held bracket (AlignMTB): the EXR is in the median exposure's frame
  StackAlignmentOptions alignment;
};

// The merge of `stack` (read by ReadStackInput) with the files' CRF, vignetting and alignment. Errors name the file.
HdrMergeResult MergeExposureStackFiles(const ExposureStack& stack, const HdrMergeFiles& files,
                                       const HdrMergeOptions& options = {});

// Consistency of a static exposure stack without ground truth: radiance recovered by eq. (2) from neighbouring
// exposures (sorted by time) must agree where both images are valid. A CRF of the wrong shape (or a moving
// scene) shows up as a median ratio off 1 and as differences well above the sensor noise.
struct ExposurePairConsistency {
  double exposure_ms = 0.0, next_exposure_ms = 0.0;
  std::size_t pixels = 0;                // valid in both images
  std::array<double, 3> median_ratio{};  // per channel, median of L_next / L
  double median = 0.0, p90 = 0.0;        // of the per-pixel difference (below)
};
struct StackConsistencyResult {
  std::vector<ExposurePairConsistency> pairs;
  std::size_t pixels = 0;            // compared pixels over all pairs
  double median = 0.0, p90 = 0.0;    // over all pairs' pixels
  double worst_ratio_deviation = 0.0;  // max over pairs and channels of |median_ratio - 1|
  std::vector<float> differences;    // per compared pixel, all pairs (histograms)
  std::string BriefReport() const;
  nlohmann::json ToJson() const;     // all but `differences`
};

// Per pixel valid in both: max over channels of |L_next - L| / ((L_next + L) / 2), L by the Preprocessor as
// in MergeExposureStack. Needs >= 2 images.
StackConsistencyResult ExposureStackConsistency(const std::vector<cv::Mat>& images,
                                                const std::vector<double>& exposures_ms, const InverseResponse& crf,
                                                const VignettingMap& vignetting, const HdrMergeOptions& options = {});
// The same from a list file or sequence directory, a CRF file and an optional vignetting map (empty: none).
StackConsistencyResult ExposureStackConsistencyFiles(const std::filesystem::path& stack,
                                                     const std::filesystem::path& crf,
                                                     const std::filesystem::path& vignetting,
                                                     const HdrMergeOptions& options = {});

// EXR with channels R, G, B (float), confidence, saturation, valid (docs/formats.md "HDR merge"). Atomic.
void WriteHdrMergeExr(const std::filesystem::path& path, const HdrMergeResult& merge);

// hdrslam-export merge: MergeExposureStackFiles written to `files.output` by WriteHdrMergeExr, under the output
// rules (README "Using the tools"): the output is checked before any pixel is read. It must be a regular file or
// absent (a device or FIFO is named as such), must not be an input (the list, its images, the CRF, the vignetting
// map), and is refused if it exists unless `files.overwrite`. A list on stdin ("-") is read from `in`.
HdrMergeResult MergeExposureStackToExr(const HdrMergeFiles& files, std::istream& in,
                                       const HdrMergeOptions& options = {});

}  // namespace hdrslam
