// CalibrateCrfFiles, hdrslam-calibrate-crf's one library call, without argv: a simulated stack's files give the CRF
// file and every asked-for output; a rejected fit and a refused output leave nothing behind.
#include "hdrslam/radiometry/crf_calibration_run.h"

#include <algorithm>
#include <random>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/calibration_stack.h"
#include "support/calibration_stacks.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

using testing::SmallCrfStack;

CrfCalibrationRun Calibrate(const CrfCalibrationFiles& files) {
  std::istringstream no_stdin;
  std::ostringstream no_stdout;
  CrfCalibrationRun run = CalibrateCrfFiles(files, CrfCalibrationOptions(), no_stdin, no_stdout);
  EXPECT_EQ(no_stdout.str(), "");  // stdout only for output "-"
  return run;
}

TEST(CalibrateCrfFiles, WritesTheCrfAndEveryAskedForOutput) {
  const testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  const fs::path list = WriteSimulatedStack(SimulateExposureStack(model, SmallCrfStack()), dir / "stack");
  WriteInverseResponse(dir / "truth.txt", model.ToInverseResponse(), {"truth"});
  CrfCalibrationFiles files{StackInput{{list}}, dir / "crf.txt",  dir / "plot.png", dir / "report.json",
                            dir / "out.png",      dir / "truth.txt", false, false, {}};
  const CrfCalibrationRun run = Calibrate(files);
  ASSERT_TRUE(run.result.ok) << run.result.message;
  EXPECT_EQ(run.num_images, SmallCrfStack().num_exposures);
  ASSERT_TRUE(run.reference);
  for (const fs::path& file : {files.output, files.plot, files.report, files.outliers})
    EXPECT_TRUE(fs::is_regular_file(file)) << file;
  EXPECT_THAT(testing::ReadText(files.output), HasSubstr("(14 images)"));
  // The file is the curve the run returned.
  const InverseResponse written = ReadInverseResponse(files.output);
  for (int c = 0; c < 3; ++c)
    for (int level = 10; level <= 245; level += 5)
      EXPECT_NEAR(written.table()[c][level] / run.result.response.table()[c][level], 1.0, 1e-5);

  // A second run is refused without overwrite; an input (the list, one of its images) never is an output.
  EXPECT_THAT(testing::ErrorOf([&] { Calibrate(files); }), HasSubstr("--overwrite"));
  CrfCalibrationFiles onto_input = files;
  onto_input.overwrite = true;
  onto_input.plot = ReadExposureStack(list).images.front().path;
  const std::string image_bytes = testing::ReadText(onto_input.plot);
  EXPECT_THAT(testing::ErrorOf([&] { Calibrate(onto_input); }),
              HasSubstr(onto_input.plot.string()));
  EXPECT_EQ(testing::ReadText(onto_input.plot), image_bytes);
  CrfCalibrationFiles wrong_extension = files;
  wrong_extension.report = dir / "report.txt";
  EXPECT_THAT(testing::ErrorOf([&] { Calibrate(wrong_extension); }),
              HasSubstr("JSON"));
}

TEST(CalibrateCrfFiles, ARejectedFitWritesNothing) {
  const testing::TempDir dir;
  SimulatedStack stack = SimulateExposureStack(BuiltinResponseModel("gamma-knee"), SmallCrfStack());
  std::mt19937_64 rng(5);
  std::shuffle(stack.exposures_ms.begin(), stack.exposures_ms.end(), rng);  // labels no longer match the images
  const fs::path list = WriteSimulatedStack(stack, dir / "stack");
  const CrfCalibrationFiles files{StackInput{{list}}, dir / "crf.txt", dir / "plot.png", dir / "report.json",
                                  dir / "out.png", {}, false, false, {}};
  const CrfCalibrationRun run = Calibrate(files);
  EXPECT_FALSE(run.result.ok);
  for (const fs::path& file : {files.output, files.plot, files.report, files.outliers})
    EXPECT_FALSE(fs::exists(file)) << file;
}

}  // namespace
}  // namespace hdrslam
