// Thread-count benchmark (issue 19 item 7): frames/s of the whole pipeline (DenseSlam::ProcessFrame on preloaded
// frames of the benchmark office, calib_data/bench/reconstruct_bench.yaml) at 1, 2, 4 and 16 threads, and the
// ratio of the 16-thread figure to the 2-thread one, which must be >= 0.8: a --threads above the core count may
// not gain, but it must not cost (it did: 2.5 frames/s at 16 threads against 90 at 2 on a 2-core machine). The
// thread count is set as --threads sets it (SetDefaultThreadCount), so it is capped like the tools' (at 4 x the
// hardware concurrency); both the count asked for and the one in effect are printed.
// Usage: threads_bench [CONFIG.yaml] [--frames N] [--runs R] [--size WxH] [--threads A,B,...]
//        (defaults: 21 frames, the median of 3 runs, 160x120, 1,2,4,16). Exit status 1 if the ratio is < 0.8.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench_office.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

// Frames/s of one run over `frames` (ProcessFrame only), on a fresh pipeline.
double FramesPerSecond(const bench::BenchConfig& c, const VirtualCamera& camera, const std::vector<RgbdInput>& frames) {
  const auto slam = bench::MakeBenchSlam(c, camera);
  double seconds = 0.0;
  for (const RgbdInput& input : frames) {
    const Timer timer;
    slam->ProcessFrame(input);
    seconds += timer.ElapsedSeconds();
  }
  return static_cast<double>(frames.size()) / seconds;
}

[[noreturn]] void Usage(const char* message) {
  std::fprintf(stderr, "threads_bench: %s (see the usage at the top of the source)\n", message);
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  ConfigureLogging(-1);
  std::string config_path = "calib_data/bench/reconstruct_bench.yaml";
  int frames = 21, runs = 3, width = 160, height = 120;
  std::vector<int> counts = {1, 2, 4, 16};
  for (int i = 1; i < argc; ++i) {
    const char* value = i + 1 < argc ? argv[i + 1] : "";
    if (!std::strcmp(argv[i], "--frames")) {
      frames = std::atoi(value), ++i;
      if (frames < 2) Usage("--frames needs a count >= 2");
    } else if (!std::strcmp(argv[i], "--runs")) {
      runs = std::atoi(value), ++i;
      if (runs < 1) Usage("--runs needs a count >= 1");
    } else if (!std::strcmp(argv[i], "--size")) {
      if (std::sscanf(value, "%dx%d", &width, &height) != 2 || width < 16 || height < 16) Usage("--size needs WxH");
      ++i;
    } else if (!std::strcmp(argv[i], "--threads")) {
      counts.clear();
      std::stringstream list(value);
      for (std::string item; std::getline(list, item, ',');) counts.push_back(std::atoi(item.c_str()));
      if (counts.empty() || *std::min_element(counts.begin(), counts.end()) < 1) Usage("--threads needs counts >= 1");
      ++i;
    } else if (argv[i][0] == '-') {
      Usage("unknown option");
    } else {
      config_path = argv[i];
    }
  }
  bench::BenchConfig c = bench::ReadBenchConfig(config_path);
  c.frames = frames;
  const CameraInfo info = bench::BenchCamera(width, height);
  const auto camera = bench::MakeBenchCamera(c, info);
  std::vector<RgbdInput> inputs;
  for (int i = 0; i < frames; ++i)
    inputs.push_back(RgbdInputFromShot(camera->Capture(i / c.fps, c.fixed_exposure_ms), i, info));

  std::printf("pipeline frames/s, the office at %dx%d, %d preloaded frames, median of %d runs; %u hardware threads\n",
              width, height, frames, runs, std::thread::hardware_concurrency());
  std::printf("%9s %10s %10s %10s\n", "threads", "in effect", "frames/s", "ms/frame");
  double at_2 = 0.0, at_16 = 0.0;
  for (int threads : counts) {
    SetDefaultThreadCount(threads);
    FramesPerSecond(c, *camera, inputs);  // warm-up: the pool's threads and their scratch buffers
    std::vector<double> rates;
    for (int r = 0; r < runs; ++r) rates.push_back(FramesPerSecond(c, *camera, inputs));
    std::sort(rates.begin(), rates.end());
    const double rate = rates[rates.size() / 2];
    std::printf("%9d %10d %10.1f %10.2f\n", threads, DefaultThreadCount(), rate, 1e3 / rate);
    if (threads == 2) at_2 = rate;
    if (threads == 16) at_16 = rate;
  }
  SetDefaultThreadCount(0);
  if (at_2 > 0.0 && at_16 > 0.0) {
    const double ratio = at_16 / at_2;
    std::printf("16 threads / 2 threads: %.2f (must be >= 0.8): %s\n", ratio, ratio >= 0.8 ? "ok" : "TOO SLOW");
    if (ratio < 0.8) return 1;
  }
  return 0;
}
