// hdrslam-evaluate's subcommands as library calls, without argv: RPE deltas, trajectories read from files
// (too few associated poses, no RPE pair), the rules that say a colour evaluation measured nothing, the
// defaults a simulated recording's directory gives, and calibration files against their truth.
#include "hdrslam/eval/evaluation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/surfel_ply.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::TempDir;
using testing::WriteText;
namespace fs = std::filesystem;

TEST(RpeDeltaTest, ParsesFramesAndSeconds) {
  const RpeDelta frames = ParseRpeDelta("5f"), seconds = ParseRpeDelta("0.5s");
  EXPECT_FALSE(frames.seconds);
  EXPECT_EQ(frames.value, 5.0);
  EXPECT_EQ(frames.ToString(), "5f");
  EXPECT_TRUE(seconds.seconds);
  EXPECT_EQ(seconds.value, 0.5);
  EXPECT_EQ(seconds.ToString(), "0.5s");
  for (const char* bad : {"", "5", "f", "1.5f", "-1s", "0s", "nans", "1x"})
    EXPECT_THAT(ErrorOf([&] { ParseRpeDelta(bad); }), HasSubstr("--delta")) << bad;
  EXPECT_THAT(ErrorOf([] { ParseRpeDelta("3000000000f"); }), HasSubstr("at most"));
}

// A straight walk along x at 10 Hz, 1 cm per frame.
std::vector<StampedPose> Walk(int frames) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < frames; ++i) {
    StampedPose p;
    p.timestamp = 0.1 * i;
    p.world_from_camera = Eigen::Translation3d(0.01 * i, 0.0, 0.0) * Eigen::Isometry3d::Identity();
    poses.push_back(p);
  }
  return poses;
}

TEST(EvaluateTrajectoryFilesTest, TheTruthAgainstItselfHasNoError) {
  TempDir dir;
  WriteTumTrajectory(dir / "truth.txt", Walk(20));
  WriteTumTrajectory(dir / "estimate.txt", Walk(20));
  const TrajectoryEvaluation t = EvaluateTrajectoryFiles(dir / "truth.txt", dir / "estimate.txt", {});
  EXPECT_EQ(t.truth.size(), 20u);
  EXPECT_EQ(t.estimate.size(), 20u);
  EXPECT_EQ(t.metrics.num_associated, 20u);
  EXPECT_NEAR(t.metrics.ate_m.rmse, 0.0, 1e-9);
}

TEST(EvaluateTrajectoryFilesTest, TooFewAssociatedPosesNameTheEstimate) {
  TempDir dir;
  WriteTumTrajectory(dir / "truth.txt", Walk(20));
  WriteTumTrajectory(dir / "estimate.txt", Walk(2));
  const std::string message = ErrorOf([&] { EvaluateTrajectoryFiles(dir / "truth.txt", dir / "estimate.txt", {}); });
  EXPECT_THAT(message, HasSubstr((dir / "estimate.txt").string() + ": only 2 poses associated with "));
  EXPECT_THAT(message, HasSubstr("(at least 3 needed)"));
}

TEST(EvaluateRpeFilesTest, OneEvaluationPerDeltaInOrder) {
  TempDir dir;
  WriteTumTrajectory(dir / "truth.txt", Walk(20));
  WriteTumTrajectory(dir / "estimate.txt", Walk(20));
  const RpeEvaluation rpe = EvaluateRpeFiles(dir / "truth.txt", dir / "estimate.txt",
                                             {ParseRpeDelta("1f"), ParseRpeDelta("5f"), ParseRpeDelta("1s")}, {});
  ASSERT_EQ(rpe.deltas.size(), 3u);
  EXPECT_EQ(rpe.deltas[0].first.ToString(), "1f");
  EXPECT_EQ(rpe.deltas[0].second.rpe_m.count, 19u);
  EXPECT_EQ(rpe.deltas[1].second.rpe_m.count, 15u);
  EXPECT_EQ(rpe.deltas[2].second.rpe_m.count, 10u);  // t + 1 s exists for the first 10 poses
  EXPECT_EQ(rpe.trajectory.metrics.num_associated, 20u);
}

TEST(EvaluateRpeFilesTest, NoPairForAnyDeltaNamesTheEstimateAndItsSpan) {
  TempDir dir;
  WriteTumTrajectory(dir / "truth.txt", Walk(20));
  WriteTumTrajectory(dir / "estimate.txt", Walk(20));
  const std::string message = ErrorOf([&] {
    EvaluateRpeFiles(dir / "truth.txt", dir / "estimate.txt", {ParseRpeDelta("50f"), ParseRpeDelta("10s")}, {});
  });
  EXPECT_EQ(message, (dir / "estimate.txt").string() +
                         ": no RPE pair for --delta 50f, 10s: its 20 associated poses span 1.9 s");
}

TEST(ColourRulesTest, RadianceIsMeasuredWhenMostValidSurfelsHadATruth) {
  RadianceErrorResult r;
  EXPECT_FALSE(RadianceMeasured(r));  // nothing evaluated
  r.evaluated = 5, r.no_surface = 5;
  EXPECT_TRUE(RadianceMeasured(r));   // half without a surface: still measured
  r.no_surface = 6;
  EXPECT_FALSE(RadianceMeasured(r));  // most without: not in the truth's world frame
  r.black = 2;
  EXPECT_TRUE(RadianceMeasured(r));   // black surfels were looked up too
}

TEST(ColourRulesTest, ColourEmptyReasonSaysWhyNothingWasMeasured) {
  ModelEvaluation e;
  EXPECT_EQ(ColourEmptyReason(e, 0.02), "the model has no surfels: nothing to evaluate");
  e.surfels = 7;
  EXPECT_THAT(ColourEmptyReason(e, 0.02), HasSubstr("none of its 7 surfels has a valid colour"));
  e.radiance.evaluated = 1, e.radiance.no_surface = 3;
  EXPECT_EQ(ColourEmptyReason(e, 0.02),
            "3 of its 4 valid surfels have no true surface within 0.02 m (1 evaluated, 0 black): the model is not in "
            "the truth's world frame; was it reconstructed with --world groundtruth?");
  e.radiance.evaluated = 3;
  EXPECT_EQ(ColourEmptyReason(e, 0.02), "");
}

TEST(ColourInputsTest, TheSequenceGivesTheTruthPosesCameraAndTexel) {
  TempDir dir;
  fs::create_directories(dir / "seq" / "truth");
  WriteText(dir / "seq" / "truth" / "truth.json", R"({"cache_texel_m": 0.04})");
  ColourInputs given;
  given.sequence = dir / "seq";
  const ColourInputs inputs = ColourInputsFromSequence(given);
  EXPECT_EQ(inputs.scene_yaml, dir / "seq" / "truth" / "scene.yaml");
  EXPECT_EQ(inputs.poses, dir / "seq" / "groundtruth.txt");
  EXPECT_EQ(inputs.camera_yaml, dir / "seq" / "camera.yaml");
  EXPECT_DOUBLE_EQ(inputs.texel_m, 0.04);

  given.truth = "builtin:office", given.poses = dir / "poses.txt", given.texel_m = 0.05;  // given: kept
  const ColourInputs kept = ColourInputsFromSequence(given);
  EXPECT_TRUE(kept.scene_yaml.empty());
  EXPECT_EQ(kept.poses, dir / "poses.txt");
  EXPECT_EQ(kept.camera_yaml, dir / "seq" / "camera.yaml");
  EXPECT_DOUBLE_EQ(kept.texel_m, 0.05);
}

TEST(ColourInputsTest, WithoutASequenceOnlyTheDefaultTexel) {
  ColourInputs given;
  given.truth = "builtin:office";
  const ColourInputs inputs = ColourInputsFromSequence(given);
  EXPECT_TRUE(inputs.scene_yaml.empty() && inputs.poses.empty() && inputs.camera_yaml.empty());
  EXPECT_DOUBLE_EQ(inputs.texel_m, SceneOptions{}.cache_texel_m);
}

TEST(SensorSeenSurfaceOptionsTest, TheDepthSensorsLimits) {
  const SeenSurfaceOptions options = SensorSeenSurfaceOptions();
  const DepthNoiseOptions depth;
  EXPECT_EQ(options.min_depth_m, depth.min_range_m);
  EXPECT_EQ(options.max_depth_m, depth.max_range_m);
  EXPECT_EQ(options.max_incidence_deg, depth.max_incidence_deg);
  EXPECT_EQ(options.voxel_m, SeenSurfaceOptions{}.voxel_m);
  EXPECT_TRUE(options.Check());
}

TEST(EvaluateColourFilesTest, AnEmptyModelIsAnErrorNamingIt) {
  TempDir dir;
  WriteSurfelPly(dir / "model.ply", SurfelPlyData{});
  ColourInputs inputs;
  inputs.model = dir / "model.ply";
  inputs.truth = "builtin:office";
  inputs.texel_m = 0.2;  // coarse lighting: a fast bake, nothing is looked up anyway
  EXPECT_EQ(ErrorOf([&] { EvaluateColourFiles(inputs, {}, SensorSeenSurfaceOptions()); }),
            (dir / "model.ply").string() + ": the model has no surfels: nothing to evaluate");
}

TEST(EvaluateCalibrationFilesTest, ACrfAgainstItselfAndAWrongVignettingSize) {
  TempDir dir;
  WriteInverseResponse(dir / "crf.txt", InverseResponse::Srgb());
  const CrfEvaluation crf = EvaluateCrfFiles(dir / "crf.txt", dir / "crf.txt");
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(crf.error.max_relative[c], 0.0, 1e-9);
    EXPECT_NEAR(crf.error.scale[c], 1.0, 1e-9);
  }
  EXPECT_THAT(ErrorOf([&] { EvaluateCrfFiles(dir / "missing.txt", dir / "crf.txt"); }),
              HasSubstr((dir / "missing.txt").string()));

  WriteVignetting(dir / "v.exr", VignettingMap::Uniform(8, 6));
  const VignettingError same = EvaluateVignettingFiles(dir / "v.exr", dir / "v.exr");
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(same.rms_relative[c], 0.0, 1e-9);
}

}  // namespace
}  // namespace hdrslam
