// The texture atlas of an exported mesh (hdrslam-export mesh --texture): the triangles grouped into charts that
// are nearly planar, each chart projected orthographically onto its plane, and the charts' rectangles packed
// (stb_rect_pack, Debian's libstb-dev) into one square atlas with empty gutters between them.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "hdrslam/io/mesh_ply.h"

namespace hdrslam {

enum class ChartMethod {
  kNormals,  // region growing over shared edges while the normal stays within max_chart_angle_deg of the chart's
  kAxes,     // the six axis directions: a chart is a connected set of triangles with the same dominant +-axis
};
const char* ToString(ChartMethod method);
ChartMethod ChartMethodFromString(const std::string& name);  // "normals", "axes"; throws naming the choices

struct MeshAtlasOptions {
  int size = 2048;                    // atlas edge, texels, [16, 16384]
  ChartMethod charts = ChartMethod::kNormals;
  // kNormals: a triangle joins a chart when its normal is within this angle of the chart's first triangle and of
  // its area-weighted mean normal (so within twice this of the projection normal: < 90, no triangle flips).
  double max_chart_angle_deg = 40.0;  // (0, 44]
  int gutter_texels = 2;              // empty texels on each side of a chart (filled by dilation), [1, 16]
  bool Check() const;                 // throws hdrslam::Error naming the field
};

struct MeshAtlas {
  int size = 0;
  double texel_m = 0.0;  // edge of one texel on the charts' planes, metres
  // Texture coordinates in texels: x to the right, y down (image rows), texel (i, j)'s centre at (i + 0.5, j + 0.5).
  // uv_vertices: one per (mesh vertex, chart) pair; corner c of triangle t uses uv_vertices[uv_index[t][c]].
  std::vector<Eigen::Vector2f> uv_vertices;
  std::vector<std::array<int, 3>> uv_index;  // per triangle
  std::vector<std::uint32_t> chart;          // per triangle
  std::size_t charts = 0;
  // Quality figures: the chart boundary's length (the seams: edges whose two triangles lie in different charts,
  // plus the mesh's own border), texel stretch (3D area / projected area of a triangle, >= 1, area-weighted mean
  // and largest), and the share of the atlas inside the projected triangles.
  double seam_length_m = 0.0, border_length_m = 0.0;
  double stretch_mean = 1.0, stretch_max = 1.0;
  double atlas_coverage = 0.0;
  int pack_attempts = 0;
  Eigen::Vector2f Uv(std::size_t triangle, int corner) const { return uv_vertices[uv_index[triangle][corner]]; }
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

// Charts, projects and packs `mesh`'s triangles. The texel size is the smallest (in 5% steps from an area
// estimate) at which every chart fits. An empty mesh gives an empty atlas of `size`.
MeshAtlas BuildMeshAtlas(const ColouredMesh& mesh, const MeshAtlasOptions& options);

}  // namespace hdrslam
