// Loop closure without tracking: frames of the simulated office along a pan that sweeps across the same view
// twice, at "tracked" poses that drift (a fixed bias per frame, as frame-to-model tracking does). Detection: the
// ferns find the earlier keyframe of the same view, not one of another view, also across a 4x exposure change.
// Verification: ICP against the candidate's frame accepts the true revisit and measures the drift; a candidate
// of another view fails ICP. Correction: the corrected poses of the revisit lie within the loop's noise of the
// truth, where the drifted ones were centimetres off.
#include "hdrslam/slam/loop_closure.h"

#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "support/test_support.h"

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/virtual_camera.h"

namespace hdrslam {
namespace {

constexpr int kShots = 28;            // every 0.25 s: one pan period (6.7 s) and a little
constexpr int kFrameStep = 10;        // frame index = shot x 10 (so min_frames_apart counts in frames)
constexpr double kShotSpacingS = 0.25;

std::unique_ptr<VirtualCamera> PanCamera() {
  SyntheticSourceOptions options;
  options.camera.camera = testing::ScaledCamera(320, 240);
  options.path.kind = PathKind::kPan;
  options.path.duration_s = kShots * kShotSpacingS + 0.5;
  options.path.seed = 5;
  options.camera.seed = 5;
  options.scene_options.cache_texel_m = 0.02;
  return MakeVirtualCamera(options);
}

struct Sequence {
  std::unique_ptr<VirtualCamera> camera;
  std::unique_ptr<Preprocessor> preprocessor;
  std::map<int, Frame> frames;          // by frame index
  std::map<int, Eigen::Isometry3d> truth, tracked;
};

// Drift per shot: 1.5 mm sideways and 0.05 degrees of yaw, compounding (4 cm and 1.4 degrees at the end).
Sequence MakeSequence(double exposure_ratio_second_half = 1.0) {
  Sequence s;
  s.camera = PanCamera();
  s.preprocessor = std::make_unique<Preprocessor>(s.camera->options().camera, s.camera->response().ToInverseResponse(),
                                                  s.camera->vignetting());
  Vector6d bias;
  bias << 0.0015, 0, 0, 0, 0.05 * M_PI / 180, 0;
  Eigen::Isometry3d drift = Eigen::Isometry3d::Identity();
  for (int k = 0; k < kShots; ++k) {
    const double exposure = k < kShots / 2 ? 8.0 : 8.0 * exposure_ratio_second_half;
    const VirtualShot shot = s.camera->Capture(s.camera->path().start_time() + k * kShotSpacingS, exposure);
    const int index = k * kFrameStep;
    s.frames.emplace(index, s.preprocessor->Process(RgbdInputFromShot(shot, index, s.camera->options().camera)));
    s.truth[index] = shot.world_from_camera;
    s.tracked[index] = shot.world_from_camera * drift;
    drift = drift * Exp(bias);
  }
  return s;
}

LoopClosureOptions TestOptions() {
  LoopClosureOptions options;
  options.keyframe_interval = 1;
  options.min_frames_apart = 100;
  return options;
}

double WorstError(const std::map<int, Eigen::Isometry3d>& poses, const Sequence& s, int first_index) {
  double worst = 0;
  for (const auto& [index, pose] : poses)
    if (index >= first_index) worst = std::max(worst, (pose.translation() - s.truth.at(index).translation()).norm());
  return worst;
}

TEST(LoopCloser, DetectsVerifiesAndCorrectsARevisit) {
  const Sequence s = MakeSequence(4.0);  // the revisit at 4x the exposure: log radiance is normalised
  LoopCloser closer(TestOptions(), TrackingOptions(),
                    [&](int index) -> std::optional<Frame> { return s.frames.at(index); });
  for (const auto& [index, frame] : s.frames) closer.AddFrame(frame, s.tracked.at(index));
  const LoopClosureResult result = closer.Finish();
  ASSERT_FALSE(closer.candidates().empty());
  int accepted_true = 0;
  for (const LoopCandidate& loop : closer.candidates()) {
    // An accepted loop measured the true relative pose (the drift between the two is what it corrects).
    const Eigen::Isometry3d error =
        (s.truth.at(loop.keyframe_frame).inverse() * s.truth.at(loop.frame)).inverse() * loop.keyframe_from_frame;
    if (loop.accepted) {
      EXPECT_LT(error.translation().norm(), 0.01) << loop.frame << " -> " << loop.keyframe_frame;
      EXPECT_LT(Eigen::AngleAxisd(error.rotation()).angle() * 180 / M_PI, 0.5);
      EXPECT_GE(loop.inlier_ratio, TestOptions().min_inlier_ratio);
      EXPECT_LE(loop.chi, TestOptions().max_loop_chi);
      ++accepted_true;
    }
  }
  EXPECT_GE(accepted_true, 2);
  EXPECT_EQ(result.loops_accepted, accepted_true);
  EXPECT_EQ(result.keyframes, kShots);
  ASSERT_EQ(result.corrected.size(), s.frames.size());
  // The revisit (the last quarter of the shots): drifted by centimetres, corrected to the loops' accuracy.
  const int revisit = (3 * kShots / 4) * kFrameStep;
  const double drifted = WorstError(s.tracked, s, revisit), corrected = WorstError(result.corrected, s, revisit);
  EXPECT_GT(drifted, 0.025);
  EXPECT_LT(corrected, 0.4 * drifted) << drifted << " -> " << corrected;
  EXPECT_LT((result.corrected.at(0).translation() - s.tracked.at(0).translation()).norm(), 1e-9);  // the anchor
}

// A frame of another scene (the cavity), from its path's start.
Frame ForeignFrame(const Sequence& s) {
  SyntheticSourceOptions foreign_options;
  foreign_options.scene = "cavity";
  foreign_options.camera.camera = s.camera->options().camera;
  foreign_options.path.duration_s = 1.0;
  foreign_options.scene_options.cache_texel_m = 0.02;
  const auto foreign_camera = MakeVirtualCamera(foreign_options);
  return s.preprocessor->Process(RgbdInputFromShot(foreign_camera->Capture(foreign_camera->path().start_time(), 8.0),
                                                   0, s.camera->options().camera));
}

// A keyframe of another scene (the cavity) where tracking believed the office's first view was: every query
// that can only see it as a candidate (ferns similarity threshold 0) is rejected by ICP.
TEST(LoopCloser, ACandidateOfAnotherPlaceFailsVerification) {
  const Sequence s = MakeSequence();
  const Frame foreign = ForeignFrame(s);

  LoopClosureOptions options = TestOptions();
  options.place.min_similarity = 0.0;
  LoopCloser closer(options, TrackingOptions(), [&](int index) -> std::optional<Frame> {
    return index == 0 ? foreign : s.frames.at(index);
  });
  closer.AddFrame(foreign, s.truth.at(0));
  for (const auto& [index, frame] : s.frames)
    if (index >= options.min_frames_apart && index < 2 * options.min_frames_apart) closer.AddFrame(frame, s.truth.at(index));
  ASSERT_EQ(closer.candidates().size(), 10u);  // frames 100..190, each with the foreign keyframe
  for (const LoopCandidate& loop : closer.candidates()) {
    EXPECT_EQ(loop.keyframe_frame, 0);
    EXPECT_FALSE(loop.icp_ok) << loop.frame << ": inliers " << loop.inlier_ratio << ", rmse " << loop.icp_rmse_m;
    EXPECT_FALSE(loop.accepted);
    EXPECT_EQ(loop.verdict.rfind("ICP: ", 0), 0u) << loop.verdict;
  }
  EXPECT_EQ(closer.Finish().loops_accepted, 0);
}

// Global relocalisation: keyframes of the pan's first half (the centre and one side) at their true poses; the
// frames of its second half (the other side, never mapped, then the centre again, at 4x the exposure) are placed
// with no prior pose: those back at the centre to the ICP test's accuracy, those of the unmapped side nowhere; a
// frame of another scene is placed nowhere.
TEST(LoopCloser, RelocalisesALostFrameAnywhereInTheMap) {
  const Sequence s = MakeSequence(4.0);
  LoopCloser closer(TestOptions(), TrackingOptions(),
                    [&](int index) -> std::optional<Frame> { return s.frames.at(index); });
  const int half = (kShots / 2) * kFrameStep;
  for (const auto& [index, frame] : s.frames)
    if (index < half) closer.AddFrame(frame, s.truth.at(index));
  int relocalised = 0;
  for (const auto& [index, frame] : s.frames) {
    if (index < half + 4 * kFrameStep) continue;  // well away from the last keyframe
    const Relocalisation r = closer.Relocalise(frame);
    EXPECT_EQ(r.frame, index);
    double nearest_deg = 180;  // the turn to the nearest keyframe's view
    for (const auto& [k, pose] : s.truth)
      if (k < half)
        nearest_deg = std::min(nearest_deg, Eigen::AngleAxisd((pose.inverse() * s.truth.at(index)).rotation()).angle() * 180 / M_PI);
    if (nearest_deg > 12) {
      EXPECT_FALSE(r.ok) << index << ": " << nearest_deg << " degrees from every keyframe's view";
    }
    if (!r.ok) continue;
    ++relocalised;
    const Eigen::Isometry3d error = s.truth.at(index).inverse() * r.world_from_camera;
    EXPECT_LT(error.translation().norm(), 0.01) << index << " at keyframe " << r.keyframe_frame;
    EXPECT_LT(Eigen::AngleAxisd(error.rotation()).angle() * 180 / M_PI, 0.5) << index;
    EXPECT_LT(r.keyframe_frame, half);
    EXPECT_EQ(r.verdict, "relocalised");
  }
  EXPECT_GE(relocalised, 2);
  LoopClosureOptions any = TestOptions();
  any.place.min_similarity = 0.0;  // every keyframe is a candidate: ICP alone must refuse them
  LoopCloser permissive(any, TrackingOptions(), [&](int index) -> std::optional<Frame> { return s.frames.at(index); });
  for (const auto& [index, frame] : s.frames)
    if (index < half) permissive.AddFrame(frame, s.truth.at(index));
  const Relocalisation foreign = permissive.Relocalise(ForeignFrame(s));
  EXPECT_FALSE(foreign.ok);
  EXPECT_EQ(foreign.candidates, any.relocalisation_candidates);
  EXPECT_EQ(foreign.verdict.rfind("ICP: ", 0), 0u) << foreign.verdict;
}

// Perceptual aliasing: the pan recorded in one room, then (after a walk of 4.2 m through a door, which tracking
// followed) the same pan in an identical room next door: the second room's frames are the first room's images,
// at tracked poses 4.2 m away. The ferns propose the first room's keyframes (identical codes); none is
// accepted, since no pose near what tracking believes explains them, while the second room's own revisits
// are.
TEST(LoopCloser, TwinRoomsGiveNoFalseLoopAndKeepTheTrueRevisits) {
  const Sequence s = MakeSequence();
  constexpr int kNextDoor = 1000;  // frame index offset of the second room's frames
  Eigen::Isometry3d next_door = Eigen::Isometry3d::Identity();
  next_door.translation() = Eigen::Vector3d(4.2, 0, 0);
  LoopClosureOptions options = TestOptions();
  options.place.max_candidates = 3;
  LoopCloser closer(options, TrackingOptions(), [&](int index) -> std::optional<Frame> {
    return s.frames.at(index % kNextDoor);
  });
  for (const auto& [index, frame] : s.frames) closer.AddFrame(frame, s.truth.at(index));
  for (const auto& [index, frame] : s.frames) {
    Frame twin = frame;
    twin.index = index + kNextDoor;
    closer.AddFrame(twin, next_door * s.truth.at(index));
  }
  const LoopClosureResult result = closer.Finish();
  int proposed_across = 0, accepted_within = 0;
  for (const LoopCandidate& loop : closer.candidates()) {
    if (loop.frame < kNextDoor) continue;  // the first room's own loops (the first test)
    if (loop.keyframe_frame < kNextDoor) {
      ++proposed_across;
      EXPECT_FALSE(loop.accepted) << loop.frame << " -> " << loop.keyframe_frame << ": " << loop.verdict;
    } else {
      accepted_within += loop.accepted;
    }
  }
  EXPECT_GE(proposed_across, 10);  // the aliasing is real: the ferns cannot tell the rooms apart
  EXPECT_GE(accepted_within, 2);
  // The second room stays next door: its corrected poses are where tracking put them (no false loop pulled it).
  for (const auto& [index, pose] : result.corrected) {
    if (index >= kNextDoor) {
      EXPECT_LT((pose.translation() - (next_door * s.truth.at(index - kNextDoor)).translation()).norm(), 0.01) << index;
    }
  }
}

TEST(LoopCloser, RejectsBadOptions) {
  LoopClosureOptions options;
  options.keyframe_interval = 0;
  EXPECT_THROW(options.Check(), std::exception);
  options = {};
  options.max_loop_chi = -1;
  EXPECT_THROW(options.Check(), std::exception);
  options = {};
  options.place.tests_per_fern = 9;
  EXPECT_THROW(options.Check(), std::exception);
  options = {};
  options.relocalisation_candidates = 0;
  EXPECT_THROW(options.Check(), std::exception);
}

}  // namespace
}  // namespace hdrslam
