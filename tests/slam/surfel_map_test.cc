// The surfel map's structure of arrays: surfels round-trip through Add/Get/Set, Compact keeps order, and the
// footprint is the 48 bytes per surfel.
#include "hdrslam/slam/surfel_map.h"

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

TEST(SurfelMap, RejectsBadIndicesAndFlags) {
  SurfelMap map;
  map.Add(MakeSurfel(1));
  EXPECT_NE(testing::ErrorOf([&] { map.Get(1); }).find("out of range"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { map.Set(5, MakeSurfel(1)); }).find("out of range"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { map.Compact({1, 1}); }).find("2 keep flags for 1 surfels"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
