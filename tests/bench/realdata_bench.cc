// Real-frame benchmark (issue 22, "Real frames"): the 50 Kinect v1 frames of 7-Scenes redkitchen in
// ../shared/realdata/7scenes-redkitchen-f150-199 (from the project's root; see its README), read as a sequence
// directory without exposure log or CRF (the sRGB fallback of hdrslam-reconstruct, exposures estimated against
// the model), preloaded, then DenseSlam::ProcessFrame over them R times at each thread count (fresh pipeline per
// run, runs interleaved). Prints frames/s (median of the runs), mean ms per stage, Gauss-Newton iterations,
// surfels, peak memory and ATE (hdrslam-evaluate's association and rigid alignment), the 2-thread / 1-thread
// ratio, whether every run gave the same trajectory, then Open3D's RGB-D odometry + TSDF integration on the same
// frames through scripts/compare-open3d in the same run, and the figures against the bars.
// Skips with a message (exit 0) when the folder is absent.
// --preprocess-only: preprocessing alone (Preprocessor::Process, the first stage), every frame R times at each
// thread count, the fastest and the median per frame, averaged over the frames: a quick A/B of that stage.
// Usage: realdata_bench [SEQDIR] [--runs R] [--threads A,B,...] [--build DIR] [--no-open3d] [--preprocess-only]
//   (defaults: 3 runs, threads 1,2 plus the machine's default where it differs; DIR, the build tree whose tools/
//   compare-open3d runs, defaults to the one holding this program)
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/pipeline.h"
#include "hdrslam/slam/rgbd_stream.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;
namespace fs = std::filesystem;

constexpr double kBarFramesPerSecond = 25.0;  // issue 22's bars on the real frames
constexpr double kBarOpen3dRatio = 12.0;
constexpr double kBarThreadScaling = 1.7;     // 2 threads against 1

struct Run {
  int threads = 0;
  double frames_per_second = 0.0;
  double cpu_ms = 0.0;   // CPU time of ProcessFrame per frame, all threads (robust to other work on the machine)
  StageTimings mean_ms;  // per frame
  double iterations = 0.0;  // Gauss-Newton iterations per tracked frame
  std::size_t surfels = 0;
  double bytes_per_surfel = 0.0, chunk_bytes_per_surfel = 0.0;  // allocated: the map's arrays, its block table
  int rejected = 0;
  double ate_rmse_m = 0.0;
  std::vector<StampedPose> trajectory;
  std::vector<StageTimings> frame_ms;  // per frame (total: ProcessFrame's wall time as the bench measures it)
};

Run RunOnce(const std::vector<StreamFrame>& frames, const CameraInfo& camera, const StreamCalibration& calibration,
            const std::vector<StampedPose>& truth, int threads) {
  SetDefaultThreadCount(threads);
  DenseSlam slam(camera, calibration.crf, calibration.vignetting, SlamOptions{});
  if (frames.front().groundtruth) slam.SetFirstPose(*frames.front().groundtruth);  // as compare-open3d's --world
  Run run;
  run.threads = threads;
  double seconds = 0.0;
  std::clock_t cpu = 0;
  int tracked = 0, iterations = 0;
  StageTimings sum;
  for (const StreamFrame& frame : frames) {
    const Timer timer;
    const std::clock_t cpu_start = std::clock();  // CPU time of the process, all threads
    const FrameReport report = slam.ProcessFrame(frame.input);
    cpu += std::clock() - cpu_start;
    const double frame_seconds = timer.ElapsedSeconds();
    seconds += frame_seconds;
    run.frame_ms.push_back(report.timings);
    run.frame_ms.back().total = 1e3 * frame_seconds;
    sum += report.timings;
    if (report.tracking.iterations > 0) ++tracked, iterations += report.tracking.iterations;
    if (report.fused) run.trajectory.push_back({report.timestamp, report.tracking.world_from_camera});
    else ++run.rejected;
  }
  const double n = static_cast<double>(frames.size());
  run.frames_per_second = n / seconds;
  run.cpu_ms = 1e3 * static_cast<double>(cpu) / CLOCKS_PER_SEC / n;
  run.mean_ms = {sum.preprocess / n, sum.track / n, sum.fuse / n, sum.predict / n, sum.control / n, sum.total / n};
  run.iterations = tracked > 0 ? static_cast<double>(iterations) / tracked : 0.0;
  run.surfels = slam.map().live();
  run.bytes_per_surfel = static_cast<double>(slam.map().capacity_bytes()) / std::max<std::size_t>(run.surfels, 1);
  run.chunk_bytes_per_surfel = static_cast<double>(slam.map().bookkeeping_bytes()) / std::max<std::size_t>(run.surfels, 1);
  run.ate_rmse_m = EvaluateTrajectory(run.trajectory, truth).ate_m.rmse;
  return run;
}

// Per frame and stage the fastest of the runs, then the mean over the frames: what other work on a shared machine
// adds to a run's time is left out (it only ever adds), so two builds compare on a busy machine.
StageTimings BestOfRuns(const std::vector<Run>& runs) {
  StageTimings mean;
  const std::size_t frames = runs.front().frame_ms.size();
  for (double StageTimings::*field : {&StageTimings::preprocess, &StageTimings::track, &StageTimings::fuse,
                                      &StageTimings::predict, &StageTimings::total}) {
    double sum = 0.0;
    for (std::size_t i = 0; i < frames; ++i) {
      double best = runs.front().frame_ms[i].*field;
      for (const Run& run : runs) best = std::min(best, run.frame_ms[i].*field);
      sum += best;
    }
    mean.*field = sum / static_cast<double>(frames);
  }
  return mean;
}

// --preprocess-only: ms per frame of Preprocessor::Process, fastest and median of `runs` per frame, averaged.
void PreprocessOnly(const std::vector<StreamFrame>& frames, const CameraInfo& camera,
                    const StreamCalibration& calibration, const std::vector<int>& counts, int runs) {
  const Preprocessor preprocessor(camera, calibration.crf, calibration.vignetting, SlamOptions{}.preprocess);
  std::printf("%-8s %12s %12s   (Preprocessor::Process, %d runs per frame)\n", "threads", "fastest ms", "median ms",
              runs);
  for (int threads : counts) {
    SetDefaultThreadCount(threads);
    double fastest = 0.0, median = 0.0;
    // The previous result is released only once the next one exists, as in the pipeline, where the frame's
    // buffers come and go among the map's and prediction's: otherwise glibc returns the whole frame's memory to
    // the system after each call and the timings are mostly the page faults of mapping it again.
    Frame kept;
    for (const StreamFrame& frame : frames) {
      std::vector<double> ms;
      for (int r = 0; r < runs; ++r) {
        const Timer timer;
        kept = preprocessor.Process(frame.input);
        ms.push_back(1e3 * timer.ElapsedSeconds());
      }
      fastest += *std::min_element(ms.begin(), ms.end());
      median += Median(ms);
    }
    const double n = static_cast<double>(frames.size());
    std::printf("%-8d %12.2f %12.2f\n", threads, fastest / n, median / n);
  }
  SetDefaultThreadCount(0);
}

bool SameTrajectory(const std::vector<StampedPose>& a, const std::vector<StampedPose>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].timestamp != b[i].timestamp || a[i].world_from_camera.matrix() != b[i].world_from_camera.matrix()) return false;
  return true;
}

// The median over runs of one figure.
template <typename F>
double MedianOf(const std::vector<Run>& runs, F figure) {
  std::vector<double> values;
  for (const Run& run : runs) values.push_back(figure(run));
  return Median(values);
}

struct Open3dFigures {
  bool available = false;
  std::string why;  // when not available
  double frames_per_second = 0.0, ate_rmse_m = 0.0;
  double hdrslam_frames_per_second = 0.0, hdrslam_ate_rmse_m = 0.0;  // compare-open3d's hdrslam-reconstruct run
  std::string version;
};

// scripts/compare-open3d on `sequence` into a temporary directory (removed afterwards): Open3D's figures and
// those of the hdrslam-reconstruct run it makes beside it.
Open3dFigures RunOpen3d(const fs::path& sequence, const fs::path& build) {
  Open3dFigures figures;
  const fs::path script = "scripts/compare-open3d";
  if (!fs::exists(script)) {
    figures.why = "scripts/compare-open3d not found (run from the project's root)";
    return figures;
  }
  if (std::system("/usr/bin/python3 -c 'import open3d' >/dev/null 2>&1") != 0) {
    figures.why = "/usr/bin/python3 cannot import open3d (scripts/install-deps installs python3-open3d)";
    return figures;
  }
  char pattern[] = "/tmp/realdata_bench.XXXXXX";
  if (!mkdtemp(pattern)) {
    figures.why = "cannot create a temporary directory";
    return figures;
  }
  const fs::path temporary = pattern, output = temporary / "comparison", log = temporary / "compare-open3d.log";
  const std::string command = "'" + script.string() + "' '" + sequence.string() + "' -o '" + output.string() +
                              "' --build '" + build.string() + "' >'" + log.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(output / "comparison.json");
  if (status != 0 || !in) {
    std::ifstream log_in(log);
    std::stringstream text;
    text << log_in.rdbuf();
    std::string tail = text.str();
    if (tail.size() > 600) tail = "..." + tail.substr(tail.size() - 600);
    figures.why = "scripts/compare-open3d failed (exit status " + std::to_string(status) + "):\n" + tail;
  } else {
    const nlohmann::json comparison = nlohmann::json::parse(in);
    for (const auto& tool : comparison["tools"]) {
      const double fps = tool["frames_per_second"], ate = tool["ate_rmse_m"];
      if (tool["tool"] == "Open3D") figures.frames_per_second = fps, figures.ate_rmse_m = ate;
      else figures.hdrslam_frames_per_second = fps, figures.hdrslam_ate_rmse_m = ate;
    }
    figures.available = true;
  }
  std::error_code ignored;
  fs::remove_all(temporary, ignored);
  return figures;
}

const char* Verdict(bool pass) { return pass ? "PASS" : "FAIL"; }

[[noreturn]] void Usage(const char* message) {
  std::fprintf(stderr, "realdata_bench: %s (see the usage at the top of the source)\n", message);
  std::exit(2);
}

// The build tree holding this program (BUILD/tests/bench/realdata_bench).
fs::path OwnBuildTree() {
  std::error_code error;
  const fs::path self = fs::read_symlink("/proc/self/exe", error);
  return error ? fs::path("build-release") : self.parent_path().parent_path().parent_path();
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each line as it is printed, also into a file or pipe
  ConfigureLogging(-1);
  fs::path sequence = "../shared/realdata/7scenes-redkitchen-f150-199";
  fs::path build = OwnBuildTree();
  int runs = 3;
  bool open3d = true, preprocess_only = false;
  std::vector<int> counts = {1, 2};
  for (int i = 1; i < argc; ++i) {
    const char* value = i + 1 < argc ? argv[i + 1] : "";
    if (!std::strcmp(argv[i], "--runs")) {
      runs = std::atoi(value), ++i;
      if (runs < 1) Usage("--runs needs a count >= 1");
    } else if (!std::strcmp(argv[i], "--threads")) {
      counts.clear();
      std::stringstream list(value);
      for (std::string item; std::getline(list, item, ',');) counts.push_back(std::atoi(item.c_str()));
      if (counts.empty() || *std::min_element(counts.begin(), counts.end()) < 1) Usage("--threads needs counts >= 1");
      ++i;
    } else if (!std::strcmp(argv[i], "--build")) {
      build = value, ++i;
    } else if (!std::strcmp(argv[i], "--no-open3d")) {
      open3d = false;
    } else if (!std::strcmp(argv[i], "--preprocess-only")) {
      preprocess_only = true;
    } else if (argv[i][0] == '-') {
      Usage("unknown option");
    } else {
      sequence = argv[i];
    }
  }
  if (!fs::is_directory(sequence)) {
    std::printf("realdata_bench: %s not found: skipped (the real frames live beside the project, in shared/; "
                "run from the project's root)\n",
                sequence.string().c_str());
    return 0;
  }
  const int machine_threads = DefaultThreadCount();
  if (std::find(counts.begin(), counts.end(), machine_threads) == counts.end()) counts.push_back(machine_threads);

  std::vector<StreamFrame> frames;
  std::vector<StampedPose> truth;
  CameraInfo camera;
  StreamCalibration calibration;
  try {
    const auto stream = OpenRgbdStream(sequence);
    camera = stream->camera();
    calibration = LoadStreamCalibration(camera);  // no CRF: sRGB, as hdrslam-reconstruct assumes
    for (int i = 0; i < stream->size(); ++i) {
      std::string problem;
      frames.push_back(stream->Read(i, &problem));
      if (!problem.empty()) throw Error(problem);
    }
    truth = ReadTumTrajectory(sequence / "groundtruth.txt");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "realdata_bench: %s\n", e.what());
    return 1;
  }
  if (frames.empty()) {
    std::fprintf(stderr, "realdata_bench: %s holds no frames\n", sequence.string().c_str());
    return 1;
  }
  std::printf("real frames: %s, %zu frames %dx%d, CRF %s, exposures %s; %d runs per thread count, "
              "%d threads by default\n\n",
              sequence.filename().string().c_str(), frames.size(), camera.width, camera.height,
              calibration.crf_source.c_str(), frames.front().input.exposure_ms ? "recorded" : "estimated", runs,
              machine_threads);

  if (preprocess_only) {
    PreprocessOnly(frames, camera, calibration, counts, runs);
    return 0;
  }
  std::map<int, std::vector<Run>> by_threads;
  for (int r = 0; r < runs; ++r)
    for (int threads : counts) by_threads[threads].push_back(RunOnce(frames, camera, calibration, truth, threads));
  SetDefaultThreadCount(0);
  bool identical = true;
  const std::vector<StampedPose>& reference = by_threads.begin()->second.front().trajectory;
  for (const auto& [threads, list] : by_threads)
    for (const Run& run : list) identical = identical && SameTrajectory(run.trajectory, reference);

  std::printf("%-8s %9s %8s %8s %8s %8s %8s %8s %6s %9s %7s %10s\n", "threads", "frames/s", "CPU ms", "prep",
              "track", "fuse", "predict", "total", "GN it", "surfels", "reject", "ATE [mm]");
  for (const auto& [threads, list] : by_threads) {
    auto ms = [&](double StageTimings::*field) { return MedianOf(list, [&](const Run& r) { return r.mean_ms.*field; }); };
    std::printf("%-8d %9.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %6.1f %9.0f %7.0f %10.2f\n", threads,
                MedianOf(list, [](const Run& r) { return r.frames_per_second; }),
                MedianOf(list, [](const Run& r) { return r.cpu_ms; }), ms(&StageTimings::preprocess),
                ms(&StageTimings::track), ms(&StageTimings::fuse), ms(&StageTimings::predict),
                ms(&StageTimings::total), MedianOf(list, [](const Run& r) { return r.iterations; }),
                MedianOf(list, [](const Run& r) { return static_cast<double>(r.surfels); }),
                MedianOf(list, [](const Run& r) { return static_cast<double>(r.rejected); }),
                1e3 * MedianOf(list, [](const Run& r) { return r.ate_rmse_m; }));
  }
  {
    const Run& run = by_threads.begin()->second.front();
    std::printf("map: %.1f bytes per surfel allocated (%zu payload), %.2f for the block table\n", run.bytes_per_surfel,
                SurfelMap::kBytesPerSurfel, run.chunk_bytes_per_surfel);
  }
  std::printf("best of the runs, per frame (the same frames' fastest run; less sensitive to other work):\n");
  for (const auto& [threads, list] : by_threads) {
    const StageTimings best = BestOfRuns(list);
    std::printf("%-8d %9.2f %8s %8.2f %8.2f %8.2f %8.2f %8.2f\n", threads, 1e3 / best.total, "", best.preprocess,
                best.track, best.fuse, best.predict, best.total);
  }
  struct rusage usage {};
  getrusage(RUSAGE_SELF, &usage);
  std::printf("(ms: mean per frame, median of the runs; CPU ms: all threads' CPU time per frame; track includes the exposure estimation; GN it: "
              "Gauss-Newton iterations per tracked frame)\n");
  std::printf("peak memory %.0f MiB; every run's trajectory bit-identical (all thread counts): %s\n\n",
              static_cast<double>(usage.ru_maxrss) / 1024.0, identical ? "yes" : "NO");

  auto fps_at = [&](int threads) {
    return MedianOf(by_threads[threads], [](const Run& r) { return r.frames_per_second; });
  };
  const double fps = fps_at(machine_threads);
  const double ate_m = MedianOf(by_threads[machine_threads], [](const Run& r) { return r.ate_rmse_m; });
  std::printf("bar: frames/s %.2f at %d threads >= %.0f: %.2fx of the bar, %s\n", fps, machine_threads,
              kBarFramesPerSecond, fps / kBarFramesPerSecond, Verdict(fps >= kBarFramesPerSecond));
  if (by_threads.count(1) && by_threads.count(2)) {
    const double scaling = fps_at(2) / fps_at(1);
    std::printf("bar: 2 threads / 1 thread %.2fx >= %.1fx: %s\n", scaling, kBarThreadScaling,
                Verdict(scaling >= kBarThreadScaling));
  }
  if (!open3d) {
    std::printf("Open3D: skipped (--no-open3d)\n");
    return 0;
  }
  std::printf("\nOpen3D: scripts/compare-open3d (hdrslam-reconstruct --preload, then Open3D's RGB-D odometry + "
              "ScalableTSDFVolume) on the same frames ...\n");
  std::fflush(stdout);
  const Open3dFigures o3d = RunOpen3d(sequence, build);
  if (!o3d.available) {
    std::printf("Open3D: not available: %s\n", o3d.why.c_str());
    return 0;
  }
  std::printf("Open3D: %.2f frames/s, ATE %.2f mm (compare-open3d's hdrslam-reconstruct run beside it: %.2f "
              "frames/s, ATE %.2f mm)\n",
              o3d.frames_per_second, 1e3 * o3d.ate_rmse_m, o3d.hdrslam_frames_per_second, 1e3 * o3d.hdrslam_ate_rmse_m);
  const double ratio = fps / o3d.frames_per_second;
  std::printf("bar: frames/s %.2fx Open3D's >= %.0fx: %.2fx of the bar, %s\n", ratio, kBarOpen3dRatio,
              ratio / kBarOpen3dRatio, Verdict(ratio >= kBarOpen3dRatio));
  std::printf("bar: ATE %.2f mm <= Open3D's %.2f mm: %s\n", 1e3 * ate_m, 1e3 * o3d.ate_rmse_m,
              Verdict(ate_m <= o3d.ate_rmse_m));
  return 0;
}
