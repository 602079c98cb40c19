// The bilateral filter's interior row (bilateral_row_kernel.h), for the baseline ISA, AVX2 and AVX-512 (per
// function, so the rest of the library keeps the baseline ISA; without FMA, so that all give the same floats: the
// same operations per column in the same order, only more columns per instruction). Compiled with -ffp-contract=off
// (SAME_BITS in lib/CMakeLists.txt).
#include "hdrslam/slam/kernels/bilateral_row_kernel.h"

#include <bit>
#include <cstddef>
#include <cstdint>

namespace hdrslam::internal {
namespace {

// One output row of the bilateral filter, columns [x0, x1) whose (2r + 1)^2 taps all lie inside the image:
// rows[k] is the input row y - r + k. Per tap, a branch-free pass over the columns (a missing depth, 0, gets
// weight 0; depths are never negative or NaN, so the test is on the bits), accumulated in sum and weight_sum;
// GCC vectorises the column loop: 4 floats for the baseline target (SSE2), 8 in the AVX2 clone below, 16 in the
// AVX-512 one.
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

// Interior rows [y_begin, y_end), columns [r, width - r), with each pair's range weight computed once: the
// weight of pixel p's tap q, exp(-(d_q - d_p)^2 inv_2sd), is the bits of q's tap p (the difference only changes
// sign, exactly), so per row only the taps below (a > 0) and to the right on the row (a = 0, b > 0) are
// evaluated: the ones below into a ring of the last r + 1 rows' weights, which the next r rows read as their taps
// above; the centre tap's weight is exp(0) = 1 exactly. The rows before y_begin fill the ring first. The sums
// then run over the taps in BilateralRowInteriorBody's order with its operations, so the output has its bits.
HDRSLAM_ALWAYS_INLINE void BilateralRowsInteriorBody(const float* depth, std::size_t stride, int width, int r,
                                                     const float* spatial, float inv_2sd, int y_begin, int y_end,
                                                     float* scratch, float* out, std::size_t out_stride) {
  const int side = 2 * r + 1, below = r * side;  // taps per row below the centre row
  const std::size_t w = static_cast<std::size_t>(width);
  float* const ring = scratch;                                      // (r + 1) rows x `below` taps x width
  float* const right = ring + static_cast<std::size_t>(r + 1) * below * w;  // r taps x width
  float* __restrict sum = right + static_cast<std::size_t>(r) * w;
  float* __restrict weight_sum = sum + w;
  auto slot = [&](int y) { return ring + static_cast<std::size_t>(y % (r + 1)) * below * w; };
  const int x0 = r, x1 = width - r;
  for (int y = y_begin - r; y < y_end; ++y) {
    const float* __restrict centre = depth + static_cast<std::size_t>(y) * stride;
    // Taps (a, b) below, a in [1, r]: the weight of (y, x) and (y + a, x + b) at column x, where both exist.
    float* const own = slot(y);
    for (int a = 1; a <= r; ++a)
      for (int b = -r; b <= r; ++b) {
        const float* __restrict tap = depth + static_cast<std::size_t>(y + a) * stride + b;
        float* __restrict e = own + static_cast<std::size_t>((a - 1) * side + b + r) * w;
        const int lo = b < 0 ? -b : 0, hi = b > 0 ? width - b : width;
        for (int x = lo; x < hi; ++x) {
          const float diff = tap[x] - centre[x];
          e[x] = ExpNegative(diff * diff * inv_2sd);
        }
      }
    if (y < y_begin) continue;
    for (int b = 1; b <= r; ++b) {
      float* __restrict e = right + static_cast<std::size_t>(b - 1) * w;
      for (int x = 0; x < width - b; ++x) {
        const float diff = centre[x + b] - centre[x];
        e[x] = ExpNegative(diff * diff * inv_2sd);
      }
    }
    for (int x = x0; x < x1; ++x) sum[x] = weight_sum[x] = 0.0f;
    for (int a = -r; a <= r; ++a)
      for (int b = -r; b <= r; ++b) {
        const float* __restrict in = depth + static_cast<std::size_t>(y + a) * stride + b;
        const float w_spatial = spatial[(a + r) * side + b + r];
        // The tap's weight at column x is e[x]: (y + a, x + b)'s tap (-a, -b) read at x + b, or this row's own.
        const float* e;
        if (a < 0) e = slot(y + a) + static_cast<std::size_t>((-a - 1) * side - b + r) * w + b;
        else if (a > 0) e = own + static_cast<std::size_t>((a - 1) * side + b + r) * w;
        else if (b < 0) e = right + static_cast<std::size_t>(-b - 1) * w + b;
        else if (b > 0) e = right + static_cast<std::size_t>(b - 1) * w;
        else e = nullptr;  // the centre: exp(0) = 1
        if (e == nullptr) {
          for (int x = x0; x < x1; ++x) {
            const float d = in[x];
            const float weight = (std::bit_cast<std::int32_t>(d) > 0 ? w_spatial : 0.0f) * 1.0f;
            sum[x] += weight * d;
            weight_sum[x] += weight;
          }
          continue;
        }
        const float* __restrict ex = e;
        for (int x = x0; x < x1; ++x) {
          const float d = in[x];
          const float weight = (std::bit_cast<std::int32_t>(d) > 0 ? w_spatial : 0.0f) * ex[x];
          sum[x] += weight * d;
          weight_sum[x] += weight;
        }
      }
    float* __restrict o = out + static_cast<std::size_t>(y) * out_stride;
    for (int x = x0; x < x1; ++x) o[x] = centre[x] > 0.0f ? sum[x] / weight_sum[x] : 0.0f;
  }
}

}  // namespace

std::size_t BilateralRowsScratchFloats(int r, int width) {
  return (static_cast<std::size_t>(r + 1) * r * (2 * r + 1) + r + 2) * static_cast<std::size_t>(width);
}

void BilateralRowsInteriorBaseline(const float* depth, std::size_t stride, int width, int r, const float* spatial,
                                   float inv_2sd, int y_begin, int y_end, float* scratch, float* out,
                                   std::size_t out_stride) {
  BilateralRowsInteriorBody(depth, stride, width, r, spatial, inv_2sd, y_begin, y_end, scratch, out, out_stride);
}

#if HDRSLAM_X86_KERNELS
HDRSLAM_TARGET_AVX2 void BilateralRowsInteriorAvx2(const float* depth, std::size_t stride, int width, int r,
                                                   const float* spatial, float inv_2sd, int y_begin, int y_end,
                                                   float* scratch, float* out, std::size_t out_stride) {
  BilateralRowsInteriorBody(depth, stride, width, r, spatial, inv_2sd, y_begin, y_end, scratch, out, out_stride);
}

HDRSLAM_TARGET_AVX512 void BilateralRowsInteriorAvx512(const float* depth, std::size_t stride, int width, int r,
                                                       const float* spatial, float inv_2sd, int y_begin, int y_end,
                                                       float* scratch, float* out, std::size_t out_stride) {
  BilateralRowsInteriorBody(depth, stride, width, r, spatial, inv_2sd, y_begin, y_end, scratch, out, out_stride);
}
#endif

void BilateralRowsInterior(const float* depth, std::size_t stride, int width, int r, const float* spatial,
                           float inv_2sd, int y_begin, int y_end, float* scratch, float* out, std::size_t out_stride) {
#if HDRSLAM_X86_KERNELS
  if (KernelIsaAvailable(KernelIsa::kAvx512))
    return BilateralRowsInteriorAvx512(depth, stride, width, r, spatial, inv_2sd, y_begin, y_end, scratch, out,
                                       out_stride);
  if (KernelIsaAvailable(KernelIsa::kAvx2))
    return BilateralRowsInteriorAvx2(depth, stride, width, r, spatial, inv_2sd, y_begin, y_end, scratch, out,
                                     out_stride);
#endif
  BilateralRowsInteriorBaseline(depth, stride, width, r, spatial, inv_2sd, y_begin, y_end, scratch, out, out_stride);
}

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

HDRSLAM_TARGET_AVX512 void BilateralRowInteriorAvx512(const float* const* rows, int r, const float* spatial,
                                                      float inv_2sd, int x0, int x1, float* __restrict sum,
                                                      float* __restrict weight_sum, float* __restrict out) {
  BilateralRowInteriorBody(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
}
#endif

void BilateralRowInterior(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                          float* sum, float* weight_sum, float* out) {
#if HDRSLAM_X86_KERNELS
  if (KernelIsaAvailable(KernelIsa::kAvx512))
    return BilateralRowInteriorAvx512(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
  if (KernelIsaAvailable(KernelIsa::kAvx2))
    return BilateralRowInteriorAvx2(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
#endif
  BilateralRowInteriorBaseline(rows, r, spatial, inv_2sd, x0, x1, sum, weight_sum, out);
}

}  // namespace hdrslam::internal
