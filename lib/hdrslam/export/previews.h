// PNG previews of a rendered model view: the tonemapped colour, the paper's figure-4 saturation view and its
// figure-7 colour-confidence view, and an LDR-vs-HDR side by side. All return CV_8UC3 in RGB order.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "hdrslam/export/model_view.h"
#include "hdrslam/export/tonemap.h"

namespace hdrslam {

// Preview colours (RGB).
inline const cv::Vec3b kPreviewOverexposed{255, 0, 0};   // figure 4: red = always overexposed
inline const cv::Vec3b kPreviewUnderexposed{0, 0, 255};  // figure 4: blue = always underexposed
inline const cv::Vec3b kPreviewInvalid{40, 0, 56};       // figure 7: a dark violet, darker than viridis' low end
inline const cv::Vec3b kPreviewEmpty{0, 0, 0};

// The valid radiance tonemapped; invalid colours as the camera saw them (overexposed white, underexposed
// black), empty pixels black.
cv::Mat TonemappedPreview(const ModelView& view, const TonemapOptions& options);

// Figure 4: pixels of always-overexposed surfels red, always-underexposed blue; valid surfaces grey, shaded by
// the angle between their normal and the optical axis (so the geometry reads); empty black.
cv::Mat SaturationPreview(const ModelView& view);

// Figure 7: log10 of the colour confidence colour-coded with the upper 4/5 of viridis (blue violet -> yellow =
// confident; the dark violet end is left to the invalid colours) over
// [log10 min_confidence, log10 max_confidence] (all yellow when they are equal), invalid colours
// kPreviewInvalid, empty black.
cv::Mat ConfidencePreview(const ModelView& view, double min_confidence, double max_confidence);

// Two images of the same size side by side with a title bar over each (e.g. "LDR", "HDR").
cv::Mat SideBySide(const cv::Mat& left, const std::string& left_title, const cv::Mat& right,
                   const std::string& right_title);

}  // namespace hdrslam
