// Scene descriptions: names of the enums, validation, and the scene YAML reader (yaml_file.h) and writer
// (cv::FileStorage).
#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <set>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/io/ply.h"
#include "hdrslam/io/yaml_file.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = 3.14159265358979323846;

constexpr EnumName<TextureKind> kTextureNames[] = {{TextureKind::kNone, "none"},
                                                   {TextureKind::kNoise, "noise"},
                                                   {TextureKind::kChecker, "checker"},
                                                   {TextureKind::kStripes, "stripes"},
                                                   {TextureKind::kMarks, "marks"}};
constexpr EnumName<ShapeKind> kShapeNames[] = {
    {ShapeKind::kBox, "box"}, {ShapeKind::kSphere, "sphere"}, {ShapeKind::kPlane, "plane"}, {ShapeKind::kMesh, "mesh"}};

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }
std::string Str(const Eigen::Vector3d& v) { return fmt::format("[{}, {}, {}]", v.x(), v.y(), v.z()); }

bool IsRigid(const Eigen::Isometry3d& pose) {
  const Eigen::Matrix3d r = pose.linear();
  return pose.matrix().allFinite() && (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-6 &&
         r.determinant() > 0.0;
}

void CheckTexture(const Texture& t, const std::string& prefix) {
  HDRSLAM_CHECK(std::isfinite(t.scale_m) && t.scale_m > 0.0, "{}texture.scale_m must be > 0 (got {})", prefix,
                t.scale_m);
  HDRSLAM_CHECK(std::isfinite(t.contrast) && t.contrast >= 0.0 && t.contrast <= 1.0,
                "{}texture.contrast must be in [0, 1] (got {})", prefix, t.contrast);
  HDRSLAM_CHECK(t.seed <= static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max()),
                "{}texture.seed must be in [0, 2^31 - 1] (got {})", prefix, t.seed);
}

void CheckMaterial(const Material& m, const std::string& prefix) {
  HDRSLAM_CHECK(Finite(m.albedo) && m.albedo.minCoeff() >= 0.0 && m.albedo.maxCoeff() <= 1.0,
                "{}albedo must be in [0, 1] (got {})", prefix, Str(m.albedo));
  HDRSLAM_CHECK(Finite(m.emission) && m.emission.minCoeff() >= 0.0, "{}emission must be finite and >= 0 (got {})",
                prefix, Str(m.emission));
  CheckTexture(m.texture, prefix);
}

// ------------------------------------------------------------------------------------------ YAML reading
// position + rotation_deg (XYZ Euler) or rotation_quat [w, x, y, z].
Eigen::Isometry3d ReadPose(const YamlMap& r) {
  const Eigen::Vector3d position = r.Vec3("position", Eigen::Vector3d::Zero());
  if (r.Has("rotation_deg") && r.Has("rotation_quat"))
    r.FailKey("rotation_quat", "cannot be given together with 'rotation_deg'");
  if (r.Has("rotation_quat")) {
    const Eigen::Vector4d q = r.Vector<4>("rotation_quat");
    if (std::abs(q.norm() - 1.0) > 1e-3) r.FailKey("rotation_quat", "must be a unit quaternion [w, x, y, z]");
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
    pose.translation() = position;
    return pose;
  }
  return PoseFromEulerDeg(position, r.Vec3("rotation_deg", Eigen::Vector3d::Zero()));
}

// "shapes[2] (desk)", or "shapes[2]" while the item has no name (read unchecked: every message names the item).
std::string ItemName(const YamlFile& file, const YAML::Node& item, const std::string& where) {
  const std::string name = YamlMap::PeekString(file, item, "name");
  return name.empty() ? where : fmt::format("{} ({})", where, name);
}

Material ReadMaterial(const YamlFile& file, const YAML::Node& node, const std::string& where) {
  const YamlMap r(file, node, where + " material", {"albedo", "texture", "emission"});
  Material m;
  m.albedo = r.Vec3("albedo", m.albedo);
  m.emission = r.Vec3("emission", m.emission);
  if (r.Has("texture")) {
    const YamlMap t(file, r.Node("texture"), where + " material.texture", {"kind", "scale_m", "contrast", "seed"});
    const std::string kind = t.String("kind");
    try {
      m.texture.kind = TextureKindFromString(kind);
    } catch (const Error& e) {
      t.FailKey("kind", e.what());
    }
    m.texture.scale_m = t.Number("scale_m", m.texture.scale_m);
    m.texture.contrast = t.Number("contrast", m.texture.contrast);
    if (t.Has("seed")) {
      const int seed = t.Int("seed");
      if (seed < 0) t.FailKey("seed", "must be >= 0");
      m.texture.seed = static_cast<std::uint64_t>(seed);
    }
  }
  return m;
}

std::string RelativeTo(const fs::path& yaml, const fs::path& file) {
  if (file.is_relative()) return file.generic_string();
  return file.lexically_relative(fs::absolute(yaml).parent_path()).generic_string();
}

void WriteVector(cv::FileStorage& out, const char* key, const Eigen::VectorXd& v) {
  out << key << "[:";
  for (int i = 0; i < v.size(); ++i) out << v[i];
  out << "]";
}

void WritePose(cv::FileStorage& out, const Eigen::Isometry3d& pose) {
  WriteVector(out, "position", pose.translation());
  WriteVector(out, "rotation_deg", EulerDegFromRotation(pose.linear()));
}

}  // namespace

const char* ToString(TextureKind kind) { return ToName(kind, kTextureNames); }
TextureKind TextureKindFromString(const std::string& name) { return FromName(name, kTextureNames, "texture kind"); }
const char* ToString(ShapeKind kind) { return ToName(kind, kShapeNames); }
ShapeKind ShapeKindFromString(const std::string& name) { return FromName(name, kShapeNames, "shape kind"); }

Eigen::Vector3d EulerDegFromRotation(const Eigen::Matrix3d& rotation) {
  // R = Rz(c) Ry(b) Rx(a): R20 = -sin b, R21 = cos b sin a, R22 = cos b cos a, R10 = sin c cos b, R00 = cos c cos b.
  const double b = std::asin(std::clamp(-rotation(2, 0), -1.0, 1.0));
  double a, c;
  if (std::abs(rotation(2, 0)) < 1.0 - 1e-12) {
    a = std::atan2(rotation(2, 1), rotation(2, 2));
    c = std::atan2(rotation(1, 0), rotation(0, 0));
  } else {  // gimbal lock: only a -/+ c is defined; put it all in a
    c = 0.0;
    a = std::atan2(-rotation(1, 2), rotation(1, 1));
  }
  return Eigen::Vector3d(a, b, c) * (180.0 / kPi);
}

bool Texture::Check() const {
  CheckTexture(*this, "");
  return true;
}
bool Material::Check() const {
  CheckMaterial(*this, "material.");
  return true;
}

bool SceneDescription::Check() const {
  std::set<std::string> names;
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    const Shape& s = shapes[i];
    const std::string prefix = fmt::format("shapes[{}] ({}): ", i, s.name);
    HDRSLAM_CHECK(!s.name.empty(), "shapes[{}]: name must not be empty", i);
    HDRSLAM_CHECK(names.insert(s.name).second, "{}name '{}' is not unique", prefix, s.name);
    HDRSLAM_CHECK(IsRigid(s.world_from_object), "{}pose must be a finite rigid transform", prefix);
    if (s.kind == ShapeKind::kBox)
      HDRSLAM_CHECK(Finite(s.size) && s.size.minCoeff() > 0.0, "{}size must be > 0 (got {})", prefix, Str(s.size));
    if (s.kind == ShapeKind::kPlane)
      HDRSLAM_CHECK(Finite(s.size) && s.size.x() > 0.0 && s.size.y() > 0.0, "{}size x and y must be > 0 (got {})",
                    prefix, Str(s.size));
    if (s.kind == ShapeKind::kSphere)
      HDRSLAM_CHECK(std::isfinite(s.radius) && s.radius > 0.0, "{}radius must be > 0 (got {})", prefix, s.radius);
    if (s.kind == ShapeKind::kMesh) {
      HDRSLAM_CHECK(!s.mesh.empty(), "{}mesh must name a PLY file", prefix);
      HDRSLAM_CHECK(std::isfinite(s.mesh_scale) && s.mesh_scale > 0.0, "{}mesh_scale must be > 0 (got {})", prefix,
                    s.mesh_scale);
    }
    CheckMaterial(s.material, prefix + "material.");
  }
  for (std::size_t i = 0; i < point_lights.size(); ++i) {
    const PointLight& l = point_lights[i];
    HDRSLAM_CHECK(Finite(l.position), "point_lights[{}]: position must be finite", i);
    HDRSLAM_CHECK(Finite(l.intensity) && l.intensity.minCoeff() >= 0.0,
                  "point_lights[{}]: intensity must be finite and >= 0 (got {})", i, Str(l.intensity));
  }
  for (std::size_t i = 0; i < area_lights.size(); ++i) {
    const AreaLight& l = area_lights[i];
    const std::string prefix = fmt::format("area_lights[{}] ({}): ", i, l.name);
    HDRSLAM_CHECK(!l.name.empty(), "area_lights[{}]: name must not be empty", i);
    HDRSLAM_CHECK(names.insert(l.name).second, "{}name '{}' is not unique among shapes and area lights", prefix,
                  l.name);
    HDRSLAM_CHECK(IsRigid(l.world_from_light), "{}pose must be a finite rigid transform", prefix);
    HDRSLAM_CHECK(l.size.allFinite() && l.size.minCoeff() > 0.0, "{}size must be > 0 (got [{}, {}])", prefix,
                  l.size.x(), l.size.y());
    HDRSLAM_CHECK(Finite(l.radiance) && l.radiance.minCoeff() >= 0.0, "{}radiance must be finite and >= 0 (got {})",
                  prefix, Str(l.radiance));
    HDRSLAM_CHECK(l.samples >= 1 && l.samples <= 4096, "{}samples must be in [1, 4096] (got {})", prefix, l.samples);
  }
  HDRSLAM_CHECK(Finite(ambient) && ambient.minCoeff() >= 0.0, "ambient must be finite and >= 0 (got {})", Str(ambient));
  HDRSLAM_CHECK(Finite(path.look_at) && Finite(path.start), "path: look_at and start must be finite");
  HDRSLAM_CHECK(Finite(path.up) && path.up.norm() > 1e-9, "path: up must be a finite non-zero vector");
  HDRSLAM_CHECK(std::isfinite(path.radius_m) && path.radius_m >= 0.0, "path: radius_m must be >= 0 (got {})",
                path.radius_m);
  HDRSLAM_CHECK((path.look_at - path.start).norm() > 1e-9, "path: look_at must differ from start");
  return true;
}

SceneDescription ReadSceneYaml(const fs::path& path) {
  const YamlFile file(path);
  const YamlMap top(file, file.root(), "", {"name", "ambient", "path", "shapes", "point_lights", "area_lights"});
  SceneDescription scene;
  scene.name = top.Has("name") ? top.String("name") : path.stem().string();
  scene.ambient = top.Vec3("ambient", scene.ambient);
  if (top.Has("path")) {
    const YamlMap p(file, top.Node("path"), "path", {"look_at", "start", "up", "radius_m"});
    scene.path.look_at = p.Vector<3>("look_at");
    scene.path.start = p.Vector<3>("start");
    scene.path.up = p.Vec3("up", scene.path.up);
    scene.path.radius_m = p.Number("radius_m", scene.path.radius_m);
  }
  if (!top.Has("shapes")) top.FailKey("shapes", "is missing (a list of shapes, may be empty: [])");
  const std::vector<YAML::Node> shapes = top.Sequence("shapes");
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    const YamlMap r(file, shapes[i], ItemName(file, shapes[i], fmt::format("shapes[{}]", i)),
                    {"name", "kind", "position", "rotation_deg", "rotation_quat", "size", "radius", "mesh",
                     "mesh_scale", "material"});
    Shape shape;
    shape.name = r.String("name");
    const std::string kind = r.String("kind");
    try {
      shape.kind = ShapeKindFromString(kind);
    } catch (const Error& e) {
      r.FailKey("kind", e.what());
    }
    shape.world_from_object = ReadPose(r);
    // Keys that do not apply to the kind are errors too: a sphere with a size is a typo waiting to bite.
    auto forbid = [&](const char* key) {
      if (r.Has(key)) r.FailKey(key, fmt::format("does not apply to a {}", ToString(shape.kind)));
    };
    switch (shape.kind) {
      case ShapeKind::kBox: shape.size = r.Vector<3>("size"); break;
      case ShapeKind::kPlane: {
        const Eigen::Vector2d size = r.Vector<2>("size");
        shape.size = Eigen::Vector3d(size.x(), size.y(), 0.0);
        break;
      }
      case ShapeKind::kSphere: shape.radius = r.Number("radius"); break;
      case ShapeKind::kMesh: {
        const std::string mesh = r.String("mesh");
        if (mesh.empty()) r.FailKey("mesh", "is an empty path");
        shape.mesh = (fs::absolute(path).parent_path() / mesh).lexically_normal();
        shape.mesh_scale = r.Number("mesh_scale", 1.0);
        try {
          ReadPlyMesh(shape.mesh);
        } catch (const Error& e) {
          r.FailKey("mesh", fmt::format("cannot be loaded: {}", e.what()));
        }
        break;
      }
    }
    if (shape.kind != ShapeKind::kBox && shape.kind != ShapeKind::kPlane) forbid("size");
    if (shape.kind != ShapeKind::kSphere) forbid("radius");
    if (shape.kind != ShapeKind::kMesh) {
      forbid("mesh");
      forbid("mesh_scale");
    }
    if (r.Has("material")) shape.material = ReadMaterial(file, r.Node("material"), r.where());
    scene.shapes.push_back(shape);
  }
  const std::vector<YAML::Node> points = top.Sequence("point_lights");
  for (std::size_t i = 0; i < points.size(); ++i) {
    const YamlMap r(file, points[i], fmt::format("point_lights[{}]", i), {"position", "intensity"});
    PointLight light;
    light.position = r.Vector<3>("position");
    light.intensity = r.Vector<3>("intensity");
    scene.point_lights.push_back(light);
  }
  const std::vector<YAML::Node> areas = top.Sequence("area_lights");
  for (std::size_t i = 0; i < areas.size(); ++i) {
    const YamlMap r(file, areas[i], ItemName(file, areas[i], fmt::format("area_lights[{}]", i)),
                    {"name", "position", "rotation_deg", "rotation_quat", "size", "radiance", "samples", "visible"});
    AreaLight light;
    light.name = r.String("name");
    light.world_from_light = ReadPose(r);
    light.size = r.Vector<2>("size");
    light.radiance = r.Vector<3>("radiance");
    if (r.Has("samples")) light.samples = r.Int("samples");
    light.visible = r.Bool("visible", true);
    scene.area_lights.push_back(light);
  }
  RethrowNamingFile(path, [&] { scene.Check(); }, FileNaming::kEveryError);
  return scene;
}

void WriteSceneYaml(const fs::path& path, const SceneDescription& scene) {
  RethrowNamingFile(path, [&] { scene.Check(); }, FileNaming::kEveryError, "refusing to write: ");
  cv::FileStorage out(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  WriteYamlString(out, "name", scene.name);
  WriteVector(out, "ambient", scene.ambient);
  out << "path" << "{";
  WriteVector(out, "look_at", scene.path.look_at);
  WriteVector(out, "start", scene.path.start);
  WriteVector(out, "up", scene.path.up);
  out << "radius_m" << scene.path.radius_m << "}";
  out << "shapes" << "[";
  for (const Shape& s : scene.shapes) {
    out << "{";
    WriteYamlString(out, "name", s.name);
    out << "kind" << ToString(s.kind);
    WritePose(out, s.world_from_object);
    if (s.kind == ShapeKind::kBox) WriteVector(out, "size", s.size);
    if (s.kind == ShapeKind::kPlane) WriteVector(out, "size", s.size.head<2>());
    if (s.kind == ShapeKind::kSphere) out << "radius" << s.radius;
    if (s.kind == ShapeKind::kMesh) {
      WriteYamlString(out, "mesh", RelativeTo(path, s.mesh));
      out << "mesh_scale" << s.mesh_scale;
    }
    out << "material" << "{";
    WriteVector(out, "albedo", s.material.albedo);
    WriteVector(out, "emission", s.material.emission);
    const Texture& t = s.material.texture;
    out << "texture" << "{" << "kind" << ToString(t.kind) << "scale_m" << t.scale_m << "contrast" << t.contrast
        << "seed" << static_cast<int>(t.seed) << "}";
    out << "}" << "}";
  }
  out << "]";
  out << "point_lights" << "[";
  for (const PointLight& l : scene.point_lights) {
    out << "{";
    WriteVector(out, "position", l.position);
    WriteVector(out, "intensity", l.intensity);
    out << "}";
  }
  out << "]";
  out << "area_lights" << "[";
  for (const AreaLight& l : scene.area_lights) {
    out << "{";
    WriteYamlString(out, "name", l.name);
    WritePose(out, l.world_from_light);
    WriteVector(out, "size", l.size);
    WriteVector(out, "radiance", l.radiance);
    out << "samples" << l.samples << "visible" << (l.visible ? 1 : 0) << "}";
  }
  out << "]";
  WriteTextFileAtomic(path, out.releaseAndGetString());
}

SceneDescription LoadScene(const std::string& name_or_path) {
  for (const std::string& name : BuiltinSceneNames())
    if (name == name_or_path) return BuiltinScene(name);
  if (!std::filesystem::exists(name_or_path)) {
    std::string names;
    for (const std::string& name : BuiltinSceneNames()) names += (names.empty() ? "" : ", ") + name;
    ThrowFileError(name_or_path, "no such scene file, and not a built-in scene (" + names + ")");
  }
  return ReadSceneYaml(name_or_path);
}

}  // namespace hdrslam
