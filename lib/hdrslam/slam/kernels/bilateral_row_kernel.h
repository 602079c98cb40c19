// Internal to slam/: the interior row of preprocessing's bilateral depth filter (frame.cc), compiled for the
// baseline target and for AVX2 and chosen at run time.
#pragma once

#include <bit>
#include <cstdint>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {

// exp(-x) for x >= 0 without a libm call and without branches, so that the loops over pixels vectorise:
// x clamped at 87 (by its bits: non-negative floats order like their bits, and an integer select is not a
// possibly trapping float comparison, which GCC refuses to if-convert), 2^t = 2^i 2^f with t = -x log2(e), i the
// nearest integer, f in [-0.5, 0.5], 2^f by its Taylor series to degree 6 (relative error < 2e-7), 2^i through
// the exponent bits. Also the weight of the border pixels, which frame.cc filters tap by tap.
inline float ExpNegative(float x) {
  constexpr std::int32_t kMaxBits = 0x42ae0000;  // 87.0f
  const std::int32_t x_bits = std::bit_cast<std::int32_t>(x);
  const float t = -1.44269504f * std::bit_cast<float>(x_bits < kMaxBits ? x_bits : kMaxBits);
  const int i = static_cast<int>(t - 0.5f);  // truncation towards zero: the nearest integer for t <= 0
  const float f = (t - static_cast<float>(i)) * 0.693147181f;
  const float p =
      1.0f + f * (1.0f + f * (0.5f + f * (1.0f / 6 + f * (1.0f / 24 + f * (1.0f / 120 + f * (1.0f / 720))))));
  return p * std::bit_cast<float>((i + 127) << 23);
}

// One output row of the bilateral filter, columns [x0, x1) whose (2r + 1)^2 taps all lie inside the image:
// rows[k] is the input row y - r + k (depths in metres, 0 where missing), spatial the (2r + 1)^2 spatial
// weights, inv_2sd = 1 / (2 sigma_depth^2). sum and weight_sum are scratch of the row's width; out[x] is the
// weighted mean of the taps' depths (weights spatial x exp(-(d - centre)^2 inv_2sd), missing depths 0), or 0
// where the centre has no depth. sum, weight_sum and out must not overlap each other or the input rows
// (restrict-qualified). The two instances give the same bits (no FMA in either);
// BilateralRowInterior runs the AVX2 instance where the build has it and the CPU has AVX2
// (KernelIsaAvailable(KernelIsa::kAvx2), util/cpu_features.h), else the baseline one.
void BilateralRowInterior(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                          float* sum, float* weight_sum, float* out);
void BilateralRowInteriorBaseline(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                                  float* sum, float* weight_sum, float* out);
#if HDRSLAM_X86_KERNELS
void BilateralRowInteriorAvx2(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                              float* sum, float* weight_sum, float* out);
#endif

}  // namespace hdrslam::internal
