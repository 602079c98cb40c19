// The benchmarks' simulated office (calib_data/bench/reconstruct_bench.yaml): its configuration, the camera at a
// given size, the synthetic source's virtual camera on its hand-held path, and a rendered shot as pipeline input.
// Shared by reconstruct_bench (end to end) and stage_bench (Google Benchmark, per stage), so both measure the
// same frames.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/pipeline.h"
#include "support/test_support.h"

namespace hdrslam::bench {

struct BenchConfig {
  std::string scene = "office", response = "gamma-knee", vignetting = "builtin";
  int width = 640, height = 480, frames = 300, seed = 7, runs = 3;
  double fps = 30, texel_m = 0.01, min_exposure_ms = 0.1, max_exposure_ms = 33, fixed_exposure_ms = 8;
};

// Exits with a message naming the file if it cannot be read.
inline BenchConfig ReadBenchConfig(const std::string& path) {
  BenchConfig c;
  cv::FileStorage fs(path, cv::FileStorage::READ);
  if (!fs.isOpened()) {
    std::fprintf(stderr, "%s: cannot read the benchmark configuration\n", path.c_str());
    std::exit(1);
  }
  fs["scene"] >> c.scene;
  fs["response"] >> c.response;
  fs["vignetting"] >> c.vignetting;
  c.width = static_cast<int>(fs["width"]);
  c.height = static_cast<int>(fs["height"]);
  c.frames = static_cast<int>(fs["frames"]);
  c.seed = static_cast<int>(fs["path_seed"]);
  c.runs = static_cast<int>(fs["throughput_runs"]);
  c.fps = static_cast<double>(fs["fps"]);
  c.texel_m = static_cast<double>(fs["texel_m"]);
  c.min_exposure_ms = static_cast<double>(fs["min_exposure_ms"]);
  c.max_exposure_ms = static_cast<double>(fs["max_exposure_ms"]);
  c.fixed_exposure_ms = static_cast<double>(fs["fixed_exposure_ms"]);
  return c;
}

// The benchmarks' camera at a size: testing::ScaledCamera (a Kinect-like pinhole, fx = 525 at 640 wide).
inline CameraInfo BenchCamera(int width, int height) { return testing::ScaledCamera(width, height); }

inline std::unique_ptr<VirtualCamera> MakeBenchCamera(const BenchConfig& c, const CameraInfo& camera) {
  SyntheticSourceOptions options;
  options.scene = c.scene;
  options.response = c.response;
  options.vignetting = c.vignetting;
  options.camera.camera = camera;
  options.camera.seed = static_cast<std::uint64_t>(c.seed);
  options.camera.limits.min_exposure_ms = c.min_exposure_ms;
  options.camera.limits.max_exposure_ms = c.max_exposure_ms;
  options.path.kind = PathKind::kHandheld;
  options.path.seed = static_cast<std::uint64_t>(c.seed);
  options.path.duration_s = (c.frames + 1) / c.fps;
  options.frame_rate_hz = c.fps;
  options.scene_options.cache_texel_m = c.texel_m;
  return MakeVirtualCamera(options);
}

// The pipeline with default options for `camera` (its true CRF and vignetting), starting at the path's first pose
// and the configuration's fixed exposure.
inline std::unique_ptr<DenseSlam> MakeBenchSlam(const BenchConfig& c, const VirtualCamera& camera) {
  SlamOptions options;
  options.initial_exposure_ms = c.fixed_exposure_ms;
  auto slam = std::make_unique<DenseSlam>(camera.options().camera, camera.response().ToInverseResponse(),
                                          camera.vignetting(), options);
  slam->SetFirstPose(camera.path().At(0.0));
  return slam;
}

}  // namespace hdrslam::bench
