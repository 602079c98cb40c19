// The bilateral filter's interior row (bilateral_row_kernel.h): the AVX2 instance must give the baseline instance's
// bits, and both the filter's definition (a Gaussian-weighted mean, computed here in double with std::exp) to
// within float rounding.
#include "hdrslam/slam/kernels/bilateral_row_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {
namespace {

TEST(BilateralRow, InstancesAgreeBitForBitAndWithTheDefinition) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  const float sigma_pixels = 1.5f, sigma_depth = 0.03f;
  const float inv_2sd = 1.0f / (2.0f * sigma_depth * sigma_depth);
  int compared = 0;
  for (int r : {1, 2, 3})
    for (int width : {2 * r + 1, 2 * r + 9, 640}) {
      const int side = 2 * r + 1;
      std::vector<float> spatial(side * side);
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          spatial[(dy + r) * side + dx + r] = std::exp(-(dx * dx + dy * dy) / (2.0f * sigma_pixels * sigma_pixels));
      // Rows of a surface at 1-2 m with steps of 4 cm and 5 cm noise (taps at up to ~3 sigma_depth, where the
      // weights vary most), and holes.
      std::vector<std::vector<float>> image(side, std::vector<float>(width));
      for (int k = 0; k < side; ++k)
        for (int x = 0; x < width; ++x)
          image[k][x] = unit(rng) < 0.1f ? 0.0f : 1.0f + 0.04f * static_cast<float>((x / 7) % 20) + 0.05f * unit(rng);
      std::vector<const float*> rows(side);
      for (int k = 0; k < side; ++k) rows[k] = image[k].data();
      const int x0 = r, x1 = width - r;
      std::vector<float> sum(width), weight_sum(width), baseline(width, -1.0f);
      [[maybe_unused]] std::vector<float> avx2(width, -1.0f);
      BilateralRowInteriorBaseline(rows.data(), r, spatial.data(), inv_2sd, x0, x1, sum.data(), weight_sum.data(),
                                   baseline.data());
#if HDRSLAM_X86_KERNELS
      if (KernelIsaAvailable(KernelIsa::kAvx2)) {
        BilateralRowInteriorAvx2(rows.data(), r, spatial.data(), inv_2sd, x0, x1, sum.data(), weight_sum.data(),
                                 avx2.data());
        ASSERT_EQ(std::memcmp(baseline.data() + x0, avx2.data() + x0, (x1 - x0) * sizeof(float)), 0)
            << "r " << r << ", width " << width;
      }
#endif
      for (int x = x0; x < x1; ++x) {
        const double centre = image[r][x];
        double expected = 0.0;
        if (centre > 0.0) {
          double s = 0.0, w = 0.0;
          for (int dy = 0; dy < side; ++dy)
            for (int dx = -r; dx <= r; ++dx) {
              const double d = image[dy][x + dx];
              if (!(d > 0.0)) continue;
              const double weight = spatial[dy * side + dx + r] * std::exp(-(d - centre) * (d - centre) * inv_2sd);
              s += weight * d;
              w += weight;
            }
          expected = s / w;
        }
        // Float sums of at most 49 taps (relative rounding < 49 x 2^-24 = 3e-6) and exp to < 2e-7.
        EXPECT_NEAR(baseline[x], expected, 5e-6 * expected) << "r " << r << ", width " << width << ", x " << x;
        ++compared;
      }
    }
  if (!KernelIsaAvailable(KernelIsa::kAvx2)) std::printf("no AVX2 on this CPU, or no x86 instances in this build: only the baseline instance was checked\n");
  EXPECT_GT(compared, 1800);
}

}  // namespace
}  // namespace hdrslam::internal
