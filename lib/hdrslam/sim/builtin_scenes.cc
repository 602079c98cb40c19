// Built-in scenes (z-up world, metres): an office with a >= 1e4:1 radiance span, a dark cavity beside a white
// panel, and a flat matte wall for flat-field captures. Radiance is in map scale per ms (scene.h): white
// paper on the office desk is about 0.1 (x = 1 at 10 ms), the window 20, the keyboard about 0.003.
#include <spdlog/fmt/fmt.h>

#include <cmath>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

Texture MakeTexture(TextureKind kind, double scale_m, double contrast, std::uint64_t seed) {
  Texture t;
  t.kind = kind;
  t.scale_m = scale_m;
  t.contrast = contrast;
  t.seed = seed;
  return t;
}

Material Matte(const Eigen::Vector3d& albedo, const Texture& texture = {}) {
  Material m;
  m.albedo = albedo;
  m.texture = texture;
  return m;
}

Eigen::Vector3d Grey(double value) { return Eigen::Vector3d::Constant(value); }

// Scene building with less noise: boxes by centre and size, optionally turned about z.
class Builder {
 public:
  explicit Builder(std::string name) { scene_.name = std::move(name); }

  Shape& Box(const std::string& name, const Eigen::Vector3d& centre, const Eigen::Vector3d& size,
             const Material& material, double yaw_deg = 0.0) {
    Shape shape;
    shape.name = name;
    shape.kind = ShapeKind::kBox;
    shape.world_from_object = PoseFromEulerDeg(centre, {0.0, 0.0, yaw_deg});
    shape.size = size;
    shape.material = material;
    scene_.shapes.push_back(shape);
    return scene_.shapes.back();
  }
  Shape& Sphere(const std::string& name, const Eigen::Vector3d& centre, double radius, const Material& material) {
    Shape shape;
    shape.name = name;
    shape.kind = ShapeKind::kSphere;
    shape.world_from_object.translation() = centre;
    shape.radius = radius;
    shape.material = material;
    scene_.shapes.push_back(shape);
    return scene_.shapes.back();
  }
  Shape& Plane(const std::string& name, const Eigen::Vector3d& centre, const Eigen::Vector3d& rotation_deg,
               double width, double height, const Material& material) {
    Shape shape;
    shape.name = name;
    shape.kind = ShapeKind::kPlane;
    shape.world_from_object = PoseFromEulerDeg(centre, rotation_deg);
    shape.size = {width, height, 0.0};
    shape.material = material;
    scene_.shapes.push_back(shape);
    return scene_.shapes.back();
  }
  void Point(const Eigen::Vector3d& position, const Eigen::Vector3d& intensity) {
    scene_.point_lights.push_back({position, intensity});
  }
  void Area(const std::string& name, const Eigen::Vector3d& centre, const Eigen::Vector3d& rotation_deg,
            const Eigen::Vector2d& size, const Eigen::Vector3d& radiance, int samples, bool visible) {
    AreaLight light;
    light.name = name;
    light.world_from_light = PoseFromEulerDeg(centre, rotation_deg);
    light.size = size;
    light.radiance = radiance;
    light.samples = samples;
    light.visible = visible;
    scene_.area_lights.push_back(light);
  }
  SceneDescription& scene() { return scene_; }

 private:
  SceneDescription scene_;
};

// A room interior x in [-w/2, w/2], y in [-d/2, d/2], z in [0, h], from thick boxes (only the inner faces
// are seen and lit).
void Room(Builder& b, double w, double d, double h, const Material& wall, const Material& floor,
          const Material& ceiling) {
  const double t = 0.1;
  b.Box("floor", {0, 0, -t / 2}, {w + 2 * t, d + 2 * t, t}, floor);
  b.Box("ceiling", {0, 0, h + t / 2}, {w + 2 * t, d + 2 * t, t}, ceiling);
  Material north = wall, south = wall, east = wall, west = wall;
  north.texture.seed = 11, south.texture.seed = 12, east.texture.seed = 13, west.texture.seed = 14;
  b.Box("wall_north", {0, d / 2 + t / 2, h / 2}, {w, t, h}, north);
  b.Box("wall_south", {0, -d / 2 - t / 2, h / 2}, {w, t, h}, south);
  b.Box("wall_east", {w / 2 + t / 2, 0, h / 2}, {t, d, h}, east);
  b.Box("wall_west", {-w / 2 - t / 2, 0, h / 2}, {t, d, h}, west);
}

SceneDescription Office() {
  Builder b("office");
  const Material wall = Matte({0.72, 0.70, 0.66}, MakeTexture(TextureKind::kNoise, 0.25, 0.12, 11));
  const Material floor = Matte({0.30, 0.24, 0.18}, MakeTexture(TextureKind::kNoise, 0.15, 0.35, 21));
  const Material ceiling = Matte(Grey(0.8), MakeTexture(TextureKind::kNoise, 0.4, 0.05, 31));
  Room(b, 4.0, 5.0, 2.7, wall, floor, ceiling);

  // Desk against the north wall, top at z = 0.75.
  const Material wood = Matte({0.45, 0.32, 0.2}, MakeTexture(TextureKind::kStripes, 0.012, 0.15, 41));
  const Material metal = Matte(Grey(0.25));
  b.Box("desk_top", {-0.6, 2.1, 0.73}, {1.4, 0.7, 0.04}, wood);
  for (int i = 0; i < 4; ++i) {
    const double x = i % 2 ? 0.05 : -1.25, y = i / 2 ? 2.4 : 1.8;
    b.Box(fmt::format("desk_leg_{}", i), {x, y, 0.355}, {0.05, 0.05, 0.71}, metal);
  }
  // Paper, keyboard, phone on the desk.
  const Material paper = Matte({0.86, 0.86, 0.84}, MakeTexture(TextureKind::kMarks, 0.004, 0.85, 51));
  b.Box("paper_0", {-0.25, 2.05, 0.7505}, {0.21, 0.297, 0.001}, paper, 8.0);
  Material paper2 = paper;
  paper2.texture.seed = 52;
  b.Box("paper_1", {-0.05, 2.15, 0.7515}, {0.21, 0.297, 0.001}, paper2, -14.0);
  b.Box("keyboard", {-0.7, 1.95, 0.7625}, {0.44, 0.14, 0.025}, Matte(Grey(0.05), MakeTexture(TextureKind::kMarks, 0.01, 0.4, 61)), 3.0);
  b.Box("phone", {-0.35, 1.88, 0.754}, {0.07, 0.145, 0.008}, Matte(Grey(0.03)), -20.0);
  b.Box("mug", {-1.05, 1.95, 0.8}, {0.08, 0.08, 0.1}, Matte({0.7, 0.15, 0.1}));
  // A computer under the desk: dark and in the desk's shadow, the darkest thing in view.
  b.Box("computer", {-0.05, 2.15, 0.23}, {0.2, 0.45, 0.46}, Matte(Grey(0.03)));
  // Desk lamp at the left end: base, pole, shade, and a bright bulb around the point light.
  b.Box("lamp_base", {-1.15, 2.3, 0.76}, {0.14, 0.14, 0.02}, metal);
  b.Box("lamp_pole", {-1.15, 2.3, 0.97}, {0.02, 0.02, 0.4}, metal);
  b.Box("lamp_shade", {-1.05, 2.22, 1.2}, {0.18, 0.18, 0.012}, Matte({0.1, 0.25, 0.15}));
  Material bulb;
  bulb.albedo = Grey(0.9);
  bulb.emission = {180.0, 160.0, 120.0};
  b.Sphere("lamp_bulb", {-1.05, 2.22, 1.16}, 0.025, bulb);
  b.Point({-1.05, 2.22, 1.16}, {0.045, 0.04, 0.03});
  // Chair in front of the desk.
  const Material fabric = Matte({0.12, 0.14, 0.25}, MakeTexture(TextureKind::kNoise, 0.01, 0.3, 71));
  b.Box("chair_seat", {-0.6, 1.3, 0.46}, {0.46, 0.44, 0.06}, fabric, 10.0);
  b.Box("chair_base", {-0.6, 1.3, 0.22}, {0.06, 0.06, 0.44}, metal);
  // Shelf on the west wall with books and a box.
  const Material board = Matte({0.6, 0.55, 0.45});
  b.Box("shelf_side_0", {-1.85, 0.2, 0.9}, {0.3, 0.02, 1.8}, board);
  b.Box("shelf_side_1", {-1.85, 1.4, 0.9}, {0.3, 0.02, 1.8}, board);
  const Eigen::Vector3d book_colours[] = {{0.6, 0.1, 0.1}, {0.1, 0.2, 0.5}, {0.85, 0.8, 0.6},
                                          {0.1, 0.35, 0.15}, {0.05, 0.05, 0.05}, {0.7, 0.5, 0.1}};
  for (int level = 0; level < 3; ++level) {
    const double z = 0.3 + 0.55 * level;
    b.Box(fmt::format("shelf_board_{}", level), {-1.85, 0.8, z}, {0.3, 1.18, 0.02}, board);
    double y = 0.25;
    for (int k = 0; k < 6 + level; ++k) {
      const double thickness = 0.03 + 0.012 * ((k * 7 + level * 3) % 4);
      const double height = 0.2 + 0.03 * ((k * 5 + level) % 3);
      if (y + thickness > 1.0) break;
      b.Box(fmt::format("book_{}_{}", level, k), {-1.88, y + thickness / 2, z + 0.01 + height / 2},
            {0.2, thickness, height}, Matte(book_colours[(k + 2 * level) % 6]));
      y += thickness + 0.004;
    }
    b.Box(fmt::format("shelf_box_{}", level), {-1.87, 1.2, z + 0.01 + 0.09}, {0.24, 0.3, 0.18},
          Matte({0.75, 0.68, 0.5}, MakeTexture(TextureKind::kChecker, 0.05, 0.2, 81 + level)));
  }
  // Window in the north wall (just in front of it), right of the desk: daylight, soft shadows.
  b.Area("window", {1.1, 2.499, 1.65}, {90.0, 0.0, 0.0}, {0.6, 0.5}, {19.0, 20.0, 22.0}, 16, true);

  SceneDescription& scene = b.scene();
  scene.ambient = {0.05, 0.05, 0.05};
  scene.path.start = {0.25, -0.6, 1.45};
  scene.path.look_at = {-0.15, 2.0, 0.95};
  scene.path.up = {0, 0, 1};
  scene.path.radius_m = 0.4;
  return scene;
}

SceneDescription Cavity() {
  Builder b("cavity");
  b.Plane("floor", {0, -0.5, 0}, {0, 0, 0}, 3.0, 3.0, Matte(Grey(0.4), MakeTexture(TextureKind::kNoise, 0.1, 0.3, 5)));
  b.Plane("back_wall", {0, 0.7, 1.2}, {90, 0, 0}, 3.0, 2.4, Matte(Grey(0.6), MakeTexture(TextureKind::kNoise, 0.2, 0.1, 6)));
  // The front panel (y = 0 faces -y): four boxes around a square opening of 0.36 m centred at z = 0.45.
  const Material white = Matte(Grey(0.88), MakeTexture(TextureKind::kNoise, 0.05, 0.04, 7));
  const double half = 0.18, zc = 0.45, t = 0.02;
  b.Box("panel_top", {0, t / 2, (zc + half + 0.85) / 2}, {0.6, t, 0.85 - zc - half}, white);
  b.Box("panel_bottom", {0, t / 2, (zc - half) / 2}, {0.6, t, zc - half}, white);
  b.Box("panel_left", {-(0.3 + half) / 2, t / 2, zc}, {0.3 - half, t, 2 * half}, white);
  b.Box("panel_right", {(0.3 + half) / 2, t / 2, zc}, {0.3 - half, t, 2 * half}, white);
  b.Box("cabinet", {0, 0.32, 0.425}, {0.6, 0.58, 0.85}, white);
  b.Box("control_strip", {0, -0.005, 0.8}, {0.5, 0.01, 0.05}, Matte(Grey(0.3), MakeTexture(TextureKind::kMarks, 0.008, 0.6, 9)));
  // The drum: an octagonal dark tube behind the opening, closed at the back.
  const Material drum = Matte(Grey(0.04), MakeTexture(TextureKind::kNoise, 0.02, 0.4, 8));
  const double apothem = half * 0.98, depth = 0.45;
  const double side = 2.0 * apothem * std::tan(3.14159265358979323846 / 8.0) * 1.02;
  for (int k = 0; k < 8; ++k) {
    const double angle = k * 45.0;
    const double a = angle * 3.14159265358979323846 / 180.0;
    Shape& wall = b.Box(fmt::format("drum_{}", k), {std::sin(a) * (apothem + 0.005), t + depth / 2, zc + std::cos(a) * (apothem + 0.005)},
                        {side, depth, 0.01}, drum);
    wall.world_from_object = PoseFromEulerDeg(wall.world_from_object.translation(), {0.0, angle, 0.0});
  }
  b.Box("drum_back", {0, t + depth + 0.005, zc}, {0.4, 0.01, 0.4}, drum);
  b.Area("ceiling_panel", {0, -0.6, 2.2}, {180, 0, 0}, {0.8, 0.8}, {8.0, 8.0, 8.0}, 16, true);
  b.Point({0.4, -0.9, 1.4}, {0.15, 0.15, 0.15});
  SceneDescription& scene = b.scene();
  scene.ambient = {0.02, 0.02, 0.02};
  scene.path.start = {0.1, -0.8, 0.75};
  scene.path.look_at = {0, 0.1, 0.45};
  scene.path.radius_m = 0.2;
  return scene;
}

SceneDescription FlatWall() {
  Builder b("flat-wall");
  b.Plane("wall", {0, 0, 1.2}, {90, 0, 0}, 4.0, 3.0, Matte(Grey(0.8)));
  // A wide, invisible panel behind the camera: smooth irradiance falling off slowly towards the edges.
  b.Area("panel", {0, -1.6, 1.4}, {-90, 0, 0}, {2.5, 2.5}, {0.8, 0.8, 0.8}, 16, false);
  SceneDescription& scene = b.scene();
  scene.ambient = {0.01, 0.01, 0.01};
  scene.path.start = {0, -0.5, 1.2};
  scene.path.look_at = {0, 0, 1.2};
  scene.path.radius_m = 0.05;
  return scene;
}

}  // namespace

std::vector<std::string> BuiltinSceneNames() { return {"office", "cavity", "flat-wall"}; }

SceneDescription BuiltinScene(const std::string& name) {
  if (name == "office") return Office();
  if (name == "cavity") return Cavity();
  if (name == "flat-wall") return FlatWall();
  throw Error(fmt::format("unknown built-in scene '{}' (expected one of: office, cavity, flat-wall)", name));
}

}  // namespace hdrslam
