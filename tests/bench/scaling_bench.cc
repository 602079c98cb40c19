// Scaling benchmark (issue 6): how the pipeline's cost and memory follow the map's size, and whether the map
// follows the mapped area or the sequence's length.
//  1. Map growth: the benchmark office (calib_data/bench/reconstruct_bench.yaml) run through DenseSlam for
//     `--frames N` frames at 320x240; the map is then grown to 1e6, 3e6 and 1e7 surfels with copies of itself
//     lifted 100 m, 200 m, ... above the room and copies of the surfels in view rotated just outside the view
//     (Grown), and the next frame's fusion (on a copy of the map, not timed) and prediction are timed on each:
//     minimum of `--repeat R`, with the map's block table and, in the same run, without it (every surfel
//     visited) and with it but compacting the arrays on every removal (eager, as before deferred compaction).
//     Printed: surfels, in view, removed, ms per stage, the compaction's cost and its amortised share per frame,
//     bytes per live surfel (arrays, block table), peak memory.
//  2. Revisits: `--long-frames L` frames (default 5000) of the office's hand-held path, which wanders around one
//     spot keeping the room's centre in view, at 320x240; the surfel count and frames/s every `--every K` frames.
//     No duplicate surfels on revisits means the count levels off once the room is mapped.
// Usage: scaling_bench [CONFIG.yaml] [--frames N] [--repeat R] [--long-frames L] [--every K] [--skip-growth]
//                      [--skip-long]
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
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

#include <spdlog/fmt/fmt.h>

namespace {
using namespace hdrslam;

double PeakMemoryMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

// The surfels of `map` whose point projects into the image at `world_from_camera` (camera frame).
std::vector<std::size_t> InViewSurfels(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                                       const Intrinsics& k) {
  const Eigen::Isometry3f camera_from_world = world_from_camera.inverse().cast<float>();
  std::vector<std::size_t> in_view;
  for (std::size_t i = 0; i < map.size(); ++i) {
    const Eigen::Vector3f p = camera_from_world * Eigen::Vector3f(map.x[i], map.y[i], map.z[i]);
    if (!(p.z() > 0.0f)) continue;
    const float u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
    if (u > -0.5f && v > -0.5f && u < k.width - 0.5f && v < k.height - 0.5f) in_view.push_back(i);
  }
  return in_view;
}

// `base` grown to `target` surfels with copies out of every view as a larger mapped area would hold them: in
// turn, the whole base lifted 100 m, 200 m, ... (far away), and the surfels in view rotated about the camera's
// vertical axis through its centre past the edge of the field of view by 3, 10, 17, ... degrees, left and right
// (beside, up to behind the camera), or about its horizontal axis past the top and bottom edges (above, below):
// each of those slots once, so that the space around the view is as dense as the view; once they are used up,
// far copies only. The nearest lie just outside the frustum, inside the 5-degree, 10 cm candidate margin.
SurfelMap Grown(const SurfelMap& base, std::size_t target, const Eigen::Isometry3d& world_from_camera,
                const Intrinsics& k) {
  SurfelMap map = base;
  map.CompactDead();  // no tombstones (nor copies of them)
  map.Reserve(target);
  const std::vector<std::size_t> in_view = InViewSurfels(base, world_from_camera, k);
  const double hfov = 2.0 * std::atan(0.5 * k.width / k.fx), vfov = 2.0 * std::atan(0.5 * k.height / k.fy);
  const double degree = M_PI / 180.0;
  std::vector<Eigen::Isometry3f> slots;  // the rotations just outside the view, nearest first
  for (int j = 0;; ++j) {
    bool any = false;
    for (const bool about_y : {true, false}) {
      const double fov = about_y ? hfov : vfov, angle = fov + (3.0 + 7.0 * j) * degree;
      if (angle > M_PI) continue;
      any = true;
      for (const double sign : {1.0, -1.0}) {
        const Eigen::Vector3d axis = about_y ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
        const Eigen::Isometry3d rotation(Eigen::AngleAxisd(sign * angle, axis));
        slots.push_back((world_from_camera * rotation * world_from_camera.inverse()).cast<float>());
      }
    }
    if (!any) break;
  }
  auto add = [&](std::size_t i, const Eigen::Isometry3f& motion) {
    Surfel s = base.Get(i);
    s.position = motion * s.position;
    s.normal = motion.linear() * s.normal;
    map.Add(s);
  };
  std::size_t slot = 0;
  for (int copy = 1; map.size() < target; ++copy) {
    if (copy % 2 == 0 && slot < slots.size()) {
      for (std::size_t i : in_view) {
        if (map.size() >= target) break;
        add(i, slots[slot]);
      }
      ++slot;
      continue;
    }
    const Eigen::Isometry3f lift(Eigen::Translation3f(0.0f, 0.0f, 100.0f * copy));
    for (std::size_t i = 0; i < base.size() && map.size() < target; ++i)
      if (base.alive(i)) add(i, lift);
  }
  return map;
}

struct StageMs {
  double fuse = 1e30, predict = 1e30;
  int in_view = 0;
  double bytes_per_surfel = 0.0, chunk_bytes_per_surfel = 0.0;  // of the fused map, per live surfel
  // Deferred compaction (mode 0): the frame's removals, and a compaction of every tombstone after the frame (the
  // one that the slack triggers moves at most as much: the whole map's tail from its first tombstone).
  int removed = 0;
  double compact = 1e30;
};

constexpr int kModes = 3;  // 0: block table, deferred compaction; 1: every surfel visited; 2: eager compaction

// Fuse (the next frame, on a copy of `grown` with the growth policy's room, as a running map has) and predict,
// min of `repeat`, with the map's block table and deferred compaction (out[0]), without the table (out[1], every
// surfel visited, as before issue 22) and with the table and eager compaction (out[2], the array tail moved on
// every frame's removal, as before deferred compaction), alternating so that other work on the machine weighs on
// all alike.
void TimeStages(const SurfelMap& grown, const Frame& frame, const Eigen::Isometry3d& pose, const Intrinsics& k,
                const SlamOptions& used, int repeat, StageMs out[kModes]) {
  ModelPrediction prediction;
  std::vector<Fuser> fusers;  // each mode's buffers, warm after the first repeat
  std::vector<ViewPredictor> predictors;
  for (int mode = 0; mode < kModes; ++mode) {
    fusers.emplace_back(used.fusion);
    predictors.emplace_back(used.prediction, true);
  }
  for (int r = 0; r < repeat; ++r)
    for (int mode = 0; mode < kModes; ++mode) {
      StageMs& ms = out[mode];
      Fuser& fuser = fusers[mode];
      ViewPredictor& predictor = predictors[mode];
      SurfelMap map = grown;
      map.SetChunked(mode != 1);
      map.SetCompactionSlack(mode == 2 ? 0.0 : SurfelMap::kDefaultCompactionSlack);
      map.ReserveForGrowth(map.size() + 4096);  // (SurfelMap::ReserveForGrowth)
      Timer timer;
      ms.removed = fuser.Fuse(frame, pose, frame.index, &map).removed;
      ms.fuse = std::min(ms.fuse, timer.ElapsedSeconds() * 1e3);
      timer.Restart();
      predictor.Predict(map, pose, k, frame.index, &prediction);
      ms.predict = std::min(ms.predict, timer.ElapsedSeconds() * 1e3);
      ms.in_view = prediction.surfels_in_view;
      ms.bytes_per_surfel = static_cast<double>(map.capacity_bytes()) / map.live();
      ms.chunk_bytes_per_surfel = static_cast<double>(map.bookkeeping_bytes()) / map.live();
      if (mode == 0) {
        timer.Restart();
        map.CompactDead();
        ms.compact = std::min(ms.compact, timer.ElapsedSeconds() * 1e3);
      }
    }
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
  const Eigen::Isometry3d& pose = tracked.world_from_camera;

  std::printf("1. map growth at %dx%d: the office after %d frames, grown with copies far away and just outside the\n"
              "   view (beside, behind, above, below); min of %d; chunked map (block table, deferred compaction),\n"
              "   every surfel visited, and the chunked map compacting on every removal (eager)\n",
              info.width, info.height, frames, repeat);
  std::printf("%10s %8s %8s %8s %8s %9s %12s %9s %14s %9s %14s %8s %9s %8s %7s %8s\n", "surfels", "in view",
              "removed", "fuse ms", "pred ms", "fuse+pred", "(x small)", "all fuse", "all fuse+pred", "eager fuse",
              "eager f+p", "compact", "amortised", "B/surfel", "B/chunk", "peak MiB");
  std::vector<std::size_t> targets = {slam.map().size()};
  for (std::size_t t : {std::size_t{1000000}, std::size_t{3000000}, std::size_t{10000000}})
    if (t > slam.map().size()) targets.push_back(t);
  double first[kModes] = {0.0, 0.0, 0.0};
  for (std::size_t target : targets) {
    const SurfelMap grown = Grown(slam.map(), target, pose, slam.intrinsics());
    StageMs modes[kModes];
    TimeStages(grown, frame, pose, slam.intrinsics(), used, repeat, modes);
    double total[kModes];
    for (int m = 0; m < kModes; ++m) {
      total[m] = modes[m].fuse + modes[m].predict;
      if (first[m] == 0.0) first[m] = total[m];
    }
    const StageMs& chunked = modes[0];
    // The compaction that the slack triggers comes once per slack x surfels / removed frames at this rate of
    // removal (at most: a suffix reaching the slack earlier moves less).
    const double amortised = chunked.removed > 0
                                 ? chunked.compact * chunked.removed /
                                       (SurfelMap::kDefaultCompactionSlack * static_cast<double>(grown.size()))
                                 : 0.0;
    std::printf("%10zu %8d %8d %8.2f %8.2f %9.2f %12s %9.2f %14s %9.2f %14s %8.1f %9.3f %8.1f %7.2f %8.0f\n",
                grown.size(), chunked.in_view, chunked.removed, chunked.fuse, chunked.predict, total[0],
                fmt::format("(x{:.2f})", total[0] / first[0]).c_str(), modes[1].fuse,
                fmt::format("{:.2f} (x{:.2f})", total[1], total[1] / first[1]).c_str(), modes[2].fuse,
                fmt::format("{:.2f} (x{:.2f})", total[2], total[2] / first[2]).c_str(), chunked.compact, amortised,
                chunked.bytes_per_surfel, chunked.chunk_bytes_per_surfel, PeakMemoryMib());
    for (int m = 1; m < kModes; ++m)
      if (modes[m].in_view != chunked.in_view || modes[m].removed != chunked.removed)
        std::printf("   !! mode %d differs: in view %d, removed %d (chunked: %d, %d)\n", m, modes[m].in_view,
                    modes[m].removed, chunked.in_view, chunked.removed);
  }
  std::printf("(x: fuse+predict relative to the first row, whose surfels in view every row shares; all: the same map\n"
              " without its block table; eager: with it, compacting the arrays on every frame's removal; compact:\n"
              " ms to compact this frame's tombstones away, amortised: that x removed / (slack x surfels), the ms per\n"
              " frame of the compactions at this rate of removal; B/surfel: the fused map's arrays' allocated\n"
              " capacity / its live surfels, B/chunk: its block table's and dead bitmap's)\n\n");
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
      std::printf("%8d %12zu %14.1f %10.1f %9d %12.0f\n", i + 1, slam.map().live(),
                  (static_cast<double>(slam.map().live()) - static_cast<double>(last_surfels)) / window,
                  window / seconds, rejected, PeakMemoryMib());
      last_surfels = slam.map().live();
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
