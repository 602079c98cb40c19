// Internal to slam/: the interior row of preprocessing's bilateral depth filter (frame.cc), compiled for the
// baseline target, for AVX2 and for AVX-512 and chosen at run time.
#pragma once

#include <bit>
#include <cstddef>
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
// (restrict-qualified). The instances give the same bits (no FMA in any); BilateralRowInterior runs the widest
// one the build has and the CPU runs (KernelIsaAvailable, util/cpu_features.h): AVX-512, AVX2, else baseline.
void BilateralRowInterior(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                          float* sum, float* weight_sum, float* out);
void BilateralRowInteriorBaseline(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                                  float* sum, float* weight_sum, float* out);
#if HDRSLAM_X86_KERNELS
void BilateralRowInteriorAvx2(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                              float* sum, float* weight_sum, float* out);
void BilateralRowInteriorAvx512(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                                float* sum, float* weight_sum, float* out);
#endif

// Interior rows [y_begin, y_end) of the filter at once (r <= y_begin <= y_end <= height - r, width >= 2r + 1):
// row y of `depth` (stride floats apart) filtered into row y of `out` (out_stride floats apart), columns
// [r, width - r), bit for bit what BilateralRowInterior gives row by row, with each pair of pixels' range weight
// computed once instead of twice (it is symmetric): 2r(r + 1) exponentials per pixel instead of (2r + 1)^2 - 1.
// scratch holds BilateralRowsScratchFloats(r, width) floats; out must not overlap depth or scratch. Instances
// and dispatch as BilateralRowInterior's.
std::size_t BilateralRowsScratchFloats(int r, int width);
void BilateralRowsInterior(const float* depth, std::size_t stride, int width, int r, const float* spatial,
                           float inv_2sd, int y_begin, int y_end, float* scratch, float* out, std::size_t out_stride);
void BilateralRowsInteriorBaseline(const float* depth, std::size_t stride, int width, int r, const float* spatial,
                                   float inv_2sd, int y_begin, int y_end, float* scratch, float* out,
                                   std::size_t out_stride);
#if HDRSLAM_X86_KERNELS
void BilateralRowsInteriorAvx2(const float* depth, std::size_t stride, int width, int r, const float* spatial,
                               float inv_2sd, int y_begin, int y_end, float* scratch, float* out,
                               std::size_t out_stride);
void BilateralRowsInteriorAvx512(const float* depth, std::size_t stride, int width, int r, const float* spatial,
                                 float inv_2sd, int y_begin, int y_end, float* scratch, float* out,
                                 std::size_t out_stride);
#endif

}  // namespace hdrslam::internal
