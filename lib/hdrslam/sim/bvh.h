// The ray-casting core of sim::Scene, usable alone: triangles and spheres in one float bounding volume
// hierarchy (binned SAH build, flattened, no allocation per ray) with closest-hit, any-hit and nearest-point
// queries. Internal to sim/: the scene assembles the primitives and gives them surfaces and lighting.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hdrslam {

struct BvhNode {
  float lo[3];
  std::int32_t offset;  // leaf: first entry of prim_order; inner: the right child (the left one follows)
  float hi[3];
  std::uint16_t count;  // > 0: leaf
  std::uint16_t axis;   // inner: split axis (children ordered by the ray's sign along it)
};

struct BvhTriangle {
  Eigen::Vector3d v0, e1, e2;  // vertices v0, v0 + e1, v0 + e2
};

struct BvhSphere {
  Eigen::Vector3d centre;
  double radius = 0.0;
};

// Ray-sphere distance in (tmin, tmax) along a unit direction, or +inf.
inline double HitSphere(const Eigen::Vector3d& centre, double radius, const Eigen::Vector3d& o,
                        const Eigen::Vector3d& d, double tmin, double tmax) {
  const Eigen::Vector3d oc = o - centre;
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
Eigen::Vector2d ClosestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& e1,
                                  const Eigen::Vector3d& e2);

// Primitive ids: the triangles in the order given, then the spheres.
class Bvh {
 public:
  // `casts_shadow` (one per primitive) marks what AnyHit with shadow = true sees.
  void Build(std::vector<BvhTriangle> triangles, std::vector<BvhSphere> spheres,
             std::vector<std::uint8_t> casts_shadow);

  int num_triangles() const { return static_cast<int>(triangles_.size()); }
  int num_prims() const { return static_cast<int>(triangles_.size() + spheres_.size()); }
  // The padded boxes of all primitives (empty without primitives).
  const Eigen::AlignedBox3d& bounds() const { return bounds_; }

  // Closest primitive along the ray in float; returns the primitive or -1. A `hint` (the primitive a
  // neighbouring ray hit) is tested first: its distance bounds the traversal from the start, and ties go to it.
  int Closest(const Eigen::Vector3f& o, const Eigen::Vector3f& d, float tmax, float* t_best, int hint = -1) const;
  // Any primitive on the open segment (tmin, tmax); shadow rays skip primitives that cast no shadow.
  bool AnyHit(const Eigen::Vector3f& o, const Eigen::Vector3f& d, float tmin, float tmax, bool shadow) const;
  // AnyHit between two points, exclusive of its ends within a length-relative epsilon.
  bool SegmentBlocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to, bool shadow) const;
  // The nearest primitive within max_distance of `point`, or -1; fills the closest point on it, its triangle
  // barycentrics (zero for spheres) and the squared distance.
  int Nearest(const Eigen::Vector3d& point, double max_distance, Eigen::Vector3d* best_point,
              Eigen::Vector2d* best_uv, double* best_distance2) const;

  struct TriangleF {  // the float copy the traversal tests
    Eigen::Vector3f v0, e1, e2;
  };

 private:
  struct BuildPrim {
    Eigen::AlignedBox3f box;
    Eigen::Vector3f centroid;
  };

  Eigen::AlignedBox3f PrimBox(int prim) const;
  int BuildNode(const std::vector<BuildPrim>& prims, int begin, int end);
  float HitPrimitive(int prim, const Eigen::Vector3f& o, const Eigen::Vector3f& d, float tmax) const;

  std::vector<BvhTriangle> triangles_;
  std::vector<TriangleF> triangles_f_;
  std::vector<BvhSphere> spheres_;
  std::vector<std::uint8_t> casts_shadow_;  // per primitive (triangles, then spheres)
  std::vector<BvhNode> nodes_;
  std::vector<std::int32_t> prim_order_;  // leaf ranges index this
  Eigen::AlignedBox3d bounds_;
};

}  // namespace hdrslam
