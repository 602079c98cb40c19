// Reconstruct, hdrslam-reconstruct's one library call, without argv: a short simulated office sequence (an
// in-memory stream, ground-truth world frame) gives every frame fused, a trajectory on the truth, a model with
// colour, and OUTDIR's three files; an existing OUTDIR is refused without `overwrite`.
#include "hdrslam/slam/reconstruction.h"

#include <fstream>

#include <gtest/gtest.h>

#include "support/test_support.h"

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/eval/reconstruction_metrics.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/sim/virtual_camera.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

constexpr int kFrames = 12;
constexpr double kFps = 30.0;

// Frames rendered once up front, read back by index (the sequence directory's contract without the files).
class ShotStream : public RgbdStream {
 public:
  explicit ShotStream(const VirtualCamera& camera) : camera_(camera.options().camera) {
    for (int i = 0; i < kFrames; ++i) {
      const VirtualShot shot = camera.Capture(i / kFps, 8.0);
      frames_.push_back({RgbdInputFromShot(shot, i, camera_), shot.world_from_camera, "shot " + std::to_string(i)});
    }
  }
  std::string description() const override { return "simulated office"; }
  const CameraInfo& camera() const override { return camera_; }
  int size() const override { return static_cast<int>(frames_.size()); }
  bool has_exposures() const override { return true; }
  StreamFrame Read(int index, std::string* problem) const override {
    (void)problem;
    return frames_[index];
  }
  std::vector<fs::path> files() const override { return {}; }

 private:
  CameraInfo camera_;
  std::vector<StreamFrame> frames_;
};

std::unique_ptr<VirtualCamera> MakeCamera() {
  SyntheticSourceOptions options;
  options.camera.camera = testing::ScaledCamera(320, 240);
  options.path.kind = PathKind::kHandheld;
  options.path.duration_s = 1.0;
  options.path.seed = 7;
  options.camera.seed = 7;
  options.scene_options.cache_texel_m = 0.02;
  return MakeVirtualCamera(options);
}

TEST(Reconstruct, ASimulatedSequenceGivesATrajectoryOnTheTruthAndAColouredModel) {
  const testing::TempDir dir;
  const auto camera = MakeCamera();
  const ShotStream stream(*camera);
  ReconstructionOptions options;
  options.world = WorldFrame::kGroundTruth;
  const fs::path output = dir.path() / "out";
  const ReconstructionSummary summary = Reconstruct(stream, camera->response().ToInverseResponse(),
                                                    camera->vignetting(), options, output);
  EXPECT_EQ(summary.frames, kFrames) << summary.BriefReport();
  EXPECT_EQ(summary.frames_fused, kFrames);
  EXPECT_EQ(summary.frames_rejected + summary.frames_skipped + summary.frames_lost, 0);
  EXPECT_TRUE(summary.losses.empty());
  EXPECT_FALSE(summary.interrupted);
  EXPECT_GT(summary.surfels_written, 5000u);
  EXPECT_LE(summary.surfels_written, summary.surfels);
  EXPECT_GT(summary.valid_colour_fraction, 0.9);
  for (const char* name : {"model.ply", "trajectory.txt", "report.json"}) EXPECT_TRUE(fs::is_regular_file(output / name));
  EXPECT_FALSE(fs::exists(dir.path() / "out.partial"));
  // In the ground truth's frame, every pose within the pipeline test's drift bound (1 cm over 24 frames).
  const std::vector<StampedPose> trajectory = ReadTumTrajectory(output / "trajectory.txt");
  ASSERT_EQ(trajectory.size(), static_cast<std::size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    const StreamFrame frame = stream.Read(i, nullptr);
    EXPECT_NEAR(trajectory[i].timestamp, frame.input.timestamp, 1e-6);
    EXPECT_LT((trajectory[i].world_from_camera.translation() - frame.groundtruth->translation()).norm(), 0.01)
        << "frame " << i;
  }
  // A second run into the same OUTDIR is refused, naming it, unless asked to overwrite.
  EXPECT_NE(testing::ErrorOf([&] {
              Reconstruct(stream, camera->response().ToInverseResponse(), camera->vignetting(), options, output);
            }).find(output.string()),
            std::string::npos);
}

// --poses: the same sequence fused at its ground truth, without tracking. The trajectory is the given one (ATE
// 0 up to the file's printed digits), and the colour is no worse than the tracked run's (at the true poses no
// misregistration blurs it).
TEST(Reconstruct, FusionAtGivenPosesKeepsThePosesAndTheColour) {
  const testing::TempDir dir;
  const auto camera = MakeCamera();
  const ShotStream stream(*camera);
  std::vector<StampedPose> truth;
  for (int i = 0; i < kFrames; ++i) {
    const StreamFrame frame = stream.Read(i, nullptr);
    truth.push_back({frame.input.timestamp, *frame.groundtruth});
  }
  const fs::path poses = dir.path() / "poses.txt";
  WriteTumTrajectory(poses, truth);
  const InverseResponse crf = camera->response().ToInverseResponse();

  ReconstructionOptions tracked_options;
  tracked_options.world = WorldFrame::kGroundTruth;
  Reconstruct(stream, crf, camera->vignetting(), tracked_options, dir.path() / "tracked");
  ReconstructionOptions given = tracked_options;
  given.poses_file = poses;
  const ReconstructionSummary summary = Reconstruct(stream, crf, camera->vignetting(), given, dir.path() / "given");
  EXPECT_EQ(summary.frames_fused, kFrames) << summary.BriefReport();
  EXPECT_EQ(summary.keyframes, 0);  // no loop closure at given poses

  const std::vector<StampedPose> trajectory = ReadTumTrajectory(dir.path() / "given" / "trajectory.txt");
  ASSERT_EQ(trajectory.size(), truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i) {
    EXPECT_LT((trajectory[i].world_from_camera.translation() - truth[i].world_from_camera.translation()).norm(), 1e-5);
    EXPECT_TRUE(trajectory[i].world_from_camera.linear().isApprox(truth[i].world_from_camera.linear(), 1e-5));
  }
  const auto radiance_error = [&](const char* run) {
    return RadianceError(camera->scene(), ModelSamplesFromPly(ReadSurfelPly(dir.path() / run / "model.ply")));
  };
  const RadianceErrorResult at_truth = radiance_error("given"), at_tracked = radiance_error("tracked");
  ASSERT_GT(at_truth.evaluated, 1000u);
  EXPECT_LE(at_truth.median, at_tracked.median + 1e-3) << at_truth.BriefReport() << " vs " << at_tracked.BriefReport();
}

TEST(Reconstruct, GivenPosesMustCoverEveryFrameAndParse) {
  const testing::TempDir dir;
  const auto camera = MakeCamera();
  const ShotStream stream(*camera);
  std::vector<StampedPose> truth;
  for (int i = 0; i < kFrames; ++i)
    if (i != 5) truth.push_back({stream.Read(i, nullptr).input.timestamp, *stream.Read(i, nullptr).groundtruth});
  const fs::path poses = dir.path() / "poses.txt";
  WriteTumTrajectory(poses, truth);
  ReconstructionOptions options;
  options.poses_file = poses;
  const InverseResponse crf = camera->response().ToInverseResponse();
  const fs::path output = dir.path() / "out";
  const std::string missing = testing::ErrorOf([&] { Reconstruct(stream, crf, camera->vignetting(), options, output); });
  EXPECT_NE(missing.find(poses.string()), std::string::npos) << missing;
  EXPECT_NE(missing.find("frame 5"), std::string::npos) << missing;
  EXPECT_FALSE(fs::exists(output));
  EXPECT_FALSE(fs::exists(dir.path() / "out.partial"));

  std::ofstream(poses) << "# a comment\n0.0 0 0 0 0 0 0 1\n0.1 0 0 zero 0 0 0 1\n";
  const std::string bad = testing::ErrorOf([&] { Reconstruct(stream, crf, camera->vignetting(), options, output); });
  EXPECT_NE(bad.find(poses.string() + ":3"), std::string::npos) << bad;
  EXPECT_FALSE(fs::exists(output));
}

TEST(ReconstructSequence, CameraFlagIsAPresetOrAFile) {
  EXPECT_EQ(StreamOptionsForCamera("fr2").camera_preset, std::optional<std::string>("fr2"));
  EXPECT_FALSE(StreamOptionsForCamera("fr2").camera_yaml);
  EXPECT_EQ(StreamOptionsForCamera("my/camera.yaml").camera_yaml, std::optional<fs::path>("my/camera.yaml"));
  EXPECT_FALSE(StreamOptionsForCamera("my/camera.yaml").camera_preset);
  EXPECT_FALSE(StreamOptionsForCamera("").camera_yaml);
  EXPECT_FALSE(StreamOptionsForCamera("").camera_preset);
}

TEST(ReconstructSequence, AnExistingOutdirIsRefusedBeforeTheSequenceIsOpened) {
  const testing::TempDir dir;
  const fs::path output = dir.path() / "out";
  fs::create_directories(output);
  ReconstructionOptions options;
  // The sequence does not exist: the error names OUTDIR, so nothing of the sequence was read.
  const std::string message = testing::ErrorOf(
      [&] { ReconstructSequence(dir.path() / "missing", {}, std::nullopt, std::nullopt, options, output); });
  EXPECT_NE(message.find(output.string()), std::string::npos) << message;
  EXPECT_NE(message.find("--overwrite"), std::string::npos) << message;
  options.overwrite = true;
  const std::string missing = testing::ErrorOf(
      [&] { ReconstructSequence(dir.path() / "missing", {}, std::nullopt, std::nullopt, options, output); });
  EXPECT_NE(missing.find((dir.path() / "missing").string()), std::string::npos) << missing;
}

}  // namespace
}  // namespace hdrslam
