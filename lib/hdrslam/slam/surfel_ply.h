// The surfel model as PLY (docs/formats.md "Surfel PLY"): the one output of hdrslam-reconstruct that viewers
// (MeshLab, CloudCompare, Open3D) open, and that hdrslam-export / -evaluate read back.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "hdrslam/slam/surfel_map.h"

namespace hdrslam {

// color_state values of the PLY (not the c4 encoding of HdrColour).
enum class SurfelPlyColourState : std::uint8_t { kValid = 0, kUnderexposed = 1, kOverexposed = 2 };

// The vertex properties, one array each, all of size().
struct SurfelPlyData {
  std::vector<float> x, y, z;                        // world frame, metres
  std::vector<float> nx, ny, nz;                     // unit normal
  std::vector<float> radius;                         // metres
  std::vector<float> weight;                         // Keller's confidence
  std::vector<float> color_confidence;               // c1 decoded; 0 where invalid
  std::vector<float> radiance_r, radiance_g, radiance_b;  // linear, map scale; 0 where invalid
  std::vector<std::uint8_t> red, green, blue;        // tonemapped sRGB preview
  std::vector<std::uint8_t> color_state;             // SurfelPlyColourState
  std::vector<float> exposure_min_ms, exposure_max_ms;  // c2, c3 decoded; 0 where valid
  std::vector<std::uint32_t> last_seen;              // frame index
  std::vector<std::string> comments;                 // the header's comment lines, without "comment "

  std::size_t size() const { return x.size(); }
  void Resize(std::size_t n);
  void Compact(const std::vector<std::uint8_t>& keep);  // keeps the vertices whose flag is set, in order
};

struct SurfelPlyOptions {
  bool all = false;         // write every surfel, not only the confident ones
  float min_weight = 10.0f; // unless `all`: only surfels with weight >= min_weight
  // The preview tonemap: radiance x scale, scale chosen so that this percentile of the written valid surfels'
  // luminance maps to 1, then clipped and sRGB-encoded.
  double preview_percentile = 99.0;  // (0, 100]
  bool Check() const;  // throws hdrslam::Error naming the field
};

struct SurfelPlyWriteResult {
  std::size_t written = 0;       // vertices in the file
  std::size_t valid = 0, underexposed = 0, overexposed = 0;  // of those, by color_state
  double preview_scale = 1.0;    // radiance (map scale) x this = linear preview value (1 = white)
  double valid_fraction() const { return written ? static_cast<double>(valid) / written : 0.0; }
  std::string BriefReport() const;
};

// Converts the surfels that pass the filter (order kept).
SurfelPlyData ToSurfelPlyData(const SurfelMap& map, const SurfelPlyOptions& options = {},
                              SurfelPlyWriteResult* result = nullptr);
// Writes binary little-endian PLY atomically (a reader sees the previous file or the complete new one).
SurfelPlyWriteResult WriteSurfelPly(const std::filesystem::path& path, const SurfelMap& map,
                                    const SurfelPlyOptions& options = {});
// Writes already converted data (red/green/blue as given).
void WriteSurfelPly(const std::filesystem::path& path, const SurfelPlyData& data);

// Reads a file of exactly this layout (comments may vary); throws hdrslam::Error naming the file (and the
// header line) for any other header, truncated data, or a color_state outside 0..2.
SurfelPlyData ReadSurfelPly(const std::filesystem::path& path);

// The surfel map of a read file (hdrslam-export renders it): colours re-encoded from the decoded fields
// (a file written by WriteSurfelPly gives back the same 16-bit codes); `created` is set to `last_seen`.
SurfelMap ToSurfelMap(const SurfelPlyData& data);

// The header's lines after `format` and `comment`s: element and properties, in order, without end_header.
std::vector<std::string> SurfelPlyPropertyLines(std::size_t vertex_count);

}  // namespace hdrslam
