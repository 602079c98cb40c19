// Display encoding of linear radiance: Rec. 709 luminance, the sRGB transfer function to 8-bit codes, and the
// percentile "auto exposure" that maps a scene's radiance to [0, 1]. Shared by the surfel PLY's preview colours
// and hdrslam-export's tonemaps, so both agree on what "white" is.
#pragma once

#include <cstdint>
#include <vector>

namespace hdrslam {

// Rec. 709 luminance of linear RGB.
inline double Luminance709(double r, double g, double b) { return 0.2126 * r + 0.7152 * g + 0.0722 * b; }

// The sRGB transfer function (IEC 61966-2-1) of linear [0, 1] as an 8-bit code; values outside are clipped,
// NaN gives 0. Tabulated at 2^16 steps of the linear value (the quantum moves a code by < 0.06 at the steepest,
// linear part).
std::uint8_t SrgbEncode8(double linear);

// 1 / (the `percentile` (0, 100], nearest rank, of `luminance`), or 1 when it is empty or that value is not
// positive and finite (util/statistics.h's Percentile).
double PercentileScale(std::vector<double>& luminance, double percentile);

}  // namespace hdrslam
