// Internal to slam/: the interior row of preprocessing's bilateral depth filter (frame.cc), compiled for the
// baseline target and for AVX2 and chosen at run time there; declared here for the test that compares them.
#pragma once

namespace hdrslam::internal {

// One output row of the bilateral filter, columns [x0, x1) whose (2r + 1)^2 taps all lie inside the image:
// rows[k] is the input row y - r + k (depths in metres, 0 where missing), spatial the (2r + 1)^2 spatial
// weights, inv_2sd = 1 / (2 sigma_depth^2). sum and weight_sum are scratch of the row's width; out[x] is the
// weighted mean of the taps' depths (weights spatial x exp(-(d - centre)^2 inv_2sd), missing depths 0), or 0
// where the centre has no depth. sum, weight_sum and out must not overlap each other or the input rows
// (restrict-qualified). The two instances give the same bits (no FMA in either);
// BilateralRowInteriorAvx2 only where the CPU has AVX2 (CpuHasAvx2, util/cpu_features.h).
void BilateralRowInteriorBaseline(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                                  float* sum, float* weight_sum, float* out);
void BilateralRowInteriorAvx2(const float* const* rows, int r, const float* spatial, float inv_2sd, int x0, int x1,
                              float* sum, float* weight_sum, float* out);

}  // namespace hdrslam::internal
