// hdrslam-export's main job: a surfel model (model.ply of hdrslam-reconstruct) -> a filtered, tonemapped PLY,
// multi-channel EXR renders and PNG previews in one output directory, all renamed into place together at the end.
#pragma once

#include <atomic>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hdrslam/export/model_view.h"
#include "hdrslam/export/ply_export.h"
#include "hdrslam/export/tonemap.h"
#include "hdrslam/geometry/intrinsics.h"

namespace hdrslam {

struct ExportOptions {
  bool write_ply = true;       // OUTDIR/model.ply
  bool write_exr = true;       // OUTDIR/view_NNN.exr
  bool write_previews = true;  // OUTDIR/view_NNN_{OP,saturation,confidence}.png
  bool overwrite = false;      // replace existing output files (otherwise each one is an error)
  SurfelFilter filter;
  TonemapOptions tonemap;
  PlyEncoding ply_encoding = PlyEncoding::kBinaryLittleEndian;
  ExrPixelType exr_type = ExrPixelType::kHalf;
  ModelRenderOptions render;
  // Views (renders and previews): the poses of `poses_file` (TUM, camera-to-world), else `poses`, else an orbit.
  std::filesystem::path poses_file;
  std::vector<Eigen::Isometry3d> poses;
  OrbitOptions orbit;
  Intrinsics intrinsics{640, 480, 525.0f, 525.0f, 319.5f, 239.5f};
  // A second model of the same scene (e.g. the LDR baseline): view_NNN_ldr_hdr.png shows it beside this one.
  std::filesystem::path compare_model;
  // Set (e.g. by SIGINT, InstallInterruptFlag) to stop at the next view: ExportModel then throws Interrupted and,
  // as on any error, leaves nothing behind.
  const std::atomic<bool>* stop = nullptr;
  bool Check() const;
};

struct ExportResult {
  std::size_t surfels_read = 0, surfels_kept = 0;
  std::optional<PlyExportResult> ply;
  int views = 0;
  std::vector<std::filesystem::path> written;  // every file, in the order written
  std::string BriefReport() const;
};

// The file names the export writes for view k (no directory).
std::string ViewFileName(int view, const std::string& suffix);

// Moves the files `names` of a staged export's `partial` directory into `output`, all at once where the file system
// allows (the files OUTDIR already holds are kept); else one by one (docs/export.md "Outputs, bad input and crash
// safety"). Shared by every hdrslam-export subcommand that writes into OUTDIR.
void CommitExportFiles(const std::filesystem::path& partial, const std::filesystem::path& output,
                       const std::vector<std::string>& names);

// Reads `model` (docs/formats.md "Surfel PLY"), writes the asked-for outputs into OUTDIR.partial/ and moves them
// into `output_dir` (created if missing) all at once (docs/export.md "Outputs, bad input and crash safety"). Before
// anything is read, every target that exists is an error naming it unless `overwrite`; on any error nothing is
// left behind.
ExportResult ExportModel(const std::filesystem::path& model, const std::filesystem::path& output_dir,
                         const ExportOptions& options);

}  // namespace hdrslam
