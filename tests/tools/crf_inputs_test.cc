// The tools on photographers' inputs and in shell pipelines (issue 21, items 4 and 5): hdrslam-calibrate-crf reads
// a list from stdin and writes the CRF to stdout with the logs on stderr; EXIF-tagged images and --align go through
// hdrslam-calibrate-crf and hdrslam-export merge alike.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/calibration_stack.h"
#include "support/exif_images.h"
#include "support/calibration_stacks.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::Quote;

using testing::SmallCrfStack;

std::string Tool(const std::string& name) { return Quote(testing::ToolsDir() / ("hdrslam-" + name)); }

TEST(CrfInputsTool, ListOnStdinCrfOnStdoutLogsOnStderr) {
  const testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  const fs::path list = WriteSimulatedStack(SimulateExposureStack(model, SmallCrfStack(2)), dir / "stack");
  // The list's paths are relative to its directory: run from there, as a pipe from a script would.
  const std::string pipe = "cd " + Quote(list.parent_path()) + " && cat " + Quote(list.filename()) + " | " +
                           Tool("calibrate-crf") + " - -o - --report " + Quote(dir / "report.json") + " > " +
                           Quote(dir / "crf.txt");
  const testing::CommandResult run = testing::RunShellCommand(pipe);
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("wrote the CRF to stdout"));  // the logs, on stderr
  const std::string crf_text = testing::ReadText(dir / "crf.txt");
  EXPECT_THAT(crf_text, HasSubstr("on <stdin> (14 images)"));
  EXPECT_THAT(crf_text, Not(HasSubstr("[info]")));
  const InverseResponse crf = ReadInverseResponse(dir / "crf.txt");
  EXPECT_LT(CompareInverseResponse(crf.table(), model.ToInverseResponse().table()).worst(), 0.005);
  EXPECT_TRUE(fs::is_regular_file(dir / "report.json"));  // the other outputs still go to their files

  // A bad line on stdin is named "<stdin>:LINE", and stdout stays empty.
  const std::string bad = "cd " + Quote(dir.path()) + " && printf 'stack/stack_00.png 1\\nnothing.png 2\\n' | " +
                          Tool("calibrate-crf") + " - -o - > " + Quote(dir / "bad.txt");
  const testing::CommandResult refused = testing::RunShellCommand(bad);
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_THAT(refused.output, HasSubstr("<stdin>:2:"));
  EXPECT_EQ(testing::ReadText(dir / "bad.txt"), "");
}

TEST(CrfInputsTool, ExifImagesCalibrateAndMergeWithAlign) {
  const testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  const SimulatedStack stack = SimulateExposureStack(model, SmallCrfStack(2));
  const std::vector<fs::path> tiffs = testing::WriteExifStack(stack, dir / "tiffs");
  std::string images;
  for (const fs::path& tiff : tiffs) images += " " + Quote(tiff);
  testing::CommandResult run =
      testing::RunToolCommand("calibrate-crf", images + " --align -o " + Quote(dir / "crf.txt"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("aligned to image 7 (AlignMTB)"));
  EXPECT_THAT(run.output, HasSubstr("no Exif:ISOSpeedRatings"));
  const InverseResponse crf = ReadInverseResponse(dir / "crf.txt");
  EXPECT_LT(CompareInverseResponse(crf.table(), model.ToInverseResponse().table()).worst(), 0.005);

  // The merge takes the directory of the same images; every channel of every pixel finite.
  run = testing::RunToolCommand("export", "merge " + Quote(dir / "tiffs") + " --align --crf " + Quote(dir / "crf.txt") +
                                              " -o " + Quote(dir / "merged.exr"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("aligned, shifts up to 0 px"));
  auto input = OIIO::ImageInput::open((dir / "merged.exr").string());
  ASSERT_TRUE(input);
  const OIIO::ImageSpec& spec = input->spec();
  std::vector<float> pixels(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()));
  EXPECT_EQ(spec.nchannels, 6);
  EXPECT_TRUE(std::all_of(pixels.begin(), pixels.end(), [](float v) { return std::isfinite(v); }));

  // Two images are not a stack: the error names the first.
  run = testing::RunToolCommand("calibrate-crf", Quote(tiffs[0]) + " " + Quote(tiffs[1]) + " -o " + Quote(dir / "x.txt"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("at least 3"));
  EXPECT_FALSE(fs::exists(dir / "x.txt"));
}

}  // namespace
}  // namespace hdrslam
