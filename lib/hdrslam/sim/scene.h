// Synthetic HDR scenes (the benchmark the paper's section 7 asks for): analytic primitives and PLY meshes
// with albedo x procedural solid textures or emitted radiance, point and area lights, Lambertian shading with
// cast shadows. Radiance is a function of the surface point only (view-independent), so the ground truth
// radiance of any 3D surface point can be looked up, and lighting is baked once per scene into a cache.
//
// Units: metres; radiance in "map-scale" units per millisecond of exposure: a camera with gain g, exposure
// t_ms and vignetting V forms x = g * t_ms * V * L, the input of the response curve (x = 1 is a mid-bright
// exposure, see radiometry/response_models.h). A Lambertian surface of albedo rho under irradiance E has
// L = rho * E / pi.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hdrslam {

// ------------------------------------------------------------------------------------------ description
enum class TextureKind {
  kNone,     // factor 1
  kNoise,    // smooth value noise (fractal, 3 octaves)
  kChecker,  // 3D checkerboard of cell `scale_m`
  kStripes,  // stripes of period `scale_m` along the object's x axis
  kMarks,    // text-like marks: short dark strokes in rows, as printed paper or keyboard labels
};
const char* ToString(TextureKind kind);
TextureKind TextureKindFromString(const std::string& name);  // throws hdrslam::Error listing the names

// A solid texture: a factor in [1 - contrast, 1] evaluated at the point in the shape's object frame.
struct Texture {
  TextureKind kind = TextureKind::kNone;
  double scale_m = 0.05;   // feature size (noise wavelength, checker cell, stripe period, mark height)
  double contrast = 0.5;   // 0 = flat, 1 = factor reaches 0
  std::uint64_t seed = 1;  // noise / marks layout
  bool Check() const;
};

struct Material {
  Eigen::Vector3d albedo{0.5, 0.5, 0.5};    // RGB reflectance in [0, 1]
  Texture texture;
  Eigen::Vector3d emission{0.0, 0.0, 0.0};  // emitted radiance (map scale), added to the reflected part
  bool Check() const;
};

enum class ShapeKind {
  kBox,     // `size` = full extents along the object axes, centred on the object origin
  kSphere,  // `radius`, centred on the object origin
  kPlane,   // a finite rectangle in the object's x-y plane, `size.x() x size.y()`, normal +z (two-sided)
  kMesh,    // triangles from a PLY file (`mesh`), in object coordinates
};
const char* ToString(ShapeKind kind);
ShapeKind ShapeKindFromString(const std::string& name);

struct Shape {
  std::string name;                   // unique within the scene; surface ids follow the shape order
  ShapeKind kind = ShapeKind::kBox;
  Eigen::Isometry3d world_from_object = Eigen::Isometry3d::Identity();
  Eigen::Vector3d size{1.0, 1.0, 1.0};  // box extents / plane width x height (z ignored), metres
  double radius = 0.5;                // sphere, metres
  std::filesystem::path mesh;         // PLY (ascii or binary, triangles or polygons), resolved against the yaml
  double mesh_scale = 1.0;            // mesh coordinates x this = metres
  Material material;
};

struct PointLight {
  Eigen::Vector3d position{0.0, 0.0, 0.0};
  Eigen::Vector3d intensity{1.0, 1.0, 1.0};  // irradiance at 1 m on a surface facing the light (1/r^2 falloff)
};

// A one-sided emitting rectangle (a window, a ceiling panel): lights the scene with soft shadows and is itself
// visible when `visible` (then it is also a shape with the given radiance as emission).
struct AreaLight {
  std::string name;
  Eigen::Isometry3d world_from_light = Eigen::Isometry3d::Identity();  // rectangle in the x-y plane, emits along +z
  Eigen::Vector2d size{1.0, 1.0};            // metres
  Eigen::Vector3d radiance{1.0, 1.0, 1.0};   // emitted radiance (map scale)
  int samples = 16;                          // shadow samples per cache point (stratified)
  bool visible = true;
};

// A default camera path for the scene (used by built-in trajectories when no TUM file is given).
struct CameraPathHint {
  Eigen::Vector3d look_at{0.0, 0.0, 0.0};    // the point the camera keeps roughly in view
  Eigen::Vector3d start{0.0, -2.0, 0.0};     // a camera position inside the free space
  Eigen::Vector3d up{0.0, 0.0, 1.0};         // world up (scenes are z-up)
  double radius_m = 0.5;                     // how far the path wanders from `start`
};

struct SceneDescription {
  std::string name = "unnamed";
  std::vector<Shape> shapes;
  std::vector<PointLight> point_lights;
  std::vector<AreaLight> area_lights;
  Eigen::Vector3d ambient{0.0, 0.0, 0.0};  // uniform irradiance on every surface, unshadowed (the indirect light)
  CameraPathHint path;
  bool Check() const;  // throws hdrslam::Error naming the shape/light and field
};

// Scene YAML as cv::FileStorage writes it, read with yaml-cpp (io/yaml_file.h; docs/formats.md "Scene file").
// Unknown keys, missing meshes and invalid values are errors naming the file, the line and the key (and the
// shape). Mesh paths are resolved against the file.
SceneDescription ReadSceneYaml(const std::filesystem::path& path);
// Writes atomically; mesh paths are written as given (relative paths stay relative).
void WriteSceneYaml(const std::filesystem::path& path, const SceneDescription& scene);

// Built-in scenes that need no file: "office" (radiance span >= 1e4:1), "cavity" (a dark washing-machine
// drum beside a bright surface), "flat-wall" (a uniform matte wall under a wide light, for flat-field captures).
std::vector<std::string> BuiltinSceneNames();
SceneDescription BuiltinScene(const std::string& name);  // throws hdrslam::Error listing the names
// "office" -> BuiltinScene("office"); anything else is read as a YAML file.
SceneDescription LoadScene(const std::string& name_or_path);

// The inverse of PoseFromEulerDeg (geometry/rigid.h) for the rotation part: angles with R = Rz * Ry * Rx (ry in
// [-90, 90] degrees).
Eigen::Vector3d EulerDegFromRotation(const Eigen::Matrix3d& rotation);

// ------------------------------------------------------------------------------------------ compiled scene
struct SceneOptions {
  double cache_texel_m = 0.01;  // spacing of the baked lighting samples on every surface, metres
  int num_threads = 0;          // 0 = all hardware threads
  // false: no bake, Radiance() evaluates the shadowed direct lighting per call (slow; the reference the cache
  // is tested and benchmarked against).
  bool cache_lighting = true;
  bool Check() const;
};

struct RayHit {
  double distance = 0.0;      // along the (unit) ray, metres
  int surface_id = -1;        // index of the shape (area lights follow the shapes), -1 = no hit
  Eigen::Vector3d point{0, 0, 0};
  Eigen::Vector3d normal{0, 0, 0};  // unit, facing the ray origin
  int primitive = -1;         // internal: triangle or sphere index
  double u = 0.0, v = 0.0;    // internal: barycentrics / sphere angles
};

// A scene ready for ray casting: triangles (boxes, planes, meshes, visible area lights) and spheres in a
// bounding volume hierarchy, with direct lighting (point lights + area lights, shadowed) baked into a cache.
class Scene {
 public:
  explicit Scene(const SceneDescription& description, const SceneOptions& options = {});
  ~Scene();
  Scene(Scene&&) noexcept;
  Scene& operator=(Scene&&) noexcept;

  const SceneDescription& description() const;
  const SceneOptions& options() const;
  int num_surfaces() const;                      // shapes + visible area lights
  const std::string& surface_name(int surface_id) const;
  Eigen::AlignedBox3d bounds() const;

  // Nearest hit along origin + t dir, t in (0, max_distance]; dir must be unit length.
  // `hint_primitive` (RayHit::primitive of a neighbouring ray, or -1) is tried first to bound the search: same
  // result up to exact ties, which go to the hint, and much faster for coherent rays.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_distance, RayHit* hit,
                 int hint_primitive = -1) const;
  // True if anything lies on the segment between the two points (exclusive of its ends within epsilon).
  // Lighting uses a shadow test that ignores emitters (visible area lights and shapes with emission > 0), so
  // that a lamp's bulb does not shadow its own point light; this one sees every surface.
  bool Occluded(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const;

  // The nearest surface point within max_distance_m of a point (hit->distance: how far), if there is one.
  bool NearestSurface(const Eigen::Vector3d& point_world, double max_distance_m, RayHit* hit) const;
  // Radiance (map scale, RGB) of a hit: emission + albedo x texture x cached irradiance / pi.
  Eigen::Vector3d Radiance(const RayHit& hit) const;
  // Ground truth at a 3D point: the radiance of the nearest surface point, if one lies within tolerance_m.
  std::optional<Eigen::Vector3d> RadianceAt(const Eigen::Vector3d& point_world, double tolerance_m = 0.01) const;
  // The same for many points (parallel); points with no surface within tolerance get NaN.
  std::vector<Eigen::Vector3d> RadianceAt(const std::vector<Eigen::Vector3d>& points_world,
                                          double tolerance_m = 0.01) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hdrslam
