// Scaling benchmark (issue 6): how the pipeline's cost and memory follow the map's size, and whether the map
// follows the mapped area or the sequence's length.
//  1. Map growth: the benchmark office (calib_data/bench/reconstruct_bench.yaml) run through DenseSlam for
//     `--frames N` frames at 320x240; the map is then grown to 1e6, 3e6 and 1e7 surfels with copies of itself
//     lifted 100 m, 200 m, ... above the room (out of every view, as a larger mapped area would be), and the next
//     frame's FuseFrame (on a copy of the map, not timed) and PredictView are timed on each: minimum of
//     `--repeat R`. Printed: surfels, in view, ms per stage, map bytes, peak resident memory.
//  2. Revisits: `--long-frames L` frames (default 5000) of the office's hand-held path, which wanders around one
//     spot keeping the room's centre in view, at 320x240; the surfel count and frames/s every `--every K` frames.
//     No duplicate surfels on revisits means the count levels off once the room is mapped.
// Usage: scaling_bench [CONFIG.yaml] [--frames N] [--repeat R] [--long-frames L] [--every K] [--skip-growth]
//                      [--skip-long]
#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bench_office.h"
#include "hdrslam/slam/fusion.h"
#include "hdrslam/slam/pipeline.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/tracking.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

double PeakMemoryMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

// `base` repeated until the map holds at least `target` surfels, copy k lifted by 100 k metres.
SurfelMap Grown(const SurfelMap& base, std::size_t target) {
  SurfelMap map = base;
  map.Reserve(target + base.size());
  for (int copy = 1; map.size() < target; ++copy)
    for (std::size_t i = 0; i < base.size() && map.size() < target; ++i) {
      Surfel s = base.Get(i);
      s.position.z() += 100.0f * copy;
      map.Add(s);
    }
  return map;
}

void MapGrowth(const bench::BenchConfig& config, int frames, int repeat) {
  bench::BenchConfig c = config;
  c.frames = frames + 1;
  const CameraInfo info = bench::BenchCamera(c.width / 2, c.height / 2);
  const auto camera = bench::MakeBenchCamera(c, info);
  const auto slam_owner = bench::MakeBenchSlam(c, *camera);
  DenseSlam& slam = *slam_owner;
  for (int i = 0; i < frames; ++i)
    slam.ProcessFrame(RgbdInputFromShot(camera->Capture(i / c.fps, c.fixed_exposure_ms), i, info));
  const RgbdInput next = RgbdInputFromShot(camera->Capture(frames / c.fps, c.fixed_exposure_ms), frames, info);
  const SlamOptions& used = slam.options();
  const Preprocessor preprocessor(info, camera->response().ToInverseResponse(), camera->vignetting(), used.preprocess);
  const Frame frame = preprocessor.Process(next);
  const TrackingResult tracked = TrackFrame(frame, slam.prediction(), slam.world_from_camera(), used.tracking);

  std::printf("1. map growth at %dx%d: the office after %d frames, grown with out-of-view copies; min of %d\n",
              info.width, info.height, frames, repeat);
  std::printf("%12s %10s %10s %11s %11s %10s %12s\n", "surfels", "in view", "fuse ms", "predict ms", "fuse+pred",
              "map MiB", "peak RSS MiB");
  std::vector<std::size_t> targets = {slam.map().size()};
  for (std::size_t t : {std::size_t{1000000}, std::size_t{3000000}, std::size_t{10000000}})
    if (t > slam.map().size()) targets.push_back(t);
  double first_total = 0.0;
  for (std::size_t target : targets) {
    const SurfelMap grown = Grown(slam.map(), target);
    double fuse_ms = 1e30, predict_ms = 1e30;
    ModelPrediction prediction;
    Fuser fuser(used.fusion);
    ViewPredictor predictor(used.prediction);
    for (int r = 0; r < repeat; ++r) {
      SurfelMap map = grown;
      Timer timer;
      fuser.Fuse(frame, tracked.world_from_camera, frame.index, &map);
      fuse_ms = std::min(fuse_ms, timer.ElapsedSeconds() * 1e3);
      timer.Restart();
      predictor.Predict(map, tracked.world_from_camera, slam.intrinsics(), frame.index, &prediction);
      predict_ms = std::min(predict_ms, timer.ElapsedSeconds() * 1e3);
    }
    if (first_total == 0.0) first_total = fuse_ms + predict_ms;
    std::printf("%12zu %10d %10.2f %11.2f %6.2f (x%.2f) %10.1f %12.0f\n", grown.size(), prediction.surfels_in_view,
                fuse_ms, predict_ms, fuse_ms + predict_ms, (fuse_ms + predict_ms) / first_total,
                grown.bytes() / 1048576.0, PeakMemoryMib());
  }
  std::printf("(x: fuse+predict relative to the first row; the surfels in view stay the same)\n\n");
}

void Revisits(const bench::BenchConfig& config, int frames, int every) {
  bench::BenchConfig c = config;
  c.frames = frames;
  const CameraInfo info = bench::BenchCamera(c.width / 2, c.height / 2);
  const auto camera = bench::MakeBenchCamera(c, info);
  const auto slam_owner = bench::MakeBenchSlam(c, *camera);
  DenseSlam& slam = *slam_owner;
  std::printf("2. revisits at %dx%d: %d frames (%.0f s) of the hand-held path around one spot in the office\n",
              info.width, info.height, frames, frames / c.fps);
  std::printf("%8s %12s %14s %10s %9s %12s\n", "frames", "surfels", "added/frame", "frames/s", "rejected",
              "peak RSS MiB");
  double seconds = 0.0;
  int rejected = 0;
  std::size_t last_surfels = 0;
  for (int i = 0; i < frames; ++i) {
    const RgbdInput input = RgbdInputFromShot(camera->Capture(i / c.fps, c.fixed_exposure_ms), i, info);
    const Timer timer;
    const FrameReport report = slam.ProcessFrame(input);
    seconds += timer.ElapsedSeconds();
    if (!report.fused) ++rejected;
    if ((i + 1) % every == 0 || i + 1 == frames) {
      const int window = (i + 1) % every == 0 ? every : (i + 1) % every;
      std::printf("%8d %12zu %14.1f %10.1f %9d %12.0f\n", i + 1, slam.map().size(),
                  (static_cast<double>(slam.map().size()) - static_cast<double>(last_surfels)) / window,
                  window / seconds, rejected, PeakMemoryMib());
      last_surfels = slam.map().size();
      seconds = 0.0;
    }
  }
  std::printf("(frames/s: ProcessFrame only, over each window; added/frame: net growth of the map per frame)\n\n");
}

}  // namespace

int main(int argc, char** argv) {
  ConfigureLogging(-1);
  std::string config_path = "calib_data/bench/reconstruct_bench.yaml";
  int frames = 60, repeat = 3, long_frames = 5000, every = 250;
  bool growth = true, long_run = true;
  for (int i = 1; i < argc; ++i) {
    auto count = [&](const char* flag, int minimum) {
      const int value = i + 1 < argc ? std::atoi(argv[++i]) : 0;
      if (value < minimum) {
        std::fprintf(stderr, "scaling_bench: %s needs a count >= %d\n", flag, minimum);
        std::exit(2);
      }
      return value;
    };
    if (!std::strcmp(argv[i], "--frames")) frames = count("--frames", 2);
    else if (!std::strcmp(argv[i], "--repeat")) repeat = count("--repeat", 1);
    else if (!std::strcmp(argv[i], "--long-frames")) long_frames = count("--long-frames", 1);
    else if (!std::strcmp(argv[i], "--every")) every = count("--every", 1);
    else if (!std::strcmp(argv[i], "--skip-growth")) growth = false;
    else if (!std::strcmp(argv[i], "--skip-long")) long_run = false;
    else if (argv[i][0] == '-') {
      std::fprintf(stderr, "scaling_bench: unknown option '%s' (see the usage at the top of the source)\n", argv[i]);
      return 2;
    } else config_path = argv[i];
  }
  const bench::BenchConfig c = bench::ReadBenchConfig(config_path);
  if (growth) MapGrowth(c, frames, repeat);
  if (long_run) Revisits(c, long_frames, every);
  std::printf("peak memory %.0f MiB\n", PeakMemoryMib());
  return 0;
}
