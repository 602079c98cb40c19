// The bilateral filter's interior row (bilateral_row_kernel.h), for the baseline ISA and for AVX2 (per function,
// so the rest of the library keeps the baseline ISA; without FMA, so that both give the same floats: the same
// operations per column in the same order, only more columns per instruction). Compiled with -ffp-contract=off
// (SAME_BITS in lib/CMakeLists.txt).
#include "hdrslam/slam/kernels/bilateral_row_kernel.h"

#include <bit>
#include <cstdint>

namespace hdrslam::internal {
namespace {

// One output row of the bilateral filter, columns [x0, x1) whose (2r + 1)^2 taps all lie inside the image:
// rows[k] is the input row y - r + k. Per tap, a branch-free pass over the columns (a missing depth, 0, gets
// weight 0; depths are never negative or NaN, so the test is on the bits), accumulated in sum and weight_sum;
// GCC vectorises the column loop: 4 floats for the baseline target (SSE2), 8 in the AVX2 clone below.
HDRSLAM_ALWAYS_INLINE void BilateralRowInteriorBody(
    const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1, float* __restrict sum,
    float* __restrict weight_sum, float* __restrict out) {
  const float* __restrict centre = rows[r];
  for (int x = x0; x < x1; ++x) sum[x] = weight_sum[x] = 0.0f;
  for (int dy = 0; dy <= 2 * r; ++dy)
    for (int dx = -r; dx <= r; ++dx) {
      const float* __restrict in = rows[dy] + dx;
      const float w_spatial = spatial[dy * (2 * r + 1) + dx + r];
      for (int x = x0; x < x1; ++x) {
        const float d = in[x], diff = d - centre[x];
        const float w = (std::bit_cast<std::int32_t>(d) > 0 ? w_spatial : 0.0f) * ExpNegative(diff * diff * inv_2sd);
        sum[x] += w * d;
        weight_sum[x] += w;
      }
    }
  for (int x = x0; x < x1; ++x) out[x] = centre[x] > 0.0f ? sum[x] / weight_sum[x] : 0.0f;
}

}  // namespace

void BilateralRowInteriorBaseline(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                                  float* __restrict sum, float* __restrict weight_sum, float* __restrict out) {
  BilateralRowInteriorBody(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
}

#if HDRSLAM_X86_KERNELS
HDRSLAM_TARGET_AVX2 void BilateralRowInteriorAvx2(const float* const* rows, int r, const float* spatial,
                                                  float inv_2sd, int x0, int x1, float* __restrict sum,
                                                  float* __restrict weight_sum, float* __restrict out) {
  BilateralRowInteriorBody(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
}
#endif

void BilateralRowInterior(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                          float* sum, float* weight_sum, float* out) {
#if HDRSLAM_X86_KERNELS
  if (KernelIsaAvailable(KernelIsa::kAvx2))
    return BilateralRowInteriorAvx2(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
#endif
  BilateralRowInteriorBaseline(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
}

}  // namespace hdrslam::internal
