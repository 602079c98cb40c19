// Loop-closure benchmark (issue 23, item 7): the simulated office on a circuit path that turns a full lap and
// comes back over its first views (calib_data/bench/loop_bench.yaml), rendered once with the camera's auto
// exposure, depth noise and motion blur, then reconstructed (Reconstruct, as hdrslam-reconstruct does, with
// --world groundtruth) four ways, each in its own process so its peak memory is its own:
//   off:        frame-to-model tracking alone (--loop-closure off)
//   on:         loop closure (ferns, ICP and pose-graph verification, Ceres, re-fusion)
//   wrong loop: on, with one wrong loop edge injected unverified (1 m and 30 degrees off; the robust loss alone)
//   poses:      fused at the true poses (--poses)
// Prints ATE (rigidly aligned, cm), the median radiance error (percent), loops accepted, and the cost ratios of
// on against off: tracking-pass frames/s, total wall time (re-fusion included), peak memory growth. With --runs R
// the on/off pair is timed R times; medians. The bars are the issue's; the figures say whether they hold.
// Usage: loop_bench [CONFIG.yaml] [--frames N] [--runs R] [--hide-exposure] [--keep DIR] [--off-only]
// (--off-only: only the frame-to-model run, for a quick look at the drift)
// (--keep: each run's OUTDIR under DIR, kept for inspection: report.json, trajectory.txt, model.ply)
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "bench_office.h"
#include "hdrslam/capture/controller.h"
#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/eval/reconstruction_metrics.h"
#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/geometry/rigid.h"
#include "hdrslam/slam/reconstruction.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/statistics.h"
#include "support/test_support.h"

namespace {
using namespace hdrslam;
namespace fs = std::filesystem;

// reconstruct_bench's keys (bench_office.h) and the circuit's own.
struct Config : bench::BenchConfig {
  double angular_speed_deg_s = 24, jitter_deg = 0.5, depth_noise_scale = 2;
  bool motion_blur = true;
  // The splice (issue 23 item 6): after splice_at frames, splice_frames frames of the cavity, then the circuit
  // again from splice_back frames earlier (the camera moved while the foreign frames played).
  int splice_at = 300, splice_frames = 5, splice_back = 60;
};

Config ReadConfig(const std::string& path) {
  Config c;
  static_cast<bench::BenchConfig&>(c) = bench::ReadBenchConfig(path);
  const cv::FileStorage fs(path, cv::FileStorage::READ);
  c.angular_speed_deg_s = static_cast<double>(fs["angular_speed_deg_s"]);
  c.jitter_deg = static_cast<double>(fs["jitter_deg"]);
  c.depth_noise_scale = static_cast<double>(fs["depth_noise_scale"]);
  c.motion_blur = static_cast<int>(fs["motion_blur"]) != 0;
  if (!fs["splice_at"].empty()) c.splice_at = static_cast<int>(fs["splice_at"]);
  if (!fs["splice_frames"].empty()) c.splice_frames = static_cast<int>(fs["splice_frames"]);
  if (!fs["splice_back"].empty()) c.splice_back = static_cast<int>(fs["splice_back"]);
  return c;
}

// The rendered frames, read back by index (shallow copies: no reading cost, no memory per run).
class MemoryStream : public RgbdStream {
 public:
  MemoryStream(CameraInfo camera, std::vector<StreamFrame> frames, bool exposures)
      : camera_(std::move(camera)), frames_(std::move(frames)), exposures_(exposures) {}
  std::string description() const override { return "simulated circuit"; }
  const CameraInfo& camera() const override { return camera_; }
  int size() const override { return static_cast<int>(frames_.size()); }
  bool has_exposures() const override { return exposures_; }
  StreamFrame Read(int index, std::string*) const override { return frames_[index]; }
  std::vector<fs::path> files() const override { return {}; }

 private:
  CameraInfo camera_;
  std::vector<StreamFrame> frames_;
  bool exposures_;
};

struct Figures {  // what a run's process sends back
  double ate_cm = 0, radiance_median = 0, fps = 0, total_s = 0, memory_mib = 0;
  int fused = 0, keyframes = 0, candidates = 0, accepted = 0;
  int first_fused_after = -1;  // the splice: the first frame fused at or after `after_frame` (-1: none)
  int foreign_fused = 0;       // the splice: frames in [foreign_first, after_frame) fused
};

struct SpliceWindow {
  int foreign_first = -1, after_frame = -1;  // frame indices; -1: not a splice run
};

double RssMib() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key)
    if (key == "VmRSS:") {
      double kib = 0;
      status >> kib;
      return kib / 1024.0;
    }
  return 0.0;
}

// One reconstruction in a child process: its figures through a pipe. Peak memory is the child's high-water
// mark above its resident size at the start (the rendered frames, shared with the parent, are not counted).
Figures RunChild(const MemoryStream& stream, const VirtualCamera& camera, const ReconstructionOptions& options,
                 const std::vector<StampedPose>& truth, const fs::path& output, SpliceWindow splice = {}) {
  int fds[2];
  if (pipe(fds) != 0) std::exit(1);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    Figures f;
    const double rss_start = RssMib();
    const ReconstructionSummary s =
        Reconstruct(stream, camera.response().ToInverseResponse(), camera.vignetting(), options, output);
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    f.memory_mib = usage.ru_maxrss / 1024.0 - rss_start;
    f.fps = s.frames_per_second;
    f.total_s = s.total_seconds;
    f.fused = s.frames_fused;
    f.keyframes = s.keyframes;
    f.candidates = s.loop_candidates;
    f.accepted = s.loops_accepted;
    if (splice.after_frame >= 0) {
      const nlohmann::json report = nlohmann::json::parse(std::ifstream(output / "report.json"));
      for (const nlohmann::json& frame : report["frames"]) {
        const int index = frame["index"].get<int>();
        if (!frame["fused"].get<bool>()) continue;
        if (index >= splice.foreign_first && index < splice.after_frame) ++f.foreign_fused;
        if (index >= splice.after_frame && f.first_fused_after < 0) f.first_fused_after = index;
      }
    }
    f.ate_cm = 100.0 * EvaluateTrajectory(ReadTumTrajectory(output / "trajectory.txt"), truth).ate_m.rmse;
    f.radiance_median = 100.0 * RadianceError(camera.scene(), ModelSamplesFromPly(ReadSurfelPly(output / "model.ply"))).median;
    if (write(fds[1], &f, sizeof f) != static_cast<ssize_t>(sizeof f)) _exit(2);
    _exit(0);
  }
  close(fds[1]);
  Figures f;
  const bool got = read(fds[0], &f, sizeof f) == static_cast<ssize_t>(sizeof f);
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (!got || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr, "a reconstruction run failed (%s)\n", output.c_str());
    std::exit(1);
  }
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  ConfigureLogging(-1);
  std::string config_path = "calib_data/bench/loop_bench.yaml";  // run from the repository root
  int frames_override = 0, runs_override = 0;
  bool hide_exposure = false, off_only = false;
  std::string keep;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) frames_override = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs_override = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--hide-exposure")) hide_exposure = true;
    else if (!std::strcmp(argv[i], "--off-only")) off_only = true;
    else if (!std::strcmp(argv[i], "--keep") && i + 1 < argc) keep = argv[++i];
    else config_path = argv[i];
  }
  Config c = ReadConfig(config_path);
  if (frames_override > 0) c.frames = frames_override;
  if (runs_override > 0) c.runs = runs_override;

  SyntheticSourceOptions source;
  source.scene = c.scene;
  source.response = c.response;
  source.vignetting = c.vignetting;
  source.camera.camera = bench::BenchCamera(c.width, c.height);
  source.camera.seed = static_cast<std::uint64_t>(c.seed);
  source.camera.limits.min_exposure_ms = c.min_exposure_ms;
  source.camera.limits.max_exposure_ms = c.max_exposure_ms;
  source.camera.depth.sigma_base_m *= c.depth_noise_scale;
  source.camera.depth.sigma_quadratic_per_m *= c.depth_noise_scale;
  source.camera.motion_blur.enabled = c.motion_blur;
  source.path.kind = PathKind::kCircuit;
  source.path.angular_speed_deg_s = c.angular_speed_deg_s;
  source.path.jitter_deg = c.jitter_deg;
  source.path.seed = static_cast<std::uint64_t>(c.seed);
  source.path.duration_s = (c.frames + 1) / c.fps;
  source.frame_rate_hz = c.fps;
  source.scene_options.cache_texel_m = c.texel_m;
  const auto camera = MakeVirtualCamera(source);
  const CameraInfo& info = camera->options().camera;

  // Rendered once, live: the auto-exposure controller meters each frame for the next.
  AutoControllerOptions auto_options;
  auto_options.initial_exposure_ms = c.fixed_exposure_ms;
  auto_options.max_exposure_ms = c.max_exposure_ms;
  const auto controller = MakeAutoController(auto_options);
  SourceInfo source_info;
  source_info.camera = info;
  source_info.has_depth = true;
  source_info.min_exposure_ms = c.min_exposure_ms;
  source_info.max_exposure_ms = c.max_exposure_ms;
  double exposure = controller->Initial(source_info).exposure_ms;
  std::vector<StreamFrame> frames;
  std::vector<StampedPose> truth;
  for (int i = 0; i < c.frames; ++i) {
    const VirtualShot shot = camera->Capture(camera->path().start_time() + i / c.fps, exposure);
    StreamFrame frame{RgbdInputFromShot(shot, i, info), shot.world_from_camera, "shot " + std::to_string(i)};
    if (hide_exposure) frame.input.exposure_ms.reset();
    frames.push_back(std::move(frame));
    truth.push_back({shot.timestamp, shot.world_from_camera});
    CapturedFrame captured;
    captured.timestamp = shot.timestamp;
    captured.rgb = shot.rgb;
    captured.depth = shot.depth;
    captured.exposure_ms = shot.exposure_ms;
    captured.gain = shot.gain;
    exposure = controller->Next(captured, source_info).exposure_ms;
  }
  // The splice: frames 0..splice_at-1, splice_frames of the cavity (same camera), then the circuit again from
  // frame splice_at - splice_back; renumbered at fps. Its truth leaves the foreign frames out.
  std::vector<StreamFrame> spliced;
  std::vector<StampedPose> spliced_truth;
  double splice_deg = 0, splice_m = 0;
  const bool splice = c.splice_frames > 0 && c.splice_at > c.splice_back && c.splice_at < c.frames;
  if (splice) {
    SyntheticSourceOptions cavity_source = source;
    cavity_source.scene = "cavity";
    cavity_source.path.kind = PathKind::kHandheld;
    const auto cavity = MakeVirtualCamera(cavity_source);
    const auto append = [&](StreamFrame frame, bool foreign) {
      const int index = static_cast<int>(spliced.size());
      frame.input.index = index;
      frame.input.timestamp = index / c.fps;
      if (foreign) frame.groundtruth.reset();
      else spliced_truth.push_back({frame.input.timestamp, *frame.groundtruth});
      spliced.push_back(std::move(frame));
    };
    for (int i = 0; i < c.splice_at; ++i) append(frames[i], false);
    for (int i = 0; i < c.splice_frames; ++i) {
      const VirtualShot shot = cavity->Capture(cavity->path().start_time() + i / c.fps, exposure);
      StreamFrame frame{RgbdInputFromShot(shot, 0, info), shot.world_from_camera, "cavity " + std::to_string(i)};
      if (hide_exposure) frame.input.exposure_ms.reset();
      append(std::move(frame), true);
    }
    for (int i = c.splice_at - c.splice_back; i < c.frames; ++i) append(frames[i], false);
    const Eigen::Isometry3d jump =
        frames[c.splice_at - 1].groundtruth->inverse() * *frames[c.splice_at - c.splice_back].groundtruth;
    splice_deg = Eigen::AngleAxisd(jump.rotation()).angle() * 180 / M_PI;
    splice_m = jump.translation().norm();
  }
  const MemoryStream spliced_stream(info, std::move(spliced), !hide_exposure);
  const MemoryStream stream(info, std::move(frames), !hide_exposure);
  double path_m = 0;
  for (std::size_t i = 1; i < truth.size(); ++i)
    path_m += (truth[i].world_from_camera.translation() - truth[i - 1].world_from_camera.translation()).norm();
  std::printf("loop_bench: %s, %dx%d, %d frames at %.0f Hz (%.2f m, %.0f degrees of turn), auto exposure%s, depth "
              "noise x%.1f, motion blur %s; %d timed run(s)\n",
              c.scene.c_str(), c.width, c.height, c.frames, c.fps, path_m, c.angular_speed_deg_s * c.frames / c.fps,
              hide_exposure ? " without its log (estimated)" : " with its log", c.depth_noise_scale,
              c.motion_blur ? "on" : "off", c.runs);

  const hdrslam::testing::TempDir temp;
  const fs::path out_root = keep.empty() ? temp.path() : fs::path(keep);
  fs::create_directories(out_root);
  ReconstructionOptions off;
  off.world = WorldFrame::kGroundTruth;
  off.slam.initial_exposure_ms = c.fixed_exposure_ms;
  off.slam.photometric_without_exposure = hide_exposure;  // the opt-in the hidden-exposure figures were taken with
  off.loop_closure.enabled = false;
  off.overwrite = true;  // --keep DIR may hold an earlier run's
  ReconstructionOptions on = off;
  on.loop_closure.enabled = true;
  int run_id = 0;
  const auto run = [&](const ReconstructionOptions& options) {
    return RunChild(stream, *camera, options, truth, out_root / ("run" + std::to_string(run_id++)));
  };
  std::vector<Figures> offs, ons;
  if (off_only) {
    const Figures f = run(off);
    std::printf("off (frame-to-model): ATE %.2f cm, radiance %.2f%%, %d fused, %.2f frames/s\n", f.ate_cm,
                f.radiance_median, f.fused, f.fps);
    return 0;
  }
  for (int r = 0; r < c.runs; ++r) {
    offs.push_back(run(off));
    ons.push_back(run(on));
  }
  ReconstructionOptions wrong = on;
  {
    const int a = c.frames / 2, b = c.frames / 8;  // a wrong loop between the middle and an early keyframe
    Vector6d offset;
    offset << 1.0, 0, 0, 0, 30 * M_PI / 180, 0;
    wrong.inject_loops.push_back(
        {b, a, truth[b].world_from_camera.inverse() * truth[a].world_from_camera * Exp(offset)});
  }
  const Figures wrong_figures = run(wrong);
  ReconstructionOptions at_truth = off;
  const fs::path poses = out_root / "truth.txt";
  WriteTumTrajectory(poses, truth);
  at_truth.poses_file = poses;
  const Figures truth_figures = run(at_truth);
  Figures splice_figures;
  if (splice)
    splice_figures = RunChild(spliced_stream, *camera, on, spliced_truth, out_root / "splice",
                              {c.splice_at, c.splice_at + c.splice_frames});

  const auto median = [](const std::vector<Figures>& runs, double Figures::*field) {
    std::vector<double> v;
    for (const Figures& f : runs) v.push_back(f.*field);
    return Median(v);
  };
  std::printf("%-34s %9s %10s %7s %9s %9s %10s %12s\n", "run", "ATE [cm]", "radiance", "fused", "loops", "frames/s",
              "total [s]", "memory [MiB]");
  const auto row = [](const char* name, const Figures& f, double fps, double total, double memory) {
    std::printf("%-34s %9.2f %9.2f%% %7d %4d/%-4d %9.2f %10.1f %12.0f\n", name, f.ate_cm, f.radiance_median, f.fused,
                f.accepted, f.candidates, fps, total, memory);
  };
  row("off (frame-to-model)", offs[0], median(offs, &Figures::fps), median(offs, &Figures::total_s),
      median(offs, &Figures::memory_mib));
  row("on (loop closure, re-fused)", ons[0], median(ons, &Figures::fps), median(ons, &Figures::total_s),
      median(ons, &Figures::memory_mib));
  row("on, one wrong loop injected", wrong_figures, wrong_figures.fps, wrong_figures.total_s, wrong_figures.memory_mib);
  row("fused at the true poses (--poses)", truth_figures, truth_figures.fps, truth_figures.total_s,
      truth_figures.memory_mib);
  if (splice)
    row("splice, loop closure on", splice_figures, splice_figures.fps, splice_figures.total_s,
        splice_figures.memory_mib);
  const double fps_ratio = median(ons, &Figures::fps) / median(offs, &Figures::fps);
  const double wall_ratio = median(ons, &Figures::total_s) / median(offs, &Figures::total_s);
  const double memory_ratio = median(ons, &Figures::memory_mib) / median(offs, &Figures::memory_mib);
  const auto verdict = [](bool ok) { return ok ? "holds" : "MISSED"; };
  std::printf("\nbars (issue 23, item 7), on %d frames (the issue asks for 2000):\n", c.frames);
  std::printf("  frame-to-model drifts >= 3 cm:            %.2f cm   %s\n", offs[0].ate_cm, verdict(offs[0].ate_cm >= 3));
  std::printf("  ATE with loop closure <= 1 cm:            %.2f cm   %s\n", ons[0].ate_cm, verdict(ons[0].ate_cm <= 1));
  std::printf("  wrong loop absorbed (ATE within 10%%):     %.2f vs %.2f cm   %s\n", wrong_figures.ate_cm,
              ons[0].ate_cm, verdict(wrong_figures.ate_cm <= 1.1 * ons[0].ate_cm));
  std::printf("  radiance error within 0.5 points of --poses: %.2f%% vs %.2f%%   %s\n", ons[0].radiance_median,
              truth_figures.radiance_median, verdict(ons[0].radiance_median <= truth_figures.radiance_median + 0.5));
  std::printf("  tracking-pass frames/s >= 0.9x:           %.3fx   %s\n", fps_ratio, verdict(fps_ratio >= 0.9));
  std::printf("  total wall time <= 2x:                    %.3fx   %s\n", wall_ratio, verdict(wall_ratio <= 2));
  std::printf("  peak memory <= 1.2x:                      %.3fx   %s\n", memory_ratio, verdict(memory_ratio <= 1.2));
  if (splice) {
    const int after = c.splice_at + c.splice_frames;
    const int recovery = splice_figures.first_fused_after < 0 ? -1 : splice_figures.first_fused_after - after;
    std::printf("  splice (%d cavity frames after frame %d; the camera moved %.0f degrees, %.2f m):\n", c.splice_frames,
                c.splice_at, splice_deg, splice_m);
    std::printf("    foreign frames fused: %d   %s\n", splice_figures.foreign_fused,
                verdict(splice_figures.foreign_fused == 0));
    std::printf("    tracking recovered %d frames after them (<= 30)   %s\n", recovery,
                verdict(recovery >= 0 && recovery <= 30));
  }
  return 0;
}
