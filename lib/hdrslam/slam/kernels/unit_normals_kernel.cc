// Unit normals of a row (unit_normals_kernel.h). Compiled with -fno-trapping-math and -fno-math-errno, without
// which GCC does not vectorise the selects below, and -ffp-contract=off (SELECTS, VECTORISE and SAME_BITS in
// lib/CMakeLists.txt).
#include "hdrslam/slam/kernels/unit_normals_kernel.h"

#include <cmath>

namespace hdrslam::internal {

namespace {

// Each lane computes what the per-pixel code computed, operation by operation in the same order (no
// contraction), so the results do not depend on the vector width. cv::norm's sum starts from 0, whose addition
// to the first square (never -0) is exact, so it is left out here; Vec::dot's is kept, as it can turn a -0
// into +0.
HDRSLAM_ALWAYS_INLINE void UnitNormalsBody(const float* __restrict cx, const float* __restrict cy,
                                           const float* __restrict cz, const float* __restrict px,
                                           const float* __restrict py, const float* __restrict pz, int count,
                                           float* __restrict nx, float* __restrict ny, float* __restrict nz) {
  for (int i = 0; i < count; ++i) {
    const double x = cx[i], y = cy[i], z = cz[i];
    const float norm = static_cast<float>(std::sqrt(x * x + y * y + z * z));
    const float inv = 1.0f / norm;
    const float ux = cx[i] * inv, uy = cy[i] * inv, uz = cz[i] * inv;
    const float dot = ((0.0f + ux * px[i]) + uy * py[i]) + uz * pz[i];
    const float sign = dot > 0.0f ? -1.0f : 1.0f;  // x -1 is exactly the negation
    const bool unit = norm > 0.0f;
    nx[i] = unit ? sign * ux : 0.0f;
    ny[i] = unit ? sign * uy : 0.0f;
    nz[i] = unit ? sign * uz : 0.0f;
  }
}

}  // namespace

void UnitNormalsBaseline(const float* cx, const float* cy, const float* cz, const float* px, const float* py,
                         const float* pz, int count, float* nx, float* ny, float* nz) {
  UnitNormalsBody(cx, cy, cz, px, py, pz, count, nx, ny, nz);
}

#if HDRSLAM_X86_KERNELS
HDRSLAM_TARGET_AVX2 void UnitNormalsAvx2(const float* cx, const float* cy, const float* cz, const float* px,
                                         const float* py, const float* pz, int count, float* nx, float* ny,
                                         float* nz) {
  UnitNormalsBody(cx, cy, cz, px, py, pz, count, nx, ny, nz);
}
#endif

void UnitNormals(const float* cx, const float* cy, const float* cz, const float* px, const float* py, const float* pz,
                 int count, float* nx, float* ny, float* nz) {
#if HDRSLAM_X86_KERNELS
  if (KernelIsaAvailable(KernelIsa::kAvx2)) return UnitNormalsAvx2(cx, cy, cz, px, py, pz, count, nx, ny, nz);
#endif
  UnitNormalsBaseline(cx, cy, cz, px, py, pz, count, nx, ny, nz);
}

}  // namespace hdrslam::internal
