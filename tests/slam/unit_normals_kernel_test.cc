// The vectorised unit normals of preprocessing (unit_normals_kernel.h) against the per-pixel OpenCV code they replaced
// (cv::norm, Vec::operator/=, Vec::dot): both instances (baseline and, where the CPU has it, AVX2) must give its
// bits, for normals that face the camera, normals that are turned, and pixels without one.
#include "hdrslam/slam/kernels/unit_normals_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {
namespace {

cv::Vec3f ReferenceNormal(const cv::Vec3f& cross, const cv::Vec3f& vertex) {
  cv::Vec3f normal = cross;
  const float norm = static_cast<float>(cv::norm(normal));
  if (!(norm > 0.0f)) return cv::Vec3f(0, 0, 0);
  normal /= norm;
  if (normal.dot(vertex) > 0.0f) normal = -normal;
  return normal;
}

TEST(UnitNormals, BothInstancesGiveTheOpenCvCodesBits) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f), signed_unit(-1.0f, 1.0f);
  int turned = 0, kept = 0, none = 0;
  for (int count : {1, 3, 7, 8, 9, 640, 641}) {
    std::vector<float> c[3], p[3];
    for (int k = 0; k < 3; ++k) c[k].resize(count), p[k].resize(count);
    for (int i = 0; i < count; ++i) {
      // Cross products of differences over a few pixels at 0.3-4 m: 1e-8 to 1e-3 m^2; a tenth without a normal.
      const float scale = std::pow(10.0f, -8.0f + 5.0f * unit(rng));
      const bool has_normal = unit(rng) > 0.1f;
      for (int k = 0; k < 3; ++k) {
        c[k][i] = has_normal ? scale * signed_unit(rng) : 0.0f;
        p[k][i] = k == 2 ? 0.3f + 3.7f * unit(rng) : signed_unit(rng);
      }
    }
    std::vector<float> n[3], m[3];
    for (int k = 0; k < 3; ++k) n[k].assign(count, -7.0f), m[k].assign(count, -7.0f);
    UnitNormalsBaseline(c[0].data(), c[1].data(), c[2].data(), p[0].data(), p[1].data(), p[2].data(), count,
                        n[0].data(), n[1].data(), n[2].data());
#if HDRSLAM_X86_KERNELS
    if (KernelIsaAvailable(KernelIsa::kAvx2))
      UnitNormalsAvx2(c[0].data(), c[1].data(), c[2].data(), p[0].data(), p[1].data(), p[2].data(), count,
                      m[0].data(), m[1].data(), m[2].data());
#endif
    for (int i = 0; i < count; ++i) {
      const cv::Vec3f cross(c[0][i], c[1][i], c[2][i]), vertex(p[0][i], p[1][i], p[2][i]);
      const cv::Vec3f expected = ReferenceNormal(cross, vertex);
      if (expected == cv::Vec3f(0, 0, 0)) ++none;
      else if (cross.dot(vertex) > 0.0f) ++turned;
      else ++kept;
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(std::memcmp(&expected[k], &n[k][i], sizeof(float)), 0)
            << "baseline, count " << count << ", pixel " << i << ", axis " << k << ": " << n[k][i] << " against "
            << expected[k];
        if (KernelIsaAvailable(KernelIsa::kAvx2)) {
          ASSERT_EQ(std::memcmp(&expected[k], &m[k][i], sizeof(float)), 0)
              << "avx2, count " << count << ", pixel " << i << ", axis " << k << ": " << m[k][i] << " against "
              << expected[k];
        }
      }
    }
  }
  if (!KernelIsaAvailable(KernelIsa::kAvx2)) std::printf("no AVX2 on this CPU, or no x86 instances in this build: only the baseline instance was checked\n");
  EXPECT_GT(turned, 200);
  EXPECT_GT(kept, 200);
  EXPECT_GT(none, 50);
}

}  // namespace
}  // namespace hdrslam::internal
