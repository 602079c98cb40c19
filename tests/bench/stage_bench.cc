// Per-stage micro-benchmarks (issue 6, Google Benchmark) of the SLAM pipeline on the benchmark office
// (calib_data/bench/reconstruct_bench.yaml) at 640x480 and 320x240, so that a regression shows up in the stage
// that caused it. Each size is set up once: the office rendered along its hand-held path at the fixed exposure,
// the first `--frames N` frames (default 60) run through DenseSlam, and the next frame then timed stage by stage
// on the state the pipeline had built: preprocessing (eq. 2, pyramid), tracking against the latest prediction,
// fusion into a copy of the map (the copy is not timed), view prediction on the map after that fusion, and the
// exposure controller (eq. 6). Counters: surfels in the map, surfels in view.
// Usage: stage_bench [CONFIG.yaml] [--frames N] [Google Benchmark flags, e.g. --benchmark_filter=Fuse
//        --benchmark_repetitions=5 --benchmark_format=json]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "bench_office.h"
#include "hdrslam/slam/exposure_control.h"
#include "hdrslam/slam/fusion.h"
#include "hdrslam/slam/pipeline.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/tracking.h"
#include "hdrslam/util/logging.h"

namespace {
using namespace hdrslam;

std::string g_config = "calib_data/bench/reconstruct_bench.yaml";
int g_frames = 60;

// The pipeline's state before frame `next.index` and that frame, at one image size.
struct StageState {
  std::unique_ptr<DenseSlam> slam;
  std::unique_ptr<Preprocessor> preprocessor;
  RgbdInput next;
  Frame frame;                  // `next`, preprocessed
  TrackingResult tracked;       // `frame` tracked against slam's prediction
  SurfelMap after;              // the map with `frame` fused
  ModelPrediction prediction;   // of `after` at the tracked pose
};

const StageState& State(int width) {
  static std::map<int, std::unique_ptr<StageState>> states;
  auto& state = states[width];
  if (state) return *state;
  state = std::make_unique<StageState>();
  bench::BenchConfig c = bench::ReadBenchConfig(g_config);
  c.frames = g_frames + 1;
  const int height = c.height * width / c.width;
  const CameraInfo info = bench::BenchCamera(width, height);
  const auto camera = bench::MakeBenchCamera(c, info);
  state->slam = bench::MakeBenchSlam(c, *camera);
  for (int i = 0; i < g_frames; ++i)
    state->slam->ProcessFrame(RgbdInputFromShot(camera->Capture(i / c.fps, c.fixed_exposure_ms), i, info));
  state->next = RgbdInputFromShot(camera->Capture(g_frames / c.fps, c.fixed_exposure_ms), g_frames, info);
  const SlamOptions& used = state->slam->options();
  state->preprocessor = std::make_unique<Preprocessor>(info, camera->response().ToInverseResponse(),
                                                       camera->vignetting(), used.preprocess);
  state->frame = state->preprocessor->Process(state->next);
  state->tracked = TrackFrame(state->frame, state->slam->prediction(), state->slam->world_from_camera(), used.tracking);
  state->after = state->slam->map();
  FuseFrame(state->frame, state->tracked.world_from_camera, state->frame.index, used.fusion, &state->after);
  PredictView(state->after, state->tracked.world_from_camera, state->slam->intrinsics(), state->frame.index,
              used.prediction, &state->prediction);
  return *state;
}

void Counters(benchmark::State& bm, const StageState& s) {
  bm.counters["surfels"] = static_cast<double>(s.after.size());
  bm.counters["in_view"] = static_cast<double>(s.prediction.surfels_in_view);
}

void BM_Preprocess(benchmark::State& bm) {
  const StageState& s = State(static_cast<int>(bm.range(0)));
  for (auto _ : bm) benchmark::DoNotOptimize(s.preprocessor->Process(s.next));
}

void BM_Track(benchmark::State& bm) {
  const StageState& s = State(static_cast<int>(bm.range(0)));
  Tracker tracker(s.slam->options().tracking);
  for (auto _ : bm)
    benchmark::DoNotOptimize(tracker.Track(s.frame, s.slam->prediction(), s.slam->world_from_camera()));
  bm.counters["iterations_gn"] = s.tracked.iterations;
}

void BM_Fuse(benchmark::State& bm) {
  const StageState& s = State(static_cast<int>(bm.range(0)));
  SurfelMap map;
  Fuser fuser(s.slam->options().fusion);
  for (auto _ : bm) {
    bm.PauseTiming();
    map = s.slam->map();
    bm.ResumeTiming();
    benchmark::DoNotOptimize(fuser.Fuse(s.frame, s.tracked.world_from_camera, s.frame.index, &map));
  }
  Counters(bm, s);
}

void BM_Predict(benchmark::State& bm) {
  const StageState& s = State(static_cast<int>(bm.range(0)));
  ModelPrediction prediction;
  ViewPredictor predictor(s.slam->options().prediction);
  for (auto _ : bm) {
    predictor.Predict(s.after, s.tracked.world_from_camera, s.slam->intrinsics(), s.frame.index, &prediction);
    benchmark::ClobberMemory();
  }
  Counters(bm, s);
}

void BM_ExposureControl(benchmark::State& bm) {
  const StageState& s = State(static_cast<int>(bm.range(0)));
  for (auto _ : bm)
    benchmark::DoNotOptimize(
        ChooseNextExposure(s.prediction.saturation, s.frame.exposure_ms, s.slam->options().exposure_control));
}

// Wall time (the stages run on the pipeline's thread pool), milliseconds.
BENCHMARK(BM_Preprocess)->Arg(640)->Arg(320)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Track)->Arg(640)->Arg(320)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fuse)->Arg(640)->Arg(320)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Predict)->Arg(640)->Arg(320)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ExposureControl)->Arg(640)->Arg(320)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  ConfigureLogging(-1);
  // Our own arguments first; the rest goes to Google Benchmark.
  std::vector<char*> rest = {argv[0]};
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) {
      g_frames = std::atoi(argv[++i]);
      if (g_frames < 2) {
        std::fprintf(stderr, "stage_bench: --frames needs a count >= 2, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (std::strncmp(argv[i], "--benchmark_", 12) != 0 && argv[i][0] != '-') {
      g_config = argv[i];
    } else {
      rest.push_back(argv[i]);
    }
  }
  int rest_count = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_count, rest.data());
  if (benchmark::ReportUnrecognizedArguments(rest_count, rest.data())) return 2;
  std::printf("stage benchmark: the state after %d frames of %s\n", g_frames, g_config.c_str());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
