// Reconstruction benchmark (issue 4 section 4): the simulated office (calib_data/bench/reconstruct_bench.yaml)
// reconstructed with the map-aware controller live, at a fixed exposure, with the camera's auto exposure, and
// the LDR baseline on the fixed-exposure frames. Prints ATE RMSE, valid-colour completeness (on the truth) and
// the median relative radiance error side by side, then throughput at 640x480 and 320x240 with ms per stage
// (preloaded frames, medians of repeated runs), bytes per surfel and peak memory.
// Runs: map controller, fixed, auto, auto with the exposures withheld (estimated), LDR baseline.
// Usage: reconstruct_bench [CONFIG.yaml] [--frames N] [--runs R] [--skip-quality] [--skip-throughput] [--full-size-only] [--per-frame]
//                          [--repeat-last R]  (the last frame's fusion and prediction R times: min, median)
//                          [--iterations FINE,MID,COARSE]  (the tracking's Gauss-Newton schedule; default TrackingOptions')
//                          [--max-depth M]  (preprocessing's depth cut in metres; default PreprocessOptions')
//                          [--explain-completeness]  (where the seen area that completeness misses lies)
//                          [--normal-gate DEG[,DEPTH]]  (fusion's normal gate: DEG up to DEPTH metres, then growing with depth;
//                                                     DEPTH 0 a fixed gate; default FusionOptions')
//                          [--normal-baseline PX]  (preprocessing's normal baseline; default PreprocessOptions')
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#include "bench_office.h"
#include "hdrslam/capture/controller.h"
#include "hdrslam/capture/sources.h"
#include "hdrslam/eval/reconstruction_metrics.h"
#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/slam/pipeline.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;
using bench::BenchConfig;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct RunResult {
  std::string name;
  std::vector<StampedPose> trajectory;
  ModelSamples model;  // stable surfels (as model.ply writes them)
  std::vector<Eigen::Vector3f> all_positions;  // every surfel, stable or not (--explain-completeness)
  std::vector<std::uint8_t> all_valid;
  std::size_t surfels = 0;
  double bytes_per_surfel = 0.0, chunk_bytes_per_surfel = 0.0;  // allocated: the map's arrays, its block table
  int rejected = 0;
  double seconds = 0.0;  // ProcessFrame only
  std::vector<StageTimings> timings;
  std::vector<double> exposures_ms;
  std::vector<double> iterations;  // Gauss-Newton iterations per frame, all levels
};

void Collect(const DenseSlam& slam, RunResult* run) {
  const SurfelMap& map = slam.map();
  run->surfels = map.live();
  run->bytes_per_surfel = static_cast<double>(map.capacity_bytes()) / std::max<std::size_t>(map.live(), 1);
  run->chunk_bytes_per_surfel = static_cast<double>(map.bookkeeping_bytes()) / std::max<std::size_t>(map.live(), 1);
  for (std::size_t i = 0; i < map.size(); ++i) {
    if (!map.alive(i)) continue;  // a tombstone (deferred compaction)
    run->all_positions.emplace_back(map.x[i], map.y[i], map.z[i]);
    run->all_valid.push_back(map.colour[i].valid() ? 1 : 0);
    if (map.weight[i] < slam.options().fusion.stable_weight) continue;
    run->model.positions.emplace_back(map.x[i], map.y[i], map.z[i]);
    run->model.valid_colour.push_back(map.colour[i].valid() ? 1 : 0);
    run->model.radiance.push_back(map.colour[i].radiance());
  }
}

void Record(const FrameReport& report, double seconds, RunResult* run) {
  run->seconds += seconds;
  run->timings.push_back(report.timings);
  run->exposures_ms.push_back(report.exposure_ms);
  run->iterations.push_back(report.tracking.iterations);
  if (report.fused) run->trajectory.push_back({report.timestamp, report.tracking.world_from_camera});
  else ++run->rejected;
}

// A live run: each frame is rendered at the exposure the controller asks for.
// hide_exposure: the frames reach the pipeline without their exposure (a camera with auto exposure that does not
// report it), so the pipeline estimates it against the model (docs/reconstruct.md).
RunResult RunLive(const std::string& name, const VirtualCamera& camera, const BenchConfig& c,
                  ExposureController* controller, const SlamOptions& options, const Eigen::Isometry3d& first_pose,
                  bool hide_exposure = false) {
  const CameraInfo& info = camera.options().camera;
  DenseSlam slam(info, camera.response().ToInverseResponse(), camera.vignetting(), options);
  slam.SetFirstPose(first_pose);
  SourceInfo source;
  source.camera = info;
  source.has_depth = true;
  source.min_exposure_ms = c.min_exposure_ms;
  source.max_exposure_ms = c.max_exposure_ms;
  double exposure = controller ? controller->Initial(source).exposure_ms : slam.next_exposure_ms();
  RunResult run;
  run.name = name;
  for (int i = 0; i < c.frames; ++i) {
    const VirtualShot shot = camera.Capture(i / c.fps, exposure);
    RgbdInput input = RgbdInputFromShot(shot, i, info);
    if (hide_exposure) input.exposure_ms.reset();
    const Timer timer;
    const FrameReport report = slam.ProcessFrame(input);
    Record(report, timer.ElapsedSeconds(), &run);
    if (controller) {
      CapturedFrame frame;
      frame.timestamp = shot.timestamp;
      frame.rgb = shot.rgb;
      frame.depth = shot.depth;
      frame.exposure_ms = shot.exposure_ms;
      frame.gain = shot.gain;
      exposure = controller->Next(frame, source).exposure_ms;
    } else {
      exposure = slam.next_exposure_ms();
    }
  }
  Collect(slam, &run);
  return run;
}

bool g_per_frame = false;  // --per-frame: print each frame's report line of the preloaded runs
int g_repeat_last = 0;     // --repeat-last R: repeat the last frame's fusion and prediction R times

// The last frame's FuseFrame (on copies of the map before it) and PredictView (on the map after it), each
// repeated g_repeat_last times at the frame's pose: the minimum is the figure of a machine nobody else is using,
// on a map as large, and as much out of view, as the sequence made it.
void RepeatLastFrame(const DenseSlam& slam, const SurfelMap& before, const RgbdInput& input,
                     const VirtualCamera& camera) {
  const SlamOptions& options = slam.options();
  Preprocessor preprocessor(camera.options().camera, camera.response().ToInverseResponse(), camera.vignetting(),
                            options.preprocess);
  const Frame frame = preprocessor.Process(input);
  std::vector<double> fuse_ms, predict_ms;
  ModelPrediction prediction;
  Fuser fuser(options.fusion);
  ViewPredictor predictor(options.prediction);
  for (int r = 0; r < g_repeat_last; ++r) {
    SurfelMap map = before;
    Timer timer;
    fuser.Fuse(frame, slam.world_from_camera(), frame.index, &map);
    fuse_ms.push_back(timer.ElapsedSeconds() * 1e3);
    timer.Restart();
    predictor.Predict(slam.map(), slam.world_from_camera(), slam.intrinsics(), frame.index, &prediction);
    predict_ms.push_back(timer.ElapsedSeconds() * 1e3);
  }
  std::printf("last frame (%zu surfels, %d in view) repeated %d times: FuseFrame min %.2f ms, median %.2f ms; "
              "PredictView min %.2f ms, median %.2f ms\n",
              slam.map().live(), prediction.surfels_in_view, g_repeat_last,
              *std::min_element(fuse_ms.begin(), fuse_ms.end()), Median(fuse_ms),
              *std::min_element(predict_ms.begin(), predict_ms.end()), Median(predict_ms));
}

RunResult RunPreloaded(const std::string& name, const VirtualCamera& camera, const std::vector<RgbdInput>& frames,
                       const SlamOptions& options, const Eigen::Isometry3d& first_pose) {
  DenseSlam slam(camera.options().camera, camera.response().ToInverseResponse(), camera.vignetting(), options);
  slam.SetFirstPose(first_pose);
  RunResult run;
  run.name = name;
  SurfelMap before_last;
  for (const RgbdInput& input : frames) {
    if (g_repeat_last > 0 && &input == &frames.back()) before_last = slam.map();
    const Timer timer;
    const FrameReport report = slam.ProcessFrame(input);
    Record(report, timer.ElapsedSeconds(), &run);
    if (g_per_frame) std::printf("%s: %s\n", name.c_str(), report.BriefReport().c_str());
  }
  if (g_repeat_last > 0 && !frames.empty()) RepeatLastFrame(slam, before_last, frames.back(), camera);
  Collect(slam, &run);
  return run;
}

std::vector<RgbdInput> Preload(const VirtualCamera& camera, const BenchConfig& c, double exposure_ms) {
  std::vector<RgbdInput> frames;
  for (int i = 0; i < c.frames; ++i)
    frames.push_back(RgbdInputFromShot(camera.Capture(i / c.fps, exposure_ms), i, camera.options().camera));
  return frames;
}

StageTimings MedianTimings(const std::vector<StageTimings>& t) {
  auto median = [&](double StageTimings::*field) {
    std::vector<double> v;
    for (const auto& s : t) v.push_back(s.*field);
    return Median(v);
  };
  return {median(&StageTimings::preprocess), median(&StageTimings::track), median(&StageTimings::fuse),
          median(&StageTimings::predict), median(&StageTimings::control), median(&StageTimings::total)};
}

// The true surface the camera saw: within the depth sensor's range and incidence limits (what it can measure).
SeenSurface SampleSeen(const VirtualCamera& camera, const CameraInfo& info, const std::vector<Eigen::Isometry3d>& poses) {
  const DepthNoiseOptions& depth = camera.options().depth;
  SeenSurfaceOptions options;
  if (depth.enabled) {
    options.min_depth_m = depth.min_range_m;
    options.max_depth_m = depth.max_range_m;
    options.max_incidence_deg = depth.max_incidence_deg;
  }
  return SampleSeenSurface(camera.scene(), info, poses, options);
}

// The nearest of a point set to a query within one cell edge (a hash grid of that edge), or +inf.
struct NearestGrid {
  explicit NearestGrid(const std::vector<Eigen::Vector3f>& points, double cell_m) : inverse(1.0 / cell_m) {
    for (const auto& p : points) cells[Key(p)].push_back(p);
  }
  std::int64_t Key(const Eigen::Vector3f& p, int dx = 0, int dy = 0, int dz = 0) const {
    const std::int64_t x = static_cast<std::int64_t>(std::floor(p.x() * inverse)) + dx;
    const std::int64_t y = static_cast<std::int64_t>(std::floor(p.y() * inverse)) + dy;
    const std::int64_t z = static_cast<std::int64_t>(std::floor(p.z() * inverse)) + dz;
    return (x & 0x1fffff) | ((y & 0x1fffff) << 21) | ((z & 0x1fffff) << 42);
  }
  double Nearest(const Eigen::Vector3f& p, Eigen::Vector3f* at = nullptr) const {  // within one cell edge at least
    double best = std::numeric_limits<double>::infinity();
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells.find(Key(p, dx, dy, dz));
          if (it == cells.end()) continue;
          for (const auto& q : it->second) {
            const double d = (q - p).norm();
            if (d < best) {
              best = d;
              if (at) *at = q;
            }
          }
        }
    return best;
  }
  double inverse;
  std::unordered_map<std::int64_t, std::vector<Eigen::Vector3f>> cells;
};

// --explain-completeness: where the seen area that completeness misses lies.
void ExplainCompleteness(const SeenSurface& seen, const RunResult& run, const Scene& scene,
                         const std::vector<Eigen::Isometry3d>& poses) {
  std::vector<double> h_offset(6, 0.0), h_range(6, 0.0), h_incidence(6, 0.0);
  std::vector<Eigen::Vector3f> valid_stable, stable, valid_any;
  for (std::size_t i = 0; i < run.model.size(); ++i) {
    stable.push_back(run.model.positions[i]);
    if (run.model.valid_colour[i]) valid_stable.push_back(run.model.positions[i]);
  }
  for (std::size_t i = 0; i < run.all_positions.size(); ++i)
    if (run.all_valid[i]) valid_any.push_back(run.all_positions[i]);
  const NearestGrid g_valid(valid_stable, 0.05), g_stable(stable, 0.05), g_any(run.all_positions, 0.05),
      g_valid_any(valid_any, 0.05);
  double total = 0, missed = 0;
  double a_near = 0, a_mid = 0, a_far = 0;    // nearest valid stable: 1-2 cm, 2-5 cm, > 5 cm
  double a_geom = 0, a_unstable = 0, a_unstable_valid = 0;  // stable within 1 cm (invalid colour); any surfel; any valid
  double a_offsurface = 0;                    // the centroid lies > 5 mm from the true surface
  double a_few = 0;                           // seen in < 10 frames
  for (std::size_t v = 0; v < seen.centroid.size(); ++v) {
    total += seen.area_m2[v];
    Eigen::Vector3f at;
    const double d = g_valid.Nearest(seen.centroid[v], &at);
    if (d <= 0.01) continue;
    const double a = seen.area_m2[v];
    if (d <= 0.02) {
      RayHit s_hit;
      const double offset = scene.NearestSurface(at.cast<double>(), 0.05, &s_hit) ? s_hit.distance : 1.0;
      h_offset[offset < 0.0025 ? 0 : offset < 0.005 ? 1 : offset < 0.0075 ? 2 : offset < 0.01 ? 3 : offset < 0.02 ? 4 : 5] += a;
      double range = 1e9, cos_incidence = 0;
      RayHit c_hit;
      const bool on = scene.NearestSurface(seen.centroid[v].cast<double>(), 0.01, &c_hit);
      for (const auto& pose : poses) {
        const Eigen::Vector3d ray = seen.centroid[v].cast<double>() - pose.translation();
        if (ray.norm() < range) {
          range = ray.norm();
          cos_incidence = on ? std::abs(ray.normalized().dot(c_hit.normal)) : 0.0;
        }
      }
      h_range[range < 1 ? 0 : range < 2 ? 1 : range < 3 ? 2 : range < 3.5 ? 3 : range < 4 ? 4 : 5] += a;
      const double deg = std::acos(std::min(1.0, cos_incidence)) * 180.0 / M_PI;
      h_incidence[deg < 30 ? 0 : deg < 45 ? 1 : deg < 60 ? 2 : deg < 70 ? 3 : deg < 80 ? 4 : 5] += a;
    }
    missed += a;
    (d <= 0.02 ? a_near : d <= 0.05 ? a_mid : a_far) += a;
    if (g_stable.Nearest(seen.centroid[v]) <= 0.01) a_geom += a;
    if (g_any.Nearest(seen.centroid[v]) <= 0.01) a_unstable += a;
    if (g_valid_any.Nearest(seen.centroid[v]) <= 0.01) a_unstable_valid += a;
    RayHit hit;
    if (!scene.NearestSurface(seen.centroid[v].cast<double>(), 0.005, &hit)) a_offsurface += a;
    if (seen.frames[v] < 10) a_few += a;
  }
  auto pct = [&](double a) { return 100.0 * a / total; };
  std::printf("  %s: missed %.3f%% of the seen area; nearest valid stable surfel 1-2 cm %.3f%%, 2-5 cm %.3f%%, "
              "none within 5 cm %.3f%%; a stable surfel (invalid colour) within 1 cm %.3f%%; any surfel within 1 cm "
              "%.3f%% (valid %.3f%%); centroid > 5 mm off the surface %.3f%%; seen in < 10 frames %.3f%%\n",
              run.name.c_str(), pct(missed), pct(a_near), pct(a_mid), pct(a_far), pct(a_geom), pct(a_unstable),
              pct(a_unstable_valid), pct(a_offsurface), pct(a_few));
  std::printf("    near misses (1-2 cm): nearest surfel off the surface <2.5/5/7.5/10/20/more mm:");
  for (double a : h_offset) std::printf(" %.3f%%", pct(a));
  std::printf("\n    nearest camera <1/2/3/3.5/4/more m:");
  for (double a : h_range) std::printf(" %.3f%%", pct(a));
  std::printf("\n    incidence from nearest camera <30/45/60/70/80/more deg:");
  for (double a : h_incidence) std::printf(" %.3f%%", pct(a));
  std::printf("\n");
}

double PeakMemoryMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

}  // namespace

int main(int argc, char** argv) {
  ConfigureLogging(-1);
  std::string config_path = "calib_data/bench/reconstruct_bench.yaml";
  int frames_override = 0, runs_override = 0;
  bool quality = true, throughput = true, half_size = true, explain = false;
  std::vector<int> iterations;  // --iterations FINE,MID,COARSE: the tracking's schedule instead of the default
  float max_depth_m = 0.0f;     // --max-depth M: preprocessing's depth cut instead of the default
  float stable_weight = -1.0f;  // --stable-weight W: fusion's c_stable (and the export threshold) instead of the default
  float normal_gate_deg = 0.0f;  // --normal-gate DEG[,DEPTH]: fusion's max_normal_angle_deg (and normal_gate_depth_m)
  float normal_gate_depth_m = -1.0f;
  int normal_baseline_px = 0;    // --normal-baseline PX: preprocessing's normal_baseline_px instead of the default
  bool map_only = false;        // --map-only: the quality table's map-controller run alone (and its LDR baseline)
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) frames_override = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs_override = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--skip-quality")) quality = false;
    else if (!std::strcmp(argv[i], "--skip-throughput")) throughput = false;
    else if (!std::strcmp(argv[i], "--full-size-only")) half_size = false;
    else if (!std::strcmp(argv[i], "--per-frame")) g_per_frame = true;
    else if (!std::strcmp(argv[i], "--explain-completeness")) explain = true;
    else if (!std::strcmp(argv[i], "--repeat-last") && i + 1 < argc) {
      g_repeat_last = std::atoi(argv[++i]);
      if (g_repeat_last <= 0) {
        std::fprintf(stderr, "reconstruct_bench: --repeat-last needs a count > 0, got '%s'\n", argv[i]);
        return 2;
      }
    }
    else if (!std::strcmp(argv[i], "--max-depth") && i + 1 < argc) {
      max_depth_m = std::strtof(argv[++i], nullptr);
      if (!(max_depth_m > 0.0f)) {
        std::fprintf(stderr, "reconstruct_bench: --max-depth needs a depth > 0 in metres, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--stable-weight") && i + 1 < argc) {
      stable_weight = std::strtof(argv[++i], nullptr);
      if (!(stable_weight >= 0.0f)) {
        std::fprintf(stderr, "reconstruct_bench: --stable-weight needs a weight >= 0, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--normal-gate") && i + 1 < argc) {
      const int fields = std::sscanf(argv[++i], "%f,%f", &normal_gate_deg, &normal_gate_depth_m);
      if (fields < 1 || !(normal_gate_deg > 0.0f && normal_gate_deg <= 180.0f) ||
          (fields == 2 && !(normal_gate_depth_m >= 0.0f))) {
        std::fprintf(stderr, "reconstruct_bench: --normal-gate needs DEG[,DEPTH], an angle in (0, 180] degrees and a "
                     "depth >= 0 in metres, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--normal-baseline") && i + 1 < argc) {
      normal_baseline_px = std::atoi(argv[++i]);
      if (normal_baseline_px <= 0) {
        std::fprintf(stderr, "reconstruct_bench: --normal-baseline needs pixels > 0, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--map-only")) {
      map_only = true;
    } else if (!std::strcmp(argv[i], "--iterations") && i + 1 < argc) {
      int fine = 0, mid = 0, coarse = 0;
      if (std::sscanf(argv[++i], "%d,%d,%d", &fine, &mid, &coarse) != 3 || fine < 0 || mid < 0 || coarse < 0) {
        std::fprintf(stderr, "reconstruct_bench: --iterations needs FINE,MID,COARSE (three counts >= 0), got '%s'\n",
                     argv[i]);
        return 2;
      }
      iterations = {fine, mid, coarse};
    }
    else config_path = argv[i];
  }
  BenchConfig c = bench::ReadBenchConfig(config_path);
  if (frames_override > 0) c.frames = frames_override;
  if (runs_override > 0) c.runs = runs_override;
  std::printf("reconstruction benchmark: %s, %dx%d, %d frames at %.0f Hz, hand-held path (seed %d), response %s\n",
              c.scene.c_str(), c.width, c.height, c.frames, c.fps, c.seed, c.response.c_str());

  const CameraInfo full = bench::BenchCamera(c.width, c.height);
  const auto camera = bench::MakeBenchCamera(c, full);
  std::vector<StampedPose> truth;
  std::vector<Eigen::Isometry3d> truth_poses;
  for (int i = 0; i < c.frames; ++i) {
    truth.push_back({i / c.fps, camera->path().At(i / c.fps)});
    truth_poses.push_back(truth.back().world_from_camera);
  }
  SlamOptions options;
  options.initial_exposure_ms = c.fixed_exposure_ms;
  options.exposure_control.min_exposure_ms = c.min_exposure_ms;
  options.exposure_control.max_exposure_ms = c.max_exposure_ms;
  if (iterations.size() == options.tracking.iterations.size())
    std::copy(iterations.begin(), iterations.end(), options.tracking.iterations.begin());
  if (max_depth_m > 0.0f) options.preprocess.max_depth_m = max_depth_m;
  if (stable_weight >= 0.0f) {
    options.fusion.stable_weight = stable_weight;
    options.prediction.stable_weight = stable_weight;
  }
  if (normal_gate_deg > 0.0f) {
    options.fusion.max_normal_angle_deg = normal_gate_deg;
    options.fusion.RaiseNormalGateCapToGate();
  }
  if (normal_gate_depth_m >= 0.0f) options.fusion.normal_gate_depth_m = normal_gate_depth_m;
  if (normal_baseline_px > 0) options.preprocess.normal_baseline_px = normal_baseline_px;
  std::printf("fusion: c_stable %.2f (export threshold and unstable-surfel removal), normal gate %.0f deg",
              options.fusion.stable_weight, options.fusion.max_normal_angle_deg);
  if (options.fusion.normal_gate_depth_m > 0.0f)
    std::printf(" to %.2f m, then x depth / %.2f m up to %.0f deg", options.fusion.normal_gate_depth_m,
                options.fusion.normal_gate_depth_m, options.fusion.max_normal_angle_cap_deg);
  std::printf("\n");
  std::printf("preprocessing keeps depth in [%.2f, %.2f] m, normals over %d px\n", options.preprocess.min_depth_m,
              options.preprocess.max_depth_m, options.preprocess.normal_baseline_px);
  std::printf("tracking: %d %d %d Gauss-Newton iterations at most per level, fine to coarse\n",
              options.tracking.iterations[0], options.tracking.iterations[1], options.tracking.iterations[2]);

  if (quality) {
    const Timer sampling;
    const SeenSurface seen = SampleSeen(*camera, full, truth_poses);
    std::printf("true surface seen in >= 5 frames: %.2f m^2 in %zu voxels (sampled in %.0f s)\n\n",
                seen.total_area_m2(), seen.centroid.size(), sampling.ElapsedSeconds());
    std::vector<RunResult> runs;
    runs.push_back(RunLive("hdr, map controller", *camera, c, nullptr, options, truth_poses[0]));
    const std::vector<RgbdInput> fixed = Preload(*camera, c, c.fixed_exposure_ms);
    if (!map_only) {
      runs.push_back(RunPreloaded("hdr, fixed exposure", *camera, fixed, options, truth_poses[0]));
      AutoControllerOptions auto_options;
      auto_options.initial_exposure_ms = c.fixed_exposure_ms;
      auto_options.max_exposure_ms = c.max_exposure_ms;
      const auto automatic = MakeAutoController(auto_options);
      runs.push_back(RunLive("hdr, auto exposure", *camera, c, automatic.get(), options, truth_poses[0]));
      const auto automatic_hidden = MakeAutoController(auto_options);
      runs.push_back(RunLive("hdr, auto, exposure estimated", *camera, c, automatic_hidden.get(), options,
                             truth_poses[0], /*hide_exposure=*/true));
    }
    SlamOptions ldr = options;
    ldr.fusion.colour = ColourMode::kLdr;
    runs.push_back(RunPreloaded("ldr baseline, fixed exposure", *camera, fixed, ldr, truth_poses[0]));

    std::printf("%-30s %10s %9s %13s %14s %9s %10s %9s %9s\n", "run", "ATE [cm]", "rejected", "completeness",
                "radiance err", "p90 err", "surfels", "exposure", "frames/s");
    for (const RunResult& run : runs) {
      const TrajectoryMetrics ate = EvaluateTrajectory(run.trajectory, truth);
      const CompletenessResult completeness = ValidColourCompleteness(seen, run.model);
      const RadianceErrorResult error = RadianceError(camera->scene(), run.model);
      std::printf("%-30s %10.3f %9d %12.2f%% %13.2f%% %8.2f%% %10zu %4.1f-%4.1f %9.1f\n", run.name.c_str(),
                  100.0 * ate.ate_m.rmse, run.rejected, 100.0 * completeness.completeness, 100.0 * error.median,
                  100.0 * error.p90, run.surfels, *std::min_element(run.exposures_ms.begin(), run.exposures_ms.end()),
                  *std::max_element(run.exposures_ms.begin(), run.exposures_ms.end()),
                  run.seconds > 0 ? run.timings.size() / run.seconds : 0.0);
    }
    if (explain)
      for (const RunResult& run : runs) ExplainCompleteness(seen, run, camera->scene(), truth_poses);
    std::printf("(bars: ATE <= 1 cm; completeness >= 99%% with the map controller; radiance error <= 3%%. The LDR\n"
                " baseline's 8-bit colour is treated as linear radiance, after the same per-channel scale fit. The\n"
                " estimated-exposure run sees the auto run's camera without its exposures; its exposure column is the\n"
                " pipeline's estimate, in units of the first frame's exposure. frames/s: ProcessFrame only, one run,\n"
                " while the frames are rendered in between; the throughput table below is the speed figure.)\n\n");
  }

  if (throughput) {
    std::printf("%-10s %8s %8s %8s %8s %8s %8s %8s %8s %10s %8s %8s\n", "size", "frames/s", "prep ms", "track ms",
                "GN iter", "fuse ms", "pred ms", "ctrl ms", "total ms", "surfels", "B/surfel", "B/chunk");
    for (const double scale : {1.0, 0.5}) {
      if (scale != 1.0 && !half_size) continue;
      const CameraInfo info = bench::BenchCamera(static_cast<int>(c.width * scale), static_cast<int>(c.height * scale));
      const auto cam = scale == 1.0 ? nullptr : bench::MakeBenchCamera(c, info);
      const VirtualCamera& source = scale == 1.0 ? *camera : *cam;
      const std::vector<RgbdInput> frames = Preload(source, c, c.fixed_exposure_ms);
      std::vector<double> fps;
      std::vector<StageTimings> timings;
      std::vector<double> iterations;
      std::size_t surfels = 0;
      double bytes = 0.0, chunk_bytes = 0.0;
      for (int r = 0; r < c.runs; ++r) {
        const RunResult run = RunPreloaded("throughput", source, frames, options, truth_poses[0]);
        fps.push_back(c.frames / run.seconds);
        timings.insert(timings.end(), run.timings.begin(), run.timings.end());
        iterations.insert(iterations.end(), run.iterations.begin(), run.iterations.end());
        surfels = run.surfels;
        bytes = run.bytes_per_surfel;
        chunk_bytes = run.chunk_bytes_per_surfel;
      }
      const StageTimings t = MedianTimings(timings);
      std::printf("%4dx%-5d %8.2f %8.2f %8.2f %8.0f %8.2f %8.2f %8.2f %8.2f %10zu %8.1f %8.2f\n", info.width,
                  info.height, Median(fps), t.preprocess, t.track, Median(iterations), t.fuse, t.predict, t.control,
                  t.total, surfels, bytes, chunk_bytes);
    }
    std::printf("(frames/s: median of %d runs over preloaded frames; ms and GN iter (Gauss-Newton iterations of the\n"
                " tracking, all levels): median per frame over all runs; B/surfel: the map's arrays' allocated\n"
                " capacity / surfels (48 payload), B/chunk: its block table's; bar >= 15\n"
                " frames/s at 640x480, goal 30)\n",
                c.runs);
  }
  std::printf("peak memory %.0f MiB\n", PeakMemoryMib());
  return 0;
}
