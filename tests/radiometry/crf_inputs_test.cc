// Photographers' inputs to CalibrateCrfFiles (issue 21, item 4): a simulated stack written as EXIF-tagged TIFFs
// (OpenImageIO) calibrates from the files alone to the list's curve; a hand-held bracket (each image a window of a
// larger scene, shifted by a few pixels) is registered by --align to within a pixel and keeps the static stack's
// accuracy, where the unregistered fit is worse.
#include "hdrslam/radiometry/crf_calibration_run.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sstream>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/calibration_stack.h"
#include "support/exif_images.h"
#include "support/calibration_stacks.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

using testing::SmallCrfStack;

CrfCalibrationFiles Files(const StackInput& input, const fs::path& output) {
  CrfCalibrationFiles files;
  files.input = input;
  files.output = output;
  return files;
}

CrfCalibrationRun Calibrate(const CrfCalibrationFiles& files, std::string* warnings = nullptr) {
  std::istringstream no_stdin;
  std::ostringstream no_stdout;
  CrfCalibrationRun run;
  const std::string logged =
      testing::WarningsOf([&] { run = CalibrateCrfFiles(files, CrfCalibrationOptions(), no_stdin, no_stdout); });
  if (warnings) *warnings = logged;
  return run;
}

double ErrorToTruth(const CrfCalibrationRun& run, const CameraResponseModel& model) {
  EXPECT_TRUE(run.result.ok) << run.result.message;
  return CompareInverseResponse(run.result.response.table(), model.ToInverseResponse().table()).worst();
}

TEST(CrfInputs, ExifTaggedTiffsCalibrateToTheListsCurve) {
  const testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack());
  const fs::path list = WriteSimulatedStack(stack, dir / "list");
  const std::vector<fs::path> tiffs = testing::WriteExifStack(stack, dir / "tiffs");

  const CrfCalibrationRun from_list = Calibrate(Files(StackInput{{list}}, dir / "list.crf"));
  std::string warnings;
  const CrfCalibrationRun from_files = Calibrate(Files(StackInput{tiffs}, dir / "files.crf"), &warnings);
  const CrfCalibrationRun from_directory = Calibrate(Files(StackInput{{dir / "tiffs"}}, dir / "directory.crf"));
  // The TIFFs carry no ISO (support/exif_images.h): constant, said once.
  EXPECT_THAT(warnings, HasSubstr("14 of 14 images have no Exif:ISOSpeedRatings"));
  std::size_t iso_warnings = 0;
  for (std::size_t at = warnings.find("ISOSpeedRatings"); at != std::string::npos;
       at = warnings.find("ISOSpeedRatings", at + 1))
    ++iso_warnings;
  EXPECT_EQ(iso_warnings, 1u) << warnings;
  EXPECT_EQ(from_files.num_images, 14);
  // crf_calibration_test bounds gamma-knee on this stack at 0.5%; the EXIF exposures are the list's to 1e-5.
  EXPECT_LT(ErrorToTruth(from_list, model), 0.005);
  EXPECT_LT(ErrorToTruth(from_files, model), 0.005);
  const InverseResponse::Table& reference = from_list.result.response.table();
  EXPECT_LT(CompareInverseResponse(from_files.result.response.table(), reference).worst(), 1e-3);
  EXPECT_LT(CompareInverseResponse(from_directory.result.response.table(), reference).worst(), 1e-3);
  EXPECT_THAT(testing::ReadText(dir / "files.crf"), HasSubstr("on img_00.tif (+13 images) (14 images)"));
}

// A hand-held bracket: every image a 160x120 window of a 176x136 stack at its own offset (up to 5 px).
struct ShiftedBracket {
  fs::path list;
  std::vector<cv::Point> offsets;
};
ShiftedBracket WriteShiftedBracket(const SimulatedStack& big, const fs::path& directory, bool shifted) {
  SimulatedStack crops = big;
  ShiftedBracket bracket;
  for (std::size_t k = 0; k < big.images.size(); ++k) {
    const int i = static_cast<int>(k);
    const cv::Point offset = shifted ? cv::Point((i * 7) % 11 - 5, (i * 5) % 9 - 4) : cv::Point(0, 0);
    bracket.offsets.push_back(offset);
    crops.images[k] = big.images[k](cv::Rect(8 + offset.x, 8 + offset.y, 160, 120)).clone();
  }
  bracket.list = WriteSimulatedStack(crops, directory);
  return bracket;
}

TEST(CrfInputs, AlignRegistersAHandHeldBracket) {
  const testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  StackSimulationOptions options = SmallCrfStack();
  options.width = 176;
  options.height = 136;
  const SimulatedStack big = SimulateExposureStack(model, options);
  const ShiftedBracket still = WriteShiftedBracket(big, dir / "still", false);
  const ShiftedBracket bracket = WriteShiftedBracket(big, dir / "bracket", true);

  const double still_error = ErrorToTruth(Calibrate(Files(StackInput{{still.list}}, dir / "still.crf")), model);
  CrfCalibrationFiles files = Files(StackInput{{bracket.list}}, dir / "aligned.crf");
  files.report = dir / "report.json";
  files.outliers = dir / "outliers.png";
  files.align = true;
  const CrfCalibrationRun aligned = Calibrate(files);
  ASSERT_TRUE(aligned.alignment);
  // Image k shows the reference's pixel (x, y) at (x, y) - (offset_k - offset_ref): its shift is offset_k - offset_ref.
  const int reference = aligned.alignment->reference;
  EXPECT_EQ(reference, 7);  // the median of 14 increasing exposures
  for (std::size_t k = 0; k < bracket.offsets.size(); ++k) {
    const cv::Point truth = bracket.offsets[k] - bracket.offsets[reference];
    EXPECT_LE(std::abs(aligned.alignment->shifts[k].x - truth.x), 1) << "image " << k;
    EXPECT_LE(std::abs(aligned.alignment->shifts[k].y - truth.y), 1) << "image " << k;
  }
  const double aligned_error = ErrorToTruth(aligned, model);
  // The common area is smaller than the still stack's image (by the shifts' spread), so its sample is a little
  // thinner: within 0.1% of range (issue 21's margin for a disturbed stack) of the still stack's error.
  EXPECT_LT(aligned_error, still_error + 0.001) << "still " << still_error;
  EXPECT_THAT(testing::ReadText(files.report), HasSubstr("\"alignment\""));
  EXPECT_EQ(ReadImageInfo(files.outliers).width, 160);  // the reference frame, not the common area

  // Unregistered, the same bracket does not fit the model as well: rejected (as measured: inlier RMS 0.9 > 0.5 log
  // units, against a still 0.12% and an aligned 0.18% of range), or else a visibly worse curve.
  const CrfCalibrationRun unaligned = Calibrate(Files(StackInput{{bracket.list}}, dir / "unaligned.crf"));
  if (unaligned.result.ok) {
    const double unaligned_error =
        CompareInverseResponse(unaligned.result.response.table(), model.ToInverseResponse().table()).worst();
    EXPECT_GT(unaligned_error, 2.0 * aligned_error) << "aligned " << aligned_error;
  } else {
    EXPECT_THAT(unaligned.result.message, HasSubstr("do not fit the model"));
  }
}

}  // namespace
}  // namespace hdrslam
