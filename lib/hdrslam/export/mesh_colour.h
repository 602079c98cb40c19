// Per-vertex HDR colour of the exported mesh from the surfels that explain each vertex, with the four-case rule of
// slam/hdr_colour.h carried over: invalid colour never averages into valid colour.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>
#include <string>

#include "hdrslam/export/surfel_index.h"
#include "hdrslam/export/tonemap.h"
#include "hdrslam/io/mesh_ply.h"

namespace hdrslam {

struct MeshColourOptions {
  // A surfel explains a vertex when the vertex lies within this distance of its disc (DistanceToSurfelDisc).
  // A vertex no disc is that near takes the nearest disc's colour within fallback_m. Metres.
  double explain_m = 0.005;
  double fallback_m = 0.02;
  TonemapOptions tonemap;  // red green blue; kLocal (an image operator) is replaced by kReinhard, as in the PLY export
  bool Check() const;
};

struct MeshColourResult {
  std::size_t valid = 0, underexposed = 0, overexposed = 0;  // vertices by color_state
  std::size_t fallback = 0;   // vertices coloured by the nearest disc beyond explain_m
  std::size_t uncoloured = 0; // vertices with no surfel within fallback_m (underexposed, black)
  std::string tonemap;        // the operator, as in the file's comment
  std::string BriefReport() const;
};

// Fills radiance, rgb, color_confidence and color_state of every vertex. Each surfel i explaining the vertex has
// the kernel k_i = exp(-|v - p_i|^2 / (2 r_i^2)) of its centre distance (fusion's splat footprint). If any is
// valid: radiance = sum k_i c_i L_i / sum k_i c_i over the valid ones only (c_i the colour confidence, fusion's
// weight), confidence = sum k_i c_i / sum k_i over them; else the vertex stays invalid, underexposed or
// overexposed by the larger summed k_i.
MeshColourResult ColourMesh(const SurfelIndex& surfels, const MeshColourOptions& options, ColouredMesh* mesh);

// The colour of one surface point by ColourMesh's rule (the vertices' and the texture's texels').
struct PointColour {
  std::uint8_t state = 1;            // SurfelPlyColourState
  Eigen::Vector3f radiance{0, 0, 0}; // linear; 0 unless valid
  float confidence = 0.0f;           // 0 unless valid
  std::uint8_t how = 2;              // 0 explained, 1 by the nearest disc within fallback_m, 2 no surfel near
};
PointColour ColourAtPoint(const SurfelIndex& surfels, const Eigen::Vector3f& point, const MeshColourOptions& options);

// The global operator of options (kLocal replaced by kReinhard) fixed by these valid luminances (reordered).
GlobalTonemap MeshTonemap(std::vector<double>& luminance, const TonemapOptions& options);

}  // namespace hdrslam
