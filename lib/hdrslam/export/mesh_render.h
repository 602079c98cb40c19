// A CPU rasteriser for the textured export mesh (hdrslam-export mesh --texture --render-poses, and mesh_bench's
// render bar): z-buffered triangles, perspective-correct texture coordinates, bilinear lookups of the HDR atlas
// that read only valid texels (invalid colour never blends into valid). Renders linear radiance (EXR) and PNG.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "hdrslam/export/mesh_atlas.h"
#include "hdrslam/export/mesh_texture.h"
#include "hdrslam/geometry/intrinsics.h"

namespace hdrslam {

struct MeshRenderOptions {
  float near_m = 0.05f;  // triangles with a vertex nearer along the optical axis are not drawn, metres (> 0)
  float far_m = 1000.0f; // nor those with all vertices farther (> near_m)
  int num_threads = 0;   // 0 = all hardware threads; rows are split among them
  bool Check() const;
};

struct MeshRender {
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  cv::Mat radiance;  // CV_32FC3 linear RGB; 0 where not valid or empty
  cv::Mat depth;     // CV_32F metres along the optical axis; 0 where empty
  cv::Mat state;     // CV_8U SurfelPlyColourState of the texels read, kEmptyTexel where no triangle is seen
};

// Renders `mesh` with `atlas`'s texture coordinates and `texture` from `world_from_camera` into `intrinsics`
// (pixel centres at integers; a pixel is covered when its centre lies inside a triangle, top-left rule free:
// a centre on a shared edge may be drawn by both, the nearer wins).
MeshRender RenderTexturedMesh(const ColouredMesh& mesh, const MeshAtlas& atlas, const MeshTexture& texture,
                              const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
                              const MeshRenderOptions& options = {});

// render_NNN.exr (R G B linear, Z, valid; the pose as header attributes) and render_NNN.png (valid radiance
// through `tonemap`, overexposed white, underexposed and empty black). Both atomic.
void WriteMeshRender(const std::filesystem::path& exr_path, const std::filesystem::path& png_path,
                     const MeshRender& render, const GlobalTonemap& tonemap);

}  // namespace hdrslam
