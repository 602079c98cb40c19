// An exposure stack's pixels as the CRF calibration and the HDR merge read them: loaded from any stack input
// (io/stack_input.h), a hand-held bracket registered by Ward's median threshold bitmaps (OpenCV's AlignMTB), and the
// regions that stay constant across the stack (fill, clipped borders) found by the calibration's own detector.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/io/stack_input.h"

namespace hdrslam {

struct StackAlignmentOptions {
  // Levels of the bitmap pyramid AlignMTB searches: shifts up to about 2^max_bits pixels are found.
  int max_bits = 6;
  // Pixels within this many levels of the median are left out of the bitmaps (noise around the threshold).
  int exclude_range = 4;
  bool Check() const;  // throws hdrslam::Error naming the field
};

// Integer translations that register every image of a stack onto a reference image (the median exposure): image k's
// pixel (x, y) shows the reference's pixel (x + shifts[k].x, y + shifts[k].y).
struct StackAlignment {
  int reference = 0;
  std::vector<cv::Point> shifts;  // pixels, one per image; the reference's is (0, 0)
  cv::Rect common;                // the reference frame's pixels that every shifted image covers
  int max_shift_px = 0;           // of any image, max(|dx|, |dy|)
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

// AlignMTB's shift of each image to the reference, on grey levels (Ward 2003: the median threshold bitmaps make
// differently exposed images comparable). `images` CV_8UC3 of one size.
StackAlignment AlignExposureStack(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                                  const StackAlignmentOptions& options = {});

// Each image's part that shows alignment.common: crops of one size, pixel for pixel the same scene point. What a
// shift brought in from outside an image is not in them (neither wrapped nor filled).
std::vector<cv::Mat> CropToCommon(const std::vector<cv::Mat>& images, const StackAlignment& alignment);

// Each image moved onto the reference at the full size, with a mask per image (CV_8UC1, 255 where the moved image
// covers the pixel, 0 where the shift left it without an observation; the image is 0 there).
std::vector<cv::Mat> ShiftOntoReference(const std::vector<cv::Mat>& images, const StackAlignment& alignment,
                                        std::vector<cv::Mat>* covered);

// A `size` mask holding `part` (a mask of alignment.common's size) at alignment.common, 0 elsewhere.
cv::Mat PlaceInReference(const cv::Mat& part, const StackAlignment& alignment, cv::Size size);

// Pixels constant across the whole stack (every channel within `tolerance` levels in every image although the
// exposure varies by more than 4x): the CRF calibration's own detector (CrfCalibrationOptions::constant_tolerance).
// CV_8UC1, 255 = constant; all 0 for tolerance < 0.
cv::Mat ConstantStackPixels(const std::vector<cv::Mat>& images, const std::vector<double>& exposures_ms,
                            int tolerance);

// A stack input read: the stack (paths, exposures) and its 8-bit RGB images (LoadStackImages' checks).
struct LoadedStack {
  ExposureStack stack;
  std::vector<cv::Mat> images;       // CV_8UC3 RGB
  std::vector<double> exposures_ms;  // one per image
};
LoadedStack LoadStack(const ExposureStack& stack);

}  // namespace hdrslam
