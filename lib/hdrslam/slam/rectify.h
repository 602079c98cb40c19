// Radiometric rectification of a colour frame (section 4.1, eq. 2): L = U(I) / (t gain V) per channel, in the
// map's linear radiance scale, with the pixel's colour state (valid, under, over) instead of averaging saturated
// values into the map.
#pragma once

#include <opencv2/core.hpp>

#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/slam/hdr_colour.h"

namespace hdrslam {

struct RectifiedFrame {
  cv::Mat radiance;  // CV_32FC3 RGB, linear map scale; 0 where the state is not valid
  cv::Mat state;     // CV_8U, ColourState values
};

// `rgb` CV_8UC3 (RGB); the vignetting map empty (none) or the image's size; exposure_ms and gain > 0. Throws
// hdrslam::Error on mismatched sizes or types.
RectifiedFrame RectifyFrame(const cv::Mat& rgb, double exposure_ms, double gain, const InverseResponse& crf,
                            const VignettingMap& vignetting);

// The state of one pixel (section 4.1): valid iff all three levels lie in the CRF's valid range, otherwise over if
// any is above it, else under.
ColourState ClassifyColour(const cv::Vec3b& levels, const InverseResponse& crf);

}  // namespace hdrslam
