// Renderer benchmark (issue: simulator): the office scene at 640x480 with TUM fr1-like intrinsics
// (CameraInfo defaults), a few poses around the hint's start pose; frames/s (median of R runs of N frames)
// of the cached renderer and of the uncached baseline (direct lighting per pixel), and the bake time.
// Usage: render_bench [--frames N] [--runs R] [--threads T] [--quick]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

// A short arc around the start position, looking at the hint's target.
std::vector<Eigen::Isometry3d> Poses(const CameraPathHint& hint, int count) {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < count; ++i) {
    const double a = 2.0 * 3.14159265358979 * i / count;
    const Eigen::Vector3d offset(0.2 * std::cos(a), 0.1 * std::sin(a), 0.05 * std::sin(2 * a));
    poses.push_back(LookAt(hint.start + offset, hint.look_at, hint.up));
  }
  return poses;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

// Frames per second, median over `runs` runs of `frames` frames.
double MeasureFps(const Scene& scene, const ViewRenderer& renderer, const std::vector<Eigen::Isometry3d>& poses,
                  int frames, int runs) {
  RenderedView view;
  renderer.Render(scene, poses[0], &view);  // warm-up, allocates the buffers
  std::vector<double> fps;
  for (int r = 0; r < runs; ++r) {
    Timer timer;
    for (int f = 0; f < frames; ++f) renderer.Render(scene, poses[f % poses.size()], &view);
    fps.push_back(frames / timer.ElapsedSeconds());
  }
  return Median(fps);
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 20, runs = 5, threads = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) frames = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::max(0, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--quick")) frames = 4, runs = 1;
  }
  ConfigureLogging(-1);
  try {
    const SceneDescription description = BuiltinScene("office");
    SceneOptions cached_options, direct_options;
    cached_options.num_threads = direct_options.num_threads = threads;
    direct_options.cache_lighting = false;
    Timer bake_timer;
    const Scene cached(description, cached_options);
    const double bake_s = bake_timer.ElapsedSeconds();
    const Scene direct(description, direct_options);
    RenderOptions render_options;
    render_options.num_threads = threads;
    const CameraInfo camera;
    const ViewRenderer renderer(camera, render_options);
    const std::vector<Eigen::Isometry3d> poses = Poses(description.path, 8);

    std::printf("Render benchmark: office, %dx%d, fx %.1f, %d thread(s), median of %d run(s) x %d frames\n",
                camera.width, camera.height, camera.fx, ResolveThreadCount(threads), runs, frames);
    std::printf("bake (cache_texel_m %.3f): %.2f s\n\n", cached_options.cache_texel_m, bake_s);
    const double fps_cached = MeasureFps(cached, renderer, poses, frames, runs);
    const double fps_direct = MeasureFps(direct, renderer, poses, std::max(1, frames / 10), runs);
    std::printf("%-28s %10s %12s %8s\n", "renderer", "frames/s", "ms/frame", "vs ours");
    std::printf("%-28s %10.2f %12.2f %7.2fx\n", "cached lighting (ours)", fps_cached, 1000.0 / fps_cached, 1.0);
    std::printf("%-28s %10.2f %12.2f %7.2fx\n", "direct lighting (baseline)", fps_direct, 1000.0 / fps_direct,
                fps_direct / fps_cached);
    std::printf("\ntarget (>= 30 frames/s cached): %s\n", fps_cached >= 30.0 ? "MET" : "NOT MET");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "render_bench: %s\n", e.what());
    return 1;
  }
}
