// The mesh export on a surfel plane with known colour: z = 0 on a 4 mm grid, positions jittered by 0.5 mm (seeded),
// the left half valid, the right half always overexposed, and a 4 cm strip with no surfel. The mesh must lie on the
// plane, end where the surfels end (nothing across the strip), face the surfels' normals, and carry the valid
// radiance exactly where any valid surfel explains a vertex (no mixing with the invalid half). Then the PLY round
// trip, bad files, ExportMesh's outputs and Open3D reading mesh.ply.
#include "hdrslam/export/mesh_export.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;

constexpr float kSpacing = 0.004f, kJitter = 0.0005f, kHalf = 0.2f, kGapLo = 0.1f, kGapHi = 0.14f;
const Eigen::Vector3f kRadiance(0.5f, 0.25f, 0.125f);

SurfelPlyData PlaneSurfels() {
  SurfelPlyData s;
  std::mt19937 rng(3);
  std::normal_distribution<float> jitter(0.0f, kJitter);
  for (float y = -kHalf; y <= kHalf; y += kSpacing)
    for (float x = -kHalf; x <= kHalf; x += kSpacing) {
      if (y > kGapLo && y < kGapHi) continue;
      const std::size_t i = s.size();
      s.Resize(i + 1);
      s.x[i] = x + jitter(rng), s.y[i] = y + jitter(rng), s.z[i] = jitter(rng);
      s.nx[i] = 0, s.ny[i] = 0, s.nz[i] = 1;
      s.radius[i] = kSpacing;
      s.weight[i] = 20;
      const bool valid = x < 0.0f;
      s.color_state[i] = static_cast<std::uint8_t>(valid ? SurfelPlyColourState::kValid : SurfelPlyColourState::kOverexposed);
      s.color_confidence[i] = valid ? 4.0f : 0.0f;
      s.radiance_r[i] = valid ? kRadiance.x() : 0, s.radiance_g[i] = valid ? kRadiance.y() : 0;
      s.radiance_b[i] = valid ? kRadiance.z() : 0;
      s.exposure_min_ms[i] = valid ? 0 : 2, s.exposure_max_ms[i] = valid ? 0 : 8;
    }
  return s;
}

TEST(MeshSurface, LiesOnThePlaneEndsWithTheSurfelsAndFacesTheirNormals) {
  const SurfelPlyData surfels = PlaneSurfels();
  const MeshSurfaceOptions options;  // 5 mm voxels
  const MeshSurfaceResult result = MeshSurfels(surfels, options);
  const ColouredMesh& mesh = result.mesh;
  ASSERT_GT(mesh.triangles.size(), 1000u) << result.BriefReport();
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < mesh.vertex_count(); ++i) {
    const Eigen::Vector3f& p = mesh.positions[i];
    // The signed distance averages many jittered discs: within 3 sigma of the jitter.
    ASSERT_LT(std::abs(p.z()), 3 * kJitter) << i;
    // The grid holds values only within a disc's reach (r + half a voxel) of a centre: nothing across the strip.
    ASSERT_FALSE(p.y() > kGapLo + 0.012f && p.y() < kGapHi - 0.012f) << p.transpose();
    ASSERT_LT(p.head<2>().cwiseAbs().maxCoeff(), kHalf + 0.012f) << p.transpose();
    mean_normal += mesh.normals[i].cast<double>();
  }
  EXPECT_GT(mean_normal.normalized().z(), 0.999);
  // Faces wind counter-clockwise seen from the normal side.
  const auto& [a, b, c] = mesh.triangles[mesh.triangles.size() / 2];
  EXPECT_GT((mesh.positions[b] - mesh.positions[a]).cross(mesh.positions[c] - mesh.positions[a]).z(), 0.0f);
  // The covered area (two rectangles) within a rim of a disc's reach plus a voxel along the perimeter.
  const double width = 2 * kHalf, below = kGapLo + kHalf, above = kHalf - kGapHi;
  const double covered = width * (below + above), perimeter = 2 * (width + below) + 2 * (width + above);
  EXPECT_NEAR(mesh.Area(), covered, perimeter * (kSpacing + options.voxel_m)) << result.BriefReport();
  const SurfelIndex index(surfels, 0.01);
  EXPECT_EQ(FarFromSurfelsAreaFraction(mesh, index, 0.01, 20000), 0.0);
}

TEST(MeshSurface, TrimRemovesWhatNoSurfelSupports) {
  // A trim distance below the jitter-free disc offsets is impossible to meet on the rim only: 0.2 mm trims some
  // rim triangles (vertices off the discs' edges) but not the interior.
  const SurfelPlyData surfels = PlaneSurfels();
  MeshSurfaceOptions tight;
  tight.trim_distance_m = 0.0002;
  const MeshSurfaceResult loose = MeshSurfels(surfels), trimmed = MeshSurfels(surfels, tight);
  EXPECT_GT(trimmed.trimmed_triangles, loose.trimmed_triangles);
  EXPECT_LT(trimmed.mesh.Area(), loose.mesh.Area());
  EXPECT_TRUE(MeshSurfels(SurfelPlyData()).mesh.triangles.empty());
  MeshSurfaceOptions bad;
  bad.voxel_m = 0;
  EXPECT_THROW(MeshSurfels(surfels, bad), Error);
}

TEST(MeshColour, ValidColourIsNeverMixedWithInvalid) {
  const SurfelPlyData surfels = PlaneSurfels();
  ColouredMesh mesh = MeshSurfels(surfels).mesh;
  const SurfelIndex index(surfels, 0.01);
  const MeshColourResult result = ColourMesh(index, {}, &mesh);
  EXPECT_GT(result.valid, 100u);
  EXPECT_GT(result.overexposed, 100u);
  EXPECT_EQ(result.uncoloured, 0u);
  const MeshColourOptions options;
  for (std::size_t i = 0; i < mesh.vertex_count(); ++i) {
    bool explained_by_valid = false;
    index.ForEachNear(mesh.positions[i], options.explain_m, [&](std::size_t k) {
      explained_by_valid |= surfels.color_state[k] == 0 &&
                            DistanceToSurfelDisc(surfels, k, mesh.positions[i]) <= options.explain_m;
      return true;
    });
    if (mesh.color_state[i] == 0) {
      // All valid surfels have the same radiance: any weighted mean of valid ones only is that radiance.
      ASSERT_LT((mesh.radiance[i] - kRadiance).norm(), 1e-5f * kRadiance.norm()) << i;
      ASSERT_NEAR(mesh.color_confidence[i], 4.0f, 1e-4f);
      ASSERT_TRUE(explained_by_valid) << "a valid vertex that no valid surfel explains, at " << mesh.positions[i].x();
    } else {
      ASSERT_EQ(mesh.color_state[i], 2) << i;
      ASSERT_EQ(mesh.radiance[i], Eigen::Vector3f::Zero());
      ASSERT_EQ(mesh.rgb[i], (std::array<std::uint8_t, 3>{255, 255, 255}));
      ASSERT_FALSE(explained_by_valid) << "an invalid vertex that a valid surfel explains, at " << mesh.positions[i].x();
    }
  }
}

TEST(MeshPly, RoundTripsAndRejectsBadFiles) {
  const TempDir dir;
  const SurfelPlyData surfels = PlaneSurfels();
  ColouredMesh mesh = MeshSurfels(surfels).mesh;
  ColourMesh(SurfelIndex(surfels, 0.01), {}, &mesh);
  mesh.comments = {"a test"};
  WriteColouredMeshPly(dir / "mesh.ply", mesh);
  const ColouredMesh back = ReadColouredMeshPly(dir / "mesh.ply");
  EXPECT_EQ(back.positions, mesh.positions);
  EXPECT_EQ(back.normals, mesh.normals);
  EXPECT_EQ(back.radiance, mesh.radiance);
  EXPECT_EQ(back.rgb, mesh.rgb);
  EXPECT_EQ(back.color_confidence, mesh.color_confidence);
  EXPECT_EQ(back.color_state, mesh.color_state);
  EXPECT_EQ(back.triangles, mesh.triangles);
  EXPECT_EQ(back.comments, mesh.comments);

  std::ifstream in(dir / "mesh.ply", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  auto expect_error = [&](const std::string& contents, const std::string& message) {
    std::ofstream(dir / "bad.ply", std::ios::binary) << contents;
    try {
      ReadColouredMeshPly(dir / "bad.ply");
      ADD_FAILURE() << "no error for " << message;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("bad.ply"));
      EXPECT_THAT(e.what(), HasSubstr(message));
    }
  };
  expect_error(bytes.substr(0, bytes.size() - 5), "truncated");
  std::string other = bytes;
  other.replace(other.find("radiance_g"), 10, "radiance_x");
  expect_error(other, "expected 'property float radiance_g'");
  std::string index = bytes;
  const int huge = 1 << 30;
  std::memcpy(index.data() + index.size() - 4, &huge, 4);
  expect_error(index, "out of range");
  expect_error("ply\nformat ascii 1.0\n", "binary_little_endian");
}

// docs/formats.md "Mesh PLY": the page's header, with 3 vertices and 1 face of data, reads back; the writer's
// header has the same element and property lines.
TEST(MeshPly, ReadsTheHeaderOfDocsFormats) {
  std::ifstream docs(testing::SourceDir() / "docs/formats.md");
  std::string text((std::istreambuf_iterator<char>(docs)), {});
  const std::size_t section = text.find("## Mesh PLY");
  ASSERT_NE(section, std::string::npos);
  const std::size_t begin = text.find("```\n", section) + 4, end = text.find("```", begin);
  const std::string header = text.substr(begin, end - begin);
  ASSERT_THAT(header, HasSubstr("end_header\n"));
  std::string bytes = header;
  for (int v = 0; v < 3; ++v) {
    const float f[9] = {float(v == 1), float(v == 2), 0, 0, 0, 1, 0.5f, 0.25f, 0.125f};
    const std::uint8_t rgb[3] = {200, 100, 50};
    const float confidence = 4;
    bytes.append(reinterpret_cast<const char*>(f), 36).append(reinterpret_cast<const char*>(rgb), 3);
    bytes.append(reinterpret_cast<const char*>(&confidence), 4).push_back(0);
  }
  const int face[3] = {0, 1, 2};
  bytes.push_back(3);
  bytes.append(reinterpret_cast<const char*>(face), 12);
  const TempDir dir;
  std::ofstream(dir / "docs.ply", std::ios::binary) << bytes;
  const ColouredMesh mesh = ReadColouredMeshPly(dir / "docs.ply");
  ASSERT_EQ(mesh.vertex_count(), 3u);
  EXPECT_EQ(mesh.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}}));
  EXPECT_EQ(mesh.radiance[2], kRadiance);
  EXPECT_EQ(mesh.comments.size(), 4u);
  EXPECT_NEAR(mesh.Area(), 0.5, 1e-6);
  WriteColouredMeshPly(dir / "written.ply", mesh);
  std::ifstream written(dir / "written.ply", std::ios::binary);
  std::string again((std::istreambuf_iterator<char>(written)), {});
  auto properties = [](const std::string& h) {  // the header without its comment lines
    std::string out;
    std::istringstream in(h.substr(0, h.find("end_header")));
    for (std::string line; std::getline(in, line);)
      if (line.rfind("comment", 0) != 0) out += line + "\n";
    return out;
  };
  EXPECT_EQ(properties(again), properties(header));
}

TEST(MeshExport, WritesMeshAndReportAtomically) {
  const TempDir dir;
  WriteSurfelPly(dir / "model.ply", PlaneSurfels());
  MeshExportOptions options;
  ColouredMesh mesh;
  const MeshExportResult result = ExportMesh(dir / "model.ply", dir / "out", options, &mesh);
  EXPECT_TRUE(fs::exists(dir / "out/mesh.ply"));
  EXPECT_TRUE(fs::exists(dir / "out/mesh_report.json"));
  EXPECT_EQ(ReadColouredMeshPly(dir / "out/mesh.ply").triangles, mesh.triangles);
  EXPECT_LE(result.far_area_fraction, 0.0);
  EXPECT_THAT(result.ToJson().dump(), HasSubstr("\"far_area_fraction\""));
  try {
    ExportMesh(dir / "model.ply", dir / "out", options);
    ADD_FAILURE() << "an existing mesh.ply was replaced without --overwrite";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("mesh.ply"));
  }
  options.overwrite = true;
  EXPECT_NO_THROW(ExportMesh(dir / "model.ply", dir / "out", options));
  EXPECT_FALSE(fs::exists(dir / "missing" / "mesh.ply"));
  EXPECT_THROW(ExportMesh(dir / "nothing.ply", dir / "missing", options), Error);
  EXPECT_FALSE(fs::exists(dir / "missing" / "mesh.ply"));

  // Open3D (python3-open3d) reads the vertices, triangles and colours.
  const char* python = std::getenv("HDRSLAM_PYTHON3");
  const std::string command = std::string(python ? python : "python3") + " '" +
                              (testing::SourceDir() / "tests/export/open3d_mesh_check.py").string() + "' '" +
                              (dir / "out/mesh.ply").string() + "' " + std::to_string(mesh.vertex_count()) + " " +
                              std::to_string(mesh.triangles.size()) + " 2>&1";
  const testing::CommandResult run = testing::RunShellCommand(command);
  EXPECT_THAT(run.output, HasSubstr("open3d_mesh_check: ok")) << run.output;
}

}  // namespace
}  // namespace hdrslam
