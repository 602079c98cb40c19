// The BVH alone (sim/bvh.h): closest hits, any hits and nearest points against boxes of triangles, single
// triangles and spheres, whose answers are known analytically; shadow rays skip what casts no shadow.
#include "hdrslam/sim/bvh.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <tuple>
#include <vector>

namespace hdrslam {
namespace {

using Vec3d = Eigen::Vector3d;
using Vec3f = Eigen::Vector3f;

// The 12 triangles of an axis-aligned box [lo, hi].
std::vector<BvhTriangle> BoxTriangles(const Vec3d& lo, const Vec3d& hi) {
  std::vector<BvhTriangle> out;
  const Vec3d size = hi - lo;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const Vec3d u = Vec3d::Unit((axis + 1) % 3) * size[(axis + 1) % 3];
      const Vec3d v = Vec3d::Unit((axis + 2) % 3) * size[(axis + 2) % 3];
      Vec3d c0 = lo;
      c0[axis] = side == 0 ? lo[axis] : hi[axis];
      out.push_back({c0, u, u + v});
      out.push_back({c0, u + v, v});
    }
  return out;
}

// Closest hit as (primitive, distance); -1 when nothing is hit.
std::pair<int, float> Closest(const Bvh& bvh, const Vec3d& origin, const Vec3d& dir, float tmax = 1e30f) {
  float t = 0.0f;
  const int prim = bvh.Closest(origin.cast<float>(), dir.normalized().cast<float>(), tmax, &t);
  return {prim, t};
}

TEST(BvhTest, EmptyHierarchyHasNoBoundsAndNoNearestPoint) {
  Bvh bvh;
  bvh.Build({}, {}, {});
  EXPECT_EQ(bvh.num_prims(), 0);
  EXPECT_TRUE(bvh.bounds().isEmpty());
  Vec3d point;
  Eigen::Vector2d uv;
  double d2 = 0.0;
  EXPECT_EQ(bvh.Nearest(Vec3d::Zero(), 10.0, &point, &uv, &d2), -1);
  // Rays through the origin, where the empty root's inverted box [1, -1] would read as [-1, 1] (it crashed).
  float t = 0.0f;
  EXPECT_EQ(bvh.Closest(Eigen::Vector3f(0, 0, -5), Eigen::Vector3f(0, 0, 1), 100.0f, &t), -1);
  EXPECT_EQ(t, 100.0f);
  EXPECT_FALSE(bvh.AnyHit(Eigen::Vector3f(0, 0, -5), Eigen::Vector3f(0, 0, 1), 0.0f, 100.0f, false));
}

TEST(BvhTest, RaysAgainstABoxHitTheFacesAtTheirAnalyticDistances) {
  Bvh bvh;
  std::vector<BvhTriangle> triangles = BoxTriangles(Vec3d(-1, -1, -1), Vec3d(1, 1, 1));
  bvh.Build(triangles, {}, std::vector<std::uint8_t>(triangles.size(), 1));
  EXPECT_EQ(bvh.num_triangles(), 12);
  EXPECT_TRUE(bvh.bounds().contains(Vec3d(1, 1, 1)));
  EXPECT_TRUE(bvh.bounds().contains(Vec3d(-1, -1, -1)));
  EXPECT_NEAR(bvh.bounds().sizes().maxCoeff(), 2.0, 1e-4);  // padded by a float margin only
  // From outside along each axis: the near face at distance 4 - 1.
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {-1.0, 1.0}) {
      Vec3d start(0.1, 0.2, 0.3);
      start[axis] = -sign * 4.0;
      const auto [prim, t] = Closest(bvh, start, sign * Vec3d::Unit(axis));
      ASSERT_GE(prim, 0) << "axis " << axis << " sign " << sign;
      EXPECT_NEAR(t, 3.0, 1e-5);
      EXPECT_DOUBLE_EQ(triangles[prim].v0[axis], -sign);  // a triangle of the facing side
    }
  // From the centre: the first face is 1 away in every direction along an axis, sqrt(3) along a diagonal.
  EXPECT_NEAR(Closest(bvh, Vec3d::Zero(), Vec3d::UnitY()).second, 1.0, 1e-5);
  EXPECT_NEAR(Closest(bvh, Vec3d::Zero(), Vec3d(1, 1, 1)).second, std::sqrt(3.0), 1e-4);
  // A ray that passes beside the box, and one that stops before it.
  EXPECT_EQ(Closest(bvh, Vec3d(-4, 1.5, 0), Vec3d::UnitX()).first, -1);
  EXPECT_EQ(Closest(bvh, Vec3d(-4, 0, 0), Vec3d::UnitX(), 2.5f).first, -1);
}

TEST(BvhTest, ClosestOfManyBoxesIsTheNearestAlongTheRay) {
  // A row of unit boxes along x at x = 3k (k = 0..19): from x = -10 the first face is at x = -0.5.
  std::vector<BvhTriangle> triangles;
  for (int k = 0; k < 20; ++k) {
    const std::vector<BvhTriangle> box = BoxTriangles(Vec3d(3 * k - 0.5, -0.5, -0.5), Vec3d(3 * k + 0.5, 0.5, 0.5));
    triangles.insert(triangles.end(), box.begin(), box.end());
  }
  Bvh bvh;
  bvh.Build(triangles, {}, std::vector<std::uint8_t>(triangles.size(), 1));
  auto [prim, t] = Closest(bvh, Vec3d(-10, 0.1, -0.2), Vec3d::UnitX());
  ASSERT_GE(prim, 0);
  EXPECT_NEAR(t, 9.5, 1e-5);
  EXPECT_LT(prim, 12);  // the first box's triangles
  // Backwards from the far end: the last box's +x face, at x = 57.5.
  std::tie(prim, t) = Closest(bvh, Vec3d(70, 0.1, -0.2), -Vec3d::UnitX());
  ASSERT_GE(prim, 0);
  EXPECT_NEAR(t, 12.5, 1e-4);
  EXPECT_GE(prim, 19 * 12);
  // Between two boxes, looking up: nothing.
  EXPECT_EQ(Closest(bvh, Vec3d(1.5, 0, 0), Vec3d::UnitZ()).first, -1);
  // A hint on a farther primitive still gives the nearest hit.
  float t_hint = 0.0f;
  const int hinted = bvh.Closest(Vec3f(-10, 0.1f, -0.2f), Vec3f::UnitX(), 1e30f, &t_hint, 19 * 12 + 2);
  EXPECT_LT(hinted, 12);
  EXPECT_NEAR(t_hint, 9.5, 1e-5);
}

TEST(BvhTest, TriangleHitsFollowMoellerTrumbore) {
  // The triangle (0,0,2), (1,0,2), (0,1,2) seen from the origin along +z: hit inside, miss outside.
  Bvh bvh;
  bvh.Build({{Vec3d(0, 0, 2), Vec3d(1, 0, 0), Vec3d(0, 1, 0)}}, {}, {1});
  EXPECT_NEAR(Closest(bvh, Vec3d(0.25, 0.25, 0), Vec3d::UnitZ()).second, 2.0, 1e-6);
  EXPECT_NEAR(Closest(bvh, Vec3d(0.25, 0.25, 5), -Vec3d::UnitZ()).second, 3.0, 1e-6);  // two-sided
  EXPECT_EQ(Closest(bvh, Vec3d(0.75, 0.75, 0), Vec3d::UnitZ()).first, -1);          // beyond the hypotenuse
  // Oblique: from (0.2, 0.2, 0) towards (0.3, 0.1, 2), the distance is the segment's length.
  const Vec3d dir = Vec3d(0.1, -0.1, 2.0);
  EXPECT_NEAR(Closest(bvh, Vec3d(0.2, 0.2, 0), dir).second, dir.norm(), 1e-5);
}

TEST(BvhTest, SphereHitsAtCentreDistanceMinusRadius) {
  Bvh bvh;
  bvh.Build({}, {{Vec3d(0, 0, 5), 1.5}}, {1});
  EXPECT_EQ(bvh.num_triangles(), 0);
  const auto [prim, t] = Closest(bvh, Vec3d::Zero(), Vec3d::UnitZ());
  EXPECT_EQ(prim, 0);
  EXPECT_NEAR(t, 3.5, 1e-5);
  // Grazing at an offset h: t = 5 - sqrt(r^2 - h^2).
  EXPECT_NEAR(Closest(bvh, Vec3d(1.2, 0, 0), Vec3d::UnitZ()).second, 5.0 - std::sqrt(1.5 * 1.5 - 1.2 * 1.2), 1e-5);
  EXPECT_EQ(Closest(bvh, Vec3d(1.6, 0, 0), Vec3d::UnitZ()).first, -1);
  // From inside: the far side, at the radius.
  EXPECT_NEAR(Closest(bvh, Vec3d(0, 0, 5), Vec3d::UnitX()).second, 1.5, 1e-5);
  EXPECT_NEAR(HitSphere(Vec3d(0, 0, 5), 1.5, Vec3d::Zero(), Vec3d::UnitZ(), 0.0, 10.0), 3.5, 1e-12);
  EXPECT_TRUE(std::isinf(HitSphere(Vec3d(0, 0, 5), 1.5, Vec3d::Zero(), Vec3d::UnitZ(), 0.0, 3.0)));
}

TEST(BvhTest, AnyHitAndSegmentsRespectTheRangeAndShadowFlags) {
  // A wall (two triangles at x = 1) that casts shadows and a sphere at x = 3 that does not.
  std::vector<BvhTriangle> triangles = {{Vec3d(1, -1, -1), Vec3d(0, 2, 0), Vec3d(0, 2, 2)},
                                        {Vec3d(1, -1, -1), Vec3d(0, 2, 2), Vec3d(0, 0, 2)}};
  Bvh bvh;
  bvh.Build(triangles, {{Vec3d(3, 0, 0), 0.5}}, {1, 1, 0});
  EXPECT_TRUE(bvh.AnyHit(Vec3f::Zero(), Vec3f::UnitX(), 0.0f, 2.0f, true));
  EXPECT_FALSE(bvh.AnyHit(Vec3f::Zero(), Vec3f::UnitX(), 0.0f, 0.9f, false));  // stops before the wall
  EXPECT_FALSE(bvh.AnyHit(Vec3f::Zero(), Vec3f::UnitX(), 1.1f, 2.4f, false));  // starts after it
  EXPECT_TRUE(bvh.AnyHit(Vec3f::Zero(), Vec3f::UnitX(), 1.1f, 2.6f, false));   // reaches the sphere
  EXPECT_FALSE(bvh.AnyHit(Vec3f::Zero(), Vec3f::UnitX(), 1.1f, 2.6f, true));   // which casts no shadow
  EXPECT_TRUE(bvh.SegmentBlocked(Vec3d::Zero(), Vec3d(2, 0, 0), true));
  EXPECT_FALSE(bvh.SegmentBlocked(Vec3d(0, 0, 3), Vec3d(2, 0, 3), false));  // above the wall
  EXPECT_FALSE(bvh.SegmentBlocked(Vec3d::Zero(), Vec3d::Zero(), false));    // empty segment
  EXPECT_TRUE(bvh.SegmentBlocked(Vec3d(1.5, 0, 0), Vec3d(5, 0, 0), false));
  EXPECT_FALSE(bvh.SegmentBlocked(Vec3d(1.5, 0, 0), Vec3d(5, 0, 0), true));
}

TEST(BvhTest, NearestPointsOnTrianglesAndSpheres) {
  // The unit right triangle in z = 0 and a sphere of radius 1 at (5, 0, 0).
  Bvh bvh;
  bvh.Build({{Vec3d::Zero(), Vec3d::UnitX(), Vec3d::UnitY()}}, {{Vec3d(5, 0, 0), 1.0}}, {1, 1});
  Vec3d point;
  Eigen::Vector2d uv;
  double d2 = 0.0;
  // Above the interior: straight down, barycentrics = (x, y).
  EXPECT_EQ(bvh.Nearest(Vec3d(0.2, 0.3, 0.5), 1.0, &point, &uv, &d2), 0);
  EXPECT_NEAR((point - Vec3d(0.2, 0.3, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(uv.x(), 0.2, 1e-12);
  EXPECT_NEAR(uv.y(), 0.3, 1e-12);
  EXPECT_NEAR(d2, 0.25, 1e-12);
  // Beyond the hypotenuse: its closest point (0.5, 0.5, 0).
  EXPECT_EQ(bvh.Nearest(Vec3d(1, 1, 0), 1.0, &point, &uv, &d2), 0);
  EXPECT_NEAR((point - Vec3d(0.5, 0.5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(d2, 0.5, 1e-12);
  // Near the sphere: on the radial line, uv zero.
  EXPECT_EQ(bvh.Nearest(Vec3d(5, 0, 1.5), 1.0, &point, &uv, &d2), 1);
  EXPECT_NEAR((point - Vec3d(5, 0, 1)).norm(), 0.0, 1e-12);
  EXPECT_EQ(uv, Eigen::Vector2d::Zero());
  EXPECT_NEAR(d2, 0.25, 1e-12);
  // Nothing within the distance.
  EXPECT_EQ(bvh.Nearest(Vec3d(2.5, 0, 3), 1.0, &point, &uv, &d2), -1);
}

TEST(BvhTest, ClosestOnTriangleCoversVerticesEdgesAndInterior) {
  const Vec3d a = Vec3d::Zero(), e1 = Vec3d::UnitX(), e2 = Vec3d::UnitY();
  EXPECT_EQ(ClosestOnTriangle(Vec3d(-1, -1, 0), a, e1, e2), Eigen::Vector2d(0, 0));
  EXPECT_EQ(ClosestOnTriangle(Vec3d(2, -1, 0), a, e1, e2), Eigen::Vector2d(1, 0));
  EXPECT_EQ(ClosestOnTriangle(Vec3d(-1, 2, 0), a, e1, e2), Eigen::Vector2d(0, 1));
  EXPECT_TRUE(ClosestOnTriangle(Vec3d(0.5, -1, 0), a, e1, e2).isApprox(Eigen::Vector2d(0.5, 0)));
  EXPECT_TRUE(ClosestOnTriangle(Vec3d(-1, 0.25, 0), a, e1, e2).isApprox(Eigen::Vector2d(0, 0.25)));
  EXPECT_TRUE(ClosestOnTriangle(Vec3d(0.25, 0.25, 3), a, e1, e2).isApprox(Eigen::Vector2d(0.25, 0.25)));
}

}  // namespace
}  // namespace hdrslam
