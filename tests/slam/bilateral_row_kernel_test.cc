// The bilateral filter's interior row (bilateral_row_kernel.h): the AVX2 and AVX-512 instances must give the
// baseline instance's bits, and both the filter's definition (a Gaussian-weighted mean, computed here in double with std::exp) to
// within float rounding.
#include "hdrslam/slam/kernels/bilateral_row_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <utility>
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
      [[maybe_unused]] std::vector<float> avx2(width, -1.0f), avx512(width, -1.0f);
      BilateralRowInteriorBaseline(rows.data(), r, spatial.data(), inv_2sd, x0, x1, sum.data(), weight_sum.data(),
                                   baseline.data());
#if HDRSLAM_X86_KERNELS
      if (KernelIsaAvailable(KernelIsa::kAvx2)) {
        BilateralRowInteriorAvx2(rows.data(), r, spatial.data(), inv_2sd, x0, x1, sum.data(), weight_sum.data(),
                                 avx2.data());
        ASSERT_EQ(std::memcmp(baseline.data() + x0, avx2.data() + x0, (x1 - x0) * sizeof(float)), 0)
            << "r " << r << ", width " << width;
      }
      if (KernelIsaAvailable(KernelIsa::kAvx512)) {
        BilateralRowInteriorAvx512(rows.data(), r, spatial.data(), inv_2sd, x0, x1, sum.data(), weight_sum.data(),
                                   avx512.data());
        ASSERT_EQ(std::memcmp(baseline.data() + x0, avx512.data() + x0, (x1 - x0) * sizeof(float)), 0)
            << "AVX-512, r " << r << ", width " << width;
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
  else if (!KernelIsaAvailable(KernelIsa::kAvx512)) std::printf("no AVX-512 on this CPU: its instance was not checked\n");
  EXPECT_GT(compared, 1800);
}

// The band kernel (each pair's range weight once) against the row kernel, bit for bit, for every instance this
// CPU runs: images with holes and depth steps, windows of radius 0 to 3, the interior rows split into bands of
// unequal sizes (each band fills its ring of weights from the rows above it).
TEST(BilateralRows, BandsGiveTheRowKernelsBits) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  EXPECT_EQ(ExpNegative(0.0f), 1.0f);  // the centre tap's weight, which the band kernel does not evaluate
  const float inv_2sd = 1.0f / (2.0f * 0.03f * 0.03f);
  int compared = 0;
  for (int r : {0, 1, 2, 3})
    for (auto [width, height] : {std::pair{2 * r + 1, 2 * r + 3}, std::pair{37, 29}, std::pair{640, 24}}) {
      const int side = 2 * r + 1;
      std::vector<float> spatial(side * side);
      for (int k = 0; k < side * side; ++k) spatial[k] = 0.2f + 0.8f * unit(rng);
      const std::size_t stride = width + 3;  // rows further apart than their width
      std::vector<float> depth(stride * height, -7.0f);
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
          depth[y * stride + x] =
              unit(rng) < 0.1f ? 0.0f : 1.0f + 0.04f * static_cast<float>((x / 5 + y / 4) % 9) + 0.05f * unit(rng);
      std::vector<float> expected(stride * height, 0.0f), sum(width), weight_sum(width);
      std::vector<const float*> rows(side);
      for (int y = r; y < height - r; ++y) {
        for (int k = 0; k < side; ++k) rows[k] = depth.data() + (y - r + k) * stride;
        BilateralRowInteriorBaseline(rows.data(), r, spatial.data(), inv_2sd, r, width - r, sum.data(),
                                     weight_sum.data(), expected.data() + y * stride);
      }
      using Instance = void (*)(const float*, std::size_t, int, int, const float*, float, int, int, float*, float*,
                                std::size_t);
      std::vector<std::pair<const char*, Instance>> instances = {{"baseline", BilateralRowsInteriorBaseline}};
#if HDRSLAM_X86_KERNELS
      if (KernelIsaAvailable(KernelIsa::kAvx2)) instances.push_back({"AVX2", BilateralRowsInteriorAvx2});
      if (KernelIsaAvailable(KernelIsa::kAvx512)) instances.push_back({"AVX-512", BilateralRowsInteriorAvx512});
#endif
      const int interior = height - 2 * r;
      const std::vector<int> cuts = {r, r + interior / 5, r + interior / 5 + 1, r + interior * 3 / 4, height - r};
      for (const auto& [name, instance] : instances) {
        std::vector<float> out(stride * height, 0.0f), scratch(BilateralRowsScratchFloats(r, width));
        for (std::size_t band = 0; band + 1 < cuts.size(); ++band)
          instance(depth.data(), stride, width, r, spatial.data(), inv_2sd, cuts[band], cuts[band + 1],
                   scratch.data(), out.data(), stride);
        for (int y = r; y < height - r; ++y, ++compared)
          ASSERT_EQ(std::memcmp(out.data() + y * stride + r, expected.data() + y * stride + r,
                                (width - 2 * r) * sizeof(float)), 0)
              << name << ", r " << r << ", " << width << "x" << height << ", row " << y;
      }
    }
  EXPECT_GT(compared, 200);
}

}  // namespace
}  // namespace hdrslam::internal
