// Tracking benchmark (issue 4, section 4.3): TrackFrame at 640x480 (CameraInfo defaults, fr1-like intrinsics) on
// the office, a frame 2 cm / 1.5 degrees from the prediction's pose, ElasticFusion's {10, 5, 4} schedule and the
// faster {2, 4, 6}; median milliseconds of R runs, for ICP + photometric and ICP alone, per thread count.
// Usage: tracking_bench [--runs R] [--threads T] [--quick]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <vector>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/slam/tracking.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Level 0 from a render (vertex by back-projection, log2 Rec. 709 luminance), coarse levels by the prediction
// pyramid.
std::array<PredictedLevel, kPyramidLevels> Pyramid(const Intrinsics& k, const RenderedView& view) {
  ModelPrediction maps;
  PredictedLevel& level = maps.levels[0];
  level.intrinsics = k;
  level.vertex.create(view.depth_m.size(), CV_32FC3);
  level.normal = view.normal.clone();
  level.intensity.create(view.depth_m.size(), CV_32F);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const float z = view.depth_m.at<float>(v, u);
      const Eigen::Vector3f p = k.Backproject(static_cast<float>(u), static_cast<float>(v), z);
      const cv::Vec3f l = view.radiance.at<cv::Vec3f>(v, u);
      const float y = 0.2126f * l[0] + 0.7152f * l[1] + 0.0722f * l[2];
      level.vertex.at<cv::Vec3f>(v, u) = z > 0 ? cv::Vec3f(p.x(), p.y(), p.z()) : cv::Vec3f(0, 0, 0);
      level.intensity.at<float>(v, u) = z > 0 && y > 0 ? std::log2(y) : kNaN;
    }
  BuildPredictionPyramid(&maps);
  return maps.levels;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 15, threads = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) threads = std::max(0, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--quick")) runs = 3;
  }
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.02;
  const Scene scene(BuiltinScene("office"), scene_options);
  const CameraInfo camera;  // 640x480
  const Intrinsics k{camera.width, camera.height, static_cast<float>(camera.fx), static_cast<float>(camera.fy),
                     static_cast<float>(camera.cx), static_cast<float>(camera.cy)};
  const ViewRenderer renderer(camera);
  const CameraPathHint& hint = scene.description().path;
  const Eigen::Isometry3d world_from_a = LookAt(hint.start, hint.look_at, hint.up);
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.linear() = Eigen::AngleAxisd(1.5 * 3.14159265358979 / 180, Eigen::Vector3d(1, 2, 0).normalized()).matrix();
  motion.translation() = Eigen::Vector3d(0.015, -0.01, 0.01);
  const Eigen::Isometry3d world_from_b = world_from_a * motion;

  ModelPrediction prediction;
  prediction.world_from_camera = world_from_a;
  prediction.levels = Pyramid(k, renderer.Render(scene, world_from_a));
  Frame frame;
  const auto levels = Pyramid(k, renderer.Render(scene, world_from_b));
  for (int l = 0; l < kPyramidLevels; ++l) {
    frame.levels[l].intrinsics = levels[l].intrinsics;
    frame.levels[l].vertex = levels[l].vertex;
    frame.levels[l].normal = levels[l].normal;
    frame.levels[l].intensity = levels[l].intensity;
  }

  const std::vector<int> thread_counts = threads > 0 ? std::vector<int>{threads} : std::vector<int>{1, 2};
  const std::array<int, kPyramidLevels> schedules[] = {{10, 5, 4}, {2, 4, 6}};
  std::printf("TrackFrame, office, %dx%d, median of %d runs\n", camera.width, camera.height, runs);
  const auto workspace = MakeTrackingWorkspace();  // kept from call to call, as a Tracker keeps it
  for (const auto& schedule : schedules)
    for (const bool photometric : {true, false})
      for (const int t : thread_counts) {
        TrackingOptions options;
        options.iterations = schedule;
        options.use_photometric = photometric;
        options.num_threads = t;
        TrackingResult result = TrackFrame(frame, prediction, world_from_a, options, workspace.get());  // warm-up
        std::vector<double> ms;
        for (int r = 0; r < runs; ++r) {
          Timer timer;
          result = TrackFrame(frame, prediction, world_from_a, options, workspace.get());
          ms.push_back(1e3 * timer.ElapsedSeconds());
        }
        const Eigen::Isometry3d error = world_from_b.inverse() * result.world_from_camera;
        std::printf("  {%d,%d,%d} %-22s %d thread(s): %6.2f ms  (error %.2f mm, %.3f deg; %s)\n", schedule[0],
                    schedule[1], schedule[2], photometric ? "ICP + photometric" : "ICP only", t, Median(ms),
                    1e3 * error.translation().norm(), Eigen::AngleAxisd(error.linear()).angle() * 180 / 3.14159265358979,
                    result.BriefReport().c_str());
      }
  return 0;
}
