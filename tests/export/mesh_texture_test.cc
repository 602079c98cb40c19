// The textured mesh export (issue 24 item 4) on meshes whose texture is known: a plane (one chart, no stretch),
// a cube (six charts, its twelve edges the seams), a plane half valid and half overexposed (valid texels carry the
// valid radiance only, renders put each half where it lies), a tilted quad whose radiance is linear in position
// (the rasteriser's perspective-correct lookups against ray casting), and ExportMesh's files read back by Open3D
// and oiiotool.
#include "hdrslam/export/mesh_export.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "hdrslam/io/image_io.h"
#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;

constexpr auto kValid = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
constexpr auto kOver = static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed);

// Vertices shared through their rounded position (so faces meeting at an edge share it).
struct MeshBuilder {
  ColouredMesh mesh;
  std::map<std::array<long, 3>, int> index;
  int Vertex(const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
    const std::array<long, 3> key = {std::lround(p.x() * 1e5), std::lround(p.y() * 1e5), std::lround(p.z() * 1e5)};
    const auto [it, added] = index.emplace(key, static_cast<int>(mesh.positions.size()));
    if (added) mesh.positions.push_back(p), mesh.normals.push_back(n);
    return it->second;
  }
  // An n x n grid of quads on origin + a u + b v (a, b in [0, 1]), counter-clockwise seen from u x v.
  void Grid(const Eigen::Vector3f& origin, const Eigen::Vector3f& u, const Eigen::Vector3f& v, int n) {
    const Eigen::Vector3f normal = u.cross(v).normalized();
    auto at = [&](int i, int j) { return Vertex(origin + (float(i) / n) * u + (float(j) / n) * v, normal); };
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const int a = at(i, j), b = at(i + 1, j), c = at(i + 1, j + 1), d = at(i, j + 1);
        mesh.triangles.push_back({a, b, c});
        mesh.triangles.push_back({a, c, d});
      }
  }
  ColouredMesh Done() {
    mesh.ResizeVertices(mesh.positions.size());
    return mesh;
  }
};

ColouredMesh CubeMesh(float half, int n) {
  MeshBuilder b;
  for (int axis = 0; axis < 3; ++axis)
    for (float sign : {1.0f, -1.0f}) {
      Eigen::Vector3f normal = Eigen::Vector3f::Zero(), u = Eigen::Vector3f::Zero();
      normal[axis] = sign;
      u[(axis + 1) % 3] = 2 * half;
      const Eigen::Vector3f v = normal.cross(u);
      b.Grid(half * normal - 0.5f * u - 0.5f * v, u, v, n);
    }
  return b.Done();
}

// Surfels on origin + a u + b v, spacing `step`, radiance(p) and valid(p) per position.
template <typename Radiance, typename Valid>
void AddSurfels(const Eigen::Vector3f& origin, const Eigen::Vector3f& u, const Eigen::Vector3f& v, float step,
                Radiance radiance, Valid valid, SurfelPlyData* s) {
  const Eigen::Vector3f n = u.cross(v).normalized();
  const int nu = static_cast<int>(u.norm() / step), nv = static_cast<int>(v.norm() / step);
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      const Eigen::Vector3f p = origin + (float(i) / nu) * u + (float(j) / nv) * v;
      const std::size_t k = s->size();
      s->Resize(k + 1);
      s->x[k] = p.x(), s->y[k] = p.y(), s->z[k] = p.z();
      s->nx[k] = n.x(), s->ny[k] = n.y(), s->nz[k] = n.z();
      s->radius[k] = step, s->weight[k] = 20;
      const bool ok = valid(p);
      const Eigen::Vector3f r = ok ? radiance(p) : Eigen::Vector3f::Zero();
      s->radiance_r[k] = r.x(), s->radiance_g[k] = r.y(), s->radiance_b[k] = r.z();
      s->color_state[k] = ok ? kValid : kOver;
      s->color_confidence[k] = ok ? 4.0f : 0.0f;
    }
}

TEST(MeshAtlas, PlaneIsOneChartWithoutStretch) {
  MeshBuilder b;
  b.Grid({-0.2f, -0.2f, 0.0f}, {0.4f, 0, 0}, {0, 0.4f, 0}, 40);
  const ColouredMesh mesh = b.Done();
  for (ChartMethod method : {ChartMethod::kNormals, ChartMethod::kAxes}) {
    MeshAtlasOptions options;
    options.size = 256, options.charts = method;
    const MeshAtlas atlas = BuildMeshAtlas(mesh, options);
    EXPECT_EQ(atlas.charts, 1u) << atlas.BriefReport();
    EXPECT_NEAR(atlas.stretch_mean, 1.0, 1e-6);
    EXPECT_EQ(atlas.uv_vertices.size(), mesh.vertex_count());  // one chart: one uv per vertex
    EXPECT_NEAR(atlas.seam_length_m, 0.0, 1e-9);
    EXPECT_NEAR(atlas.border_length_m, 1.6, 1e-4);
    // The chart fills the atlas but for the gutters and the 5% packing steps.
    EXPECT_LT(atlas.texel_m, 0.4 / (256 - 2 * options.gutter_texels - 2) * 1.3);
    for (const Eigen::Vector2f& uv : atlas.uv_vertices) {
      EXPECT_GE(uv.minCoeff(), options.gutter_texels);
      EXPECT_LE(uv.maxCoeff(), 256 - options.gutter_texels);
    }
  }
}

// An empty mesh (a model with no surfel left) gives an empty atlas, texture and render, not an error; an atlas too
// small for its charts is refused naming --texture.
TEST(MeshAtlas, EmptyMeshAndTooSmallAtlas) {
  const ColouredMesh empty;
  MeshAtlasOptions options;
  options.size = 64;
  const MeshAtlas atlas = BuildMeshAtlas(empty, options);
  EXPECT_EQ(atlas.charts, 0u);
  SurfelPlyData none;
  const SurfelIndex index(none, 0.01);
  const MeshTexture texture = FillMeshTexture(empty, atlas, index, MeshTextureOptions{});
  EXPECT_EQ(texture.covered, 0u);
  EXPECT_EQ(cv::countNonZero(TonemapTexture(texture, TextureTonemap(texture, TonemapOptions{})).reshape(1)), 0);
  const MeshRender render = RenderTexturedMesh(empty, atlas, texture, Eigen::Isometry3d::Identity(),
                                               Intrinsics{8, 6, 10.0f, 10.0f, 3.5f, 2.5f});
  EXPECT_EQ(cv::countNonZero(render.state != kEmptyTexel), 0);
  // Six charts each at least 6x6 texels (1 + 1 + 2 gutters of 2): four fit 16x16 at most.
  options.size = 16;
  try {
    BuildMeshAtlas(CubeMesh(0.1f, 10), options);
    ADD_FAILURE() << "six charts were packed into 16x16 texels";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--texture"));
  }
}

TEST(MeshAtlas, CubeHasSixChartsAndItsEdgesForSeams) {
  const ColouredMesh cube = CubeMesh(0.1f, 10);
  for (ChartMethod method : {ChartMethod::kNormals, ChartMethod::kAxes}) {
    MeshAtlasOptions options;
    options.size = 256, options.charts = method;
    const MeshAtlas atlas = BuildMeshAtlas(cube, options);
    EXPECT_EQ(atlas.charts, 6u) << atlas.BriefReport();
    EXPECT_NEAR(atlas.seam_length_m, 12 * 0.2, 1e-4);
    EXPECT_NEAR(atlas.border_length_m, 0.0, 1e-9);
    EXPECT_NEAR(atlas.stretch_max, 1.0, 1e-5);
    // Every triangle keeps its winding in the atlas (no flipped chart).
    for (std::size_t t = 0; t < cube.triangles.size(); ++t) {
      const Eigen::Vector2f a = atlas.Uv(t, 0), e1 = atlas.Uv(t, 1) - a, e2 = atlas.Uv(t, 2) - a;
      EXPECT_GT(e1.x() * e2.y() - e1.y() * e2.x(), 0.0f) << "triangle " << t;
    }
  }
}

// Each face of the cube its own colour: bilinear lookups anywhere inside any triangle read four filled texels
// (dilated gutters, no black at seams), and away from the edges (where the surfel discs of two faces meet) they
// read that face's colour only (no bleeding across the seams in the atlas).
TEST(MeshTexture, DilatedGuttersGiveNoEmptyTapAndNoBleeding) {
  const float half = 0.1f;
  const ColouredMesh cube = CubeMesh(half, 10);
  SurfelPlyData surfels;
  auto face_colour = [](const Eigen::Vector3f& n) {
    return Eigen::Vector3f(0.1f + 0.3f * std::abs(n.x()) + 0.05f * (n.sum() > 0), 0.1f + 0.3f * std::abs(n.y()),
                           0.1f + 0.3f * std::abs(n.z()));
  };
  for (int axis = 0; axis < 3; ++axis)
    for (float sign : {1.0f, -1.0f}) {
      Eigen::Vector3f normal = Eigen::Vector3f::Zero(), u = Eigen::Vector3f::Zero();
      normal[axis] = sign, u[(axis + 1) % 3] = 2 * half;
      const Eigen::Vector3f v = normal.cross(u), c = face_colour(normal);
      AddSurfels(half * normal - 0.5f * u - 0.5f * v, u, v, 0.004f, [&](const Eigen::Vector3f&) { return c; },
                 [](const Eigen::Vector3f&) { return true; }, &surfels);
    }
  const SurfelIndex index(surfels, 0.01);
  MeshAtlasOptions atlas_options;
  atlas_options.size = 256;
  const MeshAtlas atlas = BuildMeshAtlas(cube, atlas_options);
  MeshTextureOptions options;
  options.dilate_texels = atlas_options.gutter_texels + 1;
  const MeshTexture texture = FillMeshTexture(cube, atlas, index, options);
  EXPECT_EQ(texture.valid, texture.covered) << texture.BriefReport();
  EXPECT_GT(texture.dilated, 0u);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  int checked_colour = 0;
  for (std::size_t t = 0; t < cube.triangles.size(); ++t)
    for (int k = 0; k < 20; ++k) {
      float a = unit(rng), b = unit(rng);
      if (a + b > 1) a = 1 - a, b = 1 - b;
      const Eigen::Vector2f uv = (1 - a - b) * atlas.Uv(t, 0) + a * atlas.Uv(t, 1) + b * atlas.Uv(t, 2);
      const int x0 = static_cast<int>(std::floor(uv.x() - 0.5f)), y0 = static_cast<int>(std::floor(uv.y() - 0.5f));
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) {
          ASSERT_EQ(texture.state.at<std::uint8_t>(y0 + dy, x0 + dx), kValid) << "triangle " << t << " uv " << uv.transpose();
          const cv::Vec3f& r = texture.radiance.at<cv::Vec3f>(y0 + dy, x0 + dx);
          sum += 0.25f * Eigen::Vector3f(r[0], r[1], r[2]);
        }
      const auto& [i, j, l] = cube.triangles[t];
      const Eigen::Vector3f p = (1 - a - b) * cube.positions[i] + a * cube.positions[j] + b * cube.positions[l];
      const Eigen::Vector3f n =
          (cube.positions[j] - cube.positions[i]).cross(cube.positions[l] - cube.positions[i]).normalized();
      float edge_distance = 1.0f;
      for (int axis = 0; axis < 3; ++axis)
        if (std::abs(n[axis]) < 0.5f) edge_distance = std::min(edge_distance, half - std::abs(p[axis]));
      if (edge_distance > 0.02f) {
        EXPECT_LT((sum - face_colour(n)).cwiseAbs().maxCoeff(), 1e-4f) << "triangle " << t << " at " << p.transpose();
        ++checked_colour;
      }
    }
  EXPECT_GT(checked_colour, 500);
}

// A tilted 1 m quad, radiance linear in x, its +y half always overexposed: rendered from 1.2 m, every pixel whose
// ray hits the quad well inside is drawn at the ray's depth, with the radiance of the hit point (a lookup that is
// not perspective-correct would be off by up to ~0.1 here, two triangles spanning the quad), and overexposed
// pixels exactly where the surfels are.
TEST(MeshRender, PerspectiveCorrectLookupsOnATiltedQuad) {
  const float angle = 1.0f;  // radians about the x axis
  const Eigen::Vector3f origin(-0.5f, -0.5f * std::cos(angle), -0.5f * std::sin(angle));
  const Eigen::Vector3f u(1.0f, 0, 0), v(0, std::cos(angle), std::sin(angle));
  MeshBuilder b;
  b.Grid(origin, u, v, 1);
  ColouredMesh mesh = b.Done();
  auto radiance = [](const Eigen::Vector3f& p) { return Eigen::Vector3f(0.5f + 0.6f * p.x(), 0.3f, 0.2f - 0.1f * p.x()); };
  auto valid = [](const Eigen::Vector3f& p) { return p.y() < 0.0f; };
  SurfelPlyData surfels;
  AddSurfels(origin, u, v, 0.01f, radiance, valid, &surfels);
  const SurfelIndex index(surfels, 0.02);
  MeshAtlasOptions atlas_options;
  atlas_options.size = 512;
  const MeshAtlas atlas = BuildMeshAtlas(mesh, atlas_options);
  MeshTextureOptions options;
  options.colour.explain_m = 0.012;
  const MeshTexture texture = FillMeshTexture(mesh, atlas, index, options);
  const Intrinsics k{320, 240, 300.0f, 300.0f, 159.5f, 119.5f};
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  world_from_camera.translation() = Eigen::Vector3d(0, 0, -1.2);  // looking along +z at the quad
  const MeshRender render = RenderTexturedMesh(mesh, atlas, texture, world_from_camera, k);
  const Eigen::Vector3f normal = u.cross(v);
  int inside = 0, checked = 0;
  std::vector<float> errors;
  for (int y = 0; y < k.height; ++y)
    for (int x = 0; x < k.width; ++x) {
      const Eigen::Vector3f ray((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0f);
      const Eigen::Vector3f camera(0, 0, -1.2f);
      const float depth = (origin - camera).dot(normal) / ray.dot(normal);
      const Eigen::Vector3f hit = camera + depth * ray;
      const float a = (hit - origin).dot(u), c = (hit - origin).dot(v);
      if (a < 0.02f || a > 0.98f || c < 0.02f || c > 0.98f) continue;
      ++inside;
      ASSERT_NE(render.state.at<std::uint8_t>(y, x), kEmptyTexel) << x << " " << y;
      EXPECT_NEAR(render.depth.at<float>(y, x), depth, 1e-3f);
      if (std::abs(hit.y()) < 0.02f) continue;  // the valid / overexposed border
      ++checked;
      if (!valid(hit)) {
        EXPECT_EQ(render.state.at<std::uint8_t>(y, x), kOver) << x << " " << y;
        continue;
      }
      ASSERT_EQ(render.state.at<std::uint8_t>(y, x), kValid) << x << " " << y;
      const cv::Vec3f& r = render.radiance.at<cv::Vec3f>(y, x);
      errors.push_back((Eigen::Vector3f(r[0], r[1], r[2]) - radiance(hit)).cwiseAbs().maxCoeff());
    }
  EXPECT_GT(inside, 20000);
  EXPECT_GT(checked, 15000);
  ASSERT_FALSE(errors.empty());
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.003f);
  EXPECT_LT(errors.back(), 0.01f);
}

TEST(MeshExport, TextureWritesObjMtlExrPngAndRenders) {
  const TempDir dir;
  SurfelPlyData surfels;
  AddSurfels({-0.2f, -0.2f, 0.0f}, {0.4f, 0, 0}, {0, 0.4f, 0}, 0.004f,
             [](const Eigen::Vector3f& p) { return Eigen::Vector3f(0.5f + p.x(), 0.25f, 0.125f); },
             [](const Eigen::Vector3f& p) { return p.x() < 0.0f; }, &surfels);
  WriteSurfelPly(dir / "model.ply", surfels);
  MeshExportOptions options;
  options.texture = true;
  options.atlas.size = 256;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(0, 0, -0.6);
  options.render_poses = {pose};
  options.render_intrinsics = {160, 120, 150.0f, 150.0f, 79.5f, 59.5f};
  ColouredMesh mesh;
  MeshAtlas atlas;
  const MeshExportResult result = ExportMesh(dir / "model.ply", dir / "out", options, &mesh, &atlas);
  for (const char* name : {"mesh.ply", "mesh.obj", "mesh.mtl", "texture.exr", "texture.png", "render_000.exr",
                           "render_000.png", "renders.txt", "mesh_report.json"})
    EXPECT_TRUE(fs::exists(dir / "out" / name)) << name;
  EXPECT_EQ(result.renders, 1u);
  EXPECT_GT(result.texture.valid, 0u);
  EXPECT_GT(result.texture.overexposed, 0u);
  EXPECT_THAT(result.ToJson().dump(), HasSubstr("\"atlas\""));

  std::ifstream mtl(dir / "out/mesh.mtl");
  std::string mtl_text((std::istreambuf_iterator<char>(mtl)), {});
  EXPECT_THAT(mtl_text, HasSubstr("map_Kd texture.png"));
  std::ifstream obj(dir / "out/mesh.obj");
  std::size_t v = 0, vt = 0, vn = 0, f = 0;
  bool mtllib = false;
  for (std::string line; std::getline(obj, line);) {
    std::istringstream in(line);
    std::string tag;
    in >> tag;
    v += tag == "v", vt += tag == "vt", vn += tag == "vn", f += tag == "f";
    mtllib = mtllib || line == "mtllib mesh.mtl";
    if (tag == "f")
      for (int c = 0; c < 3; ++c) {
        std::string corner;
        in >> corner;
        int a = 0, t = 0, n = 0;
        ASSERT_EQ(std::sscanf(corner.c_str(), "%d/%d/%d", &a, &t, &n), 3) << line;
        EXPECT_TRUE(a >= 1 && a <= static_cast<int>(mesh.vertex_count()) && n == a) << line;
        EXPECT_TRUE(t >= 1 && t <= static_cast<int>(atlas.uv_vertices.size())) << line;
      }
  }
  EXPECT_TRUE(mtllib);
  EXPECT_EQ(v, mesh.vertex_count());
  EXPECT_EQ(vn, mesh.vertex_count());
  EXPECT_EQ(vt, atlas.uv_vertices.size());
  EXPECT_EQ(f, mesh.triangles.size());

  const cv::Mat exr = ReadImage(dir / "out/texture.exr");
  ASSERT_EQ(exr.type(), CV_32FC4);
  EXPECT_EQ(exr.size(), cv::Size(256, 256));
  EXPECT_TRUE(cv::checkRange(exr));  // no Inf or NaN
  EXPECT_EQ(ReadImage(dir / "out/texture.png").type(), CV_8UC3);

  // Open3D reads the OBJ with its PNG texture; oiiotool lists the EXR's channels.
  const char* python = std::getenv("HDRSLAM_PYTHON3");
  const testing::CommandResult open3d = testing::RunShellCommand(
      std::string(python ? python : "python3") + " '" + (testing::SourceDir() / "tests/export/open3d_obj_check.py").string() +
      "' '" + (dir / "out/mesh.obj").string() + "' " + std::to_string(mesh.triangles.size()) + " 256 2>&1");
  EXPECT_THAT(open3d.output, HasSubstr("open3d_obj_check: ")) << open3d.output;
  EXPECT_THAT(open3d.output, ::testing::Not(HasSubstr("expected"))) << open3d.output;
  EXPECT_EQ(open3d.exit_code, 0) << open3d.output;
  const testing::CommandResult oiio = testing::RunShellCommand(
      "command -v oiiotool >/dev/null || { echo 'no oiiotool'; exit 0; }; oiiotool --info -v '" +
      (dir / "out/texture.exr").string() + "' 2>&1");
  if (oiio.output.find("no oiiotool") == std::string::npos) {
    EXPECT_THAT(oiio.output, HasSubstr("channel list: R, G, B, valid")) << oiio.output;
  } else {
    std::printf("oiiotool absent (openimageio-tools): the channel listing is not checked\n");
  }

  // Renders need the texture, and the texture's files are refused without --overwrite like mesh.ply.
  MeshExportOptions no_texture = options;
  no_texture.texture = false;
  EXPECT_THROW(ExportMesh(dir / "model.ply", dir / "other", no_texture), Error);
  EXPECT_FALSE(fs::exists(dir / "other"));
  try {
    ExportMesh(dir / "model.ply", dir / "out", options);
    ADD_FAILURE() << "existing outputs were replaced without --overwrite";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("mesh.ply"));
  }
}

}  // namespace
}  // namespace hdrslam
