// The surfel map's block table (issue 22, item 1): the bounds of every block and group contain their surfels
// after adding, setting, appending directly, compacting and fusing; and the passes that skip the blocks out of
// view (the prediction's cull with and without fusion's candidates, the index map, the removal of stale unstable
// surfels) give exactly what a scan of every surfel gives, compared on random maps and poses against the same
// map without a block table (SetChunked(false): every pass visits every surfel one by one).
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "hdrslam/geometry/intrinsics.h"
#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/slam/fusion.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/surfel_map.h"
#include "hdrslam/slam/surfel_projection.h"
#include "support/test_support.h"
#include "surfel_test_frames.h"

namespace hdrslam {
namespace {

using testing::IntrinsicsOf;
using testing::SmallCamera;

// The same floats bit for bit (tombstones' NaNs included).
bool SameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Every covered live surfel inside its block's box, radius and unstable_seen; every block inside its group's.
void ExpectBoundsContainTheirSurfels(const SurfelMap& map) {
  ASSERT_EQ(map.covered(), map.size());
  const auto& blocks = map.blocks();
  const auto& groups = map.groups();
  ASSERT_EQ(blocks.size(), (map.size() + SurfelMap::kBlockSurfels - 1) / SurfelMap::kBlockSurfels);
  ASSERT_EQ(groups.size(), (blocks.size() + SurfelMap::kGroupBlocks - 1) / SurfelMap::kGroupBlocks);
  int failures = 0;
  for (std::size_t i = 0; i < map.size() && failures < 5; ++i) {
    if (!map.alive(i)) continue;  // a tombstone (SurfelMap::Remove) is in no summary
    const SurfelBounds& b = blocks[i / SurfelMap::kBlockSurfels];
    const float p[3] = {map.x[i], map.y[i], map.z[i]};
    bool inside = map.radius[i] <= b.max_radius;
    for (int a = 0; a < 3; ++a) inside = inside && b.lo[a] <= p[a] && p[a] <= b.hi[a];
    if (map.weight[i] < map.stable_weight()) inside = inside && b.unstable_seen <= map.last_seen[i];
    if (!inside) {
      ++failures;
      ADD_FAILURE() << "surfel " << i << " outside its block's bounds";
    }
  }
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const SurfelBounds& b = blocks[k];
    const SurfelBounds& g = groups[k / SurfelMap::kGroupBlocks];
    if (EmptyBounds(b)) continue;
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(g.lo[a], b.lo[a]) << "block " << k;
      EXPECT_GE(g.hi[a], b.hi[a]) << "block " << k;
    }
    EXPECT_GE(g.max_radius, b.max_radius);
    EXPECT_LE(g.unstable_seen, b.unstable_seen);
  }
}

// Clusters of surfels (as a frame's new surfels come: neighbours in index are neighbours in space) scattered
// over a 16 m cube around the origin, some large, some facing away, some unstable and old.
SurfelMap RandomMap(std::uint64_t seed, int clusters) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  SurfelMap map;
  for (int c = 0; c < clusters; ++c) {
    const Eigen::Vector3f centre(8.0f * uniform(rng), 8.0f * uniform(rng), 8.0f * uniform(rng));
    const float spread = 0.05f + 0.6f * (0.5f + 0.5f * uniform(rng));
    const int count = 20 + static_cast<int>(150 * (0.5f + 0.5f * uniform(rng)));
    for (int k = 0; k < count; ++k) {
      Surfel s;
      s.position = centre + spread * Eigen::Vector3f(uniform(rng), uniform(rng), uniform(rng));
      s.normal = Eigen::Vector3f(uniform(rng), uniform(rng), uniform(rng)).normalized();
      s.radius = 0.002f + 0.05f * (0.5f + 0.5f * uniform(rng));
      s.weight = 4.0f * (0.5f + 0.5f * uniform(rng));
      s.colour = HdrColour::Valid({0.2f, 0.3f, 0.4f}, 10.0);
      s.created = static_cast<std::uint32_t>(c);
      s.last_seen = static_cast<std::uint32_t>(c + 40 * (0.5f + 0.5f * uniform(rng)));
      map.Add(s);
    }
  }
  return map;
}

// The same surfels without a block table, so every pass visits each one.
SurfelMap WithoutBlocks(const SurfelMap& map) {
  SurfelMap plain = map;
  plain.SetChunked(false);
  return plain;
}

Eigen::Isometry3d RandomPose(std::mt19937_64* rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::Quaterniond(uniform(*rng), uniform(*rng), uniform(*rng), uniform(*rng)).normalized().toRotationMatrix();
  pose.translation() = Eigen::Vector3d(6.0 * uniform(*rng), 6.0 * uniform(*rng), 6.0 * uniform(*rng));
  return pose;
}

void ExpectSameMat(const cv::Mat& a, const cv::Mat& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  ASSERT_EQ(a.type(), b.type()) << what;
  EXPECT_EQ(std::memcmp(a.data, b.data, a.total() * a.elemSize()), 0) << what;
}

TEST(SurfelChunks, BoundsContainTheirSurfelsAfterAddSetAppendAndCompact) {
  SurfelMap map = RandomMap(1, 120);
  ASSERT_GT(map.size(), 5000u);
  ExpectBoundsContainTheirSurfels(map);
  // Set moves a surfel far away: its block grows.
  Surfel s = map.Get(777);
  s.position = {50.0f, -40.0f, 30.0f};
  s.radius = 0.2f;
  map.Set(777, s);
  ExpectBoundsContainTheirSurfels(map);
  // Direct appends are covered on the next Add (or BoundsChanged).
  map.x.push_back(-60.0f), map.y.push_back(1.0f), map.z.push_back(2.0f);
  map.nx.push_back(0.0f), map.ny.push_back(0.0f), map.nz.push_back(1.0f);
  map.radius.push_back(0.01f), map.weight.push_back(0.5f), map.colour.push_back({});
  map.created.push_back(9), map.last_seen.push_back(9);
  EXPECT_EQ(map.covered(), map.size() - 1);
  map.Add(s);
  ExpectBoundsContainTheirSurfels(map);
  // A direct move, then BoundsChanged.
  map.y[4000] = 99.0f;
  map.BoundsChanged(4000, 4001);
  ExpectBoundsContainTheirSurfels(map);
  // Compacting from several first dropped surfels, and the stable weight changed.
  for (const int which : {0, 1, 2}) {
    const std::size_t first = which == 0 ? 3 : which == 1 ? 4095 : map.size() - 2;
    std::vector<std::uint8_t> keep(map.size(), 1);
    for (std::size_t i = first; i < map.size(); i += 3) keep[i] = 0;
    const std::size_t kept = map.size() - (map.size() - first + 2) / 3;
    map.Compact(keep, first);
    EXPECT_EQ(map.size(), kept);
    ExpectBoundsContainTheirSurfels(map);
  }
  map.SetStableWeight(3.5f);
  ExpectBoundsContainTheirSurfels(map);
  map.Clear();
  EXPECT_TRUE(map.blocks().empty());
  EXPECT_EQ(map.covered(), 0u);
}

// The culled passes against the full scans, on 40 random poses of two random maps: most blocks lie out of view,
// many straddle the frustum's planes, and some hold the camera.
TEST(SurfelChunks, CullingKeepsEverySurfelAFullScanKeeps) {
  const CameraInfo camera = SmallCamera(96, 72);
  const Intrinsics k = IntrinsicsOf(camera);
  std::mt19937_64 rng(7);
  std::size_t skipped = 0, total = 0;
  for (const std::uint64_t seed : {2u, 3u}) {
    const SurfelMap map = RandomMap(seed, 400);
    const SurfelMap plain = WithoutBlocks(map);
    ASSERT_EQ(plain.covered(), 0u);
    PredictionOptions options;
    options.max_depth_m = 7.0f;
    ViewPredictor culled(options, true), scanned(options, true), culled_alone(options, false);
    ModelPrediction a, b, c;
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Isometry3d pose = RandomPose(&rng);
      culled.Predict(map, pose, k, 30, &a);
      scanned.Predict(plain, pose, k, 30, &b);
      EXPECT_EQ(a.surfels_in_view, b.surfels_in_view) << "trial " << trial;
      ExpectSameMat(a.depth, b.depth, "depth");
      ExpectSameMat(a.surfel, b.surfel, "surfel");
      ExpectSameMat(a.levels[0].normal, b.levels[0].normal, "normal");
      culled_alone.Predict(map, pose, k, 30, &c);  // the blocks the prediction alone needs
      ExpectSameMat(c.depth, b.depth, "depth without candidates");
      ExpectSameMat(c.surfel, b.surfel, "surfel without candidates");
      EXPECT_EQ(culled.index_candidates(), nullptr);  // a chunked map's index map culls its own blocks
      ASSERT_NE(scanned.index_candidates(), nullptr);
      cv::Mat index_a, index_b;
      RenderIndexMap(map, pose, k, 4, 5.0f, &index_a);
      RenderIndexMap(plain, pose, k, 4, 5.0f, &index_b);
      ExpectSameMat(index_a, index_b, "index map");
      // The culling skips most of the map.
      internal::VisibleRanges ranges;
      const internal::FrustumBoxCull cull(pose, k);
      internal::CollectVisibleRanges(map, [&](const SurfelBounds& box) { return cull.MayIndex(box, 5.0f); }, &ranges);
      skipped += map.size() - ranges.total();
      total += map.size();
    }
  }
  EXPECT_GT(skipped, total / 2);
}

// Fusion on a map with a block table and on the same map without: the same map afterwards (merges, additions,
// free-space violations and stale unstable surfels removed), and the bounds still contain their surfels.
TEST(SurfelChunks, FusionGivesTheFullScansMapAndKeepsTheBounds) {
  const Scene scene(BuiltinScene("office"), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const SceneDescription& d = scene.description();
  const Eigen::Isometry3d pose = LookAt(d.path.start, d.path.look_at, d.path.up);
  // A random map around (unstable and old surfels included) and the office's first frame fused into it.
  SurfelMap map = RandomMap(5, 300);
  FusionOptions options;
  FuseFrame(testing::FrameFromView(ViewRenderer(camera).Render(scene, pose), camera, {0.001, 0.01, 3}), pose, 40,
            options, &map);
  ExpectBoundsContainTheirSurfels(map);
  SurfelMap plain = WithoutBlocks(map);
  SurfelMap eager = map;  // compacted on every removal (slack 0), as before deferred compaction
  eager.SetCompactionSlack(0.0);
  eager.CompactDead();
  Fuser with_blocks(options), without(options), compacting(options);
  int removed = 0;
  for (int f = 1; f <= 3; ++f) {
    const Eigen::Isometry3d moved = pose * Eigen::Translation3d(0.02 * f, 0.01 * f, -0.03 * f);
    const Frame frame =
        testing::FrameFromView(ViewRenderer(camera).Render(scene, moved), camera, {0.002, 0.01, std::uint64_t(3 + f)});
    const FusionStats a = with_blocks.Fuse(frame, moved, 40 + 20 * f, &map);
    const FusionStats b = without.Fuse(frame, moved, 40 + 20 * f, &plain);
    const FusionStats c = compacting.Fuse(frame, moved, 40 + 20 * f, &eager);
    EXPECT_EQ(c.merged, a.merged);
    EXPECT_EQ(c.added, a.added);
    EXPECT_EQ(c.removed, a.removed);
    // The live surfels of the deferred map are the eager map's, in order, bit for bit.
    ASSERT_EQ(eager.dead(), 0u);
    ASSERT_EQ(map.live(), eager.size());
    for (std::size_t i = 0, j = 0; i < map.size(); ++i) {
      if (!map.alive(i)) continue;
      const Surfel p = map.Get(i), q = eager.Get(j++);
      ASSERT_TRUE(p.position == q.position && p.normal == q.normal && p.radius == q.radius && p.weight == q.weight &&
                  p.colour.c1 == q.colour.c1 && p.colour.c4 == q.colour.c4 && p.created == q.created &&
                  p.last_seen == q.last_seen)
          << "live surfel " << j - 1 << " (slot " << i << ")";
    }
    EXPECT_EQ(a.merged, b.merged);
    EXPECT_EQ(a.added, b.added);
    EXPECT_EQ(a.removed, b.removed);
    removed += a.removed;
    ASSERT_EQ(map.size(), plain.size());
    EXPECT_EQ(map.dead(), plain.dead());
    for (std::size_t i = 0; i < map.size(); ++i) ASSERT_EQ(map.alive(i), plain.alive(i)) << "surfel " << i;
    EXPECT_TRUE(SameBits(map.x, plain.x));
    EXPECT_TRUE(SameBits(map.nz, plain.nz));
    EXPECT_TRUE(SameBits(map.weight, plain.weight));
    EXPECT_EQ(map.last_seen, plain.last_seen);
    ExpectBoundsContainTheirSurfels(map);
    EXPECT_EQ(plain.covered(), 0u);
  }
  EXPECT_GT(removed, 1000);  // the random map's stale unstable surfels, found through the blocks
  EXPECT_GT(map.dead(), 0u);   // and the comparison with the eager map saw tombstones
}

}  // namespace
}  // namespace hdrslam
