// Mesh export benchmark (issue 24 item 6): the simulated office (calib_data/bench/reconstruct_bench.yaml)
// reconstructed live with the map controller, its model meshed by `hdrslam-export mesh`'s library call in a child
// process (time and peak memory of that process alone), and the mesh's figures beside the surfel model's own:
// distance to the true surface over points sampled by area, completeness of the surface seen in >= 5 frames,
// radiance error after per-channel scale fits, the area farther than 1 cm from every surfel. Then a >= 2M-surfel
// model (the office model with every surfel split into --split discs covering it) for time and memory, and with
// --poisson the study's baseline, Open3D's screened Poisson (scripts/mesh_poisson.py, /usr/bin/python3).
// The export runs with --texture 2048 (the bar's); the textured mesh is rasterised at --views recorded poses and
// compared with the simulator's true radiance image (and the surfel model's own rendering beside it), for both
// chart methods (the atlas study: charts, seams, stretch).
// Usage: mesh_bench [CONFIG.yaml] [--frames N] [--voxel M] [--split K] [--texture SIZE] [--views N]
//                   [--poisson DEPTH]... [--model MODEL.ply] [--save-model PATH]
//        mesh_bench --mesh-only MODEL.ply OUTDIR VOXEL TEXTURE   (the child: one ExportMesh, prints its seconds)
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "bench_office.h"
#include "hdrslam/eval/mesh_evaluation.h"
#include "hdrslam/eval/model_evaluation.h"
#include "hdrslam/export/mesh_export.h"
#include "hdrslam/export/model_view.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/io/ply.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

struct ChildRun {
  int status = -1;
  double seconds = 0.0, cpu_s = 0.0, peak_mb = 0.0;
};

// Runs argv to completion; its wall time and peak resident memory (wait4's rusage: that process alone).
ChildRun RunChild(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const Timer timer;
  const pid_t pid = fork();
  if (pid == 0) {
    execv(argv[0], argv.data());
    std::perror(argv[0]);
    _exit(127);
  }
  ChildRun run;
  rusage usage{};
  int status = 0;
  if (pid > 0 && wait4(pid, &status, 0, &usage) == pid) {
    run.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
    run.peak_mb = usage.ru_maxrss / 1024.0;
    run.cpu_s = usage.ru_utime.tv_sec + usage.ru_stime.tv_sec + 1e-6 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  }
  run.seconds = timer.ElapsedSeconds();
  return run;
}

// Every surfel split into k x k discs tiling it (radius r / k, centres on a k x k grid in its plane): the same
// surface with k^2 times the surfels, for the large-model timing.
SurfelPlyData Split(const SurfelPlyData& in, int k) {
  SurfelPlyData out;
  out.Resize(in.size() * k * k);
  std::size_t o = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3f n(in.nx[i], in.ny[i], in.nz[i]);
    const Eigen::Vector3f u = n.unitOrthogonal(), v = n.cross(u);
    const float r = in.radius[i], step = 2.0f * r / k;
    for (int a = 0; a < k; ++a)
      for (int b = 0; b < k; ++b, ++o) {
        const Eigen::Vector3f p = Eigen::Vector3f(in.x[i], in.y[i], in.z[i]) + (-r + (a + 0.5f) * step) * u +
                                  (-r + (b + 0.5f) * step) * v;
        out.x[o] = p.x(), out.y[o] = p.y(), out.z[o] = p.z();
        out.nx[o] = n.x(), out.ny[o] = n.y(), out.nz[o] = n.z();
        out.radius[o] = r / k * 1.42f;  // the sub-square's circumscribed disc
        out.weight[o] = in.weight[i], out.color_confidence[o] = in.color_confidence[i];
        out.radiance_r[o] = in.radiance_r[i], out.radiance_g[o] = in.radiance_g[i], out.radiance_b[o] = in.radiance_b[i];
        out.red[o] = in.red[i], out.green[o] = in.green[i], out.blue[o] = in.blue[i];
        out.color_state[o] = in.color_state[i];
        out.exposure_min_ms[o] = in.exposure_min_ms[i], out.exposure_max_ms[o] = in.exposure_max_ms[i];
        out.last_seen[o] = in.last_seen[i];
      }
  }
  return out;
}

int MeshOnly(const fs::path& model, const fs::path& out, double voxel, int texture) {
  MeshExportOptions options;
  options.overwrite = true;
  options.surface.voxel_m = voxel;
  options.texture = texture > 0;
  if (texture > 0) options.atlas.size = texture;
  const MeshExportResult result = ExportMesh(model, out, options);
  std::printf("%s\n", result.BriefReport().c_str());
  return 0;
}

void PrintRow(const char* figure, const std::string& mesh, const std::string& surfels, const char* bar) {
  std::printf("  %-44s %-14s %-14s %s\n", figure, mesh.c_str(), surfels.c_str(), bar);
}
// Rendered radiance against the simulator's true image at the same poses: per pixel where both see a surface
// and the render's colour is valid, the error after per-channel scale fits (RadianceError, as for surfels).
struct RenderComparison {
  RadianceErrorResult error;
  double valid_fraction = 0.0;  // of the true image's surface pixels
};
struct ViewTruth {
  std::vector<Eigen::Vector3d> truth;
  ModelSamples samples;
  std::size_t surface_pixels = 0;
  void Add(const RenderedView& t, const cv::Mat& radiance, const cv::Mat& valid) {
    for (int y = 0; y < radiance.rows; ++y)
      for (int x = 0; x < radiance.cols; ++x) {
        if (t.depth_m.at<float>(y, x) <= 0) continue;
        ++surface_pixels;
        if (!valid.at<std::uint8_t>(y, x)) continue;
        const cv::Vec3f& e = radiance.at<cv::Vec3f>(y, x);
        const cv::Vec3f& g = t.radiance.at<cv::Vec3f>(y, x);
        truth.emplace_back(g[0], g[1], g[2]);
        samples.positions.emplace_back(0, 0, 0);
        samples.valid_colour.push_back(1);
        samples.radiance.emplace_back(e[0], e[1], e[2]);
      }
  }
  RenderComparison Result() const {
    RenderComparison r;
    r.error = RadianceError(truth, samples, ScaleFit::kPerChannel);
    r.error.errors = {};
    r.valid_fraction = surface_pixels ? static_cast<double>(truth.size()) / surface_pixels : 0.0;
    return r;
  }
};

Intrinsics ToIntrinsics(const CameraInfo& c) {
  return {c.width, c.height, static_cast<float>(c.fx), static_cast<float>(c.fy), static_cast<float>(c.cx),
          static_cast<float>(c.cy)};
}

RenderComparison CompareSurfelRenders(const Scene& scene, const SurfelPlyData& model,
                                      const std::vector<Eigen::Isometry3d>& poses, const CameraInfo& info) {
  const SurfelMap map = ToSurfelMap(model);
  const ViewRenderer renderer(info);
  ViewTruth views;
  for (const Eigen::Isometry3d& pose : poses) {
    const ModelView view = RenderModelView(map, pose, ToIntrinsics(info), ModelRenderOptions{});
    cv::Mat valid = view.state == static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
    views.Add(renderer.Render(scene, pose), view.radiance, valid);
  }
  return views.Result();
}

struct AtlasStudyRow {
  ChartMethod method;
  MeshAtlas atlas;
  double fill_s = 0.0;
  RenderComparison render;
};

// The atlas of `method` (its figures: charts, seams, stretch), the texture filled as the export does, and the
// rendered textured mesh scored against the truth at `poses`.
AtlasStudyRow StudyAtlas(const Scene& scene, const ColouredMesh& mesh, const SurfelIndex& index, int size,
                         ChartMethod method, const std::vector<Eigen::Isometry3d>& poses, const CameraInfo& info) {
  AtlasStudyRow row;
  row.method = method;
  MeshAtlasOptions options;
  options.size = size, options.charts = method;
  row.atlas = BuildMeshAtlas(mesh, options);
  const Timer timer;
  MeshTextureOptions fill;
  fill.dilate_texels = options.gutter_texels + 1;
  const MeshTexture texture = FillMeshTexture(mesh, row.atlas, index, fill);
  row.fill_s = timer.ElapsedSeconds();
  const ViewRenderer renderer(info);
  ViewTruth views;
  for (const Eigen::Isometry3d& pose : poses) {
    const MeshRender render = RenderTexturedMesh(mesh, row.atlas, texture, pose, ToIntrinsics(info));
    cv::Mat valid = render.state == static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
    views.Add(renderer.Render(scene, pose), render.radiance, valid);
  }
  row.render = views.Result();
  return row;
}

std::string Mm(double m) { return fmt::format("{:.2f} mm", 1e3 * m); }
std::string Pct(double f) { return fmt::format("{:.2f}%", 100.0 * f); }

}  // namespace
}  // namespace hdrslam

int main(int argc, char** argv) {
  using namespace hdrslam;
  ConfigureLogging(-1);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // lines in order with the children's
  if (argc == 6 && std::string(argv[1]) == "--mesh-only")
    return MeshOnly(argv[2], argv[3], std::atof(argv[4]), std::atoi(argv[5]));
  std::string config_path = hdrslam::testing::SourceDir() / "calib_data/bench/reconstruct_bench.yaml";
  std::string model_path, save_model;
  int frames = 0, split = 3, texture = 2048, render_views = 10;
  double voxel = MeshSurfaceOptions{}.voxel_m;
  std::vector<std::string> poisson_depths;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) frames = std::atoi(argv[++i]);
    else if (a == "--voxel" && i + 1 < argc) voxel = std::atof(argv[++i]);
    else if (a == "--split" && i + 1 < argc) split = std::atoi(argv[++i]);
    else if (a == "--texture" && i + 1 < argc) texture = std::atoi(argv[++i]);
    else if (a == "--views" && i + 1 < argc) render_views = std::atoi(argv[++i]);
    else if (a == "--model" && i + 1 < argc) model_path = argv[++i];
    else if (a == "--save-model" && i + 1 < argc) save_model = argv[++i];
    else if (a == "--poisson" && i + 1 < argc) poisson_depths.push_back(argv[++i]);
    else config_path = a;
  }
  bench::BenchConfig c = bench::ReadBenchConfig(config_path);
  if (frames > 0) c.frames = frames;
  const CameraInfo info = bench::BenchCamera(c.width, c.height);
  const auto camera = bench::MakeBenchCamera(c, info);
  std::vector<Eigen::Isometry3d> truth_poses;
  for (int i = 0; i < c.frames; ++i) truth_poses.push_back(camera->path().At(i / c.fps));
  const hdrslam::testing::TempDir dir;

  SurfelPlyData model;
  if (model_path.empty()) {
    const Timer timer;
    const auto slam = bench::MakeBenchSlam(c, *camera);
    for (int i = 0; i < c.frames; ++i) {
      const VirtualShot shot = camera->Capture(i / c.fps, slam->next_exposure_ms());  // the map controller
      slam->ProcessFrame(RgbdInputFromShot(shot, i, info));
    }
    model = ToSurfelPlyData(slam->map());
    model_path = (dir / "model.ply").string();
    WriteSurfelPly(model_path, model);
    if (!save_model.empty()) WriteSurfelPly(save_model, model);
    std::printf("office, %d frames, map controller: %zu surfels exported (reconstructed in %.0f s)\n", c.frames,
                model.size(), timer.ElapsedSeconds());
  } else {
    model = ReadSurfelPly(model_path);
  }
  const DepthNoiseOptions& depth = camera->options().depth;
  SeenSurfaceOptions seen_options;
  seen_options.min_depth_m = depth.min_range_m, seen_options.max_depth_m = depth.max_range_m;
  seen_options.max_incidence_deg = depth.max_incidence_deg;
  const SeenSurface seen = SampleSeenSurface(camera->scene(), info, truth_poses, seen_options);
  const ModelEvaluation surfels = EvaluateModel(camera->scene(), model, &seen);

  const std::string self = fs::canonical("/proc/self/exe").string();
  // The export without the texture first (the baseline), then with it, in the same run.
  const ChildRun plain = RunChild({self, "--mesh-only", model_path, (dir / "plain").string(), std::to_string(voxel), "0"});
  const ChildRun run = RunChild({self, "--mesh-only", model_path, (dir / "mesh").string(), std::to_string(voxel),
                                 std::to_string(texture)});
  if (run.status != 0 || plain.status != 0) return std::fprintf(stderr, "mesh_bench: the mesh export failed\n"), 1;
  const ColouredMesh mesh = ReadColouredMeshPly(dir / "mesh/mesh.ply");
  const MeshEvaluation m = EvaluateMesh(camera->scene(), mesh, &seen);
  const SurfelIndex index(model, 0.01);
  const double far = FarFromSurfelsAreaFraction(mesh, index, 0.01, 200000);
  std::printf("mesh at --voxel %.3f m: %s\n\n", voxel, m.BriefReport().c_str());
  std::printf("  %-44s %-14s %-14s %s\n", "figure", "mesh", "surfels", "bar (mesh)");
  PrintRow("distance to the true surface, median", Mm(m.distance_median_m), Mm(surfels.surface_distance_m.median),
           "<= 3 mm");
  PrintRow("distance to the true surface, p90", Mm(m.distance_p90_m), Mm(surfels.surface_distance_p90_m), "<= 10 mm");
  PrintRow("seen surface (>= 5 frames) within 1 cm", Pct(m.completeness.completeness),
           Pct(surfels.geometry_completeness.completeness), ">= 98%");
  PrintRow("  to the triangles (point-to-triangle)", Pct(m.triangle_completeness.completeness), "-", ">= 98%");
  PrintRow("radiance error, median (per-channel scales)", Pct(m.radiance.median), Pct(surfels.radiance.median),
           "<= 3%");
  PrintRow("radiance error, p90", Pct(m.radiance.p90), Pct(surfels.radiance.p90), "");
  PrintRow("area farther than 1 cm from every surfel", Pct(far), "-", "<= 1%");
  PrintRow("export time (child process, wall)", fmt::format("{:.1f} s", run.seconds), "-", "<= 30 s");
  PrintRow("  its CPU time (user + system)", fmt::format("{:.1f} s", run.cpu_s), "-", "");
  PrintRow("export peak memory (child process)", fmt::format("{:.0f} MB", run.peak_mb), "-", "<= 2048 MB");
  PrintRow("  without the texture: wall / CPU / peak", fmt::format("{:.1f} s", plain.seconds),
           fmt::format("{:.1f} s CPU", plain.cpu_s), fmt::format("{:.0f} MB", plain.peak_mb).c_str());
  std::vector<Eigen::Isometry3d> view_poses;
  for (int v = 0; v < render_views; ++v) view_poses.push_back(truth_poses[(2 * v + 1) * truth_poses.size() / (2 * render_views)]);
  const RenderComparison surfel_render = CompareSurfelRenders(camera->scene(), model, view_poses, info);
  std::vector<AtlasStudyRow> study;
  if (texture > 0) {
    for (ChartMethod method : {ChartMethod::kNormals, ChartMethod::kAxes})
      study.push_back(StudyAtlas(camera->scene(), mesh, index, texture, method, view_poses, info));
    const RenderComparison& r = study.front().render;
    PrintRow("render at recorded poses, error median", Pct(r.error.median), Pct(surfel_render.error.median),
             "<= 3%");
    PrintRow("  p90", Pct(r.error.p90), Pct(surfel_render.error.p90), "");
    PrintRow("  true surface pixels drawn, valid colour", Pct(r.valid_fraction), Pct(surfel_render.valid_fraction), "");
  }
  std::printf("  (surfel distances: surfels within 5 cm of the truth; %zu farther. Mesh distances: area samples, "
              "%zu of %zu beyond 5 cm counted at 5 cm.)\n\n", surfels.surface_outliers, m.surface_outliers, m.samples);

  if (!study.empty()) {
    std::printf("atlas study (%d views at recorded poses; texture %dx%d):\n", render_views, texture, texture);
    for (const AtlasStudyRow& row : study)
      std::printf("  %-8s %s; fill %.1f s; rendered radiance error median %s, p90 %s\n", ToString(row.method),
                  row.atlas.BriefReport().c_str(), row.fill_s, Pct(row.render.error.median).c_str(),
                  Pct(row.render.error.p90).c_str());
    std::printf("\n");
  }
  if (split > 1) {
    const SurfelPlyData dense = Split(model, split);
    WriteSurfelPly(dir / "dense.ply", dense);
    const ChildRun big = RunChild({self, "--mesh-only", (dir / "dense.ply").string(), (dir / "dense").string(),
                                   std::to_string(voxel), std::to_string(texture)});
    const ColouredMesh dense_mesh = ReadColouredMeshPly(dir / "dense/mesh.ply");
    const MeshEvaluation d = EvaluateMesh(camera->scene(), dense_mesh, &seen);
    std::printf("dense model (every surfel split %dx%d): %zu surfels: export %.1f s (CPU %.1f s), peak %.0f MB; %s\n\n",
                split, split, dense.size(), big.seconds, big.cpu_s, big.peak_mb, d.BriefReport().c_str());
  }
  if (!poisson_depths.empty()) {
    const std::string script = (hdrslam::testing::SourceDir() / "scripts/mesh_poisson.py").string();
    for (const std::string& depth_arg : poisson_depths) {
      const ChildRun p = RunChild({"/usr/bin/python3", script, model_path, (dir / "poisson.ply").string(), "--depth", depth_arg});
      if (p.status != 0) {
        std::printf("poisson depth %s: failed (python3-open3d missing?)\n", depth_arg.c_str());
        continue;
      }
      const PlyMesh raw = ReadPlyMesh(dir / "poisson.ply");
      ColouredMesh pm;
      pm.positions.reserve(raw.vertices.size());
      for (const Eigen::Vector3d& v : raw.vertices) pm.positions.push_back(v.cast<float>());
      pm.ResizeVertices(pm.positions.size());
      pm.triangles = raw.triangles;
      pm.color_state.assign(pm.vertex_count(), 1);  // no colour: the radiance error is n/a
      const MeshEvaluation e = EvaluateMesh(camera->scene(), pm, &seen);
      std::printf("Open3D Poisson depth %s (+5%% density trim): %.1f s (CPU %.1f s), peak %.0f MB; far from surfels %s; "
                  "%s\n", depth_arg.c_str(), p.seconds, p.cpu_s, p.peak_mb, Pct(FarFromSurfelsAreaFraction(pm, index, 0.01, 200000)).c_str(),
                  e.BriefReport().c_str());
    }
  }
  return 0;
}
