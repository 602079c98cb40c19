// The compiled scene: every surface as triangles or spheres in one float BVH (sim/bvh.h), the direct lighting
// baked per surface on regular charts (sim/lighting_cache.h), so rendering costs one ray, one texture and one
// cache lookup per pixel. This file assembles the primitives, charts and surfaces from the description.
#include "hdrslam/sim/scene.h"

#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "hdrslam/io/ply.h"
#include "hdrslam/sim/bvh.h"
#include "hdrslam/sim/lighting_cache.h"
#include "hdrslam/sim/textures.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr double kPi = 3.14159265358979323846;

using Vec3d = Eigen::Vector3d;

struct Triangle {
  Vec3d v0, e1, e2, normal;  // normal = unit e1 x e2
  int surface = -1;
  int chart_front = -1, chart_back = -1;  // -1: not lit (emitters)
  std::array<Eigen::Vector2d, 3> grid;    // chart grid coordinates of the three vertices
};

struct Sphere {
  Vec3d centre;
  double radius = 0.0;
  int surface = -1;
  int chart = -1;
  Eigen::Matrix3d object_from_world;
};

struct Surface {
  std::string name;
  Material material;
  Eigen::Isometry3d object_from_world;
  bool emitter = false;     // casts no shadow
  bool area_light = false;  // emits on its front side only
  bool lit = false;         // albedo > 0: has a lighting cache
};

}  // namespace

struct Scene::Impl {
  SceneDescription description;
  SceneOptions options;
  std::vector<Surface> surfaces;
  std::vector<Triangle> triangles;  // BVH primitives 0 .. n - 1
  std::vector<Sphere> spheres;      // BVH primitives n ..
  Bvh bvh;
  LightingCache lighting;

  int num_prims() const { return static_cast<int>(triangles.size() + spheres.size()); }

  // ---------------------------------------------------------------------------------------- building
  int AddSurface(const std::string& name, const Material& material, const Eigen::Isometry3d& world_from_object,
                 bool area_light) {
    Surface s;
    s.name = name;
    s.material = material;
    s.object_from_world = world_from_object.inverse();
    s.area_light = area_light;
    s.emitter = area_light || material.emission.maxCoeff() > 0.0;
    s.lit = material.albedo.maxCoeff() > 0.0;
    surfaces.push_back(s);
    return static_cast<int>(surfaces.size()) - 1;
  }

  void AddTriangle(const Vec3d& a, const Vec3d& b, const Vec3d& c, int surface, int front, int back,
                   const std::array<Eigen::Vector2d, 3>& chart_coords) {
    Triangle t;
    t.v0 = a, t.e1 = b - a, t.e2 = c - a;
    const Vec3d normal = t.e1.cross(t.e2);
    if (normal.norm() < 1e-14) return;  // degenerate: invisible
    t.normal = normal.normalized();
    t.surface = surface;
    t.chart_front = front, t.chart_back = back;
    for (int k = 0; k < 3; ++k) {
      const LightingChart* chart = front >= 0 ? &lighting.chart(front) : nullptr;
      t.grid[k] = chart ? Eigen::Vector2d(chart_coords[k].x() * chart->nu, chart_coords[k].y() * chart->nv)
                        : Eigen::Vector2d::Zero();
    }
    triangles.push_back(t);
  }

  // A rectangle c0 + s au + t av (s, t in [0, 1]) facing au x av, as two triangles sharing one chart.
  void AddQuad(const Vec3d& c0, const Vec3d& au, const Vec3d& av, int surface, bool two_sided) {
    int front = -1, back = -1;
    if (surfaces[surface].lit && options.cache_lighting) {
      LightingChart chart;
      chart.kind = LightingChart::kQuad;
      chart.origin = c0, chart.axis_u = au, chart.axis_v = av, chart.normal = au.cross(av).normalized();
      front = lighting.AddChart(chart);
      if (two_sided) {
        chart.normal = -chart.normal;
        back = lighting.AddChart(chart);
      }
    }
    AddTriangle(c0, c0 + au, c0 + au + av, surface, front, back, {{{0, 0}, {1, 0}, {1, 1}}});
    AddTriangle(c0, c0 + au + av, c0 + av, surface, front, back, {{{0, 0}, {1, 1}, {0, 1}}});
  }

  void AddShape(const Shape& shape, int index) {
    const int surface = AddSurface(shape.name, shape.material, shape.world_from_object, false);
    const Eigen::Isometry3d& pose = shape.world_from_object;
    const Eigen::Matrix3d r = pose.linear();
    switch (shape.kind) {
      case ShapeKind::kBox: {
        const Vec3d centre = pose.translation();
        const Vec3d x = r.col(0) * shape.size.x(), y = r.col(1) * shape.size.y(), z = r.col(2) * shape.size.z();
        // Each face: centre offset, then au, av with au x av outward.
        const std::array<std::array<Vec3d, 3>, 6> faces = {{{x / 2, y, z}, {-x / 2, z, y}, {y / 2, z, x},
                                                            {-y / 2, x, z}, {z / 2, x, y}, {-z / 2, y, x}}};
        for (const auto& [offset, au, av] : faces) AddQuad(centre + offset - au / 2 - av / 2, au, av, surface, false);
        break;
      }
      case ShapeKind::kPlane: {
        const Vec3d au = r.col(0) * shape.size.x(), av = r.col(1) * shape.size.y();
        AddQuad(pose.translation() - au / 2 - av / 2, au, av, surface, true);
        break;
      }
      case ShapeKind::kSphere: {
        Sphere s;
        s.centre = pose.translation();
        s.radius = shape.radius;
        s.surface = surface;
        s.object_from_world = r.transpose();
        if (surfaces[surface].lit && options.cache_lighting) {
          LightingChart chart;
          chart.kind = LightingChart::kSphere;
          chart.origin = s.centre;
          chart.axis_u = Vec3d(shape.radius, 0, 0);
          chart.world_from_object = r;
          s.chart = lighting.AddChart(chart);
        }
        spheres.push_back(s);
        break;
      }
      case ShapeKind::kMesh: {
        PlyMesh mesh;
        try {
          mesh = ReadPlyMesh(shape.mesh);
        } catch (const Error& e) {
          throw Error(fmt::format("scene '{}': shapes[{}] ({}): mesh cannot be loaded: {}", description.name, index,
                                  shape.name, e.what()));
        }
        std::vector<Vec3d> world(mesh.vertices.size());
        for (std::size_t i = 0; i < world.size(); ++i) world[i] = pose * (shape.mesh_scale * mesh.vertices[i]);
        const bool lit = surfaces[surface].lit && options.cache_lighting;
        for (const auto& tri : mesh.triangles) {
          const Vec3d a = world[tri[0]], b = world[tri[1]], c = world[tri[2]];
          const Vec3d normal = (b - a).cross(c - a);
          if (normal.norm() < 1e-14) continue;
          int front = -1, back = -1;
          if (lit) {
            LightingChart chart;
            chart.kind = LightingChart::kTriangle;
            chart.origin = a, chart.axis_u = b - a, chart.axis_v = c - a, chart.normal = normal.normalized();
            front = lighting.AddChart(chart);
            chart.normal = -chart.normal;
            back = lighting.AddChart(chart);
          }
          AddTriangle(a, b, c, surface, front, back, {{{0, 0}, {1, 0}, {0, 1}}});
        }
        break;
      }
    }
  }

  void AddAreaLight(const AreaLight& light, int index) {
    const Eigen::Matrix3d r = light.world_from_light.linear();
    const Vec3d au = r.col(0) * light.size.x(), av = r.col(1) * light.size.y();
    const Vec3d c0 = light.world_from_light.translation() - au / 2 - av / 2;
    lighting.AddAreaLight(light, index, c0, au, av);
    if (light.visible) {
      Material material;
      material.albedo.setZero();
      material.emission = light.radiance;
      const int surface = AddSurface(light.name, material, light.world_from_light, true);
      AddQuad(c0, au, av, surface, false);
    }
  }

  // The BVH over all primitives; shadow rays skip emitters.
  void BuildBvh() {
    std::vector<BvhTriangle> bvh_triangles;
    bvh_triangles.reserve(triangles.size());
    for (const Triangle& t : triangles) bvh_triangles.push_back({t.v0, t.e1, t.e2});
    std::vector<BvhSphere> bvh_spheres;
    bvh_spheres.reserve(spheres.size());
    for (const Sphere& s : spheres) bvh_spheres.push_back({s.centre, s.radius});
    const int num_triangles = static_cast<int>(triangles.size());
    std::vector<std::uint8_t> casts_shadow(num_prims());
    for (int p = 0; p < num_prims(); ++p) {
      const int surface = p < num_triangles ? triangles[p].surface : spheres[p - num_triangles].surface;
      casts_shadow[p] = !surfaces[surface].emitter;
    }
    bvh.Build(std::move(bvh_triangles), std::move(bvh_spheres), std::move(casts_shadow));
  }

  // ---------------------------------------------------------------------------------------- queries
  // Fills a hit for primitive `prim` at (u, v) (triangle barycentrics / sphere angles) seen from `viewer`.
  void FillHit(int prim, const Vec3d& point, double u, double v, const Vec3d& towards_viewer, RayHit* hit) const {
    const int num_triangles = static_cast<int>(triangles.size());
    hit->primitive = prim;
    hit->point = point;
    hit->u = u, hit->v = v;
    if (prim < num_triangles) {
      const Triangle& t = triangles[prim];
      hit->surface_id = t.surface;
      hit->normal = t.normal.dot(towards_viewer) >= 0.0 ? t.normal : Vec3d(-t.normal);
    } else {
      const Sphere& s = spheres[prim - num_triangles];
      hit->surface_id = s.surface;
      hit->normal = (point - s.centre).normalized();
    }
  }

  static void SphereAngles(const Sphere& s, const Vec3d& point, double* phi, double* theta) {
    const Vec3d local = s.object_from_world * (point - s.centre) / s.radius;
    *phi = std::atan2(local.y(), local.x());
    if (*phi < 0.0) *phi += 2.0 * kPi;
    *theta = std::acos(std::clamp(local.z(), -1.0, 1.0));
  }

  // ---------------------------------------------------------------------------------------- lighting
  Vec3d Radiance(const RayHit& hit) const {
    if (hit.surface_id < 0 || hit.primitive < 0 || hit.primitive >= num_prims()) return Vec3d::Zero();
    const Surface& surface = surfaces[hit.surface_id];
    const int num_triangles = static_cast<int>(triangles.size());
    Vec3d emission = surface.material.emission;
    Vec3d e = Vec3d::Zero();
    if (hit.primitive < num_triangles) {
      const Triangle& t = triangles[hit.primitive];
      const bool front = hit.normal.dot(t.normal) >= 0.0;
      if (surface.area_light && !front) emission.setZero();
      if (!surface.lit) return emission;
      if (!options.cache_lighting) {
        e = lighting.DirectIrradiance(bvh, hit.point, hit.normal);
      } else {
        const int chart = !front && t.chart_back >= 0 ? t.chart_back : t.chart_front;
        const Eigen::Vector2d g = t.grid[0] + hit.u * (t.grid[1] - t.grid[0]) + hit.v * (t.grid[2] - t.grid[0]);
        e = lighting.Lookup(chart, g.x(), g.y());
      }
    } else {
      if (!surface.lit) return emission;
      const Sphere& s = spheres[hit.primitive - num_triangles];
      e = options.cache_lighting ? lighting.LookupSphere(s.chart, hit.u, hit.v)
                                 : lighting.DirectIrradiance(bvh, hit.point, hit.normal);
    }
    const double texture = TextureFactor(surface.material.texture, surface.object_from_world * hit.point);
    return emission + surface.material.albedo.cwiseProduct(e) * (texture / kPi);
  }

  // Nearest surface point within max_distance: fills `hit` (normal towards `point`).
  bool NearestSurface(const Vec3d& point, double max_distance, RayHit* hit) const {
    const int num_triangles = static_cast<int>(triangles.size());
    double best2 = 0.0;
    Vec3d best_point;
    Eigen::Vector2d best_uv;
    const int best_prim = bvh.Nearest(point, max_distance, &best_point, &best_uv, &best2);
    if (best_prim < 0) return false;
    if (best_prim >= num_triangles) {
      const Sphere& s = spheres[best_prim - num_triangles];
      SphereAngles(s, best_point, &best_uv.x(), &best_uv.y());
    }
    // A point on the surface itself (within 10 um: back-projected float depths) is on the front side; the
    // side matters for one-sided emitters and for the two lit sides of planes.
    Vec3d towards = point - best_point;
    if (best_prim < num_triangles) {
      const Vec3d& n = triangles[best_prim].normal;
      if (std::abs(towards.dot(n)) < 1e-5) towards = n;
    }
    FillHit(best_prim, best_point, best_uv.x(), best_uv.y(), towards, hit);
    hit->distance = std::sqrt(best2);
    return true;
  }
};

bool SceneOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(SceneOptions, cache_texel_m, 1e-4, 10);
  HDRSLAM_CHECK_OPTION_GE(SceneOptions, num_threads, 0);
  return true;
}

Scene::Scene(const SceneDescription& description, const SceneOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  description.Check();
  impl_->description = description;
  impl_->options = options;
  impl_->lighting = LightingCache(options.cache_texel_m, description.ambient, description.point_lights);
  for (std::size_t i = 0; i < description.shapes.size(); ++i) impl_->AddShape(description.shapes[i], static_cast<int>(i));
  for (std::size_t i = 0; i < description.area_lights.size(); ++i)
    impl_->AddAreaLight(description.area_lights[i], static_cast<int>(i));
  impl_->BuildBvh();
  if (options.cache_lighting) impl_->lighting.Bake(impl_->bvh, options.num_threads);
}

Scene::~Scene() = default;
Scene::Scene(Scene&&) noexcept = default;
Scene& Scene::operator=(Scene&&) noexcept = default;

const SceneDescription& Scene::description() const { return impl_->description; }
int Scene::num_surfaces() const { return static_cast<int>(impl_->surfaces.size()); }
const SceneOptions& Scene::options() const { return impl_->options; }
const std::string& Scene::surface_name(int surface_id) const {
  HDRSLAM_CHECK(surface_id >= 0 && surface_id < num_surfaces(), "scene: surface id {} out of range [0, {})", surface_id,
                num_surfaces());
  return impl_->surfaces[surface_id].name;
}
Eigen::AlignedBox3d Scene::bounds() const { return impl_->bvh.bounds(); }

bool Scene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_distance,
                      RayHit* hit, int hint_primitive) const {
  float t_float;
  const float tmax = static_cast<float>(std::min(max_distance, 1e30));
  const int prim = impl_->bvh.Closest(origin.cast<float>(), dir.cast<float>(), tmax, &t_float, hint_primitive);
  if (prim < 0) {
    *hit = RayHit{};
    return false;
  }
  // Refine in double on the primitive found in float.
  const int num_triangles = static_cast<int>(impl_->triangles.size());
  double t = t_float, u = 0.0, v = 0.0;
  if (prim < num_triangles) {
    const Triangle& tri = impl_->triangles[prim];
    const Vec3d p = dir.cross(tri.e2);
    const double det = tri.e1.dot(p);
    if (std::abs(det) > 1e-30) {
      const Vec3d s = origin - tri.v0;
      const Vec3d q = s.cross(tri.e1);
      t = tri.e2.dot(q) / det;
      u = std::clamp(s.dot(p) / det, 0.0, 1.0);
      v = std::clamp(dir.dot(q) / det, 0.0, 1.0 - u);
    }
  } else {
    const Sphere& s = impl_->spheres[prim - num_triangles];
    const double refined = HitSphere(s.centre, s.radius, origin, dir, 1e-7, max_distance * (1 + 1e-6) + 1e-6);
    if (std::isfinite(refined)) t = refined;
  }
  const Vec3d point = origin + t * dir;
  impl_->FillHit(prim, point, u, v, -dir, hit);
  if (prim >= num_triangles) Impl::SphereAngles(impl_->spheres[prim - num_triangles], point, &hit->u, &hit->v);
  if (prim >= num_triangles && hit->normal.dot(dir) > 0.0) hit->normal = -hit->normal;  // inside a sphere
  hit->distance = t;
  return true;
}

bool Scene::Occluded(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  return impl_->bvh.SegmentBlocked(from, to, false);
}

Eigen::Vector3d Scene::Radiance(const RayHit& hit) const { return impl_->Radiance(hit); }

bool Scene::NearestSurface(const Eigen::Vector3d& point_world, double max_distance_m, RayHit* hit) const {
  return impl_->NearestSurface(point_world, max_distance_m, hit);
}

std::optional<Eigen::Vector3d> Scene::RadianceAt(const Eigen::Vector3d& point_world, double tolerance_m) const {
  RayHit hit;
  if (!impl_->NearestSurface(point_world, tolerance_m, &hit)) return std::nullopt;
  return impl_->Radiance(hit);
}

std::vector<Eigen::Vector3d> Scene::RadianceAt(const std::vector<Eigen::Vector3d>& points_world,
                                               double tolerance_m) const {
  std::vector<Eigen::Vector3d> out(points_world.size(), Vec3d::Constant(std::numeric_limits<double>::quiet_NaN()));
  constexpr std::size_t kBlock = 1024;
  ParallelFor(
      0, (points_world.size() + kBlock - 1) / kBlock,
      [&](std::size_t block) {
        RayHit hit;
        for (std::size_t i = block * kBlock; i < std::min(points_world.size(), (block + 1) * kBlock); ++i)
          if (impl_->NearestSurface(points_world[i], tolerance_m, &hit)) out[i] = impl_->Radiance(hit);
      },
      impl_->options.num_threads);
  return out;
}

}  // namespace hdrslam
