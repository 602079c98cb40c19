// Internal to slam/: the conics of view prediction's splats (prediction.cc), computed for a block of culled
// surfels at a time in a loop that GCC vectorises, compiled for the baseline target and for AVX2 and chosen at
// run time. The conic of a disc (prediction.cc's Splat): in normalised image coordinates, offsets (s, t) from its
// projected centre (xc, yc) lie inside its projection iff A s^2 + B s t + C t^2 + D s + E t + F <= 0.
#pragma once

#include <cstdint>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {

// Surfels that passed the cheap tests of the culling, a block of them in camera coordinates (structure of
// arrays), and their conics and image extents. The conics are two square roots and four divisions in double
// precision per surfel, a chain of latencies that the per-surfel loop, with its branches on every surfel's
// tests in between, left mostly unoverlapped (docs/reconstruct.md has the timings).
constexpr int kConicBlock = 256;
struct ConicBlock {
  // In: position, unit normal (facing the camera), radius, n . p.
  alignas(32) float x[kConicBlock], y[kConicBlock], z[kConicBlock];
  alignas(32) float nx[kConicBlock], ny[kConicBlock], nz[kConicBlock];
  alignas(32) float radius[kConicBlock], plane[kConicBlock];
  std::int32_t surfel[kConicBlock];
  // Out: the Splat's conic (see there), 1 / (n . p), and the clipped extents in pixels.
  alignas(32) float xc[kConicBlock], yc[kConicBlock], a[kConicBlock], b[kConicBlock], c[kConicBlock];
  alignas(32) float d[kConicBlock], e[kConicBlock], f[kConicBlock], inv_z[kConicBlock], inv_plane[kConicBlock];
  alignas(32) float u_lo[kConicBlock], u_hi[kConicBlock], v_lo[kConicBlock], v_hi[kConicBlock];
};

struct ImageBounds {
  float fx, fy, cx, cy;
  float u_max, v_max;  // width - 1, height - 1
};

// The conic and the clipped pixel extents of the block's first `count` surfels (see splat_conics_kernel.cc), by the
// AVX2 instance where the CPU has AVX2, else by the baseline one. The two give the same bits.
void Conics(ConicBlock* block, int count, const ImageBounds& bounds);

// The two instances, for tests: ConicsAvx2 only where the build has it and the CPU has AVX2
// (KernelIsaAvailable(KernelIsa::kAvx2), util/cpu_features.h).
void ConicsBaseline(ConicBlock* block, int count, const ImageBounds& bounds);
#if HDRSLAM_X86_KERNELS
void ConicsAvx2(ConicBlock* block, int count, const ImageBounds& bounds);
#endif

}  // namespace hdrslam::internal
