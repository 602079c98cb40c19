// The surfel map's structure of arrays: surfels round-trip through Add/Get/Set, Compact keeps order, and the
// footprint is the 48 bytes per surfel.
#include "hdrslam/slam/surfel_map.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <unordered_set>

#include <gtest/gtest.h>

#include "support/test_support.h"

namespace hdrslam {
namespace {

Surfel MakeSurfel(int i) {
  Surfel s;
  s.position = {0.1f * i, -0.2f * i, 1.0f + 0.01f * i};
  s.normal = Eigen::Vector3f(0.1f * i, 0.0f, -1.0f).normalized();
  s.radius = 0.002f + 0.0001f * i;
  s.weight = 0.5f * i;
  s.colour = i % 2 ? HdrColour::Valid({0.1f * i, 0.2f, 0.3f}, 1.0 + i) : HdrColour::Saturated(ColourState::kOver, 4.0 + i);
  s.created = static_cast<std::uint32_t>(i);
  s.last_seen = static_cast<std::uint32_t>(2 * i);
  return s;
}

void ExpectSame(const Surfel& a, const Surfel& b) {
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.normal, b.normal);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.weight, b.weight);
  EXPECT_EQ(a.colour.c1, b.colour.c1);
  EXPECT_EQ(a.colour.c2, b.colour.c2);
  EXPECT_EQ(a.colour.c3, b.colour.c3);
  EXPECT_EQ(a.colour.c4, b.colour.c4);
  EXPECT_EQ(a.created, b.created);
  EXPECT_EQ(a.last_seen, b.last_seen);
}

TEST(SurfelMap, AddGetSetRoundTripAndFootprint) {
  SurfelMap map;
  EXPECT_TRUE(map.empty());
  map.Reserve(10);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(map.Add(MakeSurfel(i)), static_cast<std::size_t>(i));
  ASSERT_EQ(map.size(), 10u);
  EXPECT_EQ(SurfelMap::kBytesPerSurfel, 48u);
  EXPECT_EQ(map.bytes(), 480u);
  for (int i = 0; i < 10; ++i) ExpectSame(map.Get(i), MakeSurfel(i));
  map.Set(3, MakeSurfel(7));
  ExpectSame(map.Get(3), MakeSurfel(7));
  ExpectSame(map.Get(4), MakeSurfel(4));
  // The arrays are the storage.
  EXPECT_EQ(map.z[5], MakeSurfel(5).position.z());
  EXPECT_EQ(map.last_seen[6], 12u);
  map.Clear();
  EXPECT_TRUE(map.empty());
  EXPECT_EQ(map.x.size(), 0u);
  EXPECT_EQ(map.colour.size(), 0u);
}

TEST(SurfelMap, CompactKeepsTheFlaggedSurfelsInOrder) {
  SurfelMap map;
  for (int i = 0; i < 1000; ++i) map.Add(MakeSurfel(i));
  std::vector<std::uint8_t> keep(1000);
  for (int i = 0; i < 1000; ++i) keep[i] = (i % 3 == 0 || i == 999) ? 1 : 0;
  map.Compact(keep);
  std::size_t j = 0;
  for (int i = 0; i < 1000; ++i)
    if (keep[i]) ExpectSame(map.Get(j++), MakeSurfel(i));
  EXPECT_EQ(map.size(), j);
  for (const std::size_t n : {map.y.size(), map.nz.size(), map.radius.size(), map.weight.size(), map.colour.size(),
                              map.created.size(), map.last_seen.size()})
    EXPECT_EQ(n, j);
}

// The surfels before the first dropped one stay in place, and a map that drops nothing is unchanged.
TEST(SurfelMap, CompactKeepsALeadingPrefixAndAllKeptMaps) {
  for (const int first_dropped : {0, 1, 700, 999, 1000}) {
    SurfelMap map;
    for (int i = 0; i < 1000; ++i) map.Add(MakeSurfel(i));
    std::vector<std::uint8_t> keep(1000, 1);
    for (int i = first_dropped; i < 1000; i += 2) keep[i] = 0;
    map.Compact(keep);
    std::size_t j = 0;
    for (int i = 0; i < 1000; ++i)
      if (keep[i]) ExpectSame(map.Get(j++), MakeSurfel(i));
    EXPECT_EQ(map.size(), j) << "first dropped " << first_dropped;
    EXPECT_EQ(map.last_seen.size(), j);
  }
}

// The live surfels of `map`, in order.
std::vector<Surfel> LiveSurfels(const SurfelMap& map) {
  std::vector<Surfel> live;
  for (std::size_t i = 0; i < map.size(); ++i)
    if (map.alive(i)) live.push_back(map.Get(i));
  return live;
}

// Random sequences of adds (in batches appended directly, as fusion does, or through Add) and removals (anywhere,
// mostly recent surfels) give, with deferred compaction at several slacks and with or without the block table,
// the live surfels of eager compaction (slack 0) in the same order; the tombstones stay below the slack, never
// widen a block's summary, and are never written back by a PLY-style walk over alive().
TEST(SurfelMap, DeferredCompactionKeepsTheEagerMapsLiveSurfelsInOrder) {
  for (const double slack : {SurfelMap::kDefaultCompactionSlack, 0.01, 0.3})
    for (const bool chunked : {true, false}) {
      SCOPED_TRACE(::testing::Message() << "slack " << slack << (chunked ? ", chunked" : ", full scan"));
      std::mt19937 rng(22);
      SurfelMap eager, deferred;
      eager.SetCompactionSlack(0.0);
      deferred.SetCompactionSlack(slack);
      deferred.SetChunked(chunked);
      int next_id = 0;
      for (int step = 0; step < 300; ++step) {
        // Add a batch: directly appended to the arrays or through Add.
        const int batch = static_cast<int>(rng() % 400);
        const bool direct = rng() % 2 == 0;
        for (SurfelMap* map : {&eager, &deferred}) {
          for (int k = 0; k < batch; ++k) {
            const Surfel s = MakeSurfel(next_id + k);
            if (!direct) {
              map->Add(s);
              continue;
            }
            map->x.push_back(s.position.x()), map->y.push_back(s.position.y()), map->z.push_back(s.position.z());
            map->nx.push_back(s.normal.x()), map->ny.push_back(s.normal.y()), map->nz.push_back(s.normal.z());
            map->radius.push_back(s.radius), map->weight.push_back(s.weight), map->colour.push_back(s.colour);
            map->created.push_back(s.created), map->last_seen.push_back(s.last_seen);
          }
          if (direct) map->BoundsChanged(map->covered(), map->size());
        }
        next_id += batch;
        // Remove some live surfels (by id: `created`), three in four among the last 2000 ids.
        std::unordered_set<std::uint32_t> ids;
        const int removals = static_cast<int>(rng() % 150);
        for (int k = 0; k < removals && next_id > 0; ++k) {
          const int span = rng() % 4 != 0 ? std::min(next_id, 2000) : next_id;
          ids.insert(static_cast<std::uint32_t>(next_id - 1 - static_cast<int>(rng() % span)));
        }
        for (SurfelMap* map : {&eager, &deferred}) {
          std::vector<std::uint32_t> slots;
          for (std::size_t i = 0; i < map->size(); ++i)
            if (map->alive(i) && ids.count(map->created[i])) slots.push_back(static_cast<std::uint32_t>(i));
          std::reverse(slots.begin(), slots.end());  // any order
          map->Remove(&slots);
        }
        ASSERT_EQ(eager.dead(), 0u);
        ASSERT_EQ(eager.live(), deferred.live());
        ASSERT_LT(static_cast<double>(deferred.dead()), std::max(1.0, slack * static_cast<double>(deferred.size())));
      }
      const std::vector<Surfel> want = LiveSurfels(eager), got = LiveSurfels(deferred);
      ASSERT_EQ(want.size(), got.size());
      ASSERT_GT(want.size(), 10000u);
      ASSERT_GT(deferred.dead(), 0u);  // the comparison saw tombstones
      for (std::size_t i = 0; i < want.size(); ++i) ExpectSame(got[i], want[i]);
      // Each block's summary is that of its live surfels.
      if (chunked) {
        ASSERT_EQ(deferred.covered(), deferred.size());
        for (std::size_t b = 0; b < deferred.blocks().size(); ++b) {
          float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY}, max_radius = 0;
          for (std::size_t i = b * SurfelMap::kBlockSurfels; i < std::min(deferred.size(), (b + 1) * SurfelMap::kBlockSurfels); ++i) {
            if (!deferred.alive(i)) continue;
            const float p[3] = {deferred.x[i], deferred.y[i], deferred.z[i]};
            for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
            max_radius = std::max(max_radius, deferred.radius[i]);
          }
          const SurfelBounds& box = deferred.blocks()[b];
          for (int a = 0; a < 3; ++a) ASSERT_EQ(box.lo[a], lo[a]) << "block " << b;
          for (int a = 0; a < 3; ++a) ASSERT_EQ(box.hi[a], hi[a]) << "block " << b;
          ASSERT_EQ(box.max_radius, max_radius) << "block " << b;
        }
      }
      // A tombstone is rejected by every pass's tests on its fields.
      for (std::size_t i = 0; i < deferred.size(); ++i)
        if (!deferred.alive(i)) {
          ASSERT_TRUE(std::isnan(deferred.x[i]) && std::isnan(deferred.z[i]) && std::isnan(deferred.weight[i]));
          ASSERT_EQ(deferred.radius[i], 0.0f);
        }
      // CompactDead leaves the eager map's arrays.
      deferred.CompactDead();
      EXPECT_EQ(deferred.dead(), 0u);
      ASSERT_EQ(deferred.size(), eager.size());
      for (std::size_t i = 0; i < eager.size(); ++i) ExpectSame(deferred.Get(i), eager.Get(i));
    }
}

TEST(SurfelMap, RemoveRejectsRepeatsAndBadIndices) {
  SurfelMap map;
  for (int i = 0; i < 100; ++i) map.Add(MakeSurfel(i));
  std::vector<std::uint32_t> twice = {5, 7, 5};
  EXPECT_NE(testing::ErrorOf([&] { map.Remove(&twice); }).find("listed twice"), std::string::npos);
  std::vector<std::uint32_t> beyond = {100};
  EXPECT_NE(testing::ErrorOf([&] { map.Remove(&beyond); }).find("out of range"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { map.SetCompactionSlack(1.0); }).find("not in [0, 1)"), std::string::npos);
}

TEST(SurfelMap, RejectsBadIndicesAndFlags) {
  SurfelMap map;
  map.Add(MakeSurfel(1));
  EXPECT_NE(testing::ErrorOf([&] { map.Get(1); }).find("out of range"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { map.Set(5, MakeSurfel(1)); }).find("out of range"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { map.Compact({1, 1}); }).find("2 keep flags for 1 surfels"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
