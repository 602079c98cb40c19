// The surfel PLY: the header exactly as docs/formats.md gives it, a round trip of every field, the weight
// filter, the removed surfels skipped, the colour-state mapping (not the c4 encoding), the preview tonemap, and
// malformed files.
#include "hdrslam/slam/surfel_ply.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <tuple>
#include <vector>

#include "support/test_support.h"

namespace hdrslam {
namespace {

using ::testing::HasSubstr;

// Fills the map's public arrays directly (independent of SurfelMap's methods).
void Push(SurfelMap* map, const Eigen::Vector3f& p, const Eigen::Vector3f& n, float radius, float weight,
          HdrColour colour, std::uint32_t last_seen) {
  map->x.push_back(p.x());
  map->y.push_back(p.y());
  map->z.push_back(p.z());
  map->nx.push_back(n.x());
  map->ny.push_back(n.y());
  map->nz.push_back(n.z());
  map->radius.push_back(radius);
  map->weight.push_back(weight);
  map->colour.push_back(colour);
  map->created.push_back(0);
  map->last_seen.push_back(last_seen);
}

SurfelMap RandomMap(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-3.0f, 3.0f), unit(-1.0f, 1.0f), log_radiance(-8.0f, 4.0f);
  std::uniform_real_distribution<float> weight(0.0f, 30.0f);
  std::uniform_int_distribution<int> state(0, 3);
  SurfelMap map;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f normal = Eigen::Vector3f(unit(rng), unit(rng), unit(rng) + 2.0f).normalized();
    HdrColour colour;
    switch (state(rng)) {
      case 0:
      case 1:
        colour = HdrColour::Valid({std::exp2(log_radiance(rng)), std::exp2(log_radiance(rng)),
                                   std::exp2(log_radiance(rng))},
                                  1.0 + weight(rng));
        break;
      case 2:
        colour = HdrColour::Saturated(ColourState::kOver, 2.0);
        FuseColour({ColourState::kOver, {}, 1.0, 16.0}, &colour);
        break;
      default:
        colour = HdrColour::Saturated(ColourState::kUnder, 33.0);
        FuseColour({ColourState::kUnder, {}, 1.0, 8.0}, &colour);
        break;
    }
    Push(&map, {pos(rng), pos(rng), pos(rng)}, normal, 0.001f + 0.01f * std::abs(unit(rng)), weight(rng), colour,
         static_cast<std::uint32_t>(i * 7 + 1));
  }
  return map;
}

TEST(SurfelPly, HeaderIsExactlyTheDocumentedOne) {
  testing::TempDir dir;
  SurfelMap map = RandomMap(5, 1);
  SurfelPlyOptions options;
  options.all = true;
  const SurfelPlyWriteResult result = WriteSurfelPly(dir / "model.ply", map, options);
  const std::string text = testing::ReadText(dir / "model.ply");
  const std::string expected_tail =
      "element vertex 5\n"
      "property float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property float radius\nproperty float weight\n"
      "property float color_confidence\n"
      "property float radiance_r\nproperty float radiance_g\nproperty float radiance_b\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "property uchar color_state\n"
      "property float exposure_min_ms\nproperty float exposure_max_ms\n"
      "property uint32 last_seen\n"
      "end_header\n";
  ASSERT_EQ(text.rfind("ply\nformat binary_little_endian 1.0\ncomment hdrslam surfel model", 0), 0u);
  const std::size_t header_end = text.find("end_header\n") + std::string("end_header\n").size();
  const std::string header = text.substr(0, header_end);
  ASSERT_GE(header.size(), expected_tail.size());
  EXPECT_EQ(header.substr(header.size() - expected_tail.size()), expected_tail);
  EXPECT_THAT(header, HasSubstr(fmt::format("comment preview_scale {:.9g}", result.preview_scale)));
  EXPECT_EQ(text.size() - header_end, 5u * 64u);  // 64-byte records
}

TEST(SurfelPly, RoundTripKeepsEveryField) {
  testing::TempDir dir;
  const SurfelMap map = RandomMap(2000, 2);
  SurfelPlyOptions options;
  options.all = true;
  const SurfelPlyWriteResult result = WriteSurfelPly(dir / "model.ply", map, options);
  EXPECT_EQ(result.written, 2000u);
  EXPECT_EQ(result.valid + result.underexposed + result.overexposed, 2000u);
  const SurfelPlyData data = ReadSurfelPly(dir / "model.ply");
  ASSERT_EQ(data.size(), 2000u);
  std::size_t valid = 0;
  for (std::size_t i = 0; i < map.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(data.x[i], map.x[i]);
    EXPECT_EQ(data.y[i], map.y[i]);
    EXPECT_EQ(data.z[i], map.z[i]);
    EXPECT_EQ(data.nx[i], map.nx[i]);
    EXPECT_EQ(data.ny[i], map.ny[i]);
    EXPECT_EQ(data.nz[i], map.nz[i]);
    EXPECT_EQ(data.radius[i], map.radius[i]);
    EXPECT_EQ(data.weight[i], map.weight[i]);
    EXPECT_EQ(data.last_seen[i], map.last_seen[i]);
    const HdrColour& c = map.colour[i];
    if (c.valid()) {
      ++valid;
      EXPECT_EQ(data.color_state[i], 0);
      EXPECT_FLOAT_EQ(data.color_confidence[i], static_cast<float>(c.confidence()));
      EXPECT_EQ(data.radiance_r[i], c.radiance().x());
      EXPECT_EQ(data.radiance_g[i], c.radiance().y());
      EXPECT_EQ(data.radiance_b[i], c.radiance().z());
      EXPECT_EQ(data.exposure_min_ms[i], 0.0f);
      EXPECT_EQ(data.exposure_max_ms[i], 0.0f);
    } else {
      EXPECT_EQ(data.color_confidence[i], 0.0f);
      EXPECT_EQ(data.radiance_r[i], 0.0f);
      EXPECT_EQ(data.radiance_b[i], 0.0f);
    }
  }
  EXPECT_EQ(valid, result.valid);
  // The preview: the 99th percentile of valid luminance maps to white, so ~1% of valid surfels clip.
  std::size_t clipped = 0;
  for (std::size_t i = 0; i < data.size(); ++i)
    if (data.color_state[i] == 0 && 0.2126 * data.radiance_r[i] + 0.7152 * data.radiance_g[i] +
                                            0.0722 * data.radiance_b[i] >
                                        1.0 / result.preview_scale)
      ++clipped;
  EXPECT_NEAR(static_cast<double>(clipped) / valid, 0.01, 0.0021);
}

// Tombstones (SurfelMap::Remove, not yet compacted) are never written, with the weight filter or without: the
// file is the compacted map's, byte for byte.
TEST(SurfelPly, SkipsRemovedSurfels) {
  testing::TempDir dir;
  SurfelMap map = RandomMap(3000, 2);
  map.SetCompactionSlack(0.5);  // leaves the tombstones in place
  std::vector<std::uint32_t> removed;
  for (std::uint32_t i = 5; i < 3000; i += 7) removed.push_back(i);
  map.Remove(&removed);
  ASSERT_EQ(map.dead(), removed.size());
  SurfelMap compacted = map;
  compacted.CompactDead();
  ASSERT_EQ(compacted.size(), map.live());
  for (const bool all : {true, false}) {
    SurfelPlyOptions options;
    options.all = all;
    const SurfelPlyWriteResult a = WriteSurfelPly(dir / "deferred.ply", map, options);
    const SurfelPlyWriteResult b = WriteSurfelPly(dir / "compacted.ply", compacted, options);
    EXPECT_EQ(a.written, b.written);
    if (all) {
      EXPECT_EQ(a.written, map.live());
    }
    EXPECT_EQ(testing::ReadText(dir / "deferred.ply"), testing::ReadText(dir / "compacted.ply"));
  }
}

TEST(SurfelPly, ToSurfelMapGivesBackTheSameColourCodes) {
  const SurfelMap map = RandomMap(500, 11);
  testing::TempDir dir;
  SurfelPlyOptions options;
  options.all = true;
  WriteSurfelPly(dir / "model.ply", map, options);
  SurfelPlyData data = ReadSurfelPly(dir / "model.ply");
  const SurfelMap back = ToSurfelMap(data);
  ASSERT_EQ(back.size(), map.size());
  for (std::size_t i = 0; i < map.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(back.x[i], map.x[i]);
    EXPECT_EQ(back.nz[i], map.nz[i]);
    EXPECT_EQ(back.radius[i], map.radius[i]);
    EXPECT_EQ(back.weight[i], map.weight[i]);
    EXPECT_EQ(back.last_seen[i], map.last_seen[i]);
    const HdrColour a = map.colour[i], b = back.colour[i];
    EXPECT_EQ(std::make_tuple(a.c1, a.c2, a.c3, a.c4), std::make_tuple(b.c1, b.c2, b.c3, b.c4));
  }
  // Compact keeps the flagged vertices of every array, in order.
  std::vector<std::uint8_t> keep(data.size(), 0);
  keep[3] = keep[7] = 1;
  data.Compact(keep);
  ASSERT_EQ(data.size(), 2u);
  EXPECT_EQ(data.x[1], map.x[7]);
  EXPECT_EQ(data.last_seen[0], map.last_seen[3]);
  EXPECT_EQ(data.color_state.size(), 2u);
}

TEST(SurfelPly, ReadsModelsOfSeveralChunks) {
  const SurfelMap map = RandomMap(150000, 12);  // the reader decodes 65536 records at a time
  testing::TempDir dir;
  SurfelPlyOptions options;
  options.all = true;
  WriteSurfelPly(dir / "model.ply", map, options);
  const SurfelPlyData data = ReadSurfelPly(dir / "model.ply");
  ASSERT_EQ(data.size(), map.size());
  for (const std::size_t i : {std::size_t{0}, std::size_t{65535}, std::size_t{65536}, std::size_t{131072},
                              map.size() - 1}) {
    EXPECT_EQ(data.x[i], map.x[i]) << i;
    EXPECT_EQ(data.last_seen[i], map.last_seen[i]) << i;
  }
}

TEST(SurfelPly, StateMappingAndPreviewOfInvalidColours) {
  testing::TempDir dir;
  SurfelMap map;
  const Eigen::Vector3f p(0, 0, 1), n(0, 0, -1);
  HdrColour over = HdrColour::Saturated(ColourState::kOver, 10.0);
  FuseColour({ColourState::kOver, {}, 1.0, 2.5}, &over);
  HdrColour under = HdrColour::Saturated(ColourState::kUnder, 20.0);
  FuseColour({ColourState::kUnder, {}, 1.0, 80.0}, &under);
  ASSERT_EQ(over.c4, 0);   // the map's encoding: 0 over ...
  ASSERT_EQ(under.c4, 1);  // ... 1 under; the PLY's color_state is the other way round
  Push(&map, p, n, 0.01f, 20, HdrColour::Valid({0.5f, 0.25f, 0.125f}, 4.0), 3);
  Push(&map, p, n, 0.01f, 20, over, 4);
  Push(&map, p, n, 0.01f, 20, under, 5);
  Push(&map, p, n, 0.01f, 20, HdrColour(), 6);  // never observed: written as underexposed
  const SurfelPlyWriteResult result = WriteSurfelPly(dir / "m.ply", map);
  EXPECT_EQ(result.valid, 1u);
  EXPECT_EQ(result.overexposed, 1u);
  EXPECT_EQ(result.underexposed, 2u);
  const SurfelPlyData data = ReadSurfelPly(dir / "m.ply");
  ASSERT_EQ(data.size(), 4u);
  EXPECT_EQ(data.color_state[0], 0);
  EXPECT_EQ(data.color_state[1], 2);
  EXPECT_EQ(data.color_state[2], 1);
  EXPECT_EQ(data.color_state[3], 1);
  EXPECT_NEAR(data.exposure_min_ms[1], 2.5, 2.5 * 1e-3);
  EXPECT_NEAR(data.exposure_max_ms[1], 10.0, 10.0 * 1e-3);
  EXPECT_NEAR(data.exposure_min_ms[2], 20.0, 20.0 * 1e-3);
  EXPECT_NEAR(data.exposure_max_ms[2], 80.0, 80.0 * 1e-3);
  EXPECT_EQ(data.exposure_min_ms[3], 0.0f);
  EXPECT_EQ(data.red[1], 255);  // over: white
  EXPECT_EQ(data.blue[1], 255);
  EXPECT_EQ(data.red[2], 0);  // under: black
  EXPECT_NEAR(data.color_confidence[0], 4.0, 4e-3);
  // One valid surfel: its luminance is the percentile, scale = 1 / Y.
  const double y = 0.2126 * 0.5 + 0.7152 * 0.25 + 0.0722 * 0.125;
  EXPECT_NEAR(result.preview_scale, 1.0 / y, 1e-3 / y);
  // sRGB of 0.5 / Y = 1.68 (clipped: 255), 0.25 / Y = 0.84 -> 236, 0.125 / Y = 0.42 -> 173.
  EXPECT_EQ(data.red[0], 255);
  EXPECT_NEAR(data.green[0], 255.0 * (1.055 * std::pow(0.25 / y, 1 / 2.4) - 0.055), 1.0);
  EXPECT_NEAR(data.blue[0], 255.0 * (1.055 * std::pow(0.125 / y, 1 / 2.4) - 0.055), 1.0);
}

TEST(SurfelPly, OnlyConfidentSurfelsUnlessAll) {
  testing::TempDir dir;
  const SurfelMap map = RandomMap(500, 3);  // weights uniform in [0, 30)
  std::size_t confident = 0;
  for (float w : map.weight) confident += w >= 10.0f;
  const SurfelPlyWriteResult result = WriteSurfelPly(dir / "m.ply", map);
  EXPECT_EQ(result.written, confident);
  const SurfelPlyData data = ReadSurfelPly(dir / "m.ply");
  ASSERT_EQ(data.size(), confident);
  for (float w : data.weight) EXPECT_GE(w, 10.0f);
  // Order is kept: the first written surfel is the first confident one.
  std::size_t first = 0;
  while (map.weight[first] < 10.0f) ++first;
  EXPECT_EQ(data.x[0], map.x[first]);
  SurfelPlyOptions options;
  options.min_weight = 25.0f;
  std::size_t above = 0;
  for (float w : map.weight) above += w >= 25.0f;
  EXPECT_EQ(WriteSurfelPly(dir / "m.ply", map, options).written, above);
  options.all = true;
  EXPECT_EQ(WriteSurfelPly(dir / "m.ply", map, options).written, 500u);
  options.min_weight = -1.0f;
  EXPECT_THAT(testing::ErrorOf([&] { WriteSurfelPly(dir / "m.ply", map, options); }), HasSubstr("min_weight"));
}

TEST(SurfelPly, MalformedFilesNameTheFile) {
  testing::TempDir dir;
  SurfelPlyOptions options;
  options.all = true;
  WriteSurfelPly(dir / "m.ply", RandomMap(10, 4), options);
  const std::string good = testing::ReadText(dir / "m.ply");
  const auto bad = dir / "bad.ply";

  testing::WriteText(bad, good.substr(0, good.size() - 100));
  std::string message = testing::ErrorOf([&] { ReadSurfelPly(bad); });
  EXPECT_THAT(message, HasSubstr(bad.string()));
  EXPECT_THAT(message, HasSubstr("truncated: 10 vertices need 640 bytes"));

  // A corrupt vertex count is refused before anything is allocated for it.
  std::string huge = good;
  huge.replace(huge.find("element vertex 10"), 17, "element vertex 99999999999");
  testing::WriteText(bad, huge);
  message = testing::ErrorOf([&] { ReadSurfelPly(bad); });
  EXPECT_THAT(message, HasSubstr(testing::Loc(bad, 5)));  // after format and two comment lines
  EXPECT_THAT(message, HasSubstr("truncated: 99999999999 vertices need"));

  std::string swapped = good;
  swapped.replace(swapped.find("property float radiance_r"), 25, "property float radiance_x");
  testing::WriteText(bad, swapped);
  message = testing::ErrorOf([&] { ReadSurfelPly(bad); });
  EXPECT_THAT(message, HasSubstr(bad.string() + ":"));
  EXPECT_THAT(message, HasSubstr("expected 'property float radiance_r', got 'property float radiance_x'"));

  std::string ascii = good;
  ascii.replace(ascii.find("binary_little_endian"), 20, "ascii");
  testing::WriteText(bad, ascii);
  EXPECT_THAT(testing::ErrorOf([&] { ReadSurfelPly(bad); }), HasSubstr(testing::Loc(bad, 2)));

  testing::WriteText(bad, "ply\nformat binary_little_endian 1.0\nelement vertex 0\nend_header\n");
  EXPECT_THAT(testing::ErrorOf([&] { ReadSurfelPly(bad); }), HasSubstr("the header ends after 1 of the 20"));

  std::string state = good;
  state[good.find("end_header\n") + 11 + 64 * 3 + 51] = 7;  // vertex 3's color_state
  testing::WriteText(bad, state);
  EXPECT_THAT(testing::ErrorOf([&] { ReadSurfelPly(bad); }), HasSubstr("vertex 3: color_state 7"));

  testing::WriteText(bad, "ply\nformat binary_little_endian 1.0\nelement vertex 0\nend_hea");
  EXPECT_THAT(testing::ErrorOf([&] { ReadSurfelPly(bad); }), HasSubstr("no end_header"));

  EXPECT_THAT(testing::ErrorOf([&] { ReadSurfelPly(dir / "missing.ply"); }), HasSubstr("missing.ply"));
}

// Issue 19: models with zero normals, radii <= 0 or positions beyond 1e6 m were accepted, and every render came
// out empty. The reader names the first bad vertex.
TEST(SurfelPly, UnrenderableVerticesNameTheFirstBadOne) {
  testing::TempDir dir;
  SurfelPlyOptions options;
  options.all = true;
  WriteSurfelPly(dir / "m.ply", RandomMap(30, 4), options);
  const std::string good = testing::ReadText(dir / "m.ply");
  const std::size_t data = good.find("end_header\n") + 11;
  const auto bad = dir / "model.ply";
  // Floats of the record (x y z nx ny nz radius ...) from `first` on set to `values`, in vertex `vertex` and
  // in vertex 25 (only the first is named).
  const auto write = [&](int vertex, int first, std::vector<float> values) {
    std::string bytes = good;
    for (int v : {vertex, 25})
      std::memcpy(&bytes[data + 64 * v + 4 * first], values.data(), 4 * values.size());
    testing::WriteText(bad, bytes);
  };
  const auto with = [&](int vertex, int first, std::vector<float> values) {
    write(vertex, first, values);
    return testing::ErrorOf([&] { ReadSurfelPly(bad); });
  };
  EXPECT_THAT(with(17, 3, {0.0f, 0.0f, 0.0f}), HasSubstr(bad.string() + ": vertex 17: zero normal"));
  EXPECT_THAT(with(4, 3, {0.0f, 0.5f, 0.0f}), HasSubstr("vertex 4: normal (0, 0.5, 0) has length 0.5"));
  EXPECT_THAT(with(9, 6, {0.0f}), HasSubstr("vertex 9: radius 0 must be > 0"));
  EXPECT_THAT(with(9, 6, {-0.01f}), HasSubstr("vertex 9: radius -0.01 must be > 0"));
  EXPECT_THAT(with(2, 0, {2e6f}), HasSubstr("vertex 2: x = 2000000 m is beyond 1000000 m"));
  EXPECT_THAT(with(3, 2, {-1.5e6f}), HasSubstr("vertex 3: z = -1500000 m is beyond"));
  // Within the bounds: a normal of length 1.005 (rounding), a position at 1e6 m, a tiny radius.
  write(0, 3, {0.0f, 0.0f, 1.005f});
  EXPECT_NO_THROW(ReadSurfelPly(bad));
  write(0, 0, {1e6f, -1e6f, 1e6f});
  EXPECT_NO_THROW(ReadSurfelPly(bad));
  write(0, 6, {1e-6f});
  EXPECT_NO_THROW(ReadSurfelPly(bad));
}

}  // namespace
}  // namespace hdrslam
