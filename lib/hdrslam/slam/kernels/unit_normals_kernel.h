// Internal to slam/: the last step of preprocessing's normal maps (frame.cc), the cross products of a row's
// differences scaled to unit length and turned towards the camera, in a loop that GCC vectorises, compiled for
// the baseline target and for AVX2 and chosen at run time. Per pixel it is a square root in double precision and
// a division, a chain of latencies that the per-pixel loop, with its branches on the neighbours in between, left
// unoverlapped.
#pragma once

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {

// For each of `count` pixels: the cross product c (0 where the pixel has no normal) and the vertex p, as
// structure of arrays. Writes n = c * (1 / |c|), |c| = sqrt(c.c) in double rounded to float (OpenCV's cv::norm
// and Vec::operator/=), negated where n . p > 0 (summed as cv::Vec::dot sums), and 0 where |c| is not > 0. The
// two instances give the same bits. No two of the ten arrays may overlap (they are restrict-qualified).
void UnitNormals(const float* cx, const float* cy, const float* cz, const float* px, const float* py, const float* pz,
                 int count, float* nx, float* ny, float* nz);

// The two instances, for tests: UnitNormalsAvx2 only where the build has it and the CPU has AVX2
// (KernelIsaAvailable(KernelIsa::kAvx2), util/cpu_features.h).
void UnitNormalsBaseline(const float* cx, const float* cy, const float* cz, const float* px, const float* py,
                         const float* pz, int count, float* nx, float* ny, float* nz);
#if HDRSLAM_X86_KERNELS
void UnitNormalsAvx2(const float* cx, const float* cy, const float* cz, const float* px, const float* py,
                     const float* pz, int count, float* nx, float* ny, float* nz);
#endif

}  // namespace hdrslam::internal
