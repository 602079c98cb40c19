// hdrslam-export mesh's flags (tools/export_mesh_cli.h).
#include "export_mesh_cli.h"

#include <spdlog/spdlog.h>

#include "hdrslam/export/tonemap.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/util/interrupt.h"
#include "tool_common.h"

namespace hdrslam {

void AddExportMeshCommand(CLI::App& app, ExportMeshCli& cli) {
  CLI::App* mesh = cli.command = app.add_subcommand(
      "mesh", "Triangle mesh of a surfel model: the surfel discs splatted into a sparse OpenVDB signed distance grid, "
              "its zero level set extracted (volumeToMesh) and trimmed to the surfels; per-vertex linear radiance, "
              "tonemapped colour, colour confidence and state. Writes OUTDIR/mesh.ply and OUTDIR/mesh_report.json "
              "together at the end, or nothing (docs/export.md \"Mesh\")");
  MeshExportOptions& o = cli.options;
  mesh->add_option("MODEL", cli.model, "Surfel PLY written by hdrslam-reconstruct")->required()
      ->check(CLI::ExistingFile);
  mesh->add_option("-o,--output", cli.output, "Output directory, created if missing")->required();
  mesh->add_flag("--overwrite", o.overwrite, "Replace mesh.ply and mesh_report.json if they exist");
  mesh->add_option("--voxel", o.surface.voxel_m, "Edge of the signed distance grid's voxels, metres")
      ->capture_default_str()->check(CLI::Range(0.0005, 0.5));
  mesh->add_option("--band", o.surface.band_voxels,
                   "Half-width of the band around each disc, along its normal, in voxels")
      ->capture_default_str()->check(CLI::Range(1.0, 16.0));
  mesh->add_option("--min-weight", o.filter.min_weight, "Mesh only surfels with weight (Keller confidence) >= this")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  mesh->add_option("--min-voxel-weight", o.surface.min_voxel_weight,
                   "Keep a vertex only if every corner of its grid cell has at least this summed splat weight")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  mesh->add_option("--trim", o.surface.trim_distance_m,
                   "Remove triangles with a vertex or the centroid farther than this from every surfel disc, metres")
      ->capture_default_str()->check(CLI::Range(1e-5, 1.0));
  mesh->add_option("--tonemap", cli.tonemap, "Tonemap of red green blue: exposure or reinhard (as the PLY export)")
      ->capture_default_str()->check(CLI::IsMember({"exposure", "reinhard"}));
  mesh->add_option("--percentile", o.colour.tonemap.percentile,
                   "Luminance percentile that is white (exposure) or L_white (reinhard)")
      ->capture_default_str()->check(CLI::Range(0.001, 100.0));
  mesh->add_option("--texture", cli.texture_size,
                   "Also write mesh.obj + mesh.mtl (map_Kd texture.png), texture.exr (linear R G B + valid mask) and "
                   "texture.png: an HDR atlas of SIZE x SIZE texels filled from the surfels")
      ->check(CLI::Range(16, 16384));
  mesh->add_option("--charts", cli.charts, "Atlas charts: normals (region growing) or axes (six axis directions)")
      ->capture_default_str()->check(CLI::IsMember({"normals", "axes"}));
  mesh->add_option("--chart-angle", o.atlas.max_chart_angle_deg,
                   "normals: largest angle between a triangle's normal and its chart's, degrees")
      ->capture_default_str()->check(CLI::Range(1.0, 44.0));
  mesh->add_option("--gutter", o.atlas.gutter_texels, "Empty texels around each chart, filled by dilation")
      ->capture_default_str()->check(CLI::Range(1, 16));
  mesh->add_option("--render-poses", cli.render_poses,
                   "With --texture: render the textured mesh from each pose of this TUM file (world_from_camera) to "
                   "render_NNN.exr (R G B linear, Z, valid) and render_NNN.png")
      ->check(CLI::ExistingFile);
  mesh->add_option("--camera", cli.camera, "camera.yaml of --render-poses (its pinhole; distortion is ignored)")
      ->check(CLI::ExistingFile);
}

int RunExportMesh(ExportMeshCli& cli) {
  MeshExportOptions& o = cli.options;
  o.colour.tonemap.op = TonemapOperatorFromString(cli.tonemap);
  o.texture = cli.texture_size > 0;
  if (o.texture) o.atlas.size = cli.texture_size;
  o.atlas.charts = ChartMethodFromString(cli.charts);
  o.texture_fill.dilate_texels = o.atlas.gutter_texels + 1;
  if (!cli.render_poses.empty()) {
    if (!o.texture) throw CLI::ValidationError("--render-poses", "needs --texture SIZE");
    if (cli.camera.empty()) throw CLI::RequiredError("--camera (with --render-poses)");
    const CameraInfo info = ReadCameraYaml(cli.camera);
    o.render_intrinsics = {info.width, info.height, static_cast<float>(info.fx), static_cast<float>(info.fy),
                           static_cast<float>(info.cx), static_cast<float>(info.cy)};
    for (const StampedPose& pose : ReadTumTrajectory(cli.render_poses)) o.render_poses.push_back(pose.world_from_camera);
  }
  cli.options.Check();
  cli.options.stop = InstallInterruptFlag();  // Ctrl-C: stop between stages, remove the partial output, exit 130
  const MeshExportResult result = RethrowNamingFile(
      cli.model, [&] { return ExportMesh(cli.model, cli.output, cli.options); }, FileNaming::kAllocationFailures);
  spdlog::info("{}", result.BriefReport());
  spdlog::info("wrote {}", cli.output.string());
  return 0;
}

}  // namespace hdrslam
