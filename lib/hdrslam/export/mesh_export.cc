#include "hdrslam/export/mesh_export.h"

#include <spdlog/spdlog.h>

#include "hdrslam/export/model_export.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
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
  atlas.Check();
  texture_fill.Check();
  render.Check();
  HDRSLAM_CHECK(render_poses.empty() || texture, "MeshExportOptions: render_poses need texture (--texture SIZE)");
  HDRSLAM_CHECK(render_poses.empty() || (render_intrinsics.width > 0 && render_intrinsics.height > 0 &&
                                         render_intrinsics.fx > 0 && render_intrinsics.fy > 0),
                "MeshExportOptions: render_poses need render_intrinsics (--camera)");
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
  std::string textured;
  if (atlas.size > 0)
    textured = fmt::format("; atlas: {} ({:.2f} s); texture: {} ({:.2f} s, OBJ/EXR/PNG {:.2f} s){}",
                           atlas.BriefReport(), atlas_s, texture.BriefReport(), texture_s, textured_files_s,
                           renders ? fmt::format("; {} renders", renders) : std::string());
  return fmt::format("{} of {} surfels meshed: {}; colour: {}{}; {:.3f}% of the area farther than {:.0f} mm from "
                     "every surfel; {:.2f} s", surfels_kept, surfels_read, surface.BriefReport(), colour.BriefReport(),
                     textured, 100.0 * far_area_fraction, 1e3 * trim_distance_m, seconds);
}

nlohmann::json MeshExportResult::ToJson() const {
  nlohmann::json files = nlohmann::json::array();
  for (const fs::path& path : written) files.push_back(path.filename().string());
  nlohmann::json json = {{"surfels_read", surfels_read},
          {"surfels_kept", surfels_kept},
          {"surface", surface.ToJson()},
          {"colour", {{"valid", colour.valid}, {"underexposed", colour.underexposed},
                      {"overexposed", colour.overexposed}, {"fallback", colour.fallback},
                      {"uncoloured", colour.uncoloured}, {"tonemap", colour.tonemap}}},
          {"far_area_fraction", far_area_fraction},
          {"seconds", seconds},
          {"files", files}};
  if (atlas.size > 0) {
    json["atlas"] = atlas.ToJson();
    json["texture"] = texture.ToJson();
    json["texture"]["tonemap"] = texture_tonemap;
    json["renders"] = renders;
    json["seconds_atlas"] = atlas_s, json["seconds_texture"] = texture_s, json["seconds_textured_files"] = textured_files_s;
  }
  return json;
}

MeshExportResult ExportMesh(const fs::path& model, const fs::path& output_dir, const MeshExportOptions& options,
                            ColouredMesh* mesh_out, MeshAtlas* atlas_out, MeshTexture* texture_out) {
  options.Check();
  const Timer timer;
  std::vector<std::string> names = {"mesh.ply", "mesh_report.json"};
  if (options.texture) names.insert(names.end(), {"mesh.obj", "mesh.mtl", "texture.exr", "texture.png"});
  for (std::size_t i = 0; i < options.render_poses.size(); ++i)
    names.insert(names.end(), {fmt::format("render_{:03d}.exr", i), fmt::format("render_{:03d}.png", i)});
  if (!options.render_poses.empty()) names.push_back("renders.txt");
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
  MeshAtlas atlas;
  MeshTexture texture;
  if (options.texture) {
    Timer stage;
    atlas = BuildMeshAtlas(mesh, options.atlas);
    result.atlas_s = stage.ElapsedSeconds();
    spdlog::info("atlas: {}", atlas.BriefReport());
    ThrowIfInterrupted(options.stop);
    MeshTextureOptions fill = options.texture_fill;
    fill.colour = options.colour;
    stage.Restart();
    texture = FillMeshTexture(mesh, atlas, index, fill);
    result.texture_s = stage.ElapsedSeconds();
    const GlobalTonemap tonemap = TextureTonemap(texture, options.colour.tonemap);
    result.texture_tonemap = tonemap.Describe();
    spdlog::info("texture: {}; tonemap {}", texture.BriefReport(), result.texture_tonemap);
    ThrowIfInterrupted(options.stop);
    std::vector<std::string> comments = mesh.comments;
    comments[2] = "mesh.mtl's map_Kd texture.png: tonemap " + result.texture_tonemap +
                  "; texture.exr: linear radiance R G B and a valid mask";
    WriteTexturedObj(staged.partial() / "mesh.obj", staged.partial() / "mesh.mtl", mesh, atlas, "texture.png",
                     comments);
    WriteTextureExr(staged.partial() / "texture.exr", texture);
    WriteImage(staged.partial() / "texture.png", TonemapTexture(texture, tonemap));
    result.textured_files_s = stage.ElapsedSeconds() - result.texture_s;
    std::vector<StampedPose> stamped;
    for (std::size_t i = 0; i < options.render_poses.size(); ++i) {
      ThrowIfInterrupted(options.stop);
      const MeshRender render = RenderTexturedMesh(mesh, atlas, texture, options.render_poses[i],
                                                   options.render_intrinsics, options.render);
      WriteMeshRender(staged.partial() / fmt::format("render_{:03d}.exr", i),
                      staged.partial() / fmt::format("render_{:03d}.png", i), render, tonemap);
      stamped.push_back({static_cast<double>(i), options.render_poses[i]});
    }
    result.renders = stamped.size();
    if (!stamped.empty()) WriteTumTrajectory(staged.partial() / "renders.txt", stamped);
  }
  result.atlas = atlas;  // its figures; the arrays stay with `atlas`
  result.atlas.uv_vertices = {}, result.atlas.uv_index = {}, result.atlas.chart = {};
  result.texture = texture;
  result.texture.radiance = cv::Mat(), result.texture.state = cv::Mat();
  for (const std::string& name : names) result.written.push_back(output / name);
  result.seconds = timer.ElapsedSeconds();
  WriteTextFileAtomic(staged.partial() / "mesh_report.json", result.ToJson().dump(2) + "\n");
  CommitExportFiles(staged.partial(), staged.target(), names);
  staged.MarkCommitted();
  if (mesh_out) *mesh_out = std::move(mesh);
  result.surface.mesh = ColouredMesh();
  if (atlas_out) *atlas_out = std::move(atlas);
  if (texture_out) *texture_out = std::move(texture);
  return result;
}

}  // namespace hdrslam
