// Internal to slam/: the innermost loop of view prediction's splatting (prediction.cc), one row of one disc's
// bounding box z-buffered into the row's inverse depth, centre distance and winner. Two instances that give the
// same bits: a scalar one, and one of 4 pixels per step in SSE2 (part of the baseline x86-64 target, so chosen
// at compile time, not at run time). In scalar code GCC turns the row's selects into branches on which disc wins a pixel,
// data-dependent noise to the branch predictor; the SSE2 version has none. Each lane computes exactly the
// scalar expressions (same operations, same order, no contraction), so the results are identical.
#pragma once

#include <cstdint>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {

// The quantities of one splat row: pixel u of the row takes the disc when, with s = ray_x[u] - xc,
//   q = (a s + linear) s + constant <= 0 and inv_z = row_inv_z + ds s > min_inv_z   (its ray meets the disc)
// and inv_z > current * nearer_factor, or inv_z >= current * same_factor with s^2 + t2 < current distance^2.
struct SplatRowTerms {
  float xc, a, linear, constant;
  float row_inv_z, ds, min_inv_z, t2;
  float nearer_factor, same_factor;
  std::int32_t entry;
};

// Pixels [u0, u1] of the row, one at a time: the reference, and the code off x86 (HDRSLAM_X86_KERNELS 0).
void SplatRowScalar(const SplatRowTerms& k, const float* ray_x, int u0, int u1, float* inv_z_row,
                    float* distance_row, std::int32_t* winner_row);

#if HDRSLAM_X86_KERNELS && defined(__SSE2__)
// The same for a row of `width` pixels: 4 at a time while they lie in the row (lanes past u1 are masked and
// store back what they loaded, pixels of the same row: never another thread's), the rest by SplatRowScalar.
void SplatRowSse2(const SplatRowTerms& k, const float* ray_x, int u0, int u1, int width, float* inv_z_row,
                  float* distance_row, std::int32_t* winner_row);
#endif

// The entry: SplatRowSse2 where the x86 instances are built (and SSE2 is there), else SplatRowScalar.
void SplatRow(const SplatRowTerms& k, const float* ray_x, int u0, int u1, int width, float* inv_z_row,
              float* distance_row, std::int32_t* winner_row);

}  // namespace hdrslam::internal
