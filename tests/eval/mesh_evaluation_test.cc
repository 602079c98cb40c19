// TriangleCompleteness against distances known by construction: one large triangle (1 m legs on z = 0) and seen
// voxels above, beside and beyond it at chosen distances; a mesh vertex is 1 m away from most of them, so a
// vertex-based measure would miss what the point-to-triangle distance finds.
#include "hdrslam/eval/mesh_evaluation.h"

#include <gtest/gtest.h>

namespace hdrslam {
namespace {

TEST(TriangleCompleteness, UsesTheDistanceToTheTrianglesNotToTheVertices) {
  ColouredMesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.ResizeVertices(3);
  mesh.triangles = {{0, 1, 2}};
  SeenSurface seen;
  seen.voxel_m = 0.01;
  // Covered (within 1 cm): above the interior, beside an edge, off the hypotenuse, near a corner.
  seen.centroid = {{0.3f, 0.3f, 0.009f}, {0.5f, -0.008f, 0.0f}, {0.505f, 0.505f, 0.0f}, {1.005f, 0.0f, 0.005f},
                   // not covered: above, beside an edge, beyond the hypotenuse, beyond a corner.
                   {0.3f, 0.3f, 0.011f}, {0.5f, -0.011f, 0.0f}, {0.51f, 0.51f, 0.0f}, {1.008f, -0.008f, 0.0f}};
  seen.area_m2 = {1, 2, 3, 4, 10, 20, 30, 40};
  seen.frames.assign(8, 5);
  const CompletenessResult r = TriangleCompleteness(seen, mesh, 0.01);
  EXPECT_EQ(r.seen_voxels, 8u);
  EXPECT_EQ(r.covered_voxels, 4u);
  EXPECT_DOUBLE_EQ(r.seen_area_m2, 110.0);
  EXPECT_DOUBLE_EQ(r.covered_area_m2, 10.0);
  EXPECT_NEAR(r.completeness, 10.0 / 110.0, 1e-12);
  // The same triangle cut into 10 cm pieces (in the grid, not the list of large ones) covers the same voxels.
  ColouredMesh pieces;
  for (int j = 0; j < 10; ++j)
    for (int i = 0; i + j < 10; ++i) {
      auto add = [&](float x, float y) {
        pieces.positions.emplace_back(0.1f * x, 0.1f * y, 0.0f);
        return static_cast<int>(pieces.positions.size()) - 1;
      };
      pieces.triangles.push_back({add(i, j), add(i + 1, j), add(i, j + 1)});
      if (i + j < 9) pieces.triangles.push_back({add(i + 1, j), add(i + 1, j + 1), add(i, j + 1)});
    }
  pieces.ResizeVertices(pieces.positions.size());
  EXPECT_EQ(TriangleCompleteness(seen, pieces, 0.01).covered_voxels, 4u);
  // No triangle: nothing covered.
  mesh.triangles.clear();
  EXPECT_EQ(TriangleCompleteness(seen, mesh, 0.01).covered_voxels, 0u);
}

}  // namespace
}  // namespace hdrslam
