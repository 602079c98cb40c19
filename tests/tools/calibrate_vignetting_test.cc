// hdrslam-calibrate-vignetting end to end on flat-field data written by the simulator.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "hdrslam/io/image_io.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/sim/flat_field.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

using testing::ListFiles;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

struct FlatFieldFixture {
  TempDir dir;
  std::filesystem::path list;
  SimulatedFlatField data;
  FlatFieldFixture() {
    FlatFieldSimulationOptions options;
    options.num_frames = 12;
    const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
    data = SimulateFlatField(model, options);
    list = WriteSimulatedFlatField(data, model, dir / "flat");
    std::filesystem::create_directories(dir / "out");
  }
  std::string Args(const std::string& extra = "") const {
    return "flat-field '" + list.string() + "' --crf '" + (dir / "flat" / "crf.txt").string() + "' -o '" +
           (dir / "out" / "v.exr").string() + "' " + extra;
  }
};

TEST(CalibrateVignettingTool, FlatFieldWritesMapPlotAndReport) {
  FlatFieldFixture f;
  const auto run = RunToolCommand("calibrate-vignetting", f.Args("--plot '" + (f.dir / "out" / "v.png").string() +
                                                                 "' --report '" + (f.dir / "out" / "v.json").string() + "'"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(ListFiles(f.dir / "out"), (std::vector<std::string>{"v.exr", "v.json", "v.png"}));
  const VignettingMap map = ReadVignetting(f.dir / "out" / "v.exr");
  const auto error = RmsRelativeError(map.factors(), f.data.vignetting);
  EXPECT_LT(error[1], 0.015);
  const auto report = nlohmann::json::parse(ReadText(f.dir / "out" / "v.json"));
  EXPECT_EQ(report["mode"], "flat-field");
  EXPECT_EQ(report["num_frames"], 12);
  EXPECT_TRUE(report["channels"]["G"].contains("radial_model"));
  EXPECT_EQ(ReadRgb8(f.dir / "out" / "v.png").channels(), 3);
}

TEST(CalibrateVignettingTool, WithoutCrfAssumesSrgbAndWarns) {
  FlatFieldFixture f;
  const auto run = RunToolCommand("calibrate-vignetting", "flat-field '" + f.list.string() + "' -o '" +
                                                              (f.dir / "out" / "v.exr").string() + "'");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("assuming the sRGB transfer curve"), std::string::npos) << run.output;
  // The frames went through the gamma-knee response, so sRGB linearisation distorts the map measurably.
  const auto error = RmsRelativeError(ReadVignetting(f.dir / "out" / "v.exr").factors(), f.data.vignetting);
  EXPECT_GT(error[1], 0.015);
}

TEST(CalibrateVignettingTool, BadInputsNameTheFileAndWriteNothing) {
  FlatFieldFixture f;
  auto expect_failure = [&](const std::string& args, const std::string& needle) {
    const auto run = RunToolCommand("calibrate-vignetting", args);
    EXPECT_EQ(run.exit_code, 1) << args << "\n" << run.output;
    EXPECT_NE(run.output.find(needle), std::string::npos) << run.output;
    EXPECT_TRUE(ListFiles(f.dir / "out").empty()) << args;
  };
  const std::string crf = " --crf '" + (f.dir / "flat" / "crf.txt").string() + "'";
  const std::string out = " -o '" + (f.dir / "out" / "v.exr").string() + "'";
  expect_failure("flat-field '" + (f.dir / "nothing.txt").string() + "'" + crf + out, "nothing.txt");
  expect_failure("flat-field '" + f.list.string() + "' --crf '" + (f.dir / "no_crf.txt").string() + "'" + out,
                 "no_crf.txt");
  // An image of another size, on line 3 of a list.
  WriteImage(f.dir / "flat" / "odd.png", cv::Mat(40, 30, CV_8UC3, cv::Scalar(90, 90, 90)));
  WriteText(f.dir / "flat" / "odd.txt", "flat_00.png 10\nflat_01.png 12\nodd.png 10\n");
  expect_failure("flat-field '" + (f.dir / "flat" / "odd.txt").string() + "'" + crf + out, "odd.txt:3");
  // A non-positive exposure.
  WriteText(f.dir / "flat" / "zero.txt", "flat_00.png 10\nflat_01.png 0\nflat_02.png 10\n");
  expect_failure("flat-field '" + (f.dir / "flat" / "zero.txt").string() + "'" + crf + out, "zero.txt");
  // A missing image.
  WriteText(f.dir / "flat" / "gone.txt", "flat_00.png 10\nflat_77.png 10\nflat_02.png 10\n");
  expect_failure("flat-field '" + (f.dir / "flat" / "gone.txt").string() + "'" + crf + out, "flat_77.png");
  // An output directory that does not exist, and an output that is not EXR.
  expect_failure(f.Args().substr(0, f.Args().find(" -o ")) + " -o '" + (f.dir / "none" / "v.exr").string() + "'",
                 "none");
  expect_failure("flat-field '" + f.list.string() + "'" + crf + " -o '" + (f.dir / "out" / "v.png").string() + "'",
                 "v.png");
  // Scene mode on a directory that is not a sequence.
  expect_failure("scene '" + (f.dir / "noseq").string() + "'" + crf + out, "noseq");
  // Usage errors exit 2.
  EXPECT_EQ(RunToolCommand("calibrate-vignetting", "flat-field").exit_code, 2);
  EXPECT_EQ(RunToolCommand("calibrate-vignetting", "--help").exit_code, 0);
}

}  // namespace
}  // namespace hdrslam
