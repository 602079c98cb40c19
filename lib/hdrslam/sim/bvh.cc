// Binned-SAH bounding volume hierarchy over triangles and spheres (sim/bvh.h).
#include "hdrslam/sim/bvh.h"

#include <algorithm>
#include <array>
#include <numeric>
#include <utility>

namespace hdrslam {
namespace {

constexpr float kFloatInf = std::numeric_limits<float>::infinity();
constexpr float kHitTmin = 1e-6f;
constexpr float kEdgeSlack = 1e-6f;  // closes cracks between triangles that share an edge

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;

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
inline float HitTriangle(const Bvh::TriangleF& tri, const Vec3f& o, const Vec3f& d, float tmin, float tmax) {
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

Vec3f Inverse(const Vec3f& d) {
  Vec3f inv;
  for (int k = 0; k < 3; ++k) inv[k] = 1.0f / (std::abs(d[k]) > 1e-20f ? d[k] : std::copysign(1e-20f, d[k]));
  return inv;
}

}  // namespace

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

void Bvh::Build(std::vector<BvhTriangle> triangles, std::vector<BvhSphere> spheres,
                std::vector<std::uint8_t> casts_shadow) {
  triangles_ = std::move(triangles);
  spheres_ = std::move(spheres);
  casts_shadow_ = std::move(casts_shadow);
  triangles_f_.clear();
  triangles_f_.reserve(triangles_.size());
  for (const BvhTriangle& t : triangles_)
    triangles_f_.push_back({t.v0.cast<float>(), t.e1.cast<float>(), t.e2.cast<float>()});
  const int n = num_prims();
  std::vector<BuildPrim> prims(n);
  for (int i = 0; i < n; ++i) {
    prims[i].box = PrimBox(i);
    prims[i].centroid = prims[i].box.center();
    bounds_.extend(prims[i].box.min().cast<double>());
    bounds_.extend(prims[i].box.max().cast<double>());
  }
  prim_order_.resize(n);
  std::iota(prim_order_.begin(), prim_order_.end(), 0);
  nodes_.clear();
  nodes_.reserve(2 * std::max(n, 1));
  if (n == 0) {
    BvhNode empty{};
    empty.lo[0] = empty.lo[1] = empty.lo[2] = 1.0f;
    empty.hi[0] = empty.hi[1] = empty.hi[2] = -1.0f;  // never hit
    empty.count = 0;
    nodes_.push_back(empty);
    nodes_.push_back(empty);
    nodes_.push_back(empty);
    nodes_[0].offset = 2;
    return;
  }
  BuildNode(prims, 0, n);
}

Eigen::AlignedBox3f Bvh::PrimBox(int prim) const {
  Eigen::AlignedBox3f box;
  if (prim < static_cast<int>(triangles_.size())) {
    const BvhTriangle& t = triangles_[prim];
    for (const Vec3d& v : {t.v0, Vec3d(t.v0 + t.e1), Vec3d(t.v0 + t.e2)}) box.extend(v.cast<float>());
  } else {
    const BvhSphere& s = spheres_[prim - triangles_.size()];
    box.extend((s.centre - Vec3d::Constant(s.radius)).cast<float>());
    box.extend((s.centre + Vec3d::Constant(s.radius)).cast<float>());
  }
  // Pad by a float ulp-scale margin so that flat boxes (axis-aligned faces) are hit robustly.
  const Vec3f pad = (box.max().cwiseAbs().cwiseMax(box.min().cwiseAbs()) * 1e-6f).array() + 1e-6f;
  box.min() -= pad;
  box.max() += pad;
  return box;
}

namespace {
float Area(const Eigen::AlignedBox3f& box) {
  if (box.isEmpty()) return 0.0f;
  const Vec3f d = box.sizes();
  return 2.0f * (d.x() * d.y() + d.y() * d.z() + d.z() * d.x());
}
}  // namespace

// Binned SAH (16 bins per axis); leaves where splitting does not pay (or coincident centroids, <= 4).
int Bvh::BuildNode(const std::vector<BuildPrim>& prims, int begin, int end) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::AlignedBox3f box, centroids;
  for (int i = begin; i < end; ++i) {
    box.extend(prims[prim_order_[i]].box);
    centroids.extend(prims[prim_order_[i]].centroid);
  }
  for (int k = 0; k < 3; ++k) nodes_[index].lo[k] = box.min()[k], nodes_[index].hi[k] = box.max()[k];
  const int count = end - begin;
  auto make_leaf = [&] {
    nodes_[index].offset = begin;
    nodes_[index].count = static_cast<std::uint16_t>(count);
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
      const BuildPrim& p = prims[prim_order_[i]];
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
    const auto middle = std::partition(prim_order_.begin() + begin, prim_order_.begin() + end, [&](int prim) {
      const int b = std::min(kBins - 1, static_cast<int>(kBins * (prims[prim].centroid[best_axis] - lo) / extent));
      return b < best_split;
    });
    mid = static_cast<int>(middle - prim_order_.begin());
    if (mid == begin || mid == end) mid = begin + count / 2;
  }
  BuildNode(prims, begin, mid);
  const int right = BuildNode(prims, mid, end);
  nodes_[index].offset = right;
  nodes_[index].count = 0;
  nodes_[index].axis = static_cast<std::uint16_t>(best_axis);
  return index;
}

// Primitive `prim`'s hit distance along the ray in float (+inf if missed).
float Bvh::HitPrimitive(int prim, const Vec3f& o, const Vec3f& d, float tmax) const {
  const int num_triangles = static_cast<int>(triangles_f_.size());
  if (prim < num_triangles) return HitTriangle(triangles_f_[prim], o, d, kHitTmin, tmax);
  const BvhSphere& s = spheres_[prim - num_triangles];
  return static_cast<float>(HitSphere(s.centre, s.radius, o.cast<double>(), d.cast<double>(), kHitTmin, tmax));
}

int Bvh::Closest(const Vec3f& o, const Vec3f& d, float tmax, float* t_best, int hint) const {
  // No primitive: the root's "never hit" box (lo > hi) is not one the slab test can be trusted to miss.
  if (num_prims() == 0) {
    *t_best = tmax;
    return -1;
  }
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
  if (!HitBox(nodes_[0], oi, inv, best, &tnear)) {
    *t_best = best;
    return best_prim;
  }
  stack[sp++] = {0, tnear};
  const int num_triangles = static_cast<int>(triangles_f_.size());
  while (sp > 0) {
    const auto [node_index, node_near] = stack[--sp];
    if (node_near > best) continue;
    const BvhNode* node = &nodes_[node_index];
    while (node->count == 0) {
      int first = static_cast<int>(node - nodes_.data()) + 1, second = node->offset;
      if (negative[node->axis]) std::swap(first, second);
      float t_first, t_second;
      const bool hit_first = HitBox(nodes_[first], oi, inv, best, &t_first);
      const bool hit_second = HitBox(nodes_[second], oi, inv, best, &t_second);
      if (hit_first && hit_second) {
        if (t_second < t_first) std::swap(first, second), std::swap(t_first, t_second);
        stack[sp++] = {second, t_second};
        node = &nodes_[first];
      } else if (hit_first) {
        node = &nodes_[first];
      } else if (hit_second) {
        node = &nodes_[second];
      } else {
        node = nullptr;
        break;
      }
    }
    if (!node) continue;
    for (int i = node->offset; i < node->offset + node->count; ++i) {
      const int prim = prim_order_[i];
      if (prim == hint) continue;
      const float t = prim < num_triangles ? HitTriangle(triangles_f_[prim], o, d, kHitTmin, best)
                                           : HitPrimitive(prim, o, d, best);
      if (t < best) best = t, best_prim = prim;
    }
  }
  *t_best = best;
  return best_prim;
}

bool Bvh::AnyHit(const Vec3f& o, const Vec3f& d, float tmin, float tmax, bool shadow) const {
  if (num_prims() == 0) return false;
  const Vec3f inv_v = Inverse(d);
  const float inv[3] = {inv_v.x(), inv_v.y(), inv_v.z()};
  const float oi[3] = {o.x() * inv[0], o.y() * inv[1], o.z() * inv[2]};
  int stack[64];
  int sp = 0;
  float tnear;
  if (!HitBox(nodes_[0], oi, inv, tmax, &tnear)) return false;
  stack[sp++] = 0;
  const int num_triangles = static_cast<int>(triangles_f_.size());
  while (sp > 0) {
    const BvhNode& node = nodes_[stack[--sp]];
    if (node.count == 0) {
      const int left = static_cast<int>(&node - nodes_.data()) + 1, right = node.offset;
      if (HitBox(nodes_[left], oi, inv, tmax, &tnear)) stack[sp++] = left;
      if (HitBox(nodes_[right], oi, inv, tmax, &tnear)) stack[sp++] = right;
      continue;
    }
    for (int i = node.offset; i < node.offset + node.count; ++i) {
      const int prim = prim_order_[i];
      if (shadow && !casts_shadow_[prim]) continue;
      if (prim < num_triangles) {
        if (HitTriangle(triangles_f_[prim], o, d, tmin, tmax) < kFloatInf) return true;
      } else {
        const BvhSphere& s = spheres_[prim - num_triangles];
        if (HitSphere(s.centre, s.radius, o.cast<double>(), d.cast<double>(), tmin, tmax) <
            std::numeric_limits<double>::infinity())
          return true;
      }
    }
  }
  return false;
}

bool Bvh::SegmentBlocked(const Vec3d& from, const Vec3d& to, bool shadow) const {
  const Vec3d delta = to - from;
  const double length = delta.norm();
  if (length < 1e-9) return false;
  const float eps = 1e-5f + 1e-6f * static_cast<float>(length);
  return AnyHit(from.cast<float>(), (delta / length).cast<float>(), eps, static_cast<float>(length) - eps, shadow);
}

int Bvh::Nearest(const Vec3d& point, double max_distance, Vec3d* best_point_out, Eigen::Vector2d* best_uv_out,
                 double* best_distance2) const {
  double best2 = max_distance * max_distance;
  int best_prim = -1;
  Vec3d best_point = Vec3d::Zero();
  Eigen::Vector2d best_uv = Eigen::Vector2d::Zero();
  int stack[64];
  int sp = 0;
  stack[sp++] = 0;
  const int num_triangles = static_cast<int>(triangles_.size());
  auto box_distance2 = [&](const BvhNode& n) {
    double d2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double excess = std::max({n.lo[k] - point[k], point[k] - n.hi[k], 0.0});
      d2 += excess * excess;
    }
    return d2;
  };
  if (box_distance2(nodes_[0]) > best2 || num_prims() == 0) return -1;
  while (sp > 0) {
    const int index = stack[--sp];
    const BvhNode& node = nodes_[index];
    if (box_distance2(node) > best2) continue;
    if (node.count == 0) {
      int near = index + 1, far = node.offset;
      const double dn = box_distance2(nodes_[near]), df = box_distance2(nodes_[far]);
      if (df < dn) std::swap(near, far);
      stack[sp++] = far;
      stack[sp++] = near;
      continue;
    }
    for (int i = node.offset; i < node.offset + node.count; ++i) {
      const int prim = prim_order_[i];
      Vec3d closest;
      Eigen::Vector2d uv = Eigen::Vector2d::Zero();
      if (prim < num_triangles) {
        const BvhTriangle& t = triangles_[prim];
        uv = ClosestOnTriangle(point, t.v0, t.e1, t.e2);
        closest = t.v0 + uv.x() * t.e1 + uv.y() * t.e2;
      } else {
        const BvhSphere& s = spheres_[prim - num_triangles];
        const Vec3d radial = point - s.centre;
        const double norm = radial.norm();
        closest = s.centre + (norm > 1e-12 ? Vec3d(radial / norm) : Vec3d(Vec3d::UnitZ())) * s.radius;
      }
      const double d2 = (closest - point).squaredNorm();
      if (d2 <= best2) best2 = d2, best_prim = prim, best_point = closest, best_uv = uv;
    }
  }
  if (best_prim < 0) return -1;
  *best_point_out = best_point;
  *best_uv_out = best_uv;
  *best_distance2 = best2;
  return best_prim;
}

}  // namespace hdrslam
