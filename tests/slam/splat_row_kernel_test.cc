// The two versions of the splat row (splat_row_kernel.h) must give the same bits: the SSE2 one is what prediction
// runs, the scalar one is the reference (and the code of targets without SSE2).
#include "hdrslam/slam/kernels/splat_row_kernel.h"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace hdrslam::internal {
namespace {

struct Row {
  std::vector<float> inv_z, distance2;
  std::vector<std::int32_t> winner;
};

// Rows of random discs over random z-buffers: empty pixels (0), NaN, depths within and beyond the same-surface
// tolerance of the disc's, and boxes that end at, before and past the last multiple of 4 and the row's end.
TEST(SplatRow, Sse2AndScalarVersionsGiveTheSameBits) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f), signed_unit(-1.0f, 1.0f);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  long long taken = 0, kept = 0;
  for (int width : {1, 3, 4, 5, 37, 640}) {
    std::vector<float> ray_x(width);
    for (int u = 0; u < width; ++u) ray_x[u] = (u - 0.5f * width) / 525.0f;
    for (int trial = 0; trial < 2000; ++trial) {
      int u0 = static_cast<int>(unit(rng) * width), u1 = u0 + static_cast<int>(unit(rng) * 9.0f);
      if (u0 >= width) u0 = width - 1;
      if (u1 >= width) u1 = width - 1;
      const float xc = ray_x[u0] + (u1 - u0) * 0.5f / 525.0f;
      SplatRowTerms k;
      k.xc = xc;
      k.a = 1.0f + unit(rng);
      k.linear = 1e-3f * signed_unit(rng);
      k.constant = -1e-5f * (u1 - u0 + 1) * (u1 - u0 + 1) * unit(rng);  // a disc of about the box's size
      k.row_inv_z = 0.3f + unit(rng);
      k.ds = signed_unit(rng);
      k.min_inv_z = 0.05f * k.row_inv_z * unit(rng) * 25.0f;  // some rays miss at a grazing angle
      k.t2 = 1e-6f * unit(rng);
      k.nearer_factor = 1.0f / 0.97f;
      k.same_factor = 1.0f / 1.03f;
      k.entry = trial;
      Row row;
      row.inv_z.resize(width);
      row.distance2.resize(width);
      row.winner.resize(width);
      for (int u = 0; u < width; ++u) {
        const float r = unit(rng);
        row.inv_z[u] = r < 0.2f ? 0.0f : r < 0.25f ? nan : k.row_inv_z * (0.9f + 0.2f * unit(rng));
        row.distance2[u] = unit(rng) < 0.1f ? nan : 2e-5f * unit(rng);
        row.winner[u] = row.inv_z[u] == 0.0f ? -1 : static_cast<std::int32_t>(rng() % 1000);
      }
      Row scalar = row, simd = row;
      SplatRowScalar(k, ray_x.data(), u0, u1, scalar.inv_z.data(), scalar.distance2.data(), scalar.winner.data());
      SplatRow(k, ray_x.data(), u0, u1, width, simd.inv_z.data(), simd.distance2.data(), simd.winner.data());
      ASSERT_EQ(std::memcmp(scalar.inv_z.data(), simd.inv_z.data(), width * sizeof(float)), 0)
          << "width " << width << ", trial " << trial;
      ASSERT_EQ(std::memcmp(scalar.distance2.data(), simd.distance2.data(), width * sizeof(float)), 0)
          << "width " << width << ", trial " << trial;
      ASSERT_EQ(scalar.winner, simd.winner) << "width " << width << ", trial " << trial;
      for (int u = u0; u <= u1; ++u) (scalar.winner[u] != row.winner[u] ? taken : kept) += 1;
    }
  }
  // Both outcomes occur often, so the comparison covers the selects both ways.
  EXPECT_GT(taken, 2000);
  EXPECT_GT(kept, 2000);
}

}  // namespace
}  // namespace hdrslam::internal
