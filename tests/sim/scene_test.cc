// Scene descriptions and the compiled scene: the docs/formats.md example, YAML round trips and every rejected
// input, textures, analytic lighting (point-light shadows, area lights) and the lighting cache against direct
// evaluation.
#include "hdrslam/sim/scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/io/ply.h"
#include "hdrslam/sim/textures.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::ReadText;
using testing::TempDir;
using testing::WriteText;

constexpr double kPi = 3.14159265358979323846;

// The first ```yaml block of the "## Scene file" section of docs/formats.md.
std::string DocSceneExample() {
  const std::string page = ReadText(testing::SourceDir() / "docs" / "formats.md");
  const std::size_t section = page.find("\n## Scene file\n");
  EXPECT_NE(section, std::string::npos);
  const std::size_t begin = page.find("```yaml\n", section);
  const std::size_t end = page.find("```", begin + 8);
  EXPECT_LT(begin, page.find("\n## ", section + 5));
  return page.substr(begin + 8, end - begin - 8);
}

void WriteWedge(const std::filesystem::path& path) {
  PlyMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  std::filesystem::create_directories(path.parent_path());
  WritePlyMesh(path, mesh);
}

TEST(SceneYaml, DocsExampleParses) {
  TempDir dir;
  WriteText(dir / "scene.yaml", DocSceneExample());
  WriteWedge(dir / "meshes" / "wedge.ply");
  const SceneDescription scene = ReadSceneYaml(dir / "scene.yaml");
  EXPECT_EQ(scene.name, "desk-corner");
  ASSERT_EQ(scene.shapes.size(), 5u);
  EXPECT_EQ(scene.shapes[0].kind, ShapeKind::kPlane);
  EXPECT_EQ(scene.shapes[0].size.head<2>(), Eigen::Vector2d(4.0, 4.0));
  EXPECT_EQ(scene.shapes[0].material.texture.kind, TextureKind::kNoise);
  EXPECT_EQ(scene.shapes[0].material.texture.seed, 7u);
  const Shape& crate = scene.shapes[1];
  EXPECT_EQ(crate.kind, ShapeKind::kBox);
  EXPECT_TRUE(crate.world_from_object.isApprox(PoseFromEulerDeg({0.0, 0.5, 0.2}, {0, 0, 30})));
  EXPECT_NEAR(crate.world_from_object.linear()(1, 0), 0.5, 1e-12);  // 30 degrees about z
  EXPECT_DOUBLE_EQ(scene.shapes[2].radius, 0.15);
  EXPECT_EQ(scene.shapes[3].material.emission, Eigen::Vector3d(200, 190, 160));
  EXPECT_EQ(scene.shapes[4].kind, ShapeKind::kMesh);
  EXPECT_EQ(scene.shapes[4].mesh, (dir.path() / "meshes" / "wedge.ply").lexically_normal());
  EXPECT_DOUBLE_EQ(scene.shapes[4].mesh_scale, 0.5);
  ASSERT_EQ(scene.point_lights.size(), 1u);
  EXPECT_EQ(scene.point_lights[0].intensity, Eigen::Vector3d(0.5, 0.48, 0.4));
  ASSERT_EQ(scene.area_lights.size(), 1u);
  EXPECT_EQ(scene.area_lights[0].samples, 16);
  EXPECT_TRUE(scene.area_lights[0].visible);
  EXPECT_NEAR(scene.area_lights[0].world_from_light.linear().col(2).z(), -1.0, 1e-12);  // facing down
  EXPECT_EQ(scene.ambient, Eigen::Vector3d(0.03, 0.03, 0.03));
  EXPECT_EQ(scene.path.start, Eigen::Vector3d(0.3, -1.2, 1.1));
  // It compiles: 2 + 12 + 4 triangles (+2 for the visible light), the mesh at half size.
  SceneOptions options;
  options.cache_texel_m = 0.05;
  const Scene compiled(scene, options);
  EXPECT_EQ(compiled.num_surfaces(), 6);
  EXPECT_EQ(compiled.surface_name(5), "skylight");
  RayHit hit;
  ASSERT_TRUE(compiled.Intersect({0.7, 0.9, 2.0}, {0, 0, -1}, 10.0, &hit));
  EXPECT_EQ(compiled.surface_name(hit.surface_id), "wedge");
  EXPECT_NEAR(hit.point.z(), 0.5 * (1.0 - 0.2 - 0.2), 1e-9);  // the slanted face x + y + z = 1 of the wedge
}

void ExpectSameScene(const SceneDescription& a, const SceneDescription& b) {
  EXPECT_EQ(a.name, b.name);
  ASSERT_EQ(a.shapes.size(), b.shapes.size());
  for (std::size_t i = 0; i < a.shapes.size(); ++i) {
    const Shape &s = a.shapes[i], &t = b.shapes[i];
    SCOPED_TRACE(s.name);
    EXPECT_EQ(s.name, t.name);
    EXPECT_EQ(s.kind, t.kind);
    EXPECT_TRUE(s.world_from_object.matrix().isApprox(t.world_from_object.matrix(), 1e-12));
    if (s.kind == ShapeKind::kBox) {
      EXPECT_EQ(s.size, t.size);
    } else if (s.kind == ShapeKind::kPlane) {
      EXPECT_EQ(s.size.head<2>(), t.size.head<2>());
    } else if (s.kind == ShapeKind::kSphere) {
      EXPECT_EQ(s.radius, t.radius);
    } else {
      EXPECT_EQ(s.mesh_scale, t.mesh_scale);
    }
    EXPECT_EQ(s.material.albedo, t.material.albedo);
    EXPECT_EQ(s.material.emission, t.material.emission);
    EXPECT_EQ(s.material.texture.kind, t.material.texture.kind);
    EXPECT_EQ(s.material.texture.scale_m, t.material.texture.scale_m);
    EXPECT_EQ(s.material.texture.contrast, t.material.texture.contrast);
    EXPECT_EQ(s.material.texture.seed, t.material.texture.seed);
  }
  ASSERT_EQ(a.point_lights.size(), b.point_lights.size());
  for (std::size_t i = 0; i < a.point_lights.size(); ++i) {
    EXPECT_EQ(a.point_lights[i].position, b.point_lights[i].position);
    EXPECT_EQ(a.point_lights[i].intensity, b.point_lights[i].intensity);
  }
  ASSERT_EQ(a.area_lights.size(), b.area_lights.size());
  for (std::size_t i = 0; i < a.area_lights.size(); ++i) {
    const AreaLight &s = a.area_lights[i], &t = b.area_lights[i];
    EXPECT_EQ(s.name, t.name);
    EXPECT_TRUE(s.world_from_light.matrix().isApprox(t.world_from_light.matrix(), 1e-12));
    EXPECT_EQ(s.size, t.size);
    EXPECT_EQ(s.radiance, t.radiance);
    EXPECT_EQ(s.samples, t.samples);
    EXPECT_EQ(s.visible, t.visible);
  }
  EXPECT_EQ(a.ambient, b.ambient);
  EXPECT_EQ(a.path.look_at, b.path.look_at);
  EXPECT_EQ(a.path.start, b.path.start);
  EXPECT_EQ(a.path.up, b.path.up);
  EXPECT_EQ(a.path.radius_m, b.path.radius_m);
}

TEST(SceneYaml, RoundTripsEveryBuiltinSceneAndTheDocsExample) {
  TempDir dir;
  for (const std::string& name : BuiltinSceneNames()) {
    SCOPED_TRACE(name);
    const SceneDescription scene = BuiltinScene(name);
    WriteSceneYaml(dir / (name + ".yaml"), scene);
    ExpectSameScene(ReadSceneYaml(dir / (name + ".yaml")), scene);
    EXPECT_EQ(LoadScene(name).shapes.size(), scene.shapes.size());
  }
  WriteText(dir / "doc.yaml", DocSceneExample());
  WriteWedge(dir / "meshes" / "wedge.ply");
  SceneDescription doc = ReadSceneYaml(dir / "doc.yaml");
  doc.shapes[1].world_from_object.linear() =
      Eigen::Quaterniond(0.3, -0.5, 0.7, 0.1).normalized().toRotationMatrix();  // any rotation survives
  WriteSceneYaml(dir / "again.yaml", doc);
  EXPECT_THAT(ReadText(dir / "again.yaml"), HasSubstr("mesh: \"meshes/wedge.ply\""));  // relative to the file
  const SceneDescription again = LoadScene((dir / "again.yaml").string());
  ExpectSameScene(again, doc);
  EXPECT_EQ(again.shapes[4].mesh, doc.shapes[4].mesh);
}

// Names are free text: the ones YAML would read as null, numbers or booleans, or that need quoting, survive
// the writer (cv::FileStorage) and the reader (yaml-cpp).
TEST(SceneYaml, RoundTripsNamesThatYamlWouldReadAsSomethingElse) {
  TempDir dir;
  const std::vector<std::string> names = {"null", "Null", "NULL", "~", "123", "-1.5e3", "true", "a: b", "#x",
                                          "- x", "[x", "{y", "'q'", "\"dq\"", "it's", "trail ", "a\\b", "line\nbreak",
                                          "\xC3\xA9t\xC3\xA9", "*x", "&x"};
  SceneDescription scene = BuiltinScene("office");
  ASSERT_GE(scene.shapes.size(), names.size());
  scene.name = "null";
  for (std::size_t i = 0; i < names.size(); ++i) scene.shapes[i].name = names[i];
  WriteSceneYaml(dir / "names.yaml", scene);
  const SceneDescription back = ReadSceneYaml(dir / "names.yaml");
  EXPECT_EQ(back.name, "null");
  ExpectSameScene(back, scene);
}

// Files written before the writers quoted every string have OpenCV's unquoted null, NULL (and a hand-written ~),
// which YAML reads as null: they read as the text, also after multi-byte characters; an empty value is absent.
TEST(SceneYaml, ReadsUnquotedNullWordsAsText) {
  TempDir dir;
  const auto file = dir / "scene.yaml";
  WriteText(file, "%YAML:1.0\n---\nname: \xC3\xA9t\xC3\xA9\nshapes:\n  - { name: null, kind: sphere, radius: 1 }\n"
                  "  - name: NULL\n    kind: sphere\n    radius: 1\n  - {name: ~, kind: sphere, radius: 1}\n");
  const SceneDescription scene = ReadSceneYaml(file);
  EXPECT_EQ(scene.name, "\xC3\xA9t\xC3\xA9");
  ASSERT_EQ(scene.shapes.size(), 3u);
  EXPECT_EQ(scene.shapes[0].name, "null");
  EXPECT_EQ(scene.shapes[1].name, "NULL");
  EXPECT_EQ(scene.shapes[2].name, "~");
  WriteText(file, "shapes:\n  - name:\n    kind: sphere\n    radius: 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadSceneYaml(file); }), HasSubstr(file.string() + ":2: shapes[0]: key 'name' is missing"));
}

// Messages carry the line of the offending key or value, or of the map that lacks a key.
TEST(SceneYaml, ErrorsNameTheLine) {
  TempDir dir;
  const auto file = dir / "scene.yaml";
  WriteWedge(dir / "meshes" / "wedge.ply");
  std::string text = DocSceneExample();
  const std::size_t at = text.find("    size: [0.4, 0.4, 0.4]");
  ASSERT_NE(at, std::string::npos);
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  text.replace(at, 25, "    size: [0.4, 0.4]");
  WriteText(file, text);
  EXPECT_THAT(ErrorOf([&] { ReadSceneYaml(file); }),
              HasSubstr(fmt::format("{}:{}: shapes[1] (crate): key 'size' must be a list of 3 numbers", file.string(), line)));
  text = DocSceneExample();
  text.replace(text.find("  - name: ball"), 14, "  - name: ball\n    name: orb");
  WriteText(file, text);
  EXPECT_THAT(ErrorOf([&] { ReadSceneYaml(file); }), HasSubstr("shapes[2] (ball): key 'name' is repeated"));
  WriteText(file, "shapes:\n  - name: a\n    kind: box\n");
  EXPECT_THAT(ErrorOf([&] { ReadSceneYaml(file); }), HasSubstr(file.string() + ":2: shapes[0] (a): key 'size' is missing"));
}

TEST(SceneYaml, BadInputNamesTheFileTheKeyAndTheShape) {
  TempDir dir;
  const auto file = dir / "scene.yaml";
  WriteWedge(dir / "meshes" / "wedge.ply");
  const std::string doc = DocSceneExample();
  auto error_with = [&](const std::string& from, const std::string& to) {
    std::string text = doc;
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    WriteText(file, text);
    return ErrorOf([&] { ReadSceneYaml(file); });
  };
  EXPECT_THAT(error_with("ambient:", "ambiant:"), AllOf(HasSubstr(file.string()), HasSubstr("unknown key 'ambiant'")));
  EXPECT_THAT(error_with("    radius: 0.15", "    radius: 0.15\n    colour: 1"),
              AllOf(HasSubstr(file.string()), HasSubstr("shapes[2] (ball)"), HasSubstr("unknown key 'colour'")));
  EXPECT_THAT(error_with("contrast: 0.4, seed: 1", "contrast: 0.4, sead: 1"),
              AllOf(HasSubstr("shapes[1] (crate) material.texture"), HasSubstr("unknown key 'sead'")));
  EXPECT_THAT(error_with("  radius_m: 0.3", "  radius_m: 0.3\n  speed: 1"),
              AllOf(HasSubstr("path"), HasSubstr("unknown key 'speed'")));
  EXPECT_THAT(error_with("    kind: box\n", ""), AllOf(HasSubstr("shapes[1] (crate)"), HasSubstr("key 'kind' is missing")));
  EXPECT_THAT(error_with("    size: [0.4, 0.4, 0.4]\n", ""), AllOf(HasSubstr("shapes[1] (crate)"), HasSubstr("key 'size'")));
  EXPECT_THAT(error_with("    size: [0.4, 0.4, 0.4]", "    size: [0.4, 0.4]"),
              AllOf(HasSubstr("shapes[1] (crate)"), HasSubstr("key 'size' must be a list of 3 numbers")));
  EXPECT_THAT(error_with("radius: 0.15", "radius: -0.15"),
              AllOf(HasSubstr(file.string()), HasSubstr("shapes[2] (ball)"), HasSubstr("radius must be > 0")));
  EXPECT_THAT(error_with("albedo: [0.8, 0.1, 0.1]", "albedo: [1.8, 0.1, 0.1]"),
              AllOf(HasSubstr("shapes[2] (ball)"), HasSubstr("material.albedo must be in [0, 1]")));
  EXPECT_THAT(error_with("radius: 0.15", "radius: big"), AllOf(HasSubstr("shapes[2] (ball)"), HasSubstr("key 'radius' must be a number")));
  EXPECT_THAT(error_with("kind: sphere\n    position: [-0.5", "kind: sphere\n    size: [1, 1, 1]\n    position: [-0.5"),
              AllOf(HasSubstr("shapes[2] (ball)"), HasSubstr("key 'size' does not apply to a sphere")));
  EXPECT_THAT(error_with("kind: checker", "kind: dots"),
              AllOf(HasSubstr("shapes[1]"), HasSubstr("unknown texture kind 'dots'"), HasSubstr("marks")));
  EXPECT_THAT(error_with("mesh: meshes/wedge.ply", "mesh: meshes/absent.ply"),
              AllOf(HasSubstr(file.string()), HasSubstr("shapes[4] (wedge)"), HasSubstr("key 'mesh'"),
                    HasSubstr("absent.ply")));
  EXPECT_THAT(error_with("name: ball", "name: crate"), HasSubstr("name 'crate' is not unique"));
  EXPECT_THAT(error_with("samples: 16", "samples: 0"),
              AllOf(HasSubstr("area_lights[0] (skylight)"), HasSubstr("samples must be in [1, 4096]")));
  EXPECT_THAT(error_with("visible: 1", "visible: 2"), AllOf(HasSubstr("skylight"), HasSubstr("key 'visible'")));
  EXPECT_THAT(error_with("rotation_quat: [1.0, 0.0, 0.0, 0.0]", "rotation_quat: [2.0, 0.0, 0.0, 0.0]"),
              AllOf(HasSubstr("shapes[4] (wedge)"), HasSubstr("key 'rotation_quat' must be a unit quaternion")));
  EXPECT_THAT(error_with("  - { position: [0.6, 0.2, 1.2], intensity", "  - { position: [0.6, 0.2, 1.2], intensty"),
              AllOf(HasSubstr("point_lights[0]"), HasSubstr("unknown key 'intensty'")));
  WriteText(file, "%YAML:1.0\nname: empty\n");
  EXPECT_THAT(ErrorOf([&] { ReadSceneYaml(file); }), HasSubstr("key 'shapes' is missing"));
  WriteText(file, "%YAML:1.0\nshapes: []\n");
  EXPECT_EQ(ReadSceneYaml(file).shapes.size(), 0u);
  EXPECT_THAT(ErrorOf([&] { ReadSceneYaml(dir / "absent.yaml"); }), HasSubstr("absent.yaml"));
  EXPECT_THAT(ErrorOf([&] { LoadScene("offise"); }), HasSubstr("offise"));
  EXPECT_THAT(ErrorOf([&] { BuiltinScene("offise"); }), HasSubstr("office, cavity, flat-wall"));
  SceneDescription bad = BuiltinScene("flat-wall");
  bad.shapes[0].material.texture.contrast = 2.0;
  EXPECT_THAT(ErrorOf([&] { WriteSceneYaml(dir / "out.yaml", bad); }),
              AllOf(HasSubstr("out.yaml"), HasSubstr("shapes[0] (wall)"), HasSubstr("texture.contrast")));
  EXPECT_FALSE(std::filesystem::exists(dir / "out.yaml"));
}

TEST(SceneNames, EnumsRoundTripAndUnknownNamesListTheChoices) {
  for (TextureKind kind : {TextureKind::kNone, TextureKind::kNoise, TextureKind::kChecker, TextureKind::kStripes,
                           TextureKind::kMarks})
    EXPECT_EQ(TextureKindFromString(ToString(kind)), kind);
  for (ShapeKind kind : {ShapeKind::kBox, ShapeKind::kSphere, ShapeKind::kPlane, ShapeKind::kMesh})
    EXPECT_EQ(ShapeKindFromString(ToString(kind)), kind);
  EXPECT_THAT(ErrorOf([] { ShapeKindFromString("cone"); }), AllOf(HasSubstr("cone"), HasSubstr("box, sphere")));
  const Eigen::Vector3d angles(20.0, -35.0, 110.0);
  EXPECT_TRUE(EulerDegFromRotation(PoseFromEulerDeg({0, 0, 0}, angles).linear()).isApprox(angles, 1e-12));
}

TEST(Textures, FactorsStayInRangeAreDeterministicAndDependOnTheSeed) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coordinate(-2.0, 2.0);
  for (TextureKind kind : {TextureKind::kNoise, TextureKind::kChecker, TextureKind::kStripes, TextureKind::kMarks}) {
    SCOPED_TRACE(ToString(kind));
    Texture texture;
    texture.kind = kind;
    texture.scale_m = 0.03;
    texture.contrast = 0.6;
    Texture other = texture;
    other.seed = 2;
    double lo = 1.0, hi = 0.0;
    int differ = 0;
    for (int i = 0; i < 4000; ++i) {
      const Eigen::Vector3d p(coordinate(rng), coordinate(rng), coordinate(rng));
      const double f = TextureFactor(texture, p);
      EXPECT_EQ(f, TextureFactor(texture, p));
      lo = std::min(lo, f), hi = std::max(hi, f);
      differ += f != TextureFactor(other, p);
    }
    EXPECT_GE(lo, 0.4 - 1e-12);
    EXPECT_LE(hi, 1.0);
    EXPECT_LT(lo, 0.5);  // the pattern uses most of its range
    EXPECT_GT(hi, 0.9);
    if (kind == TextureKind::kNoise || kind == TextureKind::kMarks) {
      EXPECT_GT(differ, 400);
    } else {
      EXPECT_EQ(differ, 0);  // checker and stripes have no randomness
    }
  }
  Texture none;
  EXPECT_EQ(TextureFactor(none, {0.3, 0.2, 0.1}), 1.0);
}

// A floor (albedo rho, two-sided plane) under a point light at height h, optionally with a box in between.
SceneDescription ShadowScene(bool with_box) {
  SceneDescription scene;
  Shape floor;
  floor.name = "floor";
  floor.kind = ShapeKind::kPlane;
  floor.size = {6.0, 6.0, 0.0};
  floor.material.albedo = {0.5, 0.6, 0.7};
  scene.shapes.push_back(floor);
  if (with_box) {
    Shape box;
    box.name = "box";
    box.kind = ShapeKind::kBox;
    box.world_from_object.translation() = Eigen::Vector3d(0, 0, 1.0);
    box.size = {0.4, 0.4, 0.4};
    scene.shapes.push_back(box);
  }
  scene.point_lights.push_back({{0, 0, 2.0}, {2.0, 1.5, 1.0}});
  scene.ambient = {0.1, 0.1, 0.1};
  return scene;
}

TEST(SceneLighting, ShadowRemovesExactlyTheBlockedPointLight) {
  for (bool cache : {false, true}) {
    SCOPED_TRACE(cache ? "cached" : "direct");
    SceneOptions options;
    options.cache_lighting = cache;
    options.cache_texel_m = 0.02;
    const Scene lit(ShadowScene(false), options), shadowed(ShadowScene(true), options);
    const Eigen::Vector3d rho(0.5, 0.6, 0.7), intensity(2.0, 1.5, 1.0), ambient(0.1, 0.1, 0.1);
    // Under the box: only ambient; the blocked contribution is I cos / r^2 = I / 4.
    const Eigen::Vector3d below(0.01, -0.01, 0.0);
    const Eigen::Vector3d in_shadow = *shadowed.RadianceAt(below);
    const Eigen::Vector3d unblocked = *lit.RadianceAt(below);
    const double cos_r2 = 2.0 / std::pow(below.squaredNorm() + 4.0, 1.5);
    const double tol = cache ? 2e-4 : 1e-12;  // cache: bilinear over 2 cm of a smooth 1/r^3 falloff
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(in_shadow[c], rho[c] * ambient[c] / kPi, tol * in_shadow[c]);
      EXPECT_NEAR(unblocked[c] - in_shadow[c], rho[c] * intensity[c] * cos_r2 / kPi, tol * unblocked[c]);
    }
    // Outside the shadow both scenes agree with the formula.
    const Eigen::Vector3d outside(1.5, 0.3, 0.0);
    const double r2 = outside.head<2>().squaredNorm() + 4.0;
    for (const Scene* scene : {&lit, &shadowed}) {
      const Eigen::Vector3d l = *scene->RadianceAt(outside);
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(l[c], rho[c] * (ambient[c] + intensity[c] * 2.0 / std::pow(r2, 1.5)) / kPi, tol * l[c]);
    }
    // The underside of the floor sees no light but ambient.
    const Eigen::Vector3d underside = *lit.RadianceAt({1.5, 0.3, -0.001});
    EXPECT_NEAR(underside[0], rho[0] * ambient[0] / kPi, tol * underside[0]);
  }
}

TEST(SceneLighting, AreaLightsMatchTheirLimits) {
  // A tiny light is a point light of intensity L A; a huge one lights the whole hemisphere: E = pi L.
  SceneDescription scene;
  Shape floor;
  floor.name = "floor";
  floor.kind = ShapeKind::kPlane;
  floor.size = {2.0, 2.0, 0.0};
  floor.material.albedo = {1.0, 1.0, 1.0};
  scene.shapes.push_back(floor);
  AreaLight tiny;
  tiny.name = "tiny";
  tiny.world_from_light = PoseFromEulerDeg({0.3, 0.0, 1.0}, {180, 0, 0});
  tiny.size = {0.01, 0.01};
  tiny.radiance = {100.0, 100.0, 100.0};
  tiny.visible = false;
  scene.area_lights.push_back(tiny);
  SceneOptions options;
  options.cache_lighting = false;
  const Scene small(scene, options);
  const Eigen::Vector3d p(-0.2, 0.1, 0.0);
  const Eigen::Vector3d w = Eigen::Vector3d(0.3, 0.0, 1.0) - p;
  const double cosine = w.z() / w.norm();
  const double expected = 100.0 * 1e-4 * cosine * cosine / w.squaredNorm() / kPi;  // rho = 1
  EXPECT_NEAR((*small.RadianceAt(p))[0], expected, 1e-4 * expected);

  scene.area_lights[0].size = {1000.0, 1000.0};
  scene.area_lights[0].radiance = {0.5, 0.5, 0.5};
  const Scene huge(scene, options);
  EXPECT_NEAR((*huge.RadianceAt(p))[1], 0.5, 1e-3 * 0.5);  // rho pi L / pi
  // Behind the light's emitting side nothing arrives.
  scene.area_lights[0].world_from_light = PoseFromEulerDeg({0, 0, 1.0}, {0, 0, 0});
  EXPECT_EQ((*Scene(scene, options).RadianceAt(p))[0], 0.0);
}

TEST(SceneLighting, CacheAgreesWithDirectEvaluationAwayFromShadowEdges) {
  SceneDescription scene = ShadowScene(true);
  AreaLight panel;
  panel.name = "panel";
  panel.world_from_light = PoseFromEulerDeg({1.0, 0.5, 2.5}, {160, 0, 20});
  panel.size = {1.0, 0.6};
  panel.radiance = {1.0, 2.0, 3.0};
  scene.area_lights.push_back(panel);
  scene.shapes[1].material.texture.kind = TextureKind::kNoise;  // textures multiply both alike
  SceneOptions cached_options, direct_options;
  cached_options.cache_texel_m = 0.02;
  direct_options.cache_lighting = false;
  const Scene cached(scene, cached_options), direct(scene, direct_options);
  // Away from shadow edges = over the bilinear stencil (+-1 texel, checked at +-1.5) the point light is seen
  // alike everywhere and the panel (probed on a 10 x 10 grid, denser than its 16 samples) is either wholly
  // visible or wholly hidden. There the cache is the bilinear interpolation of a smooth function: its error is
  // O(h^2 E'' / 8), well below 2e-3 of E for h = 2 cm and lights ~2 m away.
  const double h = cached_options.cache_texel_m;
  const Eigen::Matrix3d r = panel.world_from_light.linear();
  auto state = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d from = p + Eigen::Vector3d(0, 0, 1e-4);
    int panel_visible = 0;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j) {
        const Eigen::Vector3d on_panel = panel.world_from_light.translation() + r.col(0) * ((i + 0.5) / 10 - 0.5) +
                                         r.col(1) * (0.6 * ((j + 0.5) / 10 - 0.5));
        panel_visible += !direct.Occluded(from, on_panel + r.col(2) * 1e-3);
      }
    const bool point_visible = !direct.Occluded(from, {0, 0, 2.0});
    return std::pair<bool, int>(point_visible, panel_visible);
  };
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> coordinate(-2.5, 2.5);
  int smooth = 0, point_shadowed = 0, panel_shadowed = 0;
  for (int i = 0; i < 800; ++i) {
    const Eigen::Vector3d p(coordinate(rng), coordinate(rng), 0.0);
    const auto centre_state = state(p);
    if (centre_state.second != 0 && centre_state.second != 100) continue;
    bool edge = false;
    for (int dx = -1; dx <= 1 && !edge; ++dx)
      for (int dy = -1; dy <= 1 && !edge; ++dy) edge = state(p + Eigen::Vector3d(1.5 * h * dx, 1.5 * h * dy, 0)) != centre_state;
    if (edge) continue;
    ++smooth;
    point_shadowed += !centre_state.first;
    panel_shadowed += centre_state.second == 0;
    const Eigen::Vector3d expected = *direct.RadianceAt(p), l = *cached.RadianceAt(p);
    EXPECT_LT((l - expected).norm(), 2e-3 * expected.norm()) << p.transpose();
  }
  EXPECT_GT(smooth, 700);
  EXPECT_GT(point_shadowed, 0);  // the umbrae count too
  EXPECT_GT(panel_shadowed, 0);
}

TEST(SceneQueries, RadianceAtFindsTheNearestSurfaceWithinTolerance) {
  SceneOptions options;
  options.cache_texel_m = 0.02;
  const Scene scene(ShadowScene(true), options);
  EXPECT_TRUE(scene.RadianceAt({1.0, 1.0, 0.005}, 0.01).has_value());
  EXPECT_FALSE(scene.RadianceAt({1.0, 1.0, 0.02}, 0.01).has_value());
  // The top of the box at z = 1.2.
  const Eigen::Vector3d top = *scene.RadianceAt({0.05, 0.0, 1.2005}, 0.01);
  EXPECT_NEAR(top[0], 0.5 * (0.1 + 2.0 * 0.8 / std::pow(0.64 + 0.0025, 1.5)) / kPi, 1e-3 * top[0]);
  const std::vector<Eigen::Vector3d> many = scene.RadianceAt(std::vector<Eigen::Vector3d>{{1.0, 1.0, 0.005}, {1.0, 1.0, 0.5}, {0.05, 0, 1.2005}});
  ASSERT_EQ(many.size(), 3u);
  EXPECT_EQ(many[0], *scene.RadianceAt({1.0, 1.0, 0.005}));
  EXPECT_TRUE(many[1].array().isNaN().all());
  EXPECT_EQ(many[2], top);
  RayHit hit;
  EXPECT_TRUE(scene.Occluded({0, 0, 0.5}, {0, 0, 1.5}));
  EXPECT_FALSE(scene.Occluded({1, 0, 0.5}, {1, 0, 1.5}));
  EXPECT_FALSE(scene.Intersect({0, 0, 5.0}, {0, 0, 1.0}, 100.0, &hit));
  EXPECT_EQ(hit.surface_id, -1);
  ASSERT_TRUE(scene.Intersect({0, 0, 5.0}, {0, 0, -1.0}, 100.0, &hit));
  EXPECT_NEAR(hit.distance, 3.8, 1e-12);
  EXPECT_EQ(scene.surface_name(hit.surface_id), "box");
  EXPECT_EQ(hit.normal, Eigen::Vector3d(0, 0, 1));
  EXPECT_FALSE(scene.Intersect({0, 0, 5.0}, {0, 0, -1.0}, 3.5, &hit));
  EXPECT_TRUE(scene.bounds().contains(Eigen::Vector3d(2.9, -2.9, 1.19)));
  EXPECT_THAT(ErrorOf([&] { scene.surface_name(7); }), HasSubstr("surface id 7"));
}

TEST(SceneOptionsTest, BakeIsIndependentOfTheThreadCount) {
  SceneDescription scene = BuiltinScene("cavity");
  SceneOptions one, three;
  one.cache_texel_m = three.cache_texel_m = 0.03;
  one.num_threads = 1;
  three.num_threads = 3;
  const Scene a(scene, one), b(scene, three);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> x(-0.3, 0.3), z(0.0, 0.85);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(x(rng), -0.0001, z(rng));
    const auto la = a.RadianceAt(p, 0.05), lb = b.RadianceAt(p, 0.05);
    ASSERT_EQ(la.has_value(), lb.has_value());
    if (la) {
      EXPECT_EQ(*la, *lb);
    }
  }
  SceneOptions bad;
  bad.cache_texel_m = 0.0;
  EXPECT_THAT(ErrorOf([&] { Scene(scene, bad); }), HasSubstr("cache_texel_m"));
}

}  // namespace
}  // namespace hdrslam
