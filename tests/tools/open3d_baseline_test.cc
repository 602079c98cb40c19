// scripts/open3d_baseline.py (the Open3D baseline of scripts/compare-open3d) on a tiny recorded sequence: its
// outputs parse, the trajectory has one pose per frame at the sequence's timestamps and tracks the truth, and bad
// input is one message naming the file with nothing written. Skipped where the interpreter lacks open3d.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <regex>

#include <nlohmann/json.hpp>

#include "hdrslam/eval/trajectory_metrics.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/io/trajectory.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::Quote;
using testing::RunShellCommand;
using testing::TempDir;

// The interpreter with Debian's python3-open3d (CTest sets it; a pyenv python3 on PATH would lack open3d).
std::string Python() {
  const char* python = std::getenv("HDRSLAM_PYTHON3");
  return python ? python : "python3";
}

// OMP_WAIT_POLICY=PASSIVE: Open3D's OpenMP threads sleep rather than spin at barriers, which on a loaded test
// machine would burn seconds of CPU waiting.
testing::CommandResult RunBaseline(const std::string& args) {
  return RunShellCommand("OMP_WAIT_POLICY=PASSIVE " + Quote(Python()) + " " + Quote(testing::SourceDir() / "scripts/open3d_baseline.py") + " " + args);
}

TEST(Open3dBaseline, TracksATinySequenceAndWritesItsOutputs) {
  if (RunShellCommand(Quote(Python()) + " -c 'import open3d'").exit_code != 0)
    GTEST_SKIP() << Python() << " cannot import open3d (python3-open3d not installed)";
  TempDir dir;
  const fs::path camera = dir / "camera.yaml";
  WriteCameraYaml(camera, testing::ScaledCamera(160, 120));
  const fs::path seq = dir / "seq";
  // 10 frames of the office at 10 frames/s, 160x120, fixed exposure (Open3D's photometric term assumes it).
  const auto capture = testing::RunToolCommand(
      "capture", "-q --source synthetic:office --camera " + Quote(camera) +
                     " --duration 1 --fps 10 --frames 10 --texel 0.03 --controller fixed --exposure 8 -o " + Quote(seq));
  ASSERT_EQ(capture.exit_code, 0) << capture.output;
  const Sequence sequence = ReadSequence(seq);
  ASSERT_EQ(sequence.frames.size(), 10u);

  const fs::path out = dir / "open3d";
  const auto run = RunBaseline(Quote(seq) + " -o " + Quote(out) + " --world groundtruth");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_FALSE(fs::exists(dir / "open3d.partial"));

  const nlohmann::json report = nlohmann::json::parse(testing::ReadText(out / "report.json"));
  const auto& summary = report.at("summary");
  EXPECT_EQ(summary.at("frames").get<int>(), 10);
  EXPECT_EQ(summary.at("frames_failed").get<int>(), 0);
  EXPECT_EQ(summary.at("frames_skipped").get<int>(), 0);
  EXPECT_GT(summary.at("frames_per_second").get<double>(), 0.0);
  double stages_ms = 0.0;
  for (const char* stage : {"preprocess", "odometry", "integrate"}) {
    EXPECT_GT(summary.at("stage_frames_per_second").at(stage).get<double>(), 0.0) << stage;
    stages_ms += summary.at("mean_ms").at(stage).get<double>();
  }
  EXPECT_NEAR(summary.at("mean_ms").at("total").get<double>(), stages_ms, 1e-9);

  // One pose per frame, at the frame's timestamp; the first at the ground truth's (--world groundtruth).
  const std::vector<StampedPose> trajectory = ReadTumTrajectory(out / "trajectory.txt");
  ASSERT_EQ(trajectory.size(), sequence.frames.size());
  for (std::size_t i = 0; i < trajectory.size(); ++i)
    EXPECT_NEAR(trajectory[i].timestamp, sequence.frames[i].timestamp, 1e-6) << i;
  ASSERT_TRUE(sequence.frames[0].world_from_camera);
  EXPECT_TRUE(trajectory[0].world_from_camera.isApprox(*sequence.frames[0].world_from_camera, 1e-6));
  // Odometry chained the right way round: the camera moves ~1.5 cm per frame here, so a path composed the
  // wrong way (or not at all) is centimetres off after 10 frames; Open3D's odometry on these frames is ~1 cm.
  const TrajectoryMetrics metrics = EvaluateTrajectory(trajectory, ReadTumTrajectory(seq / "groundtruth.txt"));
  ASSERT_TRUE(metrics.ok());
  EXPECT_LT(metrics.ate_m.rmse, 0.02) << metrics.BriefReport();

  // The PLY: a binary or ASCII header announcing the TSDF's points, as many as the report says.
  std::ifstream ply(out / "model.ply", std::ios::binary);
  std::string header, line;
  while (std::getline(ply, line) && line != "end_header") header += line + "\n";
  std::smatch match;
  ASSERT_TRUE(std::regex_search(header, match, std::regex("element vertex (\\d+)"))) << header;
  EXPECT_EQ(std::stoll(match[1]), summary.at("model_vertices").get<long long>());
  EXPECT_GT(std::stoll(match[1]), 1000);
  EXPECT_THAT(header, HasSubstr("property uchar red"));
}

TEST(Open3dBaseline, BadInputNamesTheFileAndWritesNothing) {
  if (RunShellCommand(Quote(Python()) + " -c 'import open3d'").exit_code != 0)
    GTEST_SKIP() << Python() << " cannot import open3d (python3-open3d not installed)";
  TempDir dir;
  const fs::path seq = dir / "seq";
  fs::create_directories(seq / "rgb");
  testing::WriteText(seq / "camera.yaml", "%YAML:1.0\nwidth: 160\nheight: 120\nfx: 131.25\nfy: 131.25\ncx: 79.5\n"
                                          "cy: 59.5\ndepth_scale: 5000.\n");
  testing::WriteText(seq / "rgb.txt", "0.0 rgb/a.png\n");
  testing::WriteText(seq / "rgb" / "a.png", "not read");
  testing::WriteText(seq / "depth.txt", "0.0 depth/a.png\n");  // the image does not exist
  const auto run = RunBaseline(Quote(seq) + " -o " + Quote(dir / "out"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr((seq / "depth.txt").string() + ":1: image file"));
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_FALSE(fs::exists(dir / "out.partial"));

  testing::WriteText(seq / "camera.yaml", "width: 160\nheight: 120\nfx: 131.25\n");
  const auto missing_key = RunBaseline(Quote(seq) + " -o " + Quote(dir / "out"));
  EXPECT_EQ(missing_key.exit_code, 1);
  EXPECT_THAT(missing_key.output, HasSubstr((seq / "camera.yaml").string() + ": missing key 'fy'"));
}

}  // namespace
}  // namespace hdrslam
