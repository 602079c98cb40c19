// Tracking loss (issue 7): hdrslam-capture records the hand-held office with a 1 s blackout (colour and depth
// zero) and a whip pan; hdrslam-reconstruct must report the loss, relocalise against the model afterwards,
// never fuse a lost frame, and keep the map and the kept frames' trajectory as good as without the perturbations.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <set>

#include <spdlog/fmt/fmt.h>

#include <nlohmann/json.hpp>

#include "hdrslam/eval/model_evaluation.h"
#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/slam/surfel_ply.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;

constexpr double kFps = 15.0;
constexpr double kBlackoutStart = 1.0, kBlackoutDuration = 1.0;  // s after the first frame: frames 15-29
constexpr double kWhipStart = 2.6, kWhipDuration = 0.5;          // frames 39-47 turn away, by up to 90 degrees

// The office at 160x120, 4 s at 15 frames/s (61 frames), fixed exposure, fixed seed; `perturbations` appended.
fs::path Record(const TempDir& dir, const std::string& name, const std::string& perturbations) {
  const fs::path camera = dir / "camera.yaml";
  if (!fs::exists(camera)) WriteCameraYaml(camera, testing::ScaledCamera(160, 120));
  const fs::path seq = dir / name;
  const auto run = RunToolCommand(
      "capture", "-q --source synthetic:office --camera " + Quote(camera) +
                     " --duration 4 --fps 15 --texel 0.03 --seed 3 --controller fixed --exposure 8 " + perturbations +
                     " -o " + Quote(seq));
  EXPECT_EQ(run.exit_code, 0) << run.output;
  return seq;
}

struct Outcome {
  nlohmann::json report;
  std::string log;
  TrajectoryMetrics ate;
  ModelEvaluation model;
};

Outcome ReconstructAndEvaluate(const fs::path& seq, const fs::path& out) {
  Outcome result;
  const auto run = RunToolCommand("reconstruct", Quote(seq) + " --world groundtruth -o " + Quote(out));
  EXPECT_EQ(run.exit_code, 0) << run.output;
  result.log = run.output;
  result.report = nlohmann::json::parse(ReadText(out / "report.json"));
  result.ate = EvaluateTrajectory(ReadTumTrajectory(out / "trajectory.txt"), ReadTumTrajectory(seq / "groundtruth.txt"));
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.03;  // as recorded
  const Scene scene(LoadScene((seq / "truth" / "scene.yaml").string()), scene_options);
  result.model = EvaluateModel(scene, ReadSurfelPly(out / "model.ply"), nullptr);
  return result;
}

TEST(TrackingLoss, BlackoutAndWhipPanAreReportedAndTheMapSurvives) {
  TempDir dir;
  const fs::path clean_seq = Record(dir, "clean", "");
  const fs::path seq = Record(dir, "perturbed",
                              fmt::format("--blackout {}:{} --whip-pan {}:{} --whip-angle 90", kBlackoutStart,
                                          kBlackoutDuration, kWhipStart, kWhipDuration));
  const Outcome clean = ReconstructAndEvaluate(clean_seq, dir / "clean_out");
  const Outcome run = ReconstructAndEvaluate(seq, dir / "out");
  // The figures docs/hardening.md quotes.
  std::printf("clean: %s\n  %s\nperturbed: %s\n  %s\n  losses %s\n", clean.ate.BriefReport().c_str(),
              clean.model.BriefReport().c_str(), run.ate.BriefReport().c_str(), run.model.BriefReport().c_str(),
              run.report["summary"]["losses"].dump().c_str());
  const nlohmann::json& summary = run.report["summary"];
  const nlohmann::json& frames = run.report["frames"];
  ASSERT_EQ(frames.size(), 61u);  // every frame has an entry, skipped ones too

  // The blackout's frames are skipped (all-zero depth) with a warning and reported lost.
  const int blackout_first = static_cast<int>(std::ceil(kBlackoutStart * kFps - 1e-9));
  const int blackout_last = static_cast<int>(std::ceil((kBlackoutStart + kBlackoutDuration) * kFps - 1e-9)) - 1;
  for (int i = blackout_first; i <= blackout_last; ++i) {
    EXPECT_TRUE(frames[i]["skipped"].get<bool>()) << i;
    EXPECT_TRUE(frames[i]["lost"].get<bool>()) << i;
    EXPECT_FALSE(frames[i]["fused"].get<bool>()) << i;
  }
  EXPECT_NE(run.log.find(fmt::format("tracking lost at frame {}", blackout_first)), std::string::npos) << run.log;
  EXPECT_NE(run.log.find("the depth image is empty"), std::string::npos) << run.log;
  EXPECT_EQ(summary["frames_skipped"], blackout_last - blackout_first + 1);

  // Every loss but possibly one at the very end is recovered; the blackout's loss starts at its first frame.
  ASSERT_GE(summary["tracking_losses"].get<int>(), 1);
  const nlohmann::json& losses = summary["losses"];
  EXPECT_EQ(losses[0]["first_frame"], blackout_first);
  EXPECT_TRUE(losses[0]["recovered"].get<bool>());
  int lost = 0;
  std::set<int> lost_frames;
  for (const auto& loss : losses) {
    lost += loss["frames"].get<int>();
    for (int i = loss["first_frame"]; i <= loss["last_frame"]; ++i) lost_frames.insert(i);
  }
  EXPECT_EQ(summary["frames_lost"], lost);
  // Flags and summary agree, and a frame is fused exactly when it is not lost (the first frame starts the map).
  int fused = 0;
  for (int i = 0; i < 61; ++i) {
    const bool is_lost = lost_frames.count(i) > 0;
    EXPECT_EQ(frames[i]["lost"].get<bool>(), is_lost) << i;
    EXPECT_EQ(frames[i]["fused"].get<bool>(), !is_lost) << i;
    fused += !is_lost;
  }
  EXPECT_EQ(summary["frames_fused"], fused);

  // Tracking resumes after the blackout, and after the whip pan: frames are fused on both sides of each.
  auto fused_in = [&](int first, int last) {
    int n = 0;
    for (int i = first; i <= last; ++i) n += frames[i]["fused"].get<bool>();
    return n;
  };
  const int whip_first = static_cast<int>(kWhipStart * kFps), whip_last = static_cast<int>((kWhipStart + kWhipDuration) * kFps);
  EXPECT_GE(fused_in(blackout_last + 1, whip_first - 1), (whip_first - blackout_last - 1) / 2);
  EXPECT_GE(fused_in(whip_last + 1, 60), (60 - whip_last) / 2);

  // The frames kept are within the ATE bar (1 cm, TUM definition, Horn alignment), and none of them is off:
  // a wrongly accepted relocalisation would show as one large error.
  ASSERT_TRUE(run.ate.ok());
  EXPECT_EQ(run.ate.num_associated, static_cast<std::size_t>(fused));
  EXPECT_LE(run.ate.ate_m.rmse, 0.01) << run.ate.BriefReport();
  EXPECT_LE(run.ate.ate_m.max, 2.0 * std::max(0.005, clean.ate.ate_m.max)) << run.ate.BriefReport();

  // The map is not corrupted: its surfels lie on the true surface as closely as without the perturbations.
  // (Fewer frames are fused, so the perturbed map has fewer, somewhat noisier surfels; a misregistered frame
  // would add a layer centimetres off the surface.)
  EXPECT_GT(run.model.surfels, clean.model.surfels / 2);
  EXPECT_LE(run.model.surface_distance_m.rmse, 1.25 * clean.model.surface_distance_m.rmse + 0.0005)
      << run.model.BriefReport() << "\nclean: " << clean.model.BriefReport();
  const double outliers = static_cast<double>(run.model.surface_outliers) / run.model.surfels;
  const double clean_outliers = static_cast<double>(clean.model.surface_outliers) / clean.model.surfels;
  EXPECT_LE(outliers, 2.0 * clean_outliers + 0.002) << run.model.BriefReport();
}

}  // namespace
}  // namespace hdrslam
