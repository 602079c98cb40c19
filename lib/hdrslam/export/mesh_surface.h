// The surface of a surfel model as a triangle mesh, the approach of VDBFusion (Vizzo et al. 2022): the surfel discs
// are splatted into a sparse OpenVDB grid as a confidence-weighted signed distance along each surfel's normal,
// within a narrow band around each disc, and openvdb::tools::volumeToMesh extracts the zero level set. Nothing is
// extracted where no surfel splatted (the band ends there), and the mesh is trimmed to the surfels' support, so
// no surface is invented far from surfels (docs/export.md "Mesh").
#pragma once

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "hdrslam/io/mesh_ply.h"
#include "hdrslam/slam/surfel_ply.h"

namespace hdrslam {

struct MeshSurfaceOptions {
  double voxel_m = 0.005;      // edge of the signed distance grid's voxels, metres (0.0005 .. 0.5)
  // The band's half-width along a surfel's normal, voxels: the signed distance is kept within +-band_voxels
  // voxel_m of each disc, and a disc reaches voxel centres within its radius + half a voxel in its plane.
  double band_voxels = 2.0;    // 1 .. 16
  // A mesh vertex is kept only if all 8 corners of its grid cell carry at least this summed splat weight
  // (the surfels' confidence times the in-plane kernel); corners no surfel reached never count.
  double min_voxel_weight = 0.0;
  // Trim: a triangle is removed when one of its vertices or its centroid lies farther than this from every
  // surfel disc (DistanceToSurfelDisc). Metres, > 0.
  double trim_distance_m = 0.01;
  bool Check() const;  // throws hdrslam::Error naming the field
};

struct MeshSurfaceResult {
  ColouredMesh mesh;                    // positions, unit normals (area-weighted) and triangles; colours unset
  std::size_t surfels = 0;              // splatted
  std::size_t active_voxels = 0;
  std::size_t raw_vertices = 0, raw_triangles = 0;  // volumeToMesh's output (quads split in two)
  std::size_t unsupported_triangles = 0;  // removed: a vertex in a cell with a corner below min_voxel_weight
  std::size_t trimmed_triangles = 0;      // removed: farther than trim_distance_m from every surfel
  std::size_t vertices = 0, triangles = 0;  // of the mesh returned (kept when the mesh is moved out)
  double area_m2 = 0.0;
  double splat_s = 0.0, extract_s = 0.0, trim_s = 0.0;
  std::string BriefReport() const;
  nlohmann::json ToJson() const;  // all but the mesh
};

// Meshes `surfels` (every surfel given is splatted; filter before). An empty model gives an empty mesh.
MeshSurfaceResult MeshSurfels(const SurfelPlyData& surfels, const MeshSurfaceOptions& options = {});

}  // namespace hdrslam
