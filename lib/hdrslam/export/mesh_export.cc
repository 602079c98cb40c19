#include "hdrslam/export/mesh_export.h"

#include <spdlog/spdlog.h>

#include "hdrslam/export/model_export.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/interrupt.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace fs = std::filesystem;

bool MeshExportOptions::Check() const {
  filter.Check();
  surface.Check();
  colour.Check();
  HDRSLAM_CHECK_OPTION_GE(MeshExportOptions, support_samples, 1);
  return true;
}

double FarFromSurfelsAreaFraction(const ColouredMesh& mesh, const SurfelIndex& surfels, double distance_m,
                                  std::size_t samples) {
  const std::vector<MeshSample> points = SampleMeshByArea(mesh, samples, 7);
  if (points.empty()) return 0.0;
  std::vector<std::uint8_t> far(points.size());
  ParallelFor(0, points.size(), [&](std::size_t k) { far[k] = !surfels.AnyDiscWithin(points[k].position, distance_m); });
  std::size_t count = 0;
  for (std::uint8_t f : far) count += f;
  return static_cast<double>(count) / points.size();
}

std::string MeshExportResult::BriefReport() const {
  return fmt::format("{} of {} surfels meshed: {}; colour: {}; {:.3f}% of the area farther than {:.0f} mm from every "
                     "surfel; {:.2f} s", surfels_kept, surfels_read, surface.BriefReport(), colour.BriefReport(),
                     100.0 * far_area_fraction, 1e3 * trim_distance_m, seconds);
}

nlohmann::json MeshExportResult::ToJson() const {
  nlohmann::json files = nlohmann::json::array();
  for (const fs::path& path : written) files.push_back(path.filename().string());
  return {{"surfels_read", surfels_read},
          {"surfels_kept", surfels_kept},
          {"surface", surface.ToJson()},
          {"colour", {{"valid", colour.valid}, {"underexposed", colour.underexposed},
                      {"overexposed", colour.overexposed}, {"fallback", colour.fallback},
                      {"uncoloured", colour.uncoloured}, {"tonemap", colour.tonemap}}},
          {"far_area_fraction", far_area_fraction},
          {"seconds", seconds},
          {"files", files}};
}

MeshExportResult ExportMesh(const fs::path& model, const fs::path& output_dir, const MeshExportOptions& options,
                            ColouredMesh* mesh_out) {
  options.Check();
  const Timer timer;
  const std::vector<std::string> names = {"mesh.ply", "mesh_report.json"};
  const fs::path output = WithoutTrailingSeparators(output_dir);
  std::error_code ec;
  if (fs::exists(output, ec) && !fs::is_directory(output, ec)) ThrowFileError(output, "exists and is not a directory");
  for (const std::string& name : names) {
    ResolveOutputFile(output / name);
    CheckNotAnInput(output / name, {model}, OutputKind::kFile);
    CheckOverwrite(output / name, options.overwrite);
  }
  StagedDirectory staged(output);
  MeshExportResult result;
  SurfelPlyData surfels = ReadSurfelPly(model);
  result.surfels_read = surfels.size();
  FilterSurfels(options.filter, &surfels);
  result.surfels_kept = surfels.size();
  spdlog::info("{}: {} surfels, {} kept by the filter", model.string(), result.surfels_read, result.surfels_kept);
  ThrowIfInterrupted(options.stop);
  result.surface = MeshSurfels(surfels, options.surface);
  spdlog::info("mesh: {}", result.surface.BriefReport());
  ThrowIfInterrupted(options.stop);
  ColouredMesh& mesh = result.surface.mesh;
  const SurfelIndex index(surfels, 0.01);
  result.colour = ColourMesh(index, options.colour, &mesh);
  result.trim_distance_m = options.surface.trim_distance_m;
  result.far_area_fraction =
      FarFromSurfelsAreaFraction(mesh, index, options.surface.trim_distance_m, options.support_samples);
  if (mesh.triangles.empty()) spdlog::warn("{}: the mesh is empty (no surfel, or none supported)", model.string());
  mesh.comments = {"hdrslam-export mesh (docs/formats.md \"Mesh PLY\") of " + model.filename().string(),
                   fmt::format("voxel {} m, band {} voxels, trimmed at {} m from the surfels", options.surface.voxel_m,
                               options.surface.band_voxels, options.surface.trim_distance_m),
                   "red green blue: tonemap " + result.colour.tonemap +
                       "; invalid colours white (always overexposed) or black (always underexposed)",
                   "radiance_r radiance_g radiance_b: linear radiance, the model's scale; 0 where invalid"};
  ThrowIfInterrupted(options.stop);
  WriteColouredMeshPly(staged.partial() / "mesh.ply", mesh);
  for (const std::string& name : names) result.written.push_back(output / name);
  result.seconds = timer.ElapsedSeconds();
  WriteTextFileAtomic(staged.partial() / "mesh_report.json", result.ToJson().dump(2) + "\n");
  CommitExportFiles(staged.partial(), staged.target(), names);
  staged.MarkCommitted();
  if (mesh_out) *mesh_out = std::move(mesh);
  result.surface.mesh = ColouredMesh();
  return result;
}

}  // namespace hdrslam
