// Global relocalisation in a whole run (Reconstruct, loop closure on): the simulated office on a circuit (45
// frames turning 90 degrees on a circle of 0.4 m), then 5 frames from elsewhere, during which the camera goes
// back near its start (about 80 degrees and 0.5 m from its last pose, beyond what tracking from the last pose
// accepts). Gap: the 5 frames have no depth (skipped). Splice (issue 23 item 6): they are of another scene (the
// cavity). Either way they are not fused, and the fern database's keyframes place the camera again within 30
// frames, at the truth to tracking's accuracy. (Without the 5 frames, a jump straight from the last pose to the
// start is tracked from the last pose to a wrong pose that passes tracking's checks: a limit of tracking's
// failure detection, not tested here.)
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "support/test_support.h"

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/reconstruction.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

constexpr double kFps = 30.0;
constexpr int kBefore = 45;           // frames on the pan before the jump
constexpr int kAfter = 30;            // frames after it
constexpr double kAfterStartS = 0.1;  // path time of the first frame after the jump

class FrameStream : public RgbdStream {
 public:
  FrameStream(CameraInfo camera, std::vector<StreamFrame> frames) : camera_(std::move(camera)), frames_(std::move(frames)) {}
  std::string description() const override { return "simulated jump"; }
  const CameraInfo& camera() const override { return camera_; }
  int size() const override { return static_cast<int>(frames_.size()); }
  bool has_exposures() const override { return true; }
  StreamFrame Read(int index, std::string*) const override { return frames_[index]; }
  std::vector<fs::path> files() const override { return {}; }

 private:
  CameraInfo camera_;
  std::vector<StreamFrame> frames_;
};

std::unique_ptr<VirtualCamera> Camera(const std::string& scene) {
  SyntheticSourceOptions options;
  options.scene = scene;
  options.camera.camera = testing::ScaledCamera(320, 240);
  options.path.kind = PathKind::kCircuit;  // turning 60 degrees/s on a circle of the scene's radius (0.4 m)
  options.path.angular_speed_deg_s = 60;
  options.path.duration_s = 2.0;
  options.path.seed = 3;
  options.camera.seed = 3;
  options.scene_options.cache_texel_m = 0.02;
  return MakeVirtualCamera(options);
}

struct Jump {
  std::unique_ptr<VirtualCamera> office;
  std::vector<StreamFrame> before, foreign, after;  // frame indices assigned when assembled
};

StreamFrame Shot(const VirtualCamera& camera, double time_s, const CameraInfo& info) {
  const VirtualShot shot = camera.Capture(camera.path().start_time() + time_s, 8.0);
  return {RgbdInputFromShot(shot, 0, info), shot.world_from_camera, ""};
}

const Jump& Frames() {
  static const Jump jump = [] {
    Jump j;
    j.office = Camera("office");
    const CameraInfo& info = j.office->options().camera;
    for (int i = 0; i < kBefore; ++i) j.before.push_back(Shot(*j.office, i / kFps, info));
    for (int i = 0; i < kAfter; ++i) j.after.push_back(Shot(*j.office, kAfterStartS + i / kFps, info));
    const auto cavity = Camera("cavity");
    for (int i = 0; i < 5; ++i) {
      StreamFrame frame = Shot(*cavity, i / kFps, info);
      frame.groundtruth.reset();  // another scene's pose means nothing here
      j.foreign.push_back(std::move(frame));
    }
    return j;
  }();
  return jump;
}

// The sequence: before, `foreign` frames of the cavity, after; indices and timestamps renumbered at 30 Hz.
FrameStream Assemble(bool blank) {
  const Jump& j = Frames();
  std::vector<StreamFrame> frames = j.before;
  for (StreamFrame frame : j.foreign) {
    if (blank) frame.input.depth.setTo(0);  // a gap: frames without depth, skipped as unusable
    frames.push_back(std::move(frame));
  }
  frames.insert(frames.end(), j.after.begin(), j.after.end());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i].input.index = static_cast<int>(i);
    frames[i].input.timestamp = static_cast<double>(i) / kFps;
    frames[i].name = "frame " + std::to_string(i);
  }
  return FrameStream(j.office->options().camera, std::move(frames));
}

void ExpectRecovery(bool blank) {
  const testing::TempDir dir;
  const FrameStream stream = Assemble(blank);
  const int foreign = static_cast<int>(Frames().foreign.size());
  const Jump& j = Frames();
  ReconstructionOptions options;
  const double options_max_translation_m = options.slam.tracking.max_translation_m;
  const double jump_deg =
      Eigen::AngleAxisd((j.before.back().groundtruth->inverse() * *j.after.front().groundtruth).rotation()).angle() *
      180 / M_PI;
  const double jump_m =
      (j.before.back().groundtruth->translation() - j.after.front().groundtruth->translation()).norm();
  ASSERT_GE(jump_deg, 30.0) << jump_m;  // the splice: the camera moves >= 30 degrees while elsewhere
  ASSERT_GT(jump_m, options_max_translation_m);
  options.world = WorldFrame::kGroundTruth;
  options.loop_closure.keyframe_interval = 5;
  const ReconstructionSummary summary =
      Reconstruct(stream, j.office->response().ToInverseResponse(), j.office->vignetting(), options, dir / "out");
  ASSERT_EQ(summary.losses.size(), 1u) << summary.BriefReport();
  const TrackingLoss& loss = summary.losses[0];
  EXPECT_EQ(loss.first_frame, kBefore);
  EXPECT_TRUE(loss.recovered);
  const int first_after = kBefore + foreign;
  EXPECT_GE(loss.last_frame, first_after - 1);      // nothing of elsewhere was fused
  EXPECT_LT(loss.last_frame + 1, first_after + 30);  // recovered within 30 frames of the jump's end
  ASSERT_FALSE(summary.relocalisations.empty());
  const Relocalisation& found = summary.relocalisations.back();
  EXPECT_TRUE(found.ok) << found.verdict;
  EXPECT_EQ(found.frame, loss.last_frame + 1);
  for (const Relocalisation& r : summary.relocalisations) {  // (a skipped frame is never tried)
    if (r.frame < first_after) {
      EXPECT_FALSE(r.ok) << "frame " << r.frame << " of the cavity placed in the office";
    }
  }
  // Every frame after the recovery on the truth (the pipeline test's bound), every one of elsewhere left out.
  std::ifstream report_file(dir / "out" / "report.json");
  const nlohmann::json report = nlohmann::json::parse(report_file);
  for (int i = kBefore; i < first_after; ++i) EXPECT_FALSE(report["frames"][i]["fused"].get<bool>()) << i;
  EXPECT_EQ(report["summary"]["relocalisations"].size(), summary.relocalisations.size());
  int checked = 0;
  for (const StampedPose& pose : ReadTumTrajectory(dir / "out" / "trajectory.txt")) {
    const int index = static_cast<int>(std::lround(pose.timestamp * kFps));
    if (index <= loss.last_frame) continue;
    const StreamFrame frame = stream.Read(index, nullptr);
    EXPECT_LT((pose.world_from_camera.translation() - frame.groundtruth->translation()).norm(), 0.02) << index;
    ++checked;
  }
  EXPECT_GE(checked, 20);
}

TEST(Relocalisation, AGapDuringWhichTheCameraMovedIsRecoveredAnywhereInTheMap) { ExpectRecovery(true); }

TEST(Relocalisation, ASpliceOfAnotherSceneIsNotFusedAndTrackingRecovers) { ExpectRecovery(false); }

}  // namespace
}  // namespace hdrslam
