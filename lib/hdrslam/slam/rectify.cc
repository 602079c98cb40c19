#include "hdrslam/slam/rectify.h"

#include <array>
#include <cmath>

#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {

ColourState ClassifyColour(const cv::Vec3b& levels, const InverseResponse& crf) {
  bool over = false, valid = true;
  for (int c = 0; c < 3; ++c) {
    if (levels[c] > crf.valid_max()) over = true;
    if (!crf.IsValidLevel(levels[c])) valid = false;
  }
  if (valid) return ColourState::kValid;
  return over ? ColourState::kOver : ColourState::kUnder;
}

RectifiedFrame RectifyFrame(const cv::Mat& rgb, double exposure_ms, double gain, const InverseResponse& crf,
                            const VignettingMap& vignetting) {
  HDRSLAM_CHECK(!rgb.empty() && rgb.type() == CV_8UC3, "rectification: the colour image must be 8-bit RGB");
  HDRSLAM_CHECK(std::isfinite(exposure_ms) && exposure_ms > 0.0 && std::isfinite(gain) && gain > 0.0,
                "rectification: exposure {} ms and gain {} must be > 0", exposure_ms, gain);
  HDRSLAM_CHECK(vignetting.empty() || (vignetting.width() == rgb.cols && vignetting.height() == rgb.rows),
                "rectification: the vignetting map is {}x{} but the image is {}x{}", vignetting.width(),
                vignetting.height(), rgb.cols, rgb.rows);
  // U(I) / (t gain) per level and channel; the vignetting divides per pixel.
  std::array<std::array<float, 256>, 3> lut{};
  for (int c = 0; c < 3; ++c)
    for (int level = 0; level < 256; ++level) lut[c][level] = static_cast<float>(crf(c, level) / (exposure_ms * gain));
  RectifiedFrame frame;
  frame.radiance.create(rgb.size(), CV_32FC3);
  frame.state.create(rgb.size(), CV_8U);
  ParallelFor(0, static_cast<std::size_t>(rgb.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const cv::Vec3b* in = rgb.ptr<cv::Vec3b>(y);
    const cv::Vec3f* v = vignetting.empty() ? nullptr : vignetting.factors().ptr<cv::Vec3f>(y);
    cv::Vec3f* out = frame.radiance.ptr<cv::Vec3f>(y);
    std::uint8_t* state = frame.state.ptr<std::uint8_t>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      const ColourState s = ClassifyColour(in[x], crf);
      state[x] = static_cast<std::uint8_t>(s);
      if (s != ColourState::kValid) {
        out[x] = cv::Vec3f(0, 0, 0);
        continue;
      }
      for (int c = 0; c < 3; ++c) out[x][c] = lut[c][in[x][c]] / (v ? v[x][c] : 1.0f);
    }
  });
  return frame;
}

}  // namespace hdrslam
