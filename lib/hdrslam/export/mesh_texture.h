// The HDR texture of an exported mesh: every atlas texel whose centre falls in a projected triangle takes the
// colour of its 3D point from the surfels (ColourAtPoint: fusion's weights, invalid never averaged into valid),
// then the gutters are dilated so that bilinear filtering across a chart's border reads no empty texel. Written
// as texture.exr (linear R G B + a valid mask) and texture.png (tonemapped), with mesh.obj + mesh.mtl.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hdrslam/export/mesh_atlas.h"
#include "hdrslam/export/mesh_colour.h"
#include "hdrslam/export/surfel_index.h"

namespace hdrslam {

inline constexpr std::uint8_t kEmptyTexel = 255;  // outside every chart (and its dilated border)

struct MeshTexture {
  cv::Mat radiance;  // CV_32FC3 linear RGB, the model's scale; 0 where the state is not valid
  cv::Mat state;     // CV_8U SurfelPlyColourState per texel, kEmptyTexel where empty
  std::size_t covered = 0, valid = 0, underexposed = 0, overexposed = 0;  // texels inside the triangles
  std::size_t dilated = 0;  // texels of the gutters filled by dilation
  std::string BriefReport() const;
  nlohmann::json ToJson() const;
};

struct MeshTextureOptions {
  MeshColourOptions colour;
  int dilate_texels = 3;  // dilation passes (8-neighbourhood) into empty texels, >= 0; >= the gutter keeps no black
  int num_threads = 0;    // 0 = all hardware threads
  bool Check() const;
};

// Fills the atlas of `mesh`. A dilated texel takes the mean radiance of its valid neighbours if it has any, else
// the state of its invalid ones (overexposed if any is), so that the valid mask grows with the colour.
MeshTexture FillMeshTexture(const ColouredMesh& mesh, const MeshAtlas& atlas, const SurfelIndex& surfels,
                            const MeshTextureOptions& options);

// The global tonemap (MeshTonemap) fixed by the valid texels' luminance: the texture's and its renders'.
GlobalTonemap TextureTonemap(const MeshTexture& texture, const TonemapOptions& options);
// The texture as 8-bit RGB: valid texels through `tonemap`, overexposed white, underexposed and empty black.
cv::Mat TonemapTexture(const MeshTexture& texture, const GlobalTonemap& tonemap);

// texture.exr: float channels R, G, B (linear radiance; 0 where not valid) and "valid" (1 valid, 0 not). Atomic.
void WriteTextureExr(const std::filesystem::path& path, const MeshTexture& texture);
std::vector<std::string> TextureExrChannels();

// Wavefront OBJ (v, vt per (vertex, chart), vn, f v/vt/vn) naming `mtl_name` and its material; the MTL's map_Kd
// names `png_name`. vt = (x / size, 1 - y / size), the OBJ convention (v up). Both atomic.
void WriteTexturedObj(const std::filesystem::path& obj_path, const std::filesystem::path& mtl_path,
                      const ColouredMesh& mesh, const MeshAtlas& atlas, const std::string& png_name,
                      const std::vector<std::string>& comments);

}  // namespace hdrslam
