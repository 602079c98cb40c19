// Baked direct lighting of the synthetic scenes (sim/lighting_cache.h).
#include "hdrslam/sim/lighting_cache.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kShadowOffset_m = 1e-4;  // shadow rays start this far off the surface, along its normal

using Vec3d = Eigen::Vector3d;

std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double Unit(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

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

void LightingChart::Sample(int i, int j, Vec3d* p, Vec3d* n) const {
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

LightingCache::LightingCache(double texel_m, const Vec3d& ambient, std::vector<PointLight> point_lights)
    : texel_m_(texel_m), ambient_(ambient), point_lights_(std::move(point_lights)) {}

int LightingCache::AddChart(LightingChart chart) {
  const double texel = texel_m_;
  if (chart.kind == LightingChart::kSphere) {
    chart.nu = std::max(4, static_cast<int>(std::ceil(2.0 * kPi * chart.axis_u.x() / texel)));
    chart.nv = std::max(2, static_cast<int>(std::ceil(kPi * chart.axis_u.x() / texel)));
  } else {
    chart.nu = std::max(1, static_cast<int>(std::ceil(chart.axis_u.norm() / texel)));
    chart.nv = std::max(1, static_cast<int>(std::ceil(chart.axis_v.norm() / texel)));
  }
  chart.offset = charts_.empty() ? 0 : charts_.back().offset + charts_.back().nu * charts_.back().nv;
  charts_.push_back(chart);
  return static_cast<int>(charts_.size()) - 1;
}

void LightingCache::AddAreaLight(const AreaLight& light, int index, const Vec3d& c0, const Vec3d& au,
                                 const Vec3d& av) {
  AreaLightData data;
  const Eigen::Matrix3d r = light.world_from_light.linear();
  data.centre = light.world_from_light.translation();
  data.normal = r.col(2);
  data.radiance = light.radiance;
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
  area_lights_.push_back(data);
}

Vec3d LightingCache::AreaIrradiance(const Bvh& bvh, const AreaLightData& light, const Vec3d& p, const Vec3d& n,
                                    const Vec3d& origin) const {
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
    if (!bvh.SegmentBlocked(origin, s, true)) visible += weight;
  }
  const double fraction = total > 0.0 ? visible / total : 1.0;
  return light.radiance * (unoccluded * fraction);
}

Vec3d LightingCache::DirectIrradiance(const Bvh& bvh, const Vec3d& p, const Vec3d& n) const {
  Vec3d e = ambient_;
  const Vec3d origin = p + n * kShadowOffset_m;
  for (const PointLight& light : point_lights_) {
    const Vec3d l = light.position - p;
    const double r2 = l.squaredNorm();
    const double cosine = n.dot(l) / std::sqrt(r2);
    if (cosine <= 0.0 || r2 < 1e-12) continue;
    if (bvh.SegmentBlocked(origin, light.position, true)) continue;
    e += light.intensity * (cosine / r2);
  }
  for (const AreaLightData& light : area_lights_) e += AreaIrradiance(bvh, light, p, n, origin);
  return e;
}

void LightingCache::Bake(const Bvh& bvh, int num_threads) {
  const std::size_t total = charts_.empty() ? 0 : charts_.back().offset + charts_.back().nu * charts_.back().nv;
  irradiance_.assign(total, Eigen::Vector3f::Zero());
  constexpr std::size_t kBlock = 512;
  std::vector<std::size_t> starts(charts_.size());
  for (std::size_t c = 0; c < charts_.size(); ++c) starts[c] = charts_[c].offset;
  ParallelFor(
      0, (total + kBlock - 1) / kBlock,
      [&](std::size_t block) {
        const std::size_t first = block * kBlock, last = std::min(total, first + kBlock);
        std::size_t c = std::upper_bound(starts.begin(), starts.end(), first) - starts.begin() - 1;
        for (std::size_t k = first; k < last; ++k) {
          while (k >= charts_[c].offset + charts_[c].nu * charts_[c].nv) ++c;
          const LightingChart& chart = charts_[c];
          const int local = static_cast<int>(k - chart.offset);
          Vec3d p, n;
          chart.Sample(local % chart.nu, local / chart.nu, &p, &n);
          irradiance_[k] = DirectIrradiance(bvh, p, n).cast<float>();
        }
      },
      num_threads);
}

Vec3d LightingCache::Lookup(int chart_index, double gx, double gy) const {
  const LightingChart& chart = charts_[chart_index];
  const double x = std::clamp(gx - 0.5, 0.0, chart.nu - 1.0);
  const double y = std::clamp(gy - 0.5, 0.0, chart.nv - 1.0);
  const int i0 = std::min(static_cast<int>(x), chart.nu - 1), j0 = std::min(static_cast<int>(y), chart.nv - 1);
  const int i1 = std::min(i0 + 1, chart.nu - 1), j1 = std::min(j0 + 1, chart.nv - 1);
  const double fx = x - i0, fy = y - j0;
  const Eigen::Vector3f* grid = irradiance_.data() + chart.offset;
  const Eigen::Vector3f top = grid[j0 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j0 * chart.nu + i1] * static_cast<float>(fx);
  const Eigen::Vector3f bottom = grid[j1 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j1 * chart.nu + i1] * static_cast<float>(fx);
  return (top * static_cast<float>(1 - fy) + bottom * static_cast<float>(fy)).cast<double>();
}

Vec3d LightingCache::LookupSphere(int chart_index, double phi, double theta) const {
  const LightingChart& chart = charts_[chart_index];
  const double x = phi / (2.0 * kPi) * chart.nu - 0.5;
  const double y = std::clamp(theta / kPi * chart.nv - 0.5, 0.0, chart.nv - 1.0);
  const double fx0 = std::floor(x);
  const double fx = x - fx0;
  const int i0 = ((static_cast<int>(fx0) % chart.nu) + chart.nu) % chart.nu, i1 = (i0 + 1) % chart.nu;
  const int j0 = std::min(static_cast<int>(y), chart.nv - 1), j1 = std::min(j0 + 1, chart.nv - 1);
  const double fy = y - j0;
  const Eigen::Vector3f* grid = irradiance_.data() + chart.offset;
  const Eigen::Vector3f top = grid[j0 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j0 * chart.nu + i1] * static_cast<float>(fx);
  const Eigen::Vector3f bottom = grid[j1 * chart.nu + i0] * static_cast<float>(1 - fx) + grid[j1 * chart.nu + i1] * static_cast<float>(fx);
  return (top * static_cast<float>(1 - fy) + bottom * static_cast<float>(fy)).cast<double>();
}

}  // namespace hdrslam
