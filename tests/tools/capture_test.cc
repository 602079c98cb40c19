// hdrslam-capture end to end: recordings from the synthetic and bracketed sources that the calibration tools
// read back (and recover the simulator's CRF and vignetting from), interruption, and bad inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <sstream>
#include <spawn.h>
#include <sys/wait.h>
#include <thread>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/sim/scene.h"
#include "support/test_support.h"

extern char** environ;

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

// A camera.yaml of a smaller camera (the tests' speed), intrinsics scaled with it.
fs::path SmallCamera(const TempDir& dir, int width, int height) {
  const fs::path path = dir / fmt::format("camera_{}x{}.yaml", width, height);
  WriteCameraYaml(path, testing::ScaledCamera(width, height));
  return path;
}

TEST(CaptureTool, RecordsSyntheticSequenceWithGroundTruth) {
  TempDir dir;
  const auto run = RunToolCommand("capture", "-q --source synthetic:office --camera " +
                                                 Quote(SmallCamera(dir, 160, 120)) +
                                                 " --duration 1 --fps 10 --texel 0.02 -o " + Quote(dir / "seq"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  SequenceReadOptions read_options;
  read_options.require_depth = true;
  const Sequence sequence = ReadSequence(dir / "seq", read_options);
  EXPECT_EQ(sequence.frames.size(), 11u);
  EXPECT_TRUE(sequence.has_exposures && sequence.has_groundtruth);
  for (const char* file : {"truth/scene.yaml", "truth/crf_true.txt", "truth/vignetting_true.exr", "truth/truth.json",
                           "capture_log.txt"})
    EXPECT_TRUE(fs::exists(dir / "seq" / file)) << file;
  // A second recording into the same directory is refused, and the first stays intact.
  const auto again = RunToolCommand("capture", "-q --source synthetic:office --camera " +
                                                   Quote(SmallCamera(dir, 160, 120)) + " --duration 0.1 -o " +
                                                   Quote(dir / "seq"));
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.output.find("rgb.txt"), std::string::npos) << again.output;
  EXPECT_EQ(ReadSequence(dir / "seq").frames.size(), 11u);
}

TEST(CaptureTool, CrfStackFromTheOfficeRecoversTheSimulatorsCurve) {
  TempDir dir;
  const auto stack = RunToolCommand("capture", "-q stack --kind crf --source synthetic:office --camera " +
                                                   Quote(SmallCamera(dir, 320, 240)) +
                                                   " --steps 20 --min-exposure 0.05 --max-exposure 100 -o " +
                                                   Quote(dir / "stack"));
  ASSERT_EQ(stack.exit_code, 0) << stack.output;
  EXPECT_EQ(ReadExposureStack(dir / "stack").images.size(), 20u);
  const auto crf = RunToolCommand("calibrate-crf", Quote(dir / "stack") + " -q -o " + Quote(dir / "crf.txt"));
  ASSERT_EQ(crf.exit_code, 0) << crf.output;
  const CrfError error = CompareInverseResponse(ReadInverseResponse(dir / "crf.txt").table(),
                                                ReadInverseResponse(dir / "stack" / "truth" / "crf_true.txt").table());
  // The foundation's bar for calibrate-crf: < 1% worst channel over levels 5..250.
  EXPECT_LT(error.worst(), 0.01) << error.BriefReport();
}

TEST(CaptureTool, SceneModeVignettingOnASimulatedSequenceWithinTwoPercent) {
  TempDir dir;
  const auto record = RunToolCommand(
      "capture", "-q --source synthetic:office --camera " + Quote(SmallCamera(dir, 320, 240)) +
                     " --path handheld --duration 6 --fps 5 --controller auto -o " + Quote(dir / "seq"));
  ASSERT_EQ(record.exit_code, 0) << record.output;
  // 4000 surface points instead of 20000 keeps the fit at a few seconds; measured 0.33/0.33/0.46% (R/G/B) here,
  // 0.22-0.24% with all 20000.
  const auto run = RunToolCommand("calibrate-vignetting", "scene " + Quote(dir / "seq") + " -q --max-points 4000 -o " +
                                                              Quote(dir / "v.exr"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const auto error = RmsRelativeError(ReadVignetting(dir / "v.exr").factors(),
                                      ReadVignetting(dir / "seq" / "truth" / "vignetting_true.exr").factors());
  for (int c = 0; c < 3; ++c) EXPECT_LT(error[c], 0.02) << "channel " << c;
}

TEST(CaptureTool, FlatFieldStackOfTheWallCalibratesWithTheSequencesOwnCrf) {
  TempDir dir;
  const auto stack = RunToolCommand("capture", "-q stack --kind flat-field --source synthetic:flat-wall --camera " +
                                                   Quote(SmallCamera(dir, 160, 120)) + " --frames-per-step 24 -o " +
                                                   Quote(dir / "flat"));
  ASSERT_EQ(stack.exit_code, 0) << stack.output;
  EXPECT_EQ(ReadExposureStack(dir / "flat").images.size(), 24u);
  const auto run = RunToolCommand("calibrate-vignetting", "flat-field " + Quote(dir / "flat") + " -o " +
                                                              Quote(dir / "v.exr"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(run.output.find("sRGB"), std::string::npos) << "camera.yaml's CRF was not used:\n" << run.output;
  const auto error = RmsRelativeError(ReadVignetting(dir / "v.exr").factors(),
                                      ReadVignetting(dir / "flat" / "truth" / "vignetting_true.exr").factors());
  // The wall's lighting gradient turns little with the camera, so the gauge (mean gradient = 0) leaves a tilt:
  // 1.7-1.8% measured (docs/capture.md); 'simulate flat-field' turns the gradient and reaches 0.5%.
  for (int c = 0; c < 3; ++c) EXPECT_LT(error[c], 0.03) << "channel " << c;
}

TEST(CaptureTool, BracketedDirectoryReplaysAsAVirtualCamera) {
  TempDir dir;
  const auto simulate = RunToolCommand("capture", "-q simulate bracketed --scene office --camera " +
                                                      Quote(SmallCamera(dir, 160, 120)) +
                                                      " --duration 1 --rate 4 --exposures 2 8 32 -o " +
                                                      Quote(dir / "brackets"));
  ASSERT_EQ(simulate.exit_code, 0) << simulate.output;
  const BracketedSequence brackets = ReadBracketed(dir / "brackets");
  ASSERT_EQ(brackets.frames.size(), 5u);
  const auto again = RunToolCommand("capture", "-q simulate bracketed --scene office --camera " +
                                                   Quote(SmallCamera(dir, 160, 120)) + " --duration 1 -o " +
                                                   Quote(dir / "brackets"));
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.output.find((dir / "brackets" / "brackets.txt").string()), std::string::npos) << again.output;
  EXPECT_EQ(brackets.frames[0].shots.size(), 3u);
  const auto record = RunToolCommand("capture", "-q --source bracketed:" + (dir / "brackets").string() +
                                                    " --controller fixed --exposure 10 -o " + Quote(dir / "seq"));
  ASSERT_EQ(record.exit_code, 0) << record.output;
  const Sequence sequence = ReadSequence(dir / "seq");
  ASSERT_EQ(sequence.frames.size(), 5u);
  for (const SequenceFrame& frame : sequence.frames) EXPECT_DOUBLE_EQ(frame.exposure->exposure_ms, 8.0);
  EXPECT_TRUE(sequence.has_groundtruth);
}

TEST(CaptureTool, SceneFileAndRadianceQueryAgreeWithTheLibrary) {
  TempDir dir;
  ASSERT_EQ(RunToolCommand("capture", "-q simulate scene office -o " + Quote(dir / "office.yaml")).exit_code, 0);
  const SceneDescription office = ReadSceneYaml(dir / "office.yaml");
  EXPECT_EQ(office.shapes.size(), BuiltinScene("office").shapes.size());
  // Points: the surface the hint's start pose looks at, and one far outside the room.
  const Scene scene(BuiltinScene("office"));
  RayHit hit;
  const Eigen::Vector3d dir_to_target = (office.path.look_at - office.path.start).normalized();
  ASSERT_TRUE(scene.Intersect(office.path.start, dir_to_target, 100.0, &hit));
  WriteText(dir / "points.txt", fmt::format("# x y z\n{:.9g} {:.9g} {:.9g}\n50 50 50\n", hit.point.x(), hit.point.y(),
                                           hit.point.z()));
  const auto run = RunToolCommand("capture", "-q simulate radiance " + Quote(dir / "points.txt") + " --scene " +
                                                 Quote(dir / "office.yaml") + " -o " + Quote(dir / "radiance.txt"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  std::istringstream lines(ReadText(dir / "radiance.txt"));
  std::string line;
  std::vector<std::vector<double>> rows;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::vector<double> row;
    std::string field;
    while (fields >> field) row.push_back(std::stod(field));
    rows.push_back(row);
  }
  ASSERT_EQ(rows.size(), 2u);
  const Eigen::Vector3d truth = scene.Radiance(hit);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(rows[0][3 + c], truth[c], 1e-6 * truth[c] + 1e-9);
  EXPECT_TRUE(std::isnan(rows[1][3]));

  WriteText(dir / "bad_points.txt", "1 2 3\n1 2\n");
  const auto bad = RunToolCommand("capture", "-q simulate radiance " + Quote(dir / "bad_points.txt") + " -o " +
                                                 Quote(dir / "r2.txt"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.output.find(testing::Loc(dir / "bad_points.txt", 2)), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir / "r2.txt"));
}

TEST(CaptureTool, ExposureScheduleIsRecordedAsUsed) {
  TempDir dir;
  const auto run = RunToolCommand("capture", "-q --source synthetic:cavity --camera " +
                                                 Quote(SmallCamera(dir, 80, 60)) +
                                                 " --duration 0.5 --fps 10 --controller schedule --schedule 2 8 32 -o " +
                                                 Quote(dir / "seq"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const Sequence sequence = ReadSequence(dir / "seq");
  ASSERT_EQ(sequence.frames.size(), 6u);
  const double expected[] = {2, 8, 32, 2, 8, 32};
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(sequence.frames[i].exposure->exposure_ms, expected[i]);
}

TEST(CaptureTool, StackRecordsEveryStepWhateverTheFrameRate) {
  TempDir dir;
  const auto stack = RunToolCommand("capture", "-q stack --kind crf --source synthetic:cavity --camera " +
                                                   Quote(SmallCamera(dir, 80, 60)) +
                                                   " --steps 6 --frames-per-step 3 --settle 2 --fps 30 -o " +
                                                   Quote(dir / "stack"));
  ASSERT_EQ(stack.exit_code, 0) << stack.output;
  const ExposureStack images = ReadExposureStack(dir / "stack");
  ASSERT_EQ(images.images.size(), 18u);
  EXPECT_NEAR(images.images.front().exposure_ms, 0.1, 1e-9);
  EXPECT_NEAR(images.images.back().exposure_ms, 100.0, 1e-9);
}

TEST(CaptureTool, InterruptLeavesAValidShorterSequence) {
  TempDir dir;
  const fs::path tool = testing::ToolsDir() / "hdrslam-capture";
  const std::string camera = SmallCamera(dir, 160, 120).string(), out = (dir / "seq").string();
  std::vector<std::string> args = {tool.string(), "-q", "--source", "synthetic:office", "--camera", camera,
                                   "--duration", "600", "--fps", "10", "--texel", "0.02", "-o", out};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, tool.c_str(), nullptr, nullptr, argv.data(), environ), 0);
  // Wait for a few frames, then Ctrl-C.
  for (int i = 0; i < 600; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (fs::exists(dir / "seq" / "rgb.txt") && ReadText(dir / "seq" / "rgb.txt").size() > 200) break;
  }
  ASSERT_EQ(kill(pid, SIGINT), 0);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  const Sequence sequence = ReadSequence(dir / "seq");
  EXPECT_GE(sequence.frames.size(), 3u);
  EXPECT_LT(sequence.frames.size(), 6001u);
  EXPECT_TRUE(sequence.has_exposures && sequence.has_groundtruth);
}

TEST(CaptureTool, BadInputsNameTheCulprit) {
  TempDir dir;
  const std::string camera = " --camera " + Quote(SmallCamera(dir, 80, 60)) + " --duration 0.2 ";
  auto expect_failure = [&](const std::string& args, const std::string& needle) {
    const auto run = RunToolCommand("capture", "-q " + args);
    EXPECT_EQ(run.exit_code, 1) << args << "\n" << run.output;
    EXPECT_NE(run.output.find(needle), std::string::npos) << args << "\n" << run.output;
  };
  WriteText(dir / "bad_key.yaml", "%YAML:1.0\n---\nname: x\nshapes:\n  - { name: a, kind: box, colour: 3 }\n");
  expect_failure("--source synthetic:" + (dir / "bad_key.yaml").string() + camera + "-o " + Quote(dir / "a"),
                 "bad_key.yaml");
  WriteText(dir / "nan.txt", "0 0 0 0 0 0 0 1\n0.1 nan 0 0 0 0 0 1\n");
  expect_failure("--source synthetic:office --trajectory " + Quote(dir / "nan.txt") + camera + "-o " +
                     Quote(dir / "b"), (dir / "nan.txt").string() + ":2");
  WriteText(dir / "back.txt", "0.2 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n");
  expect_failure("--source synthetic:office --trajectory " + Quote(dir / "back.txt") + camera + "-o " +
                     Quote(dir / "c"), (dir / "back.txt").string() + ":2");
  expect_failure("--source bracketed:" + (dir / "none").string() + " -o " + Quote(dir / "d"), "none");
  WriteText(dir / "file", "x");
  expect_failure("--source synthetic:office" + camera + "-o " + Quote(dir / "file" / "sub"),
                 (dir / "file").string());
  // Brackets beyond the camera's limits would clamp to duplicates: refused before anything is written.
  expect_failure("simulate bracketed" + camera + "--exposures 1 200 -o " + Quote(dir / "f"), "200 ms");
  EXPECT_FALSE(fs::exists(dir / "f"));
  EXPECT_FALSE(fs::exists(dir / "a") || fs::exists(dir / "b") || fs::exists(dir / "c"));

  // An exposure beyond the camera's limits is clamped, logged, and recorded as clamped.
  const auto clamped = RunToolCommand("capture", "--controller fixed --exposure 1000 --source synthetic:office" +
                                                     camera + "-o " + Quote(dir / "e"));
  ASSERT_EQ(clamped.exit_code, 0) << clamped.output;
  EXPECT_NE(clamped.output.find("clamp"), std::string::npos) << clamped.output;
  EXPECT_DOUBLE_EQ(ReadSequence(dir / "e").frames[0].exposure->exposure_ms, 100.0);
}

}  // namespace
}  // namespace hdrslam
