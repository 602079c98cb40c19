// The surfel model re-exported for other tools (MeshLab, CloudCompare, Open3D): standard vertex properties
// (x y z, nx ny nz, red green blue) with the tonemapped colour, plus the linear HDR radiance and the colour's
// confidence and state as extra float/uchar properties; filtered by confidence, colour state and a box.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hdrslam/export/tonemap.h"
#include "hdrslam/io/ply.h"
#include "hdrslam/slam/surfel_ply.h"

namespace hdrslam {

// Which surfels of a model an export keeps (all conditions must hold).
struct SurfelFilter {
  float min_weight = 0.0f;       // Keller's confidence (PLY `weight`), >= 0
  float min_confidence = 0.0f;   // colour confidence (c1, PLY `color_confidence`); > 0 drops every invalid colour
  bool keep_valid = true;        // colour states kept
  bool keep_underexposed = true;
  bool keep_overexposed = true;
  std::optional<std::array<Eigen::Vector3f, 2>> box;  // world-frame min and max corner, metres; none = no crop
  bool Check() const;
  bool Keeps(const SurfelPlyData& data, std::size_t i) const;
};

// Keeps the surfels the filter accepts (order kept); `data` is compacted in place, comments kept.
void FilterSurfels(const SurfelFilter& filter, SurfelPlyData* data);

struct PlyExportOptions {
  TonemapOptions tonemap;  // kLocal is an image operator: the PLY then uses kReinhard (the result says so)
  PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian;
  bool Check() const;
};

struct PlyExportResult {
  std::size_t written = 0;
  std::size_t valid = 0, underexposed = 0, overexposed = 0;
  std::string tonemap;  // the operator and its parameters, as in the file's comment
  std::string BriefReport() const;
};

// Writes `data` (already filtered) atomically in the export layout of docs/formats.md "Exported PLY".
PlyExportResult WriteExportPly(const std::filesystem::path& path, const SurfelPlyData& data,
                               const PlyExportOptions& options);

}  // namespace hdrslam
