// hdrslam-evaluate mesh (tools/evaluate_mesh_cli.h).
#include "evaluate_mesh_cli.h"

#include "hdrslam/io/text_table.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

void AddEvaluateMeshCommand(CLI::App& app, EvaluateCli& cli) {
  CLI::App* mesh = cli.mesh = app.add_subcommand(
      "mesh", "A mesh of hdrslam-export mesh (in the truth's world frame) against the simulator's scene: distance to "
              "the true surface over points sampled by area, completeness of the seen surface, radiance error");
  ColourInputs& in = cli.colour;
  mesh->add_option("MESH", cli.first, "mesh.ply of hdrslam-export mesh")->required();
  mesh->add_option("--truth", in.truth, "The true scene: SCENE.yaml or builtin:NAME [default: SEQDIR/truth/scene.yaml]");
  mesh->add_option("--sequence", in.sequence, "The simulated recording (truth/, groundtruth.txt, camera.yaml)");
  mesh->add_option("--poses", in.poses, "True camera poses (TUM) for the seen surface [default: SEQDIR/groundtruth.txt]");
  mesh->add_option("--camera", in.camera_yaml, "camera.yaml of those poses [default: SEQDIR/camera.yaml]");
  mesh->add_option("--texel", in.texel_m, "Lighting cache spacing of the truth, metres [default: the recording's]")
      ->check(CLI::Range(1e-4, 10.0));
  mesh->add_option("--samples", cli.mesh_options.samples, "Points sampled uniformly by area")
      ->capture_default_str()->check(CLI::Range(1, 100000000));
  mesh->add_option("--radius", cli.mesh_options.completeness_radius_m,
                   "A seen voxel is covered by the mesh within this, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  mesh->add_option("--max-distance", cli.mesh_options.max_surface_distance_m,
                   "Samples farther than this from every true surface count at this distance, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  AddReportOutputs(mesh, cli);
}

EvaluationReport EvaluateMeshCommand(const EvaluateCli& cli) {
  if (cli.colour.truth.empty() && cli.colour.sequence.empty())
    throw CLI::RequiredError("--truth (or --sequence with a truth/)");
  const ColourInputs inputs = ColourInputsFromSequence(cli.colour);
  if (!inputs.poses.empty() && inputs.camera_yaml.empty()) throw CLI::RequiredError("--camera (with --poses)");
  cli.mesh_options.Check();
  const ColouredMesh mesh = ReadColouredMeshPly(cli.first);
  const Scene scene = ReadTruthScene(inputs);
  const std::optional<SeenSurface> seen = ReadSeenSurface(scene, inputs, cli.seen_options);
  const MeshEvaluation e = EvaluateMesh(scene, mesh, seen ? &*seen : nullptr, cli.mesh_options);
  if (e.samples > 0 && e.surface_outliers == e.samples)
    ThrowFileError(cli.first, "no sample lies near the true surface: is the mesh in the truth's world frame "
                              "(hdrslam-reconstruct --world groundtruth)?");
  EvaluationReport report;
  const std::vector<std::vector<std::string>> rows = {
      {"mesh", fmt::format("{} vertices ({} valid colour), {} triangles, {:.4f} m^2", e.vertices, e.valid_vertices,
                           e.triangles, e.area_m2)},
      {"distance to the truth median / p90", fmt::format("{:.2f} / {:.2f} mm", 1e3 * e.distance_median_m,
                                                          1e3 * e.distance_p90_m)},
      {"  mean, samples beyond --max-distance", fmt::format("{:.2f} mm, {} of {}", 1e3 * e.distance_mean_m,
                                                             e.surface_outliers, e.samples)},
      {"seen surface within --radius", e.has_seen_surface ? PercentCell(e.completeness.completeness) +
                                                                fmt::format(" of {:.3f} m^2", e.completeness.seen_area_m2)
                                                          : std::string("n/a (no poses)")},
      {"  to the triangles (point-to-triangle)", e.has_seen_surface
                                                   ? PercentCell(e.triangle_completeness.completeness)
                                                   : std::string("n/a (no poses)")},
      {"radiance error median / p90", e.radiance.evaluated ? PercentCell(e.radiance.median) + " / " +
                                                                 PercentCell(e.radiance.p90)
                                                           : std::string(kNotAvailableCell)},
      {"  evaluated / no surface / black", fmt::format("{} / {} / {}", e.radiance.evaluated, e.radiance.no_surface,
                                                       e.radiance.black)},
  };
  report.table = FormatTextTable({"metric", "value"}, rows);
  report.json = e.ToJson();
  report.json["mesh"] = cli.first.string();
  return report;
}

}  // namespace hdrslam
