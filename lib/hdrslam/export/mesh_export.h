// hdrslam-export mesh: a surfel model -> OUTDIR/mesh.ply (a trimmed triangle mesh with per-vertex HDR colour,
// docs/formats.md "Mesh PLY") and OUTDIR/mesh_report.json, moved into place together at the end.
#pragma once

#include <atomic>
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hdrslam/export/mesh_atlas.h"
#include "hdrslam/export/mesh_colour.h"
#include "hdrslam/export/mesh_render.h"
#include "hdrslam/export/mesh_surface.h"
#include "hdrslam/export/mesh_texture.h"
#include "hdrslam/export/ply_export.h"

namespace hdrslam {

struct MeshExportOptions {
  bool overwrite = false;     // replace mesh.ply / mesh_report.json if they exist
  SurfelFilter filter;        // the surfels meshed (all by default)
  MeshSurfaceOptions surface;
  MeshColourOptions colour;
  std::size_t support_samples = 200000;  // area samples of the support check (far_area_fraction), >= 1
  // --texture SIZE: also mesh.obj + mesh.mtl + texture.exr + texture.png, an atlas of atlas.size texels a side.
  bool texture = false;
  MeshAtlasOptions atlas;
  MeshTextureOptions texture_fill;  // its colour options are replaced by `colour`
  // With texture: render_NNN.exr + render_NNN.png of the textured mesh from each pose (and renders.txt, TUM).
  std::vector<Eigen::Isometry3d> render_poses;
  Intrinsics render_intrinsics;  // required with render_poses
  MeshRenderOptions render;
  const std::atomic<bool>* stop = nullptr;  // set (SIGINT): stop between stages, leave nothing behind
  bool Check() const;
};

// The share of a mesh's area farther than `distance_m` from every surfel disc, estimated on `samples` points drawn
// uniformly by area (the bar: <= 1% at 1 cm).
double FarFromSurfelsAreaFraction(const ColouredMesh& mesh, const SurfelIndex& surfels, double distance_m,
                                  std::size_t samples);

struct MeshExportResult {
  std::size_t surfels_read = 0, surfels_kept = 0;
  MeshSurfaceResult surface;  // its mesh moved out after writing
  MeshColourResult colour;
  MeshAtlas atlas;         // with texture: its figures (the uv arrays moved out)
  MeshTexture texture;     // with texture: its counts (the images moved out)
  std::string texture_tonemap;
  std::size_t renders = 0;
  double atlas_s = 0.0, texture_s = 0.0, textured_files_s = 0.0;  // with texture: the stages' wall seconds
  double far_area_fraction = 0.0;  // of the written mesh, at trim_distance_m
  double trim_distance_m = 0.0;
  double seconds = 0.0;
  std::vector<std::filesystem::path> written;
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

// Meshes and colours the surfels of `model` that pass the filter, writes mesh.ply and mesh_report.json into
// OUTDIR (created if missing) all at once; existing targets are errors unless `overwrite`; on any error nothing
// is left behind. `mesh`, `atlas` and `texture`, if given, receive the written mesh, atlas and texture.
MeshExportResult ExportMesh(const std::filesystem::path& model, const std::filesystem::path& output_dir,
                            const MeshExportOptions& options, ColouredMesh* mesh = nullptr, MeshAtlas* atlas = nullptr,
                            MeshTexture* texture = nullptr);

}  // namespace hdrslam
