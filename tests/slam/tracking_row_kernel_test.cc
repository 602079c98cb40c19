// Tracking's row kernel (tracking_row_kernel.h): the AVX2 + FMA instance against the baseline one on a synthetic
// level (a tilted, textured plane seen by the frame and the prediction, a small motion between
// them, holes, saturated pixels). The FMA instance rounds differently, so the inlier counts must agree exactly
// and the sums within float rounding of a row's sums (relative 1e-4 of the largest magnitude of each sum).
#include "hdrslam/slam/kernels/tracking_row_kernel.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {
namespace {

struct Level {
  int width = 0, height = 0;
  std::vector<float> px, py, pz, nx, ny, nz, intensity;   // the frame, one array per coordinate
  std::vector<float> vertex, normal, photometric;         // the prediction, interleaved (3 floats per pixel)
};

// Plane z = 1.5 + 0.2 x - 0.1 y (metres) at fx = fy = 100, intensity a smooth pattern; 5% of the frame's pixels
// without depth and 3% of the prediction's photometric pixels NaN (saturated).
Level MakeLevel(int width, int height, std::mt19937* rng) {
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  Level level;
  level.width = width, level.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * height;
  for (auto* v : {&level.px, &level.py, &level.pz, &level.nx, &level.ny, &level.nz, &level.intensity}) v->resize(n);
  level.vertex.resize(3 * n), level.normal.resize(3 * n), level.photometric.resize(3 * n);
  const float fx = 100.0f, cx = 0.5f * (width - 1), cy = 0.5f * (height - 1);
  const float nlen = std::sqrt(0.2f * 0.2f + 0.1f * 0.1f + 1.0f);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const float rx = (x - cx) / fx, ry = (y - cy) / fx;
      const float z = 1.5f / (1.0f - 0.2f * rx + 0.1f * ry);
      const float noise = 0.002f * (unit(*rng) - 0.5f);
      const bool hole = unit(*rng) < 0.05f;
      level.px[i] = hole ? 0.0f : rx * (z + noise);
      level.py[i] = hole ? 0.0f : ry * (z + noise);
      level.pz[i] = hole ? 0.0f : z + noise;
      level.nx[i] = hole ? 0.0f : 0.2f / nlen;
      level.ny[i] = hole ? 0.0f : -0.1f / nlen;
      level.nz[i] = hole ? 0.0f : -1.0f / nlen;
      level.intensity[i] = std::sin(0.3f * x) + std::cos(0.2f * y) + 0.01f * unit(*rng);
      level.vertex[3 * i] = rx * z, level.vertex[3 * i + 1] = ry * z, level.vertex[3 * i + 2] = z;
      level.normal[3 * i] = 0.2f / nlen, level.normal[3 * i + 1] = -0.1f / nlen, level.normal[3 * i + 2] = -1.0f / nlen;
      const bool saturated = unit(*rng) < 0.03f;
      level.photometric[3 * i] = saturated ? std::numeric_limits<float>::quiet_NaN()
                                           : std::sin(0.3f * x + 0.05f) + std::cos(0.2f * y);
      level.photometric[3 * i + 1] = 0.3f * std::cos(0.3f * x + 0.05f);
      level.photometric[3 * i + 2] = -0.2f * std::sin(0.2f * y);
    }
  return level;
}

RowInput MakeInput(const Level& level, bool photometric) {
  RowInput in{};
  in.px = level.px.data(), in.py = level.py.data(), in.pz = level.pz.data();
  in.nx = level.nx.data(), in.ny = level.ny.data(), in.nz = level.nz.data();
  in.intensity = photometric ? level.intensity.data() : nullptr;
  in.width = level.width;
  in.predicted_vertex = level.vertex.data(), in.predicted_normal = level.normal.data();
  in.vertex_step = in.normal_step = 3 * level.width;
  in.photometric = level.photometric.data(), in.photometric_step = 3 * level.width;
  in.predicted_width = level.width, in.predicted_height = level.height;
  in.fx = in.fy = 100.0f, in.cx = 0.5f * (level.width - 1), in.cy = 0.5f * (level.height - 1);
  // A small rotation about y (0.01 rad) and a translation of 1 cm.
  const float c = std::cos(0.01f), s = std::sin(0.01f);
  const float r[9] = {c, 0, s, 0, 1, 0, -s, 0, c};
  std::copy(r, r + 9, in.r);
  in.t[0] = 0.01f, in.t[1] = -0.005f, in.t[2] = 0.003f;
  in.max_distance2_m2 = 0.1f * 0.1f, in.min_normal_cos = 0.9f, in.max_photometric_residual = 0.5f;
  in.icp_weight2 = 100.0f, in.huber = 1.345f * 0.1f;
  return in;
}

void ExpectClose(const NormalEquations& a, const NormalEquations& b, const char* name, int y) {
  ASSERT_EQ(a.icp_inliers, b.icp_inliers) << name << ", row " << y;
  ASSERT_EQ(a.photometric_inliers, b.photometric_inliers) << name << ", row " << y;
  ASSERT_EQ(a.depth_pixels, b.depth_pixels) << name << ", row " << y;
  double scale = 0.0;
  for (double v : a.ata) scale = std::max(scale, std::abs(v));
  for (int k = 0; k < 21; ++k) EXPECT_NEAR(a.ata[k], b.ata[k], 1e-4 * scale) << name << ", row " << y << ", A " << k;
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(a.atb[k], b.atb[k], 1e-4 * scale) << name << ", row " << y << ", b " << k;
  EXPECT_NEAR(a.icp_squared_m2, b.icp_squared_m2, 1e-4 * a.icp_squared_m2 + 1e-12) << name << ", row " << y;
  EXPECT_NEAR(a.photometric_squared, b.photometric_squared, 1e-4 * a.photometric_squared + 1e-12)
      << name << ", row " << y;
}

TEST(TrackingRow, InstancesAgreeWithTheBaseline) {
  std::mt19937 rng(31);
  using Instance = void (*)(const RowInput&, int, RowTerms*, NormalEquations*);
  std::vector<std::pair<const char*, Instance>> instances;
#if HDRSLAM_X86_KERNELS
  if (KernelIsaAvailable(KernelIsa::kAvx2Fma)) instances.push_back({"AVX2+FMA", TrackingRowAvx2Fma});
  if (KernelIsaAvailable(KernelIsa::kAvx512) && KernelIsaAvailable(KernelIsa::kAvx2Fma))
    instances.push_back({"AVX-512+FMA", TrackingRowAvx512});
#endif
  int inliers = 0;
  for (auto [width, height] : {std::pair{37, 9}, std::pair{160, 12}}) {
    const Level level = MakeLevel(width, height, &rng);
    for (bool photometric : {false, true}) {
      const RowInput in = MakeInput(level, photometric);
      RowTerms terms;
      terms.Resize(width);
      for (int y = 0; y < height; ++y) {
        NormalEquations baseline;
        TrackingRowBaseline(in, y, &terms, &baseline);
        inliers += baseline.icp_inliers + baseline.photometric_inliers;
        for (const auto& [name, instance] : instances) {
          NormalEquations other;
          instance(in, y, &terms, &other);
          ExpectClose(baseline, other, name, y);
        }
      }
    }
  }
  EXPECT_GT(inliers, 1000);  // the gates pass most pixels: the comparison is not of empty sums
  if (instances.empty()) std::printf("no AVX2 + FMA on this CPU, or no x86 instances in this build: only the baseline instance ran\n");
}

// The AVX-512 instance keeps the AVX2 + FMA one's arithmetic (the same contractions into FMA, the same 8 lanes of
// partial sums), so the two agree bit for bit: the pipeline's results on an AVX-512 CPU are those of AVX2.
TEST(TrackingRow, Avx512IsBitIdenticalToAvx2Fma) {
#if HDRSLAM_X86_KERNELS
  if (!KernelIsaAvailable(KernelIsa::kAvx512) || !KernelIsaAvailable(KernelIsa::kAvx2Fma))
    GTEST_SKIP() << "no AVX-512 on this CPU: its instance was not checked";
  std::mt19937 rng(32);
  int inliers = 0;
  for (auto [width, height] : {std::pair{37, 9}, std::pair{161, 12}, std::pair{640, 6}}) {
    const Level level = MakeLevel(width, height, &rng);
    for (bool photometric : {false, true}) {
      const RowInput in = MakeInput(level, photometric);
      RowTerms terms;
      terms.Resize(width);
      for (int y = 0; y < height; ++y) {
        NormalEquations avx2, avx512;
        TrackingRowAvx2Fma(in, y, &terms, &avx2);
        TrackingRowAvx512(in, y, &terms, &avx512);
        inliers += avx2.icp_inliers + avx2.photometric_inliers;
        // Bit for bit (memcmp, not ==: also -0 against +0), field by field (the struct has padding).
        const auto same = [](const auto& a, const auto& b) { return std::memcmp(&a, &b, sizeof(a)) == 0; };
        EXPECT_TRUE(same(avx2.ata, avx512.ata) && same(avx2.atb, avx512.atb) &&
                    same(avx2.icp_squared_m2, avx512.icp_squared_m2) &&
                    same(avx2.photometric_squared, avx512.photometric_squared) &&
                    avx2.icp_inliers == avx512.icp_inliers && avx2.photometric_inliers == avx512.photometric_inliers &&
                    avx2.depth_pixels == avx512.depth_pixels)
            << width << "x" << height << (photometric ? " photometric" : " geometry") << ", row " << y;
      }
    }
  }
  EXPECT_GT(inliers, 1000);
#else
  GTEST_SKIP() << "no x86 instances in this build";
#endif
}

}  // namespace
}  // namespace hdrslam::internal
