// The compiled scene: every surface as triangles or spheres in one float BVH (flattened, no allocation per
// ray), the direct lighting baked per surface on regular charts (quads, triangles, lat-long spheres) and
// looked up bilinearly, so rendering costs one ray, one texture and one cache lookup per pixel.
#include "hdrslam/sim/scene.h"

#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>

#include "hdrslam/io/ply.h"
#include "hdrslam/sim/textures.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kFloatInf = std::numeric_limits<float>::infinity();
constexpr double kShadowOffset_m = 1e-4;  // shadow rays start this far off the surface, along its normal
constexpr float kHitTmin = 1e-6f;
constexpr float kEdgeSlack = 1e-6f;  // closes cracks between triangles that share an edge

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;

struct BvhNode {
  float lo[3];
  std::int32_t offset;  // leaf: first entry of prim_order; inner: the right child (the left one follows)
  float hi[3];
  std::uint16_t count;  // > 0: leaf
  std::uint16_t axis;   // inner: split axis (children ordered by the ray's sign along it)
};

struct TriangleF {
  Vec3f v0, e1, e2;
};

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

// A regular grid of lighting samples on one surface patch: cell-centred samples, bilinear lookups clamped
// at the border (the grid never extrapolates), longitude wrapping on spheres.
struct Chart {
  enum Kind { kQuad, kTriangle, kSphere } kind = kQuad;
  int nu = 1, nv = 1;
  std::size_t offset = 0;
  Vec3d origin = Vec3d::Zero(), axis_u = Vec3d::Zero(), axis_v = Vec3d::Zero(), normal = Vec3d::Zero();  // sphere: origin = centre, axis_u.x() = radius
  Eigen::Matrix3d world_from_object = Eigen::Matrix3d::Identity();  // sphere

  void Sample(int i, int j, Vec3d* p, Vec3d* n) const {
    double a = (i + 0.5) / nu, b = (j + 0.5) / nv;
    if (kind == kSphere) {
      const double phi = 2.0 * kPi * a, theta = kPi * b;
      const Vec3d dir = world_from_object * Vec3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                                                  std::cos(theta));
      *n = dir;
      *p = origin + axis_u.x() * dir;
      return;
    }
    if (kind == kTriangle && a + b > 1.0) {  // keep samples on the triangle: baking outside it could be in a wall
      const double s = a + b;
      a /= s, b /= s;
    }
    *p = origin + a * axis_u + b * axis_v;
    *n = normal;
  }
};

struct AreaLightData {
  std::array<Vec3d, 4> corners;
  Vec3d centre, normal, radiance;
  std::vector<Vec3d> samples;  // stratified, one fixed jitter per stratum (the same pattern everywhere)
};

std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double Unit(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

// Slab test; `oi` = origin x inverse direction, so each slab is one fused multiply-add.
inline bool HitBox(const BvhNode& n, const float* oi, const float* inv, float tmax, float* tnear) {
  const float ax = n.lo[0] * inv[0] - oi[0], bx = n.hi[0] * inv[0] - oi[0];
  const float ay = n.lo[1] * inv[1] - oi[1], by = n.hi[1] * inv[1] - oi[1];
  const float az = n.lo[2] * inv[2] - oi[2], bz = n.hi[2] * inv[2] - oi[2];
  const float t0 = std::max(std::max(std::min(ax, bx), std::min(ay, by)), std::max(std::min(az, bz), 0.0f));
  const float t1 = std::min(std::min(std::max(ax, bx), std::max(ay, by)), std::min(std::max(az, bz), tmax));
  *tnear = t0;
  return t0 <= t1;
}

// Moeller-Trumbore in float; returns t or +inf.
inline float HitTriangle(const TriangleF& tri, const Vec3f& o, const Vec3f& d, float tmin, float tmax) {
  const Vec3f p = d.cross(tri.e2);
  const float det = tri.e1.dot(p);
  if (std::abs(det) < 1e-20f) return kFloatInf;
  const float inv = 1.0f / det;
  const Vec3f s = o - tri.v0;
  const float u = s.dot(p) * inv;
  if (u < -kEdgeSlack || u > 1.0f + kEdgeSlack) return kFloatInf;
  const Vec3f q = s.cross(tri.e1);
  const float v = d.dot(q) * inv;
  if (v < -kEdgeSlack || u + v > 1.0f + kEdgeSlack) return kFloatInf;
  const float t = tri.e2.dot(q) * inv;
  return t > tmin && t < tmax ? t : kFloatInf;
}

inline double HitSphere(const Vec3d& centre, double radius, const Vec3d& o, const Vec3d& d, double tmin,
                        double tmax) {
  const Vec3d oc = o - centre;
  const double b = oc.dot(d);
  const double c = oc.squaredNorm() - radius * radius;
  const double disc = b * b - c;
  if (disc < 0.0) return std::numeric_limits<double>::infinity();
  const double s = std::sqrt(disc);
  double t = -b - s;
  if (t <= tmin) t = -b + s;
  return t > tmin && t < tmax ? t : std::numeric_limits<double>::infinity();
}

// Closest point on a triangle (Ericson, Real-Time Collision Detection 5.1.5), as barycentrics (u, v) of e1, e2.
Eigen::Vector2d ClosestOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& e1, const Vec3d& e2) {
  const Vec3d ap = p - a;
  const double d1 = e1.dot(ap), d2 = e2.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {0, 0};
  const Vec3d bp = ap - e1;
  const double d3 = e1.dot(bp), d4 = e2.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return {d1 / (d1 - d3), 0};
  const Vec3d cp = ap - e2;
  const double d5 = e1.dot(cp), d6 = e2.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return {0, d2 / (d2 - d6)};
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {1 - w, w};
  }
  const double denom = 1.0 / (va + vb + vc);
  return {vb * denom, vc * denom};
}

// Irradiance per unit radiance from a polygon (Lambert's formula), the polygon already clipped to the
// hemisphere above the receiver.
double PolygonIrradiance(const Vec3d& p, const Vec3d& n, const Vec3d* vertices, int count) {
  double sum = 0.0;
  for (int i = 0; i < count; ++i) {
    const Vec3d a = (vertices[i] - p).normalized(), b = (vertices[(i + 1) % count] - p).normalized();
    const Vec3d cross = a.cross(b);
    const double norm = cross.norm();
    if (norm < 1e-15) continue;
    const double angle = std::atan2(norm, a.dot(b));
    sum += angle * n.dot(cross / norm);
  }
  return 0.5 * std::abs(sum);
}

}  // namespace

struct Scene::Impl {
  SceneDescription description;
  SceneOptions options;
  std::vector<Surface> surfaces;
  std::vector<TriangleF> triangles_f;
  std::vector<Triangle> triangles;
  std::vector<Sphere> spheres;
  std::vector<std::uint8_t> casts_shadow;  // per primitive (triangles, then spheres)
  std::vector<BvhNode> nodes;
  std::vector<std::int32_t> prim_order;  // leaf ranges index this
  std::vector<Chart> charts;
  std::vector<Eigen::Vector3f> irradiance;  // the baked cache, all charts
  std::vector<AreaLightData> area_lights;
  Eigen::AlignedBox3d bounds;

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

  int AddChart(Chart chart) {
    const double texel = options.cache_texel_m;
    if (chart.kind == Chart::kSphere) {
      chart.nu = std::max(4, static_cast<int>(std::ceil(2.0 * kPi * chart.axis_u.x() / texel)));
      chart.nv = std::max(2, static_cast<int>(std::ceil(kPi * chart.axis_u.x() / texel)));
    } else {
      chart.nu = std::max(1, static_cast<int>(std::ceil(chart.axis_u.norm() / texel)));
      chart.nv = std::max(1, static_cast<int>(std::ceil(chart.axis_v.norm() / texel)));
    }
    chart.offset = charts.empty() ? 0 : charts.back().offset + charts.back().nu * charts.back().nv;
    charts.push_back(chart);
    return static_cast<int>(charts.size()) - 1;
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
      const Chart* chart = front >= 0 ? &charts[front] : nullptr;
      t.grid[k] = chart ? Eigen::Vector2d(chart_coords[k].x() * chart->nu, chart_coords[k].y() * chart->nv)
                        : Eigen::Vector2d::Zero();
    }
    triangles.push_back(t);
    triangles_f.push_back({t.v0.cast<float>(), t.e1.cast<float>(), t.e2.cast<float>()});
  }

  // A rectangle c0 + s au + t av (s, t in [0, 1]) facing au x av, as two triangles sharing one chart.
  void AddQuad(const Vec3d& c0, const Vec3d& au, const Vec3d& av, int surface, bool two_sided) {
    int front = -1, back = -1;
    if (surfaces[surface].lit && options.cache_lighting) {
      Chart chart;
      chart.kind = Chart::kQuad;
      chart.origin = c0, chart.axis_u = au, chart.axis_v = av, chart.normal = au.cross(av).normalized();
      front = AddChart(chart);
      if (two_sided) {
        chart.normal = -chart.normal;
        back = AddChart(chart);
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
          Chart chart;
          chart.kind = Chart::kSphere;
          chart.origin = s.centre;
          chart.axis_u = Vec3d(shape.radius, 0, 0);
          chart.world_from_object = r;
          s.chart = AddChart(chart);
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
            Chart chart;
            chart.kind = Chart::kTriangle;
            chart.origin = a, chart.axis_u = b - a, chart.axis_v = c - a, chart.normal = normal.normalized();
            front = AddChart(chart);
            chart.normal = -chart.normal;
            back = AddChart(chart);
          }
          AddTriangle(a, b, c, surface, front, back, {{{0, 0}, {1, 0}, {0, 1}}});
        }
        break;
      }
    }
  }

  void AddAreaLight(const AreaLight& light, int index) {
    AreaLightData data;
    const Eigen::Matrix3d r = light.world_from_light.linear();
    const Vec3d au = r.col(0) * light.size.x(), av = r.col(1) * light.size.y();
    data.centre = light.world_from_light.translation();
    data.normal = r.col(2);
    data.radiance = light.radiance;
    const Vec3d c0 = data.centre - au / 2 - av / 2;
    data.corners = {c0, c0 + au, c0 + au + av, c0 + av};
    // Strata: gu x gv cells with gu / gv close to the aspect ratio, gu * gv >= samples.
    const double aspect = light.size.x() / light.size.y();
    const int gu = std::max(1, static_cast<int>(std::round(std::sqrt(light.samples * aspect))));
    const int gv = std::max(1, (light.samples + gu - 1) / gu);
    for (int j = 0; j < gv; ++j)
      for (int i = 0; i < gu; ++i) {
        const std::uint64_t h = Mix(Mix(static_cast<std::uint64_t>(index) + 1) ^ static_cast<std::uint64_t>(j * gu + i));
        data.samples.push_back(c0 + au * ((i + Unit(h)) / gu) + av * ((j + Unit(Mix(h))) / gv));
      }
    area_lights.push_back(data);
    if (light.visible) {
      Material material;
      material.albedo.setZero();
      material.emission = light.radiance;
      const int surface = AddSurface(light.name, material, light.world_from_light, true);
      AddQuad(c0, au, av, surface, false);
    }
  }

  // ---------------------------------------------------------------------------------------- BVH
  struct BuildPrim {
    Eigen::AlignedBox3f box;
    Vec3f centroid;
  };

  Eigen::AlignedBox3f PrimBox(int prim) const {
    Eigen::AlignedBox3f box;
    if (prim < static_cast<int>(triangles.size())) {
      const Triangle& t = triangles[prim];
      for (const Vec3d& v : {t.v0, Vec3d(t.v0 + t.e1), Vec3d(t.v0 + t.e2)}) box.extend(v.cast<float>());
    } else {
      const Sphere& s = spheres[prim - triangles.size()];
      box.extend((s.centre - Vec3d::Constant(s.radius)).cast<float>());
      box.extend((s.centre + Vec3d::Constant(s.radius)).cast<float>());
    }
    // Pad by a float ulp-scale margin so that flat boxes (axis-aligned faces) are hit robustly.
    const Vec3f pad = (box.max().cwiseAbs().cwiseMax(box.min().cwiseAbs()) * 1e-6f).array() + 1e-6f;
    box.min() -= pad;
    box.max() += pad;
    return box;
  }

  void BuildBvh() {
    const int n = num_prims();
    std::vector<BuildPrim> prims(n);
    for (int i = 0; i < n; ++i) {
      prims[i].box = PrimBox(i);
      prims[i].centroid = prims[i].box.center();
      bounds.extend(prims[i].box.min().cast<double>());
      bounds.extend(prims[i].box.max().cast<double>());
    }
    prim_order.resize(n);
    std::iota(prim_order.begin(), prim_order.end(), 0);
    nodes.clear();
    nodes.reserve(2 * std::max(n, 1));
    if (n == 0) {
      BvhNode empty{};
      empty.lo[0] = empty.lo[1] = empty.lo[2] = 1.0f;
      empty.hi[0] = empty.hi[1] = empty.hi[2] = -1.0f;  // never hit
      empty.count = 0;
      nodes.push_back(empty);
      nodes.push_back(empty);
      nodes.push_back(empty);
      nodes[0].offset = 2;
      return;
    }
    BuildNode(prims, 0, n);
  }

  static float Area(const Eigen::AlignedBox3f& box) {
    if (box.isEmpty()) return 0.0f;
    const Vec3f d = box.sizes();
    return 2.0f * (d.x() * d.y() + d.y() * d.z() + d.z() * d.x());
  }

  // Binned SAH (16 bins per axis); leaves where splitting does not pay (or coincident centroids, <= 4).
  int BuildNode(const std::vector<BuildPrim>& prims, int begin, int end) {
    const int index = static_cast<int>(nodes.size());
    nodes.emplace_back();
    Eigen::AlignedBox3f box, centroids;
    for (int i = begin; i < end; ++i) {
      box.extend(prims[prim_order[i]].box);
      centroids.extend(prims[prim_order[i]].centroid);
    }
    for (int k = 0; k < 3; ++k) nodes[index].lo[k] = box.min()[k], nodes[index].hi[k] = box.max()[k];
    const int count = end - begin;
    auto make_leaf = [&] {
      nodes[index].offset = begin;
      nodes[index].count = static_cast<std::uint16_t>(count);
      return index;
    };
    if (count <= 2) return make_leaf();

    constexpr int kBins = 16;
    int best_axis = -1, best_split = -1;
    float best_cost = count * Area(box);  // cost of a leaf (intersection cost 1, traversal 1)
    for (int axis = 0; axis < 3; ++axis) {
      const float lo = centroids.min()[axis], extent = centroids.max()[axis] - lo;
      if (extent <= 0.0f) continue;
      std::array<Eigen::AlignedBox3f, kBins> bin_box;
      std::array<int, kBins> bin_count{};
      for (int i = begin; i < end; ++i) {
        const BuildPrim& p = prims[prim_order[i]];
        const int b = std::min(kBins - 1, static_cast<int>(kBins * (p.centroid[axis] - lo) / extent));
        bin_box[b].extend(p.box);
        ++bin_count[b];
      }
      std::array<float, kBins> right_area{};
      std::array<int, kBins> right_count{};
      Eigen::AlignedBox3f acc;
      int acc_count = 0;
      for (int b = kBins - 1; b > 0; --b) {
        acc.extend(bin_box[b]);
        acc_count += bin_count[b];
        right_area[b] = Area(acc);
        right_count[b] = acc_count;
      }
      acc.setEmpty();
      acc_count = 0;
      for (int b = 1; b < kBins; ++b) {
        acc.extend(bin_box[b - 1]);
        acc_count += bin_count[b - 1];
        if (acc_count == 0 || right_count[b] == 0) continue;
        const float cost = Area(box) + acc_count * Area(acc) + right_count[b] * right_area[b];
        if (cost < best_cost) best_cost = cost, best_axis = axis, best_split = b;
      }
    }
    int mid;
    if (best_axis < 0) {
      if (count <= 4) return make_leaf();
      // No useful split (coincident centroids): halve by index.
      mid = begin + count / 2;
      best_axis = 0;
    } else {
      const float lo = centroids.min()[best_axis], extent = centroids.max()[best_axis] - lo;
      const auto middle = std::partition(prim_order.begin() + begin, prim_order.begin() + end, [&](int prim) {
        const int b = std::min(kBins - 1, static_cast<int>(kBins * (prims[prim].centroid[best_axis] - lo) / extent));
        return b < best_split;
      });
      mid = static_cast<int>(middle - prim_order.begin());
      if (mid == begin || mid == end) mid = begin + count / 2;
    }
    BuildNode(prims, begin, mid);
    const int right = BuildNode(prims, mid, end);
    nodes[index].offset = right;
    nodes[index].count = 0;
    nodes[index].axis = static_cast<std::uint16_t>(best_axis);
    return index;
  }

  // ---------------------------------------------------------------------------------------- queries
  static Vec3f Inverse(const Vec3f& d) {
    Vec3f inv;
    for (int k = 0; k < 3; ++k) inv[k] = 1.0f / (std::abs(d[k]) > 1e-20f ? d[k] : std::copysign(1e-20f, d[k]));
    return inv;
  }

  // Primitive `prim`'s hit distance along the ray in float (+inf if missed).
  float HitPrimitive(int prim, const Vec3f& o, const Vec3f& d, float tmax) const {
    const int num_triangles = static_cast<int>(triangles_f.size());
    if (prim < num_triangles) return HitTriangle(triangles_f[prim], o, d, kHitTmin, tmax);
    const Sphere& s = spheres[prim - num_triangles];
    return static_cast<float>(HitSphere(s.centre, s.radius, o.cast<double>(), d.cast<double>(), kHitTmin, tmax));
  }

  // Closest primitive along the ray in float; returns the primitive or -1. A `hint` (the primitive a
  // neighbouring ray hit) is tested first: its distance bounds the traversal from the start, and ties go to it.
  int Closest(const Vec3f& o, const Vec3f& d, float tmax, float* t_best, int hint = -1) const {
    const Vec3f inv_v = Inverse(d);
    const float inv[3] = {inv_v.x(), inv_v.y(), inv_v.z()};
    const float oi[3] = {o.x() * inv[0], o.y() * inv[1], o.z() * inv[2]};
    const bool negative[3] = {d.x() < 0, d.y() < 0, d.z() < 0};
    std::pair<int, float> stack[64];
    int sp = 0;
    float best = tmax;
    int best_prim = -1;
    if (hint >= 0) {
      const float t = HitPrimitive(hint, o, d, best);
      if (t < best) best = t, best_prim = hint;
    }
    float tnear;
    if (!HitBox(nodes[0], oi, inv, best, &tnear)) {
      *t_best = best;
      return best_prim;
    }
    stack[sp++] = {0, tnear};
    const int num_triangles = static_cast<int>(triangles_f.size());
    while (sp > 0) {
      const auto [node_index, node_near] = stack[--sp];
      if (node_near > best) continue;
      const BvhNode* node = &nodes[node_index];
      while (node->count == 0) {
        int first = static_cast<int>(node - nodes.data()) + 1, second = node->offset;
        if (negative[node->axis]) std::swap(first, second);
        float t_first, t_second;
        const bool hit_first = HitBox(nodes[first], oi, inv, best, &t_first);
        const bool hit_second = HitBox(nodes[second], oi, inv, best, &t_second);
        if (hit_first && hit_second) {
          if (t_second < t_first) std::swap(first, second), std::swap(t_first, t_second);
          stack[sp++] = {second, t_second};
          node = &nodes[first];
        } else if (hit_first) {
          node = &nodes[first];
        } else if (hit_second) {
          node = &nodes[second];
        } else {
          node = nullptr;
          break;
        }
      }
      if (!node) continue;
      for (int i = node->offset; i < node->offset + node->count; ++i) {
        const int prim = prim_order[i];
        if (prim == hint) continue;
        const float t = prim < num_triangles ? HitTriangle(triangles_f[prim], o, d, kHitTmin, best)
                                             : HitPrimitive(prim, o, d, best);
        if (t < best) best = t, best_prim = prim;
      }
    }
    *t_best = best;
    return best_prim;
  }

  // Any primitive on the open segment (tmin, tmax); shadow rays skip emitters.
  bool AnyHit(const Vec3f& o, const Vec3f& d, float tmin, float tmax, bool shadow) const {
    const Vec3f inv_v = Inverse(d);
    const float inv[3] = {inv_v.x(), inv_v.y(), inv_v.z()};
    const float oi[3] = {o.x() * inv[0], o.y() * inv[1], o.z() * inv[2]};
    int stack[64];
    int sp = 0;
    float tnear;
    if (!HitBox(nodes[0], oi, inv, tmax, &tnear)) return false;
    stack[sp++] = 0;
    const int num_triangles = static_cast<int>(triangles_f.size());
    while (sp > 0) {
      const BvhNode& node = nodes[stack[--sp]];
      if (node.count == 0) {
        const int left = static_cast<int>(&node - nodes.data()) + 1, right = node.offset;
        if (HitBox(nodes[left], oi, inv, tmax, &tnear)) stack[sp++] = left;
        if (HitBox(nodes[right], oi, inv, tmax, &tnear)) stack[sp++] = right;
        continue;
      }
      for (int i = node.offset; i < node.offset + node.count; ++i) {
        const int prim = prim_order[i];
        if (shadow && !casts_shadow[prim]) continue;
        if (prim < num_triangles) {
          if (HitTriangle(triangles_f[prim], o, d, tmin, tmax) < kFloatInf) return true;
        } else {
          const Sphere& s = spheres[prim - num_triangles];
          if (HitSphere(s.centre, s.radius, o.cast<double>(), d.cast<double>(), tmin, tmax) <
              std::numeric_limits<double>::infinity())
            return true;
        }
      }
    }
    return false;
  }

  bool SegmentBlocked(const Vec3d& from, const Vec3d& to, bool shadow) const {
    const Vec3d delta = to - from;
    const double length = delta.norm();
    if (length < 1e-9) return false;
    const float eps = 1e-5f + 1e-6f * static_cast<float>(length);
    return AnyHit(from.cast<float>(), (delta / length).cast<float>(), eps, static_cast<float>(length) - eps, shadow);
  }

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
  Vec3d AreaIrradiance(const AreaLightData& light, const Vec3d& p, const Vec3d& n, const Vec3d& origin) const {
    if (light.normal.dot(p - light.centre) <= 0.0) return Vec3d::Zero();  // behind the emitting side
    // Clip the rectangle to the receiver's upper hemisphere (Sutherland-Hodgman, one plane).
    Vec3d clipped[8];
    int count = 0;
    for (int i = 0; i < 4; ++i) {
      const Vec3d& a = light.corners[i];
      const Vec3d& b = light.corners[(i + 1) % 4];
      const double da = n.dot(a - p), db = n.dot(b - p);
      if (da > 0.0) clipped[count++] = a;
      if ((da > 0.0) != (db > 0.0)) clipped[count++] = a + (b - a) * (da / (da - db));
    }
    if (count < 3) return Vec3d::Zero();
    const double unoccluded = PolygonIrradiance(p, n, clipped, count);
    if (unoccluded <= 0.0) return Vec3d::Zero();
    // Shadowing: the contribution-weighted fraction of the stratified samples that are visible.
    double total = 0.0, visible = 0.0;
    for (const Vec3d& s : light.samples) {
      const Vec3d w = s - p;
      const double r2 = w.squaredNorm();
      const double r = std::sqrt(r2);
      const double cos_receiver = n.dot(w) / r, cos_light = -light.normal.dot(w) / r;
      if (cos_receiver <= 0.0 || cos_light <= 0.0) continue;
      const double weight = cos_receiver * cos_light / r2;
      total += weight;
      if (!SegmentBlocked(origin, s, true)) visible += weight;
    }
    const double fraction = total > 0.0 ? visible / total : 1.0;
    return light.radiance * (unoccluded * fraction);
  }

  // Shadowed direct irradiance plus ambient at a surface point with unit normal n.
  Vec3d DirectIrradiance(const Vec3d& p, const Vec3d& n) const {
    Vec3d e = description.ambient;
    const Vec3d origin = p + n * kShadowOffset_m;
    for (const PointLight& light : description.point_lights) {
      const Vec3d l = light.position - p;
      const double r2 = l.squaredNorm();
      const double cosine = n.dot(l) / std::sqrt(r2);
      if (cosine <= 0.0 || r2 < 1e-12) continue;
      if (SegmentBlocked(origin, light.position, true)) continue;
      e += light.intensity * (cosine / r2);
    }
    for (const AreaLightData& light : area_lights) e += AreaIrradiance(light, p, n, origin);
    return e;
  }

  void Bake() {
    const std::size_t total = charts.empty() ? 0 : charts.back().offset + charts.back().nu * charts.back().nv;
    irradiance.assign(total, Eigen::Vector3f::Zero());
    constexpr std::size_t kBlock = 512;
    std::vector<std::size_t> starts(charts.size());
    for (std::size_t c = 0; c < charts.size(); ++c) starts[c] = charts[c].offset;
    ParallelFor(
        0, (total + kBlock - 1) / kBlock,
        [&](std::size_t block) {
          const std::size_t first = block * kBlock, last = std::min(total, first + kBlock);
          std::size_t c = std::upper_bound(starts.begin(), starts.end(), first) - starts.begin() - 1;
          for (std::size_t k = first; k < last; ++k) {
            while (k >= charts[c].offset + charts[c].nu * charts[c].nv) ++c;
            const Chart& chart = charts[c];
            const int local = static_cast<int>(k - chart.offset);
            Vec3d p, n;
            chart.Sample(local % chart.nu, local / chart.nu, &p, &n);
            irradiance[k] = DirectIrradiance(p, n).cast<float>();
          }
        },
        options.num_threads);
  }

  Vec3d Lookup(const Chart& chart, double gx, double gy) const {
    const double x = std::clamp(gx - 0.5, 0.0, chart.nu - 1.0);
    const double y = std::clamp(gy - 0.5, 0.0, chart.nv - 1.0);
    const int i0 = std::min(static_cast<int>(x), chart.nu - 1), j0 = std::min(static_cast<int>(y), chart.nv - 1);
    const int i1 = std::min(i0 + 1, chart.nu - 1), j1 = std::min(j0 + 1, chart.nv - 1);
    const double fx = x - i0, fy = y - j0;
    const Eigen::Vector3f* grid = irradiance.data() + chart.offset;
    const Eigen::Vector3f top = grid[j0 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j0 * chart.nu + i1] * static_cast<float>(fx);
    const Eigen::Vector3f bottom = grid[j1 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j1 * chart.nu + i1] * static_cast<float>(fx);
    return (top * static_cast<float>(1 - fy) + bottom * static_cast<float>(fy)).cast<double>();
  }

  Vec3d LookupSphere(const Chart& chart, double phi, double theta) const {
    const double x = phi / (2.0 * kPi) * chart.nu - 0.5;
    const double y = std::clamp(theta / kPi * chart.nv - 0.5, 0.0, chart.nv - 1.0);
    const double fx0 = std::floor(x);
    const double fx = x - fx0;
    const int i0 = ((static_cast<int>(fx0) % chart.nu) + chart.nu) % chart.nu, i1 = (i0 + 1) % chart.nu;
    const int j0 = std::min(static_cast<int>(y), chart.nv - 1), j1 = std::min(j0 + 1, chart.nv - 1);
    const double fy = y - j0;
    const Eigen::Vector3f* grid = irradiance.data() + chart.offset;
    const Eigen::Vector3f top = grid[j0 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j0 * chart.nu + i1] * static_cast<float>(fx);
    const Eigen::Vector3f bottom = grid[j1 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j1 * chart.nu + i1] * static_cast<float>(fx);
    return (top * static_cast<float>(1 - fy) + bottom * static_cast<float>(fy)).cast<double>();
  }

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
        e = DirectIrradiance(hit.point, hit.normal);
      } else {
        const int chart = !front && t.chart_back >= 0 ? t.chart_back : t.chart_front;
        const Eigen::Vector2d g = t.grid[0] + hit.u * (t.grid[1] - t.grid[0]) + hit.v * (t.grid[2] - t.grid[0]);
        e = Lookup(charts[chart], g.x(), g.y());
      }
    } else {
      if (!surface.lit) return emission;
      const Sphere& s = spheres[hit.primitive - num_triangles];
      e = options.cache_lighting ? LookupSphere(charts[s.chart], hit.u, hit.v) : DirectIrradiance(hit.point, hit.normal);
    }
    const double texture = TextureFactor(surface.material.texture, surface.object_from_world * hit.point);
    return emission + surface.material.albedo.cwiseProduct(e) * (texture / kPi);
  }

  // Nearest surface point within max_distance: fills `hit` (normal towards `point`).
  bool NearestSurface(const Vec3d& point, double max_distance, RayHit* hit) const {
    double best2 = max_distance * max_distance;
    int best_prim = -1;
    Vec3d best_point = Vec3d::Zero();
    Eigen::Vector2d best_uv = Eigen::Vector2d::Zero();
    int stack[64];
    int sp = 0;
    stack[sp++] = 0;
    const int num_triangles = static_cast<int>(triangles.size());
    auto box_distance2 = [&](const BvhNode& n) {
      double d2 = 0.0;
      for (int k = 0; k < 3; ++k) {
        const double excess = std::max({n.lo[k] - point[k], point[k] - n.hi[k], 0.0});
        d2 += excess * excess;
      }
      return d2;
    };
    if (box_distance2(nodes[0]) > best2 || num_prims() == 0) return false;
    while (sp > 0) {
      const int index = stack[--sp];
      const BvhNode& node = nodes[index];
      if (box_distance2(node) > best2) continue;
      if (node.count == 0) {
        int near = index + 1, far = node.offset;
        const double dn = box_distance2(nodes[near]), df = box_distance2(nodes[far]);
        if (df < dn) std::swap(near, far);
        stack[sp++] = far;
        stack[sp++] = near;
        continue;
      }
      for (int i = node.offset; i < node.offset + node.count; ++i) {
        const int prim = prim_order[i];
        Vec3d closest;
        Eigen::Vector2d uv = Eigen::Vector2d::Zero();
        if (prim < num_triangles) {
          const Triangle& t = triangles[prim];
          uv = ClosestOnTriangle(point, t.v0, t.e1, t.e2);
          closest = t.v0 + uv.x() * t.e1 + uv.y() * t.e2;
        } else {
          const Sphere& s = spheres[prim - num_triangles];
          const Vec3d radial = point - s.centre;
          const double norm = radial.norm();
          closest = s.centre + (norm > 1e-12 ? Vec3d(radial / norm) : Vec3d(Vec3d::UnitZ())) * s.radius;
        }
        const double d2 = (closest - point).squaredNorm();
        if (d2 <= best2) best2 = d2, best_prim = prim, best_point = closest, best_uv = uv;
      }
    }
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
  HDRSLAM_CHECK(std::isfinite(cache_texel_m) && cache_texel_m >= 1e-4 && cache_texel_m <= 10.0,
                "scene options: cache_texel_m must be in [1e-4, 10] metres (got {})", cache_texel_m);
  HDRSLAM_CHECK(num_threads >= 0, "scene options: num_threads must be >= 0 (got {})", num_threads);
  return true;
}

Scene::Scene(const SceneDescription& description, const SceneOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  description.Check();
  impl_->description = description;
  impl_->options = options;
  for (std::size_t i = 0; i < description.shapes.size(); ++i) impl_->AddShape(description.shapes[i], static_cast<int>(i));
  for (std::size_t i = 0; i < description.area_lights.size(); ++i)
    impl_->AddAreaLight(description.area_lights[i], static_cast<int>(i));
  const int num_triangles = static_cast<int>(impl_->triangles.size());
  impl_->casts_shadow.resize(impl_->num_prims());
  for (int p = 0; p < impl_->num_prims(); ++p) {
    const int surface = p < num_triangles ? impl_->triangles[p].surface : impl_->spheres[p - num_triangles].surface;
    impl_->casts_shadow[p] = !impl_->surfaces[surface].emitter;
  }
  impl_->BuildBvh();
  if (options.cache_lighting) impl_->Bake();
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
Eigen::AlignedBox3d Scene::bounds() const { return impl_->bounds; }

bool Scene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_distance,
                      RayHit* hit, int hint_primitive) const {
  float t_float;
  const float tmax = static_cast<float>(std::min(max_distance, 1e30));
  const int prim = impl_->Closest(origin.cast<float>(), dir.cast<float>(), tmax, &t_float, hint_primitive);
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
  return impl_->SegmentBlocked(from, to, false);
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
