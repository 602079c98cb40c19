// The exposure stack's INPUT forms (io/stack_input.h, docs/formats.md "Exposure stack input"): images with EXIF
// exposure tags, directories of images, a list on stdin, shutter times in seconds, and the errors of each.
#include "hdrslam/io/stack_input.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sstream>

#include "hdrslam/io/image_io.h"
#include "support/exif_images.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::ExifTags;
using testing::WarningsOf;
using testing::WriteExifImage;

cv::Mat Grey8(int level) { return cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(level)); }

// Grey images with `tags`, as TIFF (ExposureTime and FNumber only: support/exif_images.h) or JPEG (ISO too).
std::vector<fs::path> WriteThree(const fs::path& directory, const std::vector<ExifTags>& tags,
                                 const std::string& extension = ".tif") {
  fs::create_directories(directory);
  std::vector<fs::path> paths;
  for (std::size_t k = 0; k < tags.size(); ++k) {
    paths.push_back(directory / ("shot_" + std::to_string(k) + extension));
    WriteExifImage(paths.back(), Grey8(40 + 60 * static_cast<int>(k)), tags[k]);
  }
  return paths;
}

TEST(StackInput, ExposureComesFromExifAtTheFirstAperture) {
  const testing::TempDir dir;
  const auto paths =
      WriteThree(dir / "shots", {{1.0 / 250, 8.0, 100.0}, {1.0 / 60, 8.0, 100.0}, {1.0 / 15, 8.0, 400.0}}, ".jpg");
  const ExposureMetadata metadata = ReadExposureMetadata(paths[0]);
  ASSERT_TRUE(metadata.exposure_time_s && metadata.f_number && metadata.iso);
  EXPECT_NEAR(*metadata.exposure_time_s, 0.004, 1e-7);
  std::istringstream no_stdin;
  std::string warnings;
  ExposureStack stack;
  warnings = WarningsOf([&] { stack = ReadStackInput(StackInput{paths}, no_stdin); });
  EXPECT_EQ(warnings, "");
  ASSERT_EQ(stack.images.size(), 3u);
  // EXIF stores rationals; OpenImageIO's writer rounds a float's to about 5 digits.
  EXPECT_NEAR(stack.images[0].exposure_ms / 4.0, 1.0, 1e-4);
  EXPECT_NEAR(stack.images[1].exposure_ms / (1000.0 / 60), 1.0, 1e-4);
  EXPECT_NEAR(stack.images[2].exposure_ms / (4.0 * 1000.0 / 15), 1.0, 1e-4);  // ISO 400: 4x ISO 100's exposure
  EXPECT_EQ(stack.images[1].path, fs::absolute(paths[1]).lexically_normal());

  // The directory without rgb.txt: its images sorted by name, whatever else lies there.
  testing::WriteText(dir / "shots" / "notes.txt", "not an image\n");
  const ExposureStack from_directory = ReadStackInput(StackInput{{dir / "shots"}}, no_stdin);
  ASSERT_EQ(from_directory.images.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(from_directory.images[k].path, stack.images[k].path);
}

TEST(StackInput, ApertureChangesScaleTheExposureAndWarnOnce) {
  const testing::TempDir dir;
  // f/8 -> f/4 lets in four times the light: 1/250 s at f/4 is 1/62.5 s at f/8.
  const auto paths =
      WriteThree(dir.path(), {{1.0 / 250, 8.0, 100.0}, {1.0 / 250, 4.0, 100.0}, {1.0 / 125, 4.0, 100.0}}, ".jpg");
  std::istringstream no_stdin;
  ExposureStack stack;
  const std::string warnings = WarningsOf([&] { stack = ReadStackInput(StackInput{paths}, no_stdin); });
  EXPECT_THAT(warnings, HasSubstr("aperture changes from f/8"));
  EXPECT_THAT(warnings, HasSubstr(paths[1].filename().string()));
  EXPECT_EQ(warnings.find("aperture", warnings.find("aperture") + 1), std::string::npos) << warnings;
  EXPECT_NEAR(stack.images[1].exposure_ms / 16.0, 1.0, 1e-4);
  EXPECT_NEAR(stack.images[2].exposure_ms / 32.0, 1.0, 1e-4);
}

TEST(StackInput, MissingIsoOrApertureIsConstantWithOneWarning) {
  const testing::TempDir dir;
  const auto paths = WriteThree(dir.path(), {{0.01, std::nullopt, std::nullopt}, {0.02, std::nullopt, std::nullopt},
                                      {0.04, std::nullopt, std::nullopt}});
  std::istringstream no_stdin;
  ExposureStack stack;
  const std::string warnings = WarningsOf([&] { stack = ReadStackInput(StackInput{paths}, no_stdin); });
  EXPECT_THAT(warnings, HasSubstr("3 of 3 images have no FNumber"));
  EXPECT_THAT(warnings, HasSubstr("3 of 3 images have no Exif:ISOSpeedRatings"));
  EXPECT_EQ(std::count(warnings.begin(), warnings.end(), '\n'), 1) << warnings;
  EXPECT_NEAR(stack.images[0].exposure_ms / 10.0, 1.0, 1e-4);
  EXPECT_NEAR(stack.images[2].exposure_ms / 40.0, 1.0, 1e-4);
}

TEST(StackInput, ErrorsNameTheFile) {
  const testing::TempDir dir;
  std::istringstream no_stdin;
  auto paths = WriteThree(dir / "a", {{0.01, 8.0, 100.0}, {std::nullopt, 8.0, 100.0}, {0.04, 8.0, 100.0}});
  std::string message = ErrorOf([&] { ReadStackInput(StackInput{paths}, no_stdin); });
  EXPECT_THAT(message, HasSubstr(paths[1].string()));
  EXPECT_THAT(message, HasSubstr("no ExposureTime"));

  // 16 bits per channel: a clear error naming the file (docs/calibration.md "Inputs").
  paths = WriteThree(dir / "b", {{0.01, 8.0, 100.0}, {0.02, 8.0, 100.0}, {0.04, 8.0, 100.0}});
  WriteExifImage(paths[2], cv::Mat(8, 8, CV_16UC3, cv::Scalar::all(30000)), {0.04, 8.0, 100.0});
  message = ErrorOf([&] { ReadStackInput(StackInput{paths}, no_stdin); });
  EXPECT_THAT(message, HasSubstr(paths[2].string()));
  EXPECT_THAT(message, HasSubstr("16 bits per channel"));

  // A camera RAW file is named and refused before it is opened.
  testing::WriteText(dir / "b" / "IMG_0001.CR2", "raw");
  message = ErrorOf([&] { ReadStackInput(StackInput{{paths[0], paths[1], dir / "b" / "IMG_0001.CR2"}}, no_stdin); });
  EXPECT_THAT(message, HasSubstr("IMG_0001.CR2"));
  EXPECT_THAT(message, HasSubstr("RAW"));

  // Two images are no stack; one image neither; a list among images is named.
  EXPECT_THAT(ErrorOf([&] { ReadStackInput(StackInput{{paths[0], paths[1]}}, no_stdin); }), HasSubstr("at least 3"));
  EXPECT_THAT(ErrorOf([&] { ReadStackInput(StackInput{{paths[0]}}, no_stdin); }), HasSubstr("one image is not"));
  testing::WriteText(dir / "list.txt", "x.png 1\n");
  message = ErrorOf([&] { ReadStackInput(StackInput{{paths[0], paths[1], dir / "list.txt"}}, no_stdin); });
  EXPECT_THAT(message, HasSubstr("list.txt"));
  EXPECT_THAT(message, HasSubstr("not an image"));
  fs::create_directories(dir / "empty");
  EXPECT_THAT(ErrorOf([&] { ReadStackInput(StackInput{{dir / "empty"}}, no_stdin); }), HasSubstr("neither rgb.txt"));
}

TEST(StackInput, AListOnStdinTakesPathsFromTheWorkingDirectory) {
  const testing::TempDir dir;
  fs::create_directories(dir / "shots");
  for (const char* name : {"a.png", "b.png", "c.png"}) testing::WriteText(dir / "shots" / name, "");
  const fs::path previous = fs::current_path();
  fs::current_path(dir.path());
  std::istringstream in("# from a pipe\nshots/a.png 1\nshots/b.png 2\nshots/c.png 4\n");
  const ExposureStack stack = ReadStackInput(StackInput{{"-"}}, in);
  std::istringstream bad("shots/a.png 1\nshots/zzz.png 2\n");
  const std::string message = ErrorOf([&] { ReadStackInput(StackInput{{"-"}}, bad); });
  fs::current_path(previous);
  ASSERT_EQ(stack.images.size(), 3u);
  EXPECT_EQ(stack.source, kStdinName);
  EXPECT_EQ(stack.images[2].path, fs::absolute(dir / "shots" / "c.png").lexically_normal());
  EXPECT_DOUBLE_EQ(stack.images[1].exposure_ms, 2.0);
  EXPECT_THAT(message, HasSubstr("<stdin>:2:"));
  EXPECT_THAT(message, HasSubstr("zzz.png"));
}

TEST(StackInput, ShutterTimesInSeconds) {
  const testing::TempDir dir;
  for (const char* name : {"a.png", "b.png", "c.png"}) testing::WriteText(dir / name, "");
  testing::WriteText(dir / "list.txt", "a.png 1/250\nb.png 1/4\nc.png 2\n");
  std::istringstream no_stdin;
  const ExposureStack stack = ReadStackInput(StackInput{{dir / "list.txt"}, ExposureUnit::kSeconds}, no_stdin);
  EXPECT_DOUBLE_EQ(stack.images[0].exposure_ms, 4.0);
  EXPECT_DOUBLE_EQ(stack.images[1].exposure_ms, 250.0);
  EXPECT_DOUBLE_EQ(stack.images[2].exposure_ms, 2000.0);
  // Read as milliseconds, the fraction is an error that says which flag reads it.
  std::string message = ErrorOf([&] { ReadStackInput(StackInput{{dir / "list.txt"}}, no_stdin); });
  EXPECT_THAT(message, HasSubstr(testing::Loc(fs::absolute(dir / "list.txt").lexically_normal(), 1)));
  EXPECT_THAT(message, HasSubstr("--exposure-unit s"));
  testing::WriteText(dir / "list.txt", "a.png 1/0\nb.png 1/4\nc.png 2\n");
  message = ErrorOf([&] { ReadStackInput(StackInput{{dir / "list.txt"}, ExposureUnit::kSeconds}, no_stdin); });
  EXPECT_THAT(message, HasSubstr("divides by 0"));
}

}  // namespace
}  // namespace hdrslam
