// The index map's two layouts (surfel_projection.h): fusion's per-pixel blocks must hold exactly the winners of
// the super-sampled cell image, block by block in raster order of the cells, for any thread count.
#include "hdrslam/slam/surfel_projection.h"

#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <vector>

#include "hdrslam/slam/prediction.h"
#include "slam/surfel_test_frames.h"

namespace hdrslam {
namespace {

// Surfels scattered in front of the camera, several per pixel on average, so that cells are shared (the nearest
// wins), some fall outside the image or behind the camera, and some sit at exactly equal depth (ties).
SurfelMap ScatteredSurfels(int count, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> lateral(-0.8f, 0.8f), depth(0.5f, 3.0f), coarse(0.0f, 1.0f);
  SurfelMap map;
  for (int i = 0; i < count; ++i) {
    float z = coarse(rng) < 0.2f ? 1.0f : depth(rng);  // a fifth at exactly 1 m: ties between equal depths
    if (coarse(rng) < 0.05f) z = -z;                    // behind the camera
    Surfel s;
    s.position = {lateral(rng) * z, 0.75f * lateral(rng) * z, z};
    s.normal = Eigen::Vector3f(lateral(rng), lateral(rng), -1.0f).normalized();
    s.radius = 0.01f;
    s.weight = 1.0f + coarse(rng);
    map.Add(s);
  }
  return map;
}

// Every band is visited exactly once, with its own rows, whatever the numbers of bands and threads (also when
// the bands do not divide among the threads, or are fewer than them).
TEST(ForEachBandOf, VisitsEveryBandOnceForAnyBandAndThreadCount) {
  for (int threads : {1, 2, 3, 16})
    for (int bands : {1, 2, 5, 8, 17, 32}) {
      std::vector<int> first_row(bands + 1);
      for (int b = 0; b <= bands; ++b) first_row[b] = 3 * b;
      std::vector<std::atomic<int>> visits(bands);
      std::atomic<bool> rows_right{true};
      internal::ForEachBandOf(bands, first_row, threads, [&](int band, int first, int end) {
        ++visits[band];
        if (first != 3 * band || end != 3 * band + 3) rows_right = false;
      });
      for (int b = 0; b < bands; ++b) EXPECT_EQ(visits[b].load(), 1) << bands << " bands, " << threads << " threads";
      EXPECT_TRUE(rows_right.load());
    }
}

TEST(IndexBlocks, HoldEachPixelsCellWinnersInRasterOrder) {
  const Intrinsics k = testing::IntrinsicsOf(testing::SmallCamera(40, 30));
  const SurfelMap map = ScatteredSurfels(6000, 5);
  const Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (const int ss : {1, 2, 4, 8}) {
    cv::Mat cells;
    RenderIndexMap(map, pose, k, ss, 2.5f, &cells);  // surfel ids per cell, -1 where empty
    for (const int threads : {1, 2, 3}) {
      SCOPED_TRACE(::testing::Message() << "supersample " << ss << ", " << threads << " threads");
      internal::IndexMapScratch scratch;
      internal::IndexBlocks blocks;
      internal::RenderIndexBlocks(map, pose, k, ss, 2.5f, threads, &scratch, &blocks);
      int winners = 0, mismatches = 0;
      for (int v = 0; v < k.height; ++v)
        for (int u = 0; u < k.width; ++u) {
          std::vector<int> expected, actual;
          for (int dv = 0; dv < ss; ++dv)
            for (int du = 0; du < ss; ++du) {
              const int id = cells.at<int>(v * ss + dv, u * ss + du);
              if (id >= 0) expected.push_back(id);
            }
          for (std::uint32_t e = blocks.Begin(u, v); e < blocks.Begin(u + 1, v); ++e) {
            actual.push_back(blocks.entries[e].surfel);
            // Camera frame = world frame here: the entry carries the surfel's own position, normal and weight.
            const internal::BlockEntry& b = blocks.entries[e];
            const Surfel s = map.Get(b.surfel);
            if (b.x != s.position.x() || b.y != s.position.y() || b.z != s.position.z() || b.nx != s.normal.x() ||
                b.ny != s.normal.y() || b.nz != s.normal.z() || b.weight != s.weight)
              ++mismatches;
          }
          winners += static_cast<int>(expected.size());
          if (expected != actual) ++mismatches;
        }
      EXPECT_EQ(mismatches, 0);
      EXPECT_GT(winners, k.width * k.height / 4);  // the scene is dense enough to test anything
    }
  }
}

}  // namespace
}  // namespace hdrslam
