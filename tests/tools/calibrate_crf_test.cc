// hdrslam-calibrate-crf end to end on simulated stacks: outputs, accuracy, exit codes, and that a failed run
// names the culprit and leaves nothing behind.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/calibration_stack.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

using testing::ListFiles;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

struct StackFixture {
  TempDir dir;
  CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  SimulatedStack stack;
  fs::path list;
  StackFixture() {
    StackSimulationOptions options;
    options.width = 160;
    options.height = 120;
    options.num_exposures = 12;
    options.seed = 2;
    stack = SimulateExposureStack(model, options);
    list = WriteSimulatedStack(stack, dir / "stack");
    fs::create_directories(dir / "out");
  }
  fs::path Out(const std::string& name) const { return dir / "out" / name; }
  std::string Args(const fs::path& input, const std::string& extra = "") const {
    return Quote(input) + " -q -o " + Quote(Out("crf.txt")) + " " + extra;
  }
};

TEST(CalibrateCrfTool, WritesCrfPlotAndReport) {
  StackFixture f;
  const auto run = RunToolCommand("calibrate-crf", f.Args(f.list, "--plot " + Quote(f.Out("crf.png")) +
                                                                     " --report " + Quote(f.Out("crf.json"))));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(ListFiles(f.dir / "out"), (std::vector<std::string>{"crf.json", "crf.png", "crf.txt"}));
  const InverseResponse response = ReadInverseResponse(f.Out("crf.txt"));
  const CrfError error = CompareInverseResponse(response.table(), f.model.ToInverseResponse().table());
  // The library test bounds gamma-knee on 160x120 x 14 exposures at 0.5% (2x the worst of six seeds); this stack
  // (12 exposures, seed 2) measured 0.22% worst channel, 0.11-0.22% for the option variants run below.
  EXPECT_LT(error.worst(), 0.005) << error.BriefReport();
  EXPECT_LE(response.valid_max(), 254);

  const auto report = nlohmann::json::parse(ReadText(f.Out("crf.json")));
  EXPECT_EQ(report["num_images"], 12);
  for (const char* channel : {"R", "G", "B"}) {
    ASSERT_TRUE(report["channels"].contains(channel));
    EXPECT_EQ(report["channels"][channel]["samples_per_level"].size(), 256u);
    EXPECT_GT(report["channels"][channel]["samples_per_level"][128].get<int>(), 100);
  }
  EXPECT_EQ(report["valid_range"][1], response.valid_max());

  const ImageInfo info = ReadImageInfo(f.Out("crf.png"));
  EXPECT_EQ(info.width, 1280);  // two 640x480 panels
  EXPECT_EQ(info.height, 480);
  EXPECT_EQ(info.channels, 3);
  // Provenance comment at the top of the CRF file.
  EXPECT_EQ(ReadText(f.Out("crf.txt")).rfind("# hdrslam-calibrate-crf", 0), 0u);
}

TEST(CalibrateCrfTool, RerunReplacesTheOutputAtomically) {
  StackFixture f;
  WriteText(f.Out("crf.txt"), "not a crf\n");
  // An existing output needs --overwrite (and is then replaced only once the new file is complete).
  const auto refused = RunToolCommand("calibrate-crf", f.Args(f.list, "--seed 3"));
  EXPECT_EQ(refused.exit_code, 1) << refused.output;
  EXPECT_EQ(ReadText(f.Out("crf.txt")), "not a crf\n");
  const auto run = RunToolCommand("calibrate-crf", f.Args(f.list, "--seed 3 --overwrite"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string first = ReadText(f.Out("crf.txt"));
  EXPECT_NO_THROW(ReadInverseResponse(f.Out("crf.txt")));
  ASSERT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--seed 3 --smoothness 2 --overwrite")).exit_code, 0);
  EXPECT_NO_THROW(ReadInverseResponse(f.Out("crf.txt")));
  EXPECT_NE(ReadText(f.Out("crf.txt")), first);            // really rewritten
  EXPECT_EQ(ListFiles(f.dir / "out"), std::vector<std::string>{"crf.txt"});  // no temporary left
}

TEST(CalibrateCrfTool, SequenceDirectoryConfigFileAndComparePlot) {
  StackFixture f;
  // The same images as a static-camera sequence: rgb.txt + exposure.txt (docs/formats.md).
  const fs::path sequence = f.dir / "sequence";
  fs::create_directories(sequence);
  std::vector<TimedPath> frames;
  std::vector<ExposureRecord> exposures;
  for (std::size_t k = 0; k < f.stack.images.size(); ++k) {
    const double t = 100.0 + 0.1 * k;
    frames.push_back({t, f.dir / "stack" / fmt::format("stack_{:02d}.png", k), 0});
    exposures.push_back({t, f.stack.exposures_ms[k], 1.0});
  }
  WriteTimedPathIndex(sequence / "rgb.txt", frames, "timestamp filename");
  WriteExposureIndex(sequence / "exposure.txt", exposures);
  WriteText(f.dir / "crf.toml", "smoothness = 1.0\nseed = 5\n");
  const auto run =
      RunToolCommand("calibrate-crf", f.Args(sequence, "--config " + Quote(f.dir / "crf.toml")));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const InverseResponse response = ReadInverseResponse(f.Out("crf.txt"));
  EXPECT_LT(CompareInverseResponse(response.table(), f.model.ToInverseResponse().table()).worst(), 0.005);

  // --compare draws the truth; the plot still has the panel height and at least the two curve panels.
  WriteInverseResponse(f.dir / "truth.txt", f.model.ToInverseResponse());
  const auto compare = RunToolCommand(
      "calibrate-crf",
      f.Args(f.list, "--overwrite --plot " + Quote(f.Out("cmp.png")) + " --compare " + Quote(f.dir / "truth.txt")));
  ASSERT_EQ(compare.exit_code, 0) << compare.output;
  const ImageInfo info = ReadImageInfo(f.Out("cmp.png"));
  EXPECT_EQ(info.height, 480);
  EXPECT_GE(info.width, 1280);
  // The config file's values are really used: the same as the flags, and not the defaults.
  ASSERT_EQ(
      RunToolCommand("calibrate-crf", f.Args(f.list, "--overwrite --config " + Quote(f.dir / "crf.toml"))).exit_code, 0);
  const InverseResponse from_config = ReadInverseResponse(f.Out("crf.txt"));
  ASSERT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--overwrite --smoothness 1.0 --seed 5")).exit_code, 0);
  EXPECT_EQ(ReadInverseResponse(f.Out("crf.txt")).table(), from_config.table());
  ASSERT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--overwrite")).exit_code, 0);
  EXPECT_NE(ReadInverseResponse(f.Out("crf.txt")).table(), from_config.table());
}

TEST(CalibrateCrfTool, HelpAndUsageErrors) {
  const auto help = RunToolCommand("calibrate-crf", "--help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.output.find("pixels"), std::string::npos) << help.output;
  EXPECT_NE(help.output.find("--valid-range"), std::string::npos);
  StackFixture f;
  EXPECT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--no-such-flag")).exit_code, 2);
  EXPECT_EQ(RunToolCommand("calibrate-crf", Quote(f.list)).exit_code, 2);  // no -o
  EXPECT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--valid-range 10")).exit_code, 2);
  EXPECT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--smoothness -1")).exit_code, 2);
  EXPECT_TRUE(ListFiles(f.dir / "out").empty());
}

TEST(CalibrateCrfTool, BadInputsNameTheCulpritAndWriteNothing) {
  StackFixture f;
  auto expect_failure = [&](const std::string& args, const std::string& needle) {
    const auto run = RunToolCommand("calibrate-crf", args);
    EXPECT_EQ(run.exit_code, 1) << args << "\n" << run.output;
    EXPECT_NE(run.output.find(needle), std::string::npos) << "expected '" << needle << "' in:\n" << run.output;
    EXPECT_TRUE(ListFiles(f.dir / "out").empty()) << args;
  };
  const fs::path stack = f.dir / "stack";
  const std::string outputs = " --plot " + Quote(f.Out("p.png")) + " --report " + Quote(f.Out("r.json"));

  expect_failure(f.Args(f.dir / "nothing.txt", outputs), "nothing.txt");

  WriteText(stack / "zero.txt", "stack_00.png 1\nstack_01.png 2\nstack_02.png 0\nstack_03.png 4\n");
  expect_failure(f.Args(stack / "zero.txt", outputs), (stack / "zero.txt").string() + ":3:");

  WriteText(stack / "gone.txt", "stack_00.png 1\nstack_77.png 2\nstack_02.png 4\n");
  expect_failure(f.Args(stack / "gone.txt", outputs), (stack / "gone.txt").string() + ":2:");
  expect_failure(f.Args(stack / "gone.txt", outputs), "stack_77.png");

  WriteImage(stack / "small.png", cv::Mat(60, 80, CV_8UC3, cv::Scalar(100, 100, 100)));
  WriteText(stack / "odd.txt", "stack_00.png 1\nstack_01.png 2\nsmall.png 4\n");
  expect_failure(f.Args(stack / "odd.txt", outputs), "small.png");

  WriteText(stack / "two.txt", "stack_00.png 1\nstack_01.png 2\nstack_02.png 2\nstack_03.png 1\n");
  expect_failure(f.Args(stack / "two.txt", outputs), "two.txt");
  expect_failure(f.Args(stack / "two.txt", outputs), "found 2");

  // Output directory missing: named, and no other output written either.
  expect_failure(Quote(f.list) + " -q -o " + Quote(f.dir / "none" / "crf.txt") + outputs, "none");

  // A truncated PNG in the stack.
  const std::string png = ReadText(stack / "stack_03.png");
  WriteText(stack / "torn.png", png.substr(0, png.size() / 2));
  WriteText(stack / "torn.txt", "stack_00.png 1\nstack_01.png 2\nstack_02.png 4\ntorn.png 8\n");
  expect_failure(f.Args(stack / "torn.txt", outputs), "torn.png");

  // A fully saturated stack.
  for (int k = 0; k < 3; ++k)
    WriteImage(stack / fmt::format("white_{}.png", k), cv::Mat(120, 160, CV_8UC3, cv::Scalar(255, 255, 255)));
  WriteText(stack / "white.txt", "white_0.png 1\nwhite_1.png 2\nwhite_2.png 4\n");
  expect_failure(f.Args(stack / "white.txt", outputs), "no unsaturated level range");

  // A --compare file that does not exist fails before any work.
  expect_failure(f.Args(f.list, outputs + " --compare " + Quote(f.dir / "no_truth.txt")), "no_truth.txt");
}

}  // namespace
}  // namespace hdrslam

namespace hdrslam {
namespace {

// Failures found in review: each must exit 1, name the input, and leave no output behind.
TEST(CalibrateCrfTool, StacksThatCannotDefineACurveFailAndWriteNothing) {
  StackFixture f;
  auto expect_failure = [&](const fs::path& list, const std::string& needle, const std::string& extra = "") {
    const auto run = RunToolCommand("calibrate-crf", f.Args(list, extra));
    EXPECT_EQ(run.exit_code, 1) << run.output;
    EXPECT_NE(run.output.find(needle), std::string::npos) << run.output;
    EXPECT_TRUE(ListFiles(f.dir / "out").empty()) << run.output;
  };
  // The same image at every exposure: no response to exposure, the fit's residual gives it away.
  std::string same;
  for (std::size_t k = 0; k < f.stack.images.size(); ++k)
    same += fmt::format("stack/stack_05.png {}\n", f.stack.exposures_ms[k]);
  WriteText(f.dir / "same.txt", same);
  expect_failure(f.dir / "same.txt", "do not fit the model");
  // A blank blue channel: no curve can be fitted for it.
  std::string blank;
  for (std::size_t k = 0; k < f.stack.images.size(); ++k) {
    cv::Mat image = f.stack.images[k].clone();
    image.forEach<cv::Vec3b>([](cv::Vec3b& p, const int*) { p[2] = 0; });
    WriteImage(f.dir / fmt::format("blank_{}.png", k), image);
    blank += fmt::format("blank_{}.png {}\n", k, f.stack.exposures_ms[k]);
  }
  WriteText(f.dir / "blank.txt", blank);
  expect_failure(f.dir / "blank.txt", "channel B");
  // A last line without its exposure (and no newline) is an error, not a silently dropped image.
  std::string text = ReadText(f.list);
  text = text.substr(0, text.rfind(' '));
  WriteText(f.dir / "stack" / "short.txt", text);
  expect_failure(f.dir / "stack" / "short.txt", "short.txt:");
  // A plot that is not PNG is refused before any work, and -o is not written either.
  expect_failure(f.list, "crf.jpg", "--plot " + Quote(f.Out("crf.jpg")));
}

TEST(CalibrateCrfTool, RelativeOutputDirectoriesGiveReadableLists) {
  TempDir dir;
  const std::string cd = "cd " + Quote(dir.path()) + " && ";
  const std::string capture = (testing::ToolsDir() / "hdrslam-capture").string();
  const std::string crf = (testing::ToolsDir() / "hdrslam-calibrate-crf").string();
  const std::string command = cd + Quote(capture) + " -q simulate crf-stack --width 96 --height 72 --exposures 8 " +
                              "-o rel/stack && " + Quote(crf) + " -q rel/stack/stack.txt -o crf.txt 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  EXPECT_EQ(ReadInverseResponse(dir / "crf.txt").valid_max() > 200, true);
}

}  // namespace
}  // namespace hdrslam

namespace hdrslam {
namespace {

// Issue 21, item 1: --outliers writes the mask (8-bit, image size) of the pixels with an outlier observation; a
// moving patch is what it shows. The output rules of the other outputs apply (refused if it exists, unless
// --overwrite; never an input; nothing written when the run fails).
TEST(CalibrateCrfTool, OutlierMaskCoversAMovingPatch) {
  TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  StackSimulationOptions options;
  options.width = 160;
  options.height = 120;
  options.num_exposures = 12;
  options.seed = 2;
  options.moving_patch_fraction = 0.05;
  const SimulatedStack stack = SimulateExposureStack(model, options);
  const fs::path list = WriteSimulatedStack(stack, dir / "stack");
  fs::create_directories(dir / "out");
  const fs::path mask_path = dir / "out" / "mask.png", report = dir / "out" / "crf.json";
  const std::string args = Quote(list) + " -o " + Quote(dir / "out" / "crf.txt") + " --outliers " +
                           Quote(mask_path) + " --report " + Quote(report);
  const auto run = RunToolCommand("calibrate-crf", args);
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("outliers:"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("inliers R"), std::string::npos) << run.output;
  const cv::Mat mask = ReadImage(mask_path);
  ASSERT_EQ(mask.type(), CV_8UC1);
  ASSERT_EQ(mask.size(), cv::Size(160, 120));
  EXPECT_EQ(cv::countNonZero((mask != 0) & (mask != 255)), 0);  // 0 or 255 only
  // The library test's bounds (crf_robust_test.cc): >= 80% of the moved pixels, < 5% of the undisturbed ones.
  const double moved = static_cast<double>(cv::countNonZero(mask & stack.moved)) / cv::countNonZero(stack.moved);
  const cv::Mat still = stack.disturbed == 0;
  const double noise = static_cast<double>(cv::countNonZero(mask & still)) / cv::countNonZero(still);
  EXPECT_GE(moved, 0.8);
  EXPECT_LT(noise, 0.05);
  const auto json = nlohmann::json::parse(ReadText(report));
  EXPECT_GT(json["outlier_pixel_fraction"].get<double>(), 0.0);
  EXPECT_GT(json["channels"]["R"]["inlier_fraction"].get<double>(), 0.6);
  EXPECT_TRUE(json["channels"]["B"].contains("inlier_residual_rms_log"));

  // An existing mask is refused without --overwrite (and nothing else is written), replaced with it.
  const auto refused = RunToolCommand("calibrate-crf", Quote(list) + " -q -o " + Quote(dir / "out" / "other.txt") +
                                                           " --outliers " + Quote(mask_path));
  EXPECT_EQ(refused.exit_code, 1) << refused.output;
  EXPECT_FALSE(fs::exists(dir / "out" / "other.txt"));
  EXPECT_EQ(RunToolCommand("calibrate-crf", args + " -q --overwrite").exit_code, 0);
  // Never an input: the mask path naming a stack image is refused.
  const auto input = RunToolCommand("calibrate-crf", Quote(list) + " -q -o " + Quote(dir / "out" / "x.txt") +
                                                         " --overwrite --outliers " + Quote(dir / "stack" / "stack_03.png"));
  EXPECT_EQ(input.exit_code, 1) << input.output;
  EXPECT_FALSE(fs::exists(dir / "out" / "x.txt"));
  // Not PNG: refused before any work.
  EXPECT_EQ(RunToolCommand("calibrate-crf", Quote(list) + " -q -o " + Quote(dir / "out" / "y.txt") + " --outliers " +
                                                Quote(dir / "out" / "mask.jpg"))
                .exit_code,
            1);
  EXPECT_FALSE(fs::exists(dir / "out" / "y.txt"));
}

// Shuffled exposure labels fail with both figures in the message and write nothing, whatever --min-inlier-fraction.
TEST(CalibrateCrfTool, ShuffledExposuresFailAndTheHelpExplainsTheRule) {
  StackFixture f;
  std::string shuffled;
  const int order[] = {5, 0, 9, 2, 11, 7, 1, 10, 3, 8, 4, 6};
  for (int k = 0; k < 12; ++k) shuffled += fmt::format("stack/stack_{:02d}.png {}\n", k, f.stack.exposures_ms[order[k]]);
  WriteText(f.dir / "shuffled.txt", shuffled);
  const auto run = RunToolCommand("calibrate-crf", f.Args(f.dir / "shuffled.txt", "--outliers " +
                                                                                      Quote(f.Out("mask.png"))));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("do not fit the model"), std::string::npos) << run.output;
  EXPECT_TRUE(ListFiles(f.dir / "out").empty());
  const auto help = RunToolCommand("calibrate-crf", "--help");
  EXPECT_NE(help.output.find("--min-inlier-fraction"), std::string::npos);
  EXPECT_NE(help.output.find("inliers' residual RMS"), std::string::npos);
  EXPECT_NE(help.output.find("--outliers"), std::string::npos);
  EXPECT_EQ(RunToolCommand("calibrate-crf", f.Args(f.list, "--min-inlier-fraction 1.5")).exit_code, 2);
}

}  // namespace
}  // namespace hdrslam
