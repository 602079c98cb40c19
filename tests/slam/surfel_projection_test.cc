// The index map's two layouts (surfel_projection.h): fusion's per-pixel blocks must hold exactly the winners of
// the super-sampled cell image, block by block in raster order of the cells, for any thread count; and the
// prediction's candidates must give fusion's next index map exactly, at any pose within their margins.
#include "hdrslam/slam/surfel_projection.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <set>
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

// The index map of `map` at `pose`, of the candidates where given.
internal::IndexBlocks BlocksAt(const SurfelMap& map, const Eigen::Isometry3d& pose, const Intrinsics& k,
                               const internal::IndexCandidates* candidates) {
  internal::IndexMapScratch scratch;
  internal::IndexBlocks blocks;
  internal::RenderIndexBlocks(map, pose, k, 4, std::numeric_limits<float>::max(), 2, &scratch, &blocks, candidates);
  blocks.entries.resize(blocks.begin.back());  // this call's entries only
  return blocks;
}

// Issue 22, item 2: the candidates the prediction keeps at one pose give the index map at any pose within the
// margins (up to 5 degrees and 10 cm away) entry for entry, bit for bit, from fewer surfels than the map holds;
// poses and maps beyond what they cover are refused, so fusion then projects the whole map.
TEST(IndexCandidates, GiveTheWholeMapsIndexMapAtAnyPoseWithinTheMargins) {
  const Intrinsics k = testing::IntrinsicsOf(testing::SmallCamera(40, 30));
  SurfelMap map = ScatteredSurfels(6000, 5);
  // As many again out of view: beside the camera (just outside the field of view and far) and behind it.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  for (int i = 0; i < 6000; ++i) {
    Surfel s;
    const float z = 0.3f + 4.0f * unit(rng), side = unit(rng) < 0.5f ? -1.0f : 1.0f;
    if (i % 3 == 0) s.position = {side * (0.7f + 3.0f * unit(rng)) * z, (unit(rng) - 0.5f) * z, z};  // beside
    else if (i % 3 == 1) s.position = {(unit(rng) - 0.5f) * z, side * (0.55f + 2.0f * unit(rng)) * z, z};
    else s.position = {(unit(rng) - 0.5f) * 4.0f, (unit(rng) - 0.5f) * 4.0f, -z};  // behind
    s.normal = Eigen::Vector3f(0, 0, -1);
    s.radius = 0.01f;
    s.weight = 1.0f + unit(rng);
    map.Add(s);
  }
  map.SetChunked(false);  // candidates are kept of maps without a block table (a chunked map culls its blocks)
  const Eigen::Isometry3d culled_at = Eigen::Isometry3d::Identity();
  ViewPredictor predictor(PredictionOptions{}, /*keep_index_candidates=*/true);
  EXPECT_EQ(predictor.index_candidates(), nullptr);  // none before the first prediction
  ModelPrediction prediction;
  predictor.Predict(map, culled_at, k, 0, &prediction);
  const internal::IndexCandidates* candidates = predictor.index_candidates();
  ASSERT_NE(candidates, nullptr);
  EXPECT_LT(candidates->surfel.size(), map.size() * 3 / 5);  // the surfels out of view are culled
  EXPECT_TRUE(std::is_sorted(candidates->surfel.begin(), candidates->surfel.end()));

  const internal::IndexBlocks at_cull = BlocksAt(map, culled_at, k, nullptr);
  std::set<int> seen_at_cull;
  for (const internal::BlockEntry& e : at_cull.entries) seen_at_cull.insert(e.surfel);
  std::uniform_real_distribution<double> signed_unit(-1.0, 1.0);
  int newly_seen = 0;
  for (int trial = 0; trial < 40; ++trial) {
    // A random rotation of up to 4.9 degrees about a random axis and a move of up to 9.9 cm; every tenth trial at
    // the limits.
    const Eigen::Vector3d axis = Eigen::Vector3d(signed_unit(rng), signed_unit(rng), signed_unit(rng)).normalized();
    const Eigen::Vector3d move = Eigen::Vector3d(signed_unit(rng), signed_unit(rng), signed_unit(rng)).normalized();
    const double fraction = trial % 10 == 0 ? 1.0 : unit(rng);
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    motion.linear() = Eigen::AngleAxisd(fraction * 4.9 * M_PI / 180.0, axis).toRotationMatrix();
    motion.translation() = fraction * 0.099 * move;
    const Eigen::Isometry3d pose = culled_at * motion;
    SCOPED_TRACE(::testing::Message() << "trial " << trial);
    ASSERT_TRUE(internal::CandidatesCover(*candidates, map, pose, k));
    const internal::IndexBlocks whole = BlocksAt(map, pose, k, nullptr);
    const internal::IndexBlocks culled = BlocksAt(map, pose, k, candidates);
    ASSERT_EQ(whole.begin, culled.begin);
    ASSERT_EQ(whole.entries.size(), culled.entries.size());
    EXPECT_EQ(std::memcmp(whole.entries.data(), culled.entries.data(),
                          whole.entries.size() * sizeof(internal::BlockEntry)),
              0);
    for (const internal::BlockEntry& e : whole.entries) newly_seen += seen_at_cull.count(e.surfel) == 0;
  }
  EXPECT_GT(newly_seen, 100);  // the moves bring surfels into view that were outside it at the culling pose

  // Beyond the margins, for another map or another camera: not covered.
  Eigen::Isometry3d turned = culled_at;
  turned.linear() = Eigen::AngleAxisd(5.2 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_FALSE(internal::CandidatesCover(*candidates, map, turned, k));
  Eigen::Isometry3d moved = culled_at;
  moved.translation() = Eigen::Vector3d(0.0, 0.0, 0.101);
  EXPECT_FALSE(internal::CandidatesCover(*candidates, map, moved, k));
  Intrinsics wider = k;
  wider.fx *= 0.9f;
  EXPECT_FALSE(internal::CandidatesCover(*candidates, map, culled_at, wider));
  SurfelMap grown = map;
  grown.Add(map.Get(0));
  EXPECT_FALSE(internal::CandidatesCover(*candidates, grown, culled_at, k));
}

}  // namespace
}  // namespace hdrslam
