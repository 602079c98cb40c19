// Fusion and view-prediction benchmark (issue 4): the office at 640x480 (CameraInfo defaults), frames rendered
// along a short hand-held-like arc with 1 mm depth noise and fused at their true poses; per frame the time of
// FuseFrame and of PredictView (the next frame's prediction), medians over the frames after the first, and the
// map's size and bytes per surfel. Rendering is excluded from the timings. Besides wall time it reports the CPU
// time of the process per call (all threads), which a busy machine inflates far less than wall time.
// Then it repeats the last frame's FuseFrame (on copies of the map before it) and PredictView R times and prints
// the minimum and median, the minimum being the figure for a machine nobody else is using.
// It also times Preprocessor::Process (sRGB response, no vignetting, 16-bit depth) on each rendered view, and,
// side by side in the same loop, the last frame's fusion with its index map from the whole map, from the
// candidates the previous frame's prediction kept (issue 22, item 2; both without the block table) and through
// the block table, and the prediction with and without keeping them.
// Usage: fusion_bench [--frames N] [--threads T] [--width W] [--repeat R]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <vector>

#include "../slam/surfel_test_frames.h"
#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/fusion.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/surfel_projection.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

double CpuMs() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return 1e3 * t.tv_sec + 1e-6 * t.tv_nsec;
}

// The 8-bit sRGB image and 16-bit depth a camera would deliver for `view` at `exposure_ms`.
RgbdInput InputFromView(const RenderedView& view, const CameraInfo& camera, double exposure_ms, int index) {
  RgbdInput input;
  input.index = index;
  input.exposure_ms = exposure_ms;
  input.depth_scale = camera.depth_scale;
  input.rgb.create(view.radiance.size(), CV_8UC3);
  input.depth.create(view.depth_m.size(), CV_16U);
  for (int y = 0; y < view.radiance.rows; ++y)
    for (int x = 0; x < view.radiance.cols; ++x) {
      const cv::Vec3f l = view.radiance.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c)
        input.rgb.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<std::uint8_t>(
            255.0 * std::pow(std::min(1.0, std::max(0.0, l[c] * exposure_ms)), 1.0 / 2.2));
      input.depth.at<std::uint16_t>(y, x) = cv::saturate_cast<std::uint16_t>(view.depth_m.at<float>(y, x) * camera.depth_scale);
    }
  return input;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values.empty() ? 0.0 : values[values.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 30, threads = 0, width = 640, repeat = 15;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--frames")) frames = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--width")) width = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--repeat")) repeat = std::atoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "usage: fusion_bench [--frames N] [--threads T] [--width W] [--repeat R]\n");
      return 2;
    }
  }
  const Scene scene(BuiltinScene("office"), testing::CoarseSceneOptions());
  const CameraInfo camera = testing::SmallCamera(width, width * 3 / 4);
  const ViewRenderer renderer(camera);
  const CameraPathHint& hint = scene.description().path;
  FusionOptions fusion_options;
  fusion_options.num_threads = threads;
  PredictionOptions prediction_options;
  prediction_options.num_threads = threads;
  Fuser fuser(fusion_options);  // the stages as the pipeline holds them (buffers kept from frame to frame)
  ViewPredictor predictor(prediction_options);
  PreprocessOptions preprocess_options;
  preprocess_options.num_threads = threads;
  const Preprocessor preprocessor(camera, InverseResponse::Srgb(), VignettingMap(), preprocess_options);
  std::vector<double> preprocess_ms;
  SurfelMap map;
  ModelPrediction prediction;
  std::vector<double> fuse_ms, predict_ms, fuse_cpu_ms, predict_cpu_ms;
  RenderedView view;
  SurfelMap map_before_last;
  Frame last_frame;
  Eigen::Isometry3d last_pose = Eigen::Isometry3d::Identity(), previous_pose = last_pose;
  for (int f = 0; f < frames; ++f) {
    const double a = 0.6 * f / std::max(1, frames - 1);  // about 35 degrees of pan over the run
    const Eigen::Vector3d position = hint.start + Eigen::Vector3d(0.3 * a, 0.1 * a, 0.02 * std::sin(5 * a));
    const Eigen::Vector3d target = hint.look_at + Eigen::Vector3d(1.5 * std::sin(a), 0.0, 0.1 * a);
    const Eigen::Isometry3d pose = LookAt(position, target, hint.up);
    if (f == frames - 1) previous_pose = last_pose;  // the pose of frame f - 1 (set below at every frame)
    renderer.Render(scene, pose, &view);
    {
      const RgbdInput input = InputFromView(view, camera, 10.0, f);
      Timer timer;
      const Frame processed = preprocessor.Process(input);
      preprocess_ms.push_back(1e3 * timer.ElapsedSeconds());
    }
    const Frame frame = testing::FrameFromView(view, camera, {0.001, 0.01, static_cast<std::uint64_t>(f + 1)}, 10.0, f);
    if (f == frames - 1) {
      map_before_last = map;
      last_frame = frame;
      last_pose = pose;
    }
    Timer timer;
    double cpu = CpuMs();
    const FusionStats stats = fuser.Fuse(frame, pose, f, &map);
    const double fuse = 1e3 * timer.ElapsedSeconds(), fuse_cpu = CpuMs() - cpu;
    if (f < frames - 1) last_pose = pose;
    timer.Restart();
    cpu = CpuMs();
    predictor.Predict(map, pose, frame.intrinsics(), f + 1, &prediction);
    const double predict = 1e3 * timer.ElapsedSeconds(), predict_cpu = CpuMs() - cpu;
    if (f > 0) {
      fuse_ms.push_back(fuse);
      predict_ms.push_back(predict);
      fuse_cpu_ms.push_back(fuse_cpu);
      predict_cpu_ms.push_back(predict_cpu);
    }
    std::printf("frame %2d: fuse %6.2f ms (%s), predict %6.2f ms (%d in view), map %zu surfels\n", f, fuse,
                stats.BriefReport().c_str(), predict, prediction.surfels_in_view, map.live());
  }
  std::vector<double> fuse_repeat, predict_repeat;
  for (int r = 0; r < repeat; ++r) {
    SurfelMap copy;
    copy.Reserve(2 * map_before_last.size());  // as a map grown frame by frame: room to add without reallocating
    copy = map_before_last;
    Timer timer;
    fuser.Fuse(last_frame, last_pose, frames - 1, &copy);
    fuse_repeat.push_back(1e3 * timer.ElapsedSeconds());
    timer.Restart();
    predictor.Predict(copy, last_pose, last_frame.intrinsics(), frames, &prediction);
    predict_repeat.push_back(1e3 * timer.ElapsedSeconds());
  }
  if (repeat > 0)
    std::printf("last frame repeated %d times: FuseFrame min %.2f ms, median %.2f ms; PredictView min %.2f ms, median "
                "%.2f ms (%d surfels in view)\n",
                repeat, *std::min_element(fuse_repeat.begin(), fuse_repeat.end()), Median(fuse_repeat),
                *std::min_element(predict_repeat.begin(), predict_repeat.end()), Median(predict_repeat),
                prediction.surfels_in_view);
  if (repeat > 0 && frames > 1) {
    // The candidates the previous frame's prediction kept, as DenseSlam keeps them: only of a map without its
    // block table (ViewPredictor::index_candidates); the chunked map's index map culls its own blocks instead.
    SurfelMap plain_before = map_before_last;
    plain_before.SetChunked(false);
    ViewPredictor kept_before(prediction_options, /*keep_index_candidates=*/true);
    ModelPrediction previous;
    kept_before.Predict(plain_before, previous_pose, last_frame.intrinsics(), frames - 1, &previous);
    const internal::IndexCandidates* candidates = kept_before.index_candidates();
    if (candidates == nullptr) {
      std::printf("one projection per frame: the prediction kept no candidates\n");
    } else {
      const bool covered = internal::CandidatesCover(*candidates, plain_before, last_pose, last_frame.intrinsics());
      SurfelMap plain = map;
      plain.SetChunked(false);
      ViewPredictor keeping(prediction_options, /*keep_index_candidates=*/true);
      std::vector<double> ms[3], plain_ms, keeping_ms;  // fuse: whole map, candidates, block table
      for (int r = 0; r < repeat; ++r) {
        for (int mode = 0; mode < 3; ++mode) {
          SurfelMap copy;
          copy.Reserve(2 * map_before_last.size());
          copy = mode == 2 ? map_before_last : plain_before;
          Timer timer;
          fuser.Fuse(last_frame, last_pose, frames - 1, &copy, mode == 1 ? candidates : nullptr);
          ms[mode].push_back(1e3 * timer.ElapsedSeconds());
        }
        Timer timer;
        predictor.Predict(plain, last_pose, last_frame.intrinsics(), frames, &prediction);
        plain_ms.push_back(1e3 * timer.ElapsedSeconds());
        timer.Restart();
        keeping.Predict(plain, last_pose, last_frame.intrinsics(), frames, &prediction);
        keeping_ms.push_back(1e3 * timer.ElapsedSeconds());
      }
      std::printf("one projection per frame (%zu of %zu surfels are candidates%s), medians of %d: fuse %.2f ms from "
                  "the whole map, %.2f ms from the candidates, %.2f ms through the block table; predict (no block "
                  "table) %.2f ms, %.2f ms keeping the candidates\n",
                  candidates->surfel.size(), map_before_last.live(), covered ? "" : ", NOT covering the view", repeat,
                  Median(ms[0]), Median(ms[1]), Median(ms[2]), Median(plain_ms), Median(keeping_ms));
    }
  }
  std::printf("Preprocessor::Process median %.2f ms, min %.2f ms\n", Median(preprocess_ms),
              preprocess_ms.empty() ? 0.0 : *std::min_element(preprocess_ms.begin(), preprocess_ms.end()));
  std::printf("%dx%d, %d threads: FuseFrame median %.2f ms (CPU %.2f ms), PredictView median %.2f ms (CPU %.2f ms); "
              "map %zu live surfels (%zu tombstones), %zu bytes of payload (%zu per surfel); allocated per live "
              "surfel %.1f bytes for the arrays, %.2f for the block table and dead bitmap\n",
              camera.width, camera.height, ResolveThreadCount(threads), Median(fuse_ms), Median(fuse_cpu_ms),
              Median(predict_ms), Median(predict_cpu_ms), map.live(), map.dead(), map.bytes(),
              map.live() ? map.bytes() / map.live() : 0,
              static_cast<double>(map.capacity_bytes()) / std::max<std::size_t>(map.live(), 1),
              static_cast<double>(map.bookkeeping_bytes()) / std::max<std::size_t>(map.live(), 1));
  return 0;
}
