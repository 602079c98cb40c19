#include "hdrslam/export/mesh_colour.h"

#include <cmath>
#include <limits>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/radiometry/display.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {

bool MeshColourOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshColourOptions, explain_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(MeshColourOptions, fallback_m, explain_m);
  return tonemap.Check();
}

std::string MeshColourResult::BriefReport() const {
  return fmt::format("{} valid, {} underexposed, {} overexposed vertices ({} by the nearest disc, {} uncoloured); "
                     "tonemap {}", valid, underexposed, overexposed, fallback, uncoloured, tonemap);
}

PointColour ColourAtPoint(const SurfelIndex& index, const Eigen::Vector3f& x, const MeshColourOptions& options) {
  const SurfelPlyData& s = index.surfels();
  const auto valid_state = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
  double sum_kc = 0.0, sum_k_valid = 0.0, sum_under = 0.0, sum_over = 0.0;
  Eigen::Vector3d sum_radiance = Eigen::Vector3d::Zero();
  index.ForEachNear(x, options.explain_m, [&](std::size_t i) {
    if (DistanceToSurfelDisc(s, i, x) > options.explain_m) return true;
    const double r = std::max(1e-4f, s.radius[i]);
    const double k = std::exp(-(x - Eigen::Vector3f(s.x[i], s.y[i], s.z[i])).squaredNorm() / (2.0 * r * r));
    if (s.color_state[i] == valid_state && s.color_confidence[i] > 0) {
      const double kc = k * s.color_confidence[i];
      sum_kc += kc;
      sum_k_valid += k;
      sum_radiance += kc * Eigen::Vector3d(s.radiance_r[i], s.radiance_g[i], s.radiance_b[i]);
    } else {
      (s.color_state[i] == static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed) ? sum_over : sum_under) += k;
    }
    return true;
  });
  PointColour c;
  if (sum_kc > 0) {
    c.how = 0, c.state = valid_state;
    c.radiance = (sum_radiance / sum_kc).cast<float>();
    c.confidence = static_cast<float>(sum_kc / sum_k_valid);
    return c;
  }
  if (sum_under + sum_over > 0) {
    c.how = 0;
    c.state = static_cast<std::uint8_t>(sum_over > sum_under ? SurfelPlyColourState::kOverexposed
                                                             : SurfelPlyColourState::kUnderexposed);
    return c;
  }
  // Only a point no disc explains searches the wider fallback radius.
  std::size_t nearest = std::numeric_limits<std::size_t>::max();
  double nearest_distance = options.fallback_m;
  index.ForEachNear(x, options.fallback_m, [&](std::size_t i) {
    const double d = DistanceToSurfelDisc(s, i, x);
    if (d <= nearest_distance) nearest_distance = d, nearest = i;
    return true;
  });
  if (nearest == std::numeric_limits<std::size_t>::max()) return c;  // how 2: underexposed, black
  c.how = 1;
  c.state = s.color_state[nearest];
  if (c.state == valid_state) {
    c.radiance = {s.radiance_r[nearest], s.radiance_g[nearest], s.radiance_b[nearest]};
    c.confidence = s.color_confidence[nearest];
  }
  return c;
}

GlobalTonemap MeshTonemap(std::vector<double>& luminance, const TonemapOptions& options) {
  TonemapOptions global = options;
  if (global.op == TonemapOperator::kLocal) global.op = TonemapOperator::kReinhard;
  return GlobalTonemap(luminance, global);
}

MeshColourResult ColourMesh(const SurfelIndex& index, const MeshColourOptions& options, ColouredMesh* mesh) {
  options.Check();
  const std::size_t n = mesh->vertex_count();
  mesh->ResizeVertices(n);
  std::vector<std::uint8_t> how(n, 0);  // 0 explained, 1 fallback, 2 none
  const auto valid_state = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
  ParallelFor(0, n, [&](std::size_t v) {
    const PointColour c = ColourAtPoint(index, mesh->positions[v], options);
    how[v] = c.how;
    mesh->color_state[v] = c.state;
    mesh->radiance[v] = c.radiance;
    mesh->color_confidence[v] = c.confidence;
  });

  MeshColourResult result;
  std::vector<double> luminance;
  for (std::size_t v = 0; v < n; ++v) {
    result.fallback += how[v] == 1;
    result.uncoloured += how[v] == 2;
    switch (static_cast<SurfelPlyColourState>(mesh->color_state[v])) {
      case SurfelPlyColourState::kValid:
        ++result.valid;
        luminance.push_back(Luminance709(mesh->radiance[v].x(), mesh->radiance[v].y(), mesh->radiance[v].z()));
        break;
      case SurfelPlyColourState::kUnderexposed: ++result.underexposed; break;
      case SurfelPlyColourState::kOverexposed: ++result.overexposed; break;
    }
  }
  const GlobalTonemap tonemap = MeshTonemap(luminance, options.tonemap);
  result.tonemap = tonemap.Describe();
  for (std::size_t v = 0; v < n; ++v) {
    cv::Vec3b rgb(0, 0, 0);
    if (mesh->color_state[v] == valid_state) rgb = tonemap(mesh->radiance[v]);
    else if (mesh->color_state[v] == static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed))
      rgb = cv::Vec3b(255, 255, 255);
    mesh->rgb[v] = {rgb[0], rgb[1], rgb[2]};
  }
  return result;
}

}  // namespace hdrslam
