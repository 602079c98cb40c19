// The direct lighting of sim::Scene, baked once: shadowed point and area lights plus ambient, sampled on a
// regular chart per surface patch (quads, triangles, lat-long spheres) and looked up bilinearly. Internal to
// sim/: the scene makes the charts while it assembles its surfaces.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "hdrslam/sim/bvh.h"
#include "hdrslam/sim/scene.h"

namespace hdrslam {

// A regular grid of lighting samples on one surface patch: cell-centred samples, bilinear lookups clamped
// at the border (the grid never extrapolates), longitude wrapping on spheres.
struct LightingChart {
  enum Kind { kQuad, kTriangle, kSphere } kind = kQuad;
  int nu = 1, nv = 1;
  std::size_t offset = 0;
  // sphere: origin = centre, axis_u.x() = radius
  Eigen::Vector3d origin = Eigen::Vector3d::Zero(), axis_u = Eigen::Vector3d::Zero(),
                  axis_v = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_object = Eigen::Matrix3d::Identity();  // sphere

  // The position and unit normal of sample (i, j).
  void Sample(int i, int j, Eigen::Vector3d* p, Eigen::Vector3d* n) const;
};

class LightingCache {
 public:
  LightingCache() = default;
  // Samples `texel_m` apart; the unshadowed `ambient` and the point lights of the scene.
  LightingCache(double texel_m, const Eigen::Vector3d& ambient, std::vector<PointLight> point_lights);

  // Sizes the chart's grid to the texel and returns its index.
  int AddChart(LightingChart chart);
  const LightingChart& chart(int index) const { return charts_[index]; }
  // The light's rectangle c0 + s au + t av (s, t in [0, 1]); `index` seeds its stratified shadow samples.
  void AddAreaLight(const AreaLight& light, int index, const Eigen::Vector3d& c0, const Eigen::Vector3d& au,
                    const Eigen::Vector3d& av);

  // Shadowed direct irradiance plus ambient at a surface point with unit normal n.
  Eigen::Vector3d DirectIrradiance(const Bvh& bvh, const Eigen::Vector3d& p, const Eigen::Vector3d& n) const;
  // Evaluates DirectIrradiance at every sample of every chart.
  void Bake(const Bvh& bvh, int num_threads);
  // Bilinear look-up at chart grid coordinates (gx, gy) (cells of the grid, 0..nu, 0..nv).
  Eigen::Vector3d Lookup(int chart, double gx, double gy) const;
  // Look-up on a sphere's chart at longitude phi in [0, 2 pi) and colatitude theta in [0, pi].
  Eigen::Vector3d LookupSphere(int chart, double phi, double theta) const;

 private:
  struct AreaLightData {
    std::array<Eigen::Vector3d, 4> corners;
    Eigen::Vector3d centre, normal, radiance;
    std::vector<Eigen::Vector3d> samples;  // stratified, one fixed jitter per stratum (the same pattern everywhere)
  };

  Eigen::Vector3d AreaIrradiance(const Bvh& bvh, const AreaLightData& light, const Eigen::Vector3d& p,
                                 const Eigen::Vector3d& n, const Eigen::Vector3d& origin) const;

  double texel_m_ = 0.01;
  Eigen::Vector3d ambient_ = Eigen::Vector3d::Zero();
  std::vector<PointLight> point_lights_;
  std::vector<AreaLightData> area_lights_;
  std::vector<LightingChart> charts_;
  std::vector<Eigen::Vector3f> irradiance_;  // the baked cache, all charts
};

}  // namespace hdrslam
