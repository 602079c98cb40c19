// HDR merge of a static exposure stack (section 2.2, eq. 3): L = sum_i w_i U(I_i) / (t_i V) / sum_i w_i per
// pixel, with the radiometric confidence w that fusion weighs every observation by (the Preprocessor's inverse
// variance of eq. 2's radiance, frame.h), so a merged image and a fused model are at the same map scale.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/slam/frame.h"

namespace hdrslam {

struct HdrMergeOptions {
  PreprocessOptions preprocess;  // its noise model (read_noise_levels, shot_noise_levels) sets the weights
  bool Check() const;
};

struct HdrMergeResult {
  cv::Mat radiance;    // CV_32FC3 linear, map scale; 0 where no image saw the pixel validly
  cv::Mat confidence;  // CV_32F sum of the weights (as a surfel's c1 after fusing the stack); 0 where invalid
  cv::Mat saturation;  // CV_32F eq. (5) for pixels never valid: +shortest exposure (over), -longest (under)
  int images = 0;
  double valid_fraction = 0.0;  // pixels with a valid radiance
  std::string BriefReport() const;
};

// `images` CV_8UC3 RGB of one size, `exposures_ms` > 0 one per image; `vignetting` empty or the image size.
HdrMergeResult MergeExposureStack(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const InverseResponse& crf, const VignettingMap& vignetting,
                                  const HdrMergeOptions& options = {});

// The files of `hdrslam-export merge`: an exposure stack (list file or sequence directory), a CRF file and an
// optional vignetting map (empty path: none). Errors name the file.
HdrMergeResult MergeExposureStackFiles(const std::filesystem::path& stack, const std::filesystem::path& crf,
                                       const std::filesystem::path& vignetting, const HdrMergeOptions& options = {});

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
// The same from the files of MergeExposureStackFiles.
StackConsistencyResult ExposureStackConsistencyFiles(const std::filesystem::path& stack,
                                                     const std::filesystem::path& crf,
                                                     const std::filesystem::path& vignetting,
                                                     const HdrMergeOptions& options = {});

// EXR with channels R, G, B (float), confidence, saturation (docs/formats.md "HDR merge"). Atomic.
void WriteHdrMergeExr(const std::filesystem::path& path, const HdrMergeResult& merge);

// hdrslam-export merge: MergeExposureStackFiles written to `output` by WriteHdrMergeExr, under the output rules
// (README "Using the tools"): `output` is checked before any pixel is read. It must be a regular file or absent
// (a device or FIFO is named as such), must not be an input (the list, its images, the CRF, the vignetting map),
// and is refused if it exists unless `overwrite`.
HdrMergeResult MergeExposureStackToExr(const std::filesystem::path& stack, const std::filesystem::path& crf,
                                       const std::filesystem::path& vignetting, const std::filesystem::path& output,
                                       bool overwrite);

}  // namespace hdrslam
