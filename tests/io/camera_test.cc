// camera.yaml: the docs/formats.md example, round trips, presets and every rejected input.
#include "hdrslam/io/camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <utility>

#include "hdrslam/util/error.h"
#include "support/docs_examples.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ListFiles;
using testing::ErrorOf;
using testing::Loc;
using testing::TempDir;
using testing::WriteText;


TEST(CameraYaml, ParsesTheDocumentedExample) {
  TempDir dir;
  WriteText(dir / "camera.yaml", testing::kDocCameraYaml);
  const CameraInfo camera = ReadCameraYaml(dir / "camera.yaml");
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  EXPECT_DOUBLE_EQ(camera.fx, 517.3);
  EXPECT_DOUBLE_EQ(camera.fy, 516.5);
  EXPECT_DOUBLE_EQ(camera.cx, 318.6);
  EXPECT_DOUBLE_EQ(camera.cy, 255.3);
  EXPECT_DOUBLE_EQ(camera.depth_scale, 5000.0);
  ASSERT_TRUE(camera.distortion.has_value());
  EXPECT_DOUBLE_EQ((*camera.distortion)[0], 0.2624);
  EXPECT_DOUBLE_EQ((*camera.distortion)[1], -0.9531);
  EXPECT_DOUBLE_EQ((*camera.distortion)[2], -0.0054);
  EXPECT_DOUBLE_EQ((*camera.distortion)[3], 0.0026);
  EXPECT_DOUBLE_EQ((*camera.distortion)[4], 1.1633);
  ASSERT_TRUE(camera.crf.has_value());
  ASSERT_TRUE(camera.vignetting.has_value());
  EXPECT_EQ(*camera.crf, dir.path() / "calib" / "camera.crf.txt");
  EXPECT_EQ(*camera.vignetting, dir.path() / "calib" / "vignetting.exr");
}

TEST(CameraYaml, ReadsWithoutYamlHeaderAndOptionalKeys) {
  TempDir dir;
  WriteText(dir / "camera.yaml", "width: 320\nheight: 240\nfx: 300\nfy: 301.5\ncx: 160\ncy: 120\ndepth_scale: 1000\n");
  const CameraInfo camera = ReadCameraYaml(dir / "camera.yaml");
  EXPECT_EQ(camera.width, 320);
  EXPECT_DOUBLE_EQ(camera.fx, 300.0);  // an integer in the file is fine for a number
  EXPECT_DOUBLE_EQ(camera.fy, 301.5);
  EXPECT_DOUBLE_EQ(camera.depth_scale, 1000.0);
  EXPECT_FALSE(camera.distortion.has_value());
  EXPECT_FALSE(camera.crf.has_value());
  EXPECT_FALSE(camera.vignetting.has_value());
}

TEST(CameraYaml, RoundTripIsExact) {
  TempDir dir;
  CameraInfo camera;
  camera.width = 1280;
  camera.height = 720;
  camera.fx = 911.123456789012345;
  camera.fy = 910.987654321;
  camera.cx = 640.25 + 1e-9;
  camera.cy = 359.75;
  camera.depth_scale = 1000.0;
  camera.distortion = std::array<double, 5>{0.1, -0.25, 1e-4, -2e-4, 0.03};
  camera.crf = dir.path() / "calib" / "cam.crf.txt";  // absolute: written relative to the yaml
  camera.vignetting = fs::path("vig.exr");            // relative: written unchanged
  WriteCameraYaml(dir / "camera.yaml", camera);

  const std::string text = testing::ReadText(dir / "camera.yaml");
  EXPECT_THAT(text, HasSubstr("calib/cam.crf.txt"));
  EXPECT_THAT(text, ::testing::Not(HasSubstr(dir.path().string())));

  const CameraInfo back = ReadCameraYaml(dir / "camera.yaml");
  EXPECT_EQ(back.width, camera.width);
  EXPECT_EQ(back.height, camera.height);
  EXPECT_EQ(back.fx, camera.fx);
  EXPECT_EQ(back.fy, camera.fy);
  EXPECT_EQ(back.cx, camera.cx);
  EXPECT_EQ(back.cy, camera.cy);
  EXPECT_EQ(back.depth_scale, camera.depth_scale);
  ASSERT_TRUE(back.distortion.has_value());
  EXPECT_EQ(*back.distortion, *camera.distortion);
  EXPECT_EQ(*back.crf, *camera.crf);
  EXPECT_EQ(*back.vignetting, dir.path() / "vig.exr");
}

// Paths are free text: FileStorage's own quoting wrote 'q', "dq" and "trail " so that they read back as q, dq
// and trail; the writer quotes every string itself.
TEST(CameraYaml, PathsThatNeedQuotingRoundTrip) {
  TempDir dir;
  for (const std::string name : {"o'brien.crf.txt", "'q'", "\"dq\"", "[1] {2}.txt", "null", "trail ", "a\\b #c"}) {
    SCOPED_TRACE(name);
    CameraInfo camera;
    camera.crf = fs::path(name);
    WriteCameraYaml(dir / "camera.yaml", camera);
    EXPECT_EQ(*ReadCameraYaml(dir / "camera.yaml").crf, dir.path() / name);
  }
}

TEST(CameraYaml, RejectsMissingKeyNamingFileAndKey) {
  TempDir dir;
  const fs::path file = dir / "camera.yaml";
  WriteText(file, "%YAML:1.0\nwidth: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n");
  const std::string message = ErrorOf([&] { ReadCameraYaml(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("depth_scale"));
}

// Found by fuzzing (tests/fuzz/regression/camera_yaml/, tests/fuzz/regression/scene/): a document that is no map,
// input on which OpenCV's parser threw std::length_error, and input on which it looped forever, are errors
// naming the file and the line.
TEST(CameraYaml, RejectsDocumentsThatAreNoMapAndWhatOpenCvCouldNotParse) {
  TempDir dir;
  const fs::path file = dir / "camera.yaml";
  WriteText(file, "%YAML:1.0\n-%YAML:1.0\n-\n");
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(file.string() + ": the YAML document must be a map"));
  WriteText(file, "- 1\n- 2\n");
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr("must be a map"));
  const fs::path regression = testing::SourceDir() / "tests/fuzz/regression";
  const fs::path length_error = regression / "scene/opencv_length_error.yaml";
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(length_error); }),
              HasSubstr(length_error.string() + ":180: not valid YAML: unknown token"));
  const fs::path hang = regression / "camera_yaml/opencv_yaml_parser_hang.yaml";  // ---t:6 / ab:- / :
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(hang); }), HasSubstr(hang.string() + ":3: not valid YAML: illegal map value"));
  const fs::path fuzzed_hang = regression / "camera_yaml/opencv_yaml_parser_hang_fuzzed.yaml";
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(fuzzed_hang); }), HasSubstr(fuzzed_hang.string() + ":5: not valid YAML"));
}

// The forms docs/formats.md allows a hand-written file: with or without OpenCV's %YAML:1.0 line and the "---",
// comments, a flow map, numbers as OpenCV writes them ("5000.") and as people type them ("+500", ".5e3").
TEST(CameraYaml, ReadsTheFormsAHandWrittenFileMayTake) {
  TempDir dir;
  const fs::path file = dir / "camera.yaml";
  const std::string body = "width: 640\nheight: 480 # pixels\nfx: +500\nfy: 5.0e2\ncx: 320.\ncy: .24e3\ndepth_scale: 5000\n";
  for (const std::string head : {"", "%YAML:1.0\n", "%YAML:1.0\n---\n", "---\n", "\xEF\xBB\xBF# a comment\n"}) {
    SCOPED_TRACE(head);
    WriteText(file, head + body);
    const CameraInfo camera = ReadCameraYaml(file);
    EXPECT_EQ(camera.width, 640);
    EXPECT_EQ(camera.height, 480);
    EXPECT_EQ(camera.fx, 500.0);
    EXPECT_EQ(camera.fy, 500.0);
    EXPECT_EQ(camera.cx, 320.0);
    EXPECT_EQ(camera.cy, 240.0);
    EXPECT_EQ(camera.depth_scale, 5000.0);
    EXPECT_FALSE(camera.distortion.has_value());
    EXPECT_FALSE(camera.crf.has_value());
  }
  WriteText(file, "{width: 64, height: 48, fx: 50, fy: 50, cx: 32, cy: 24, depth_scale: 1000, crf: 'a b.txt', owner: me}\n");
  const CameraInfo flow = ReadCameraYaml(file);
  EXPECT_EQ(flow.width, 64);
  EXPECT_EQ(*flow.crf, dir.path() / "a b.txt");
  WriteText(file, body + "k1: 1e-400\nk2: 0\np1: 0\np2: 0\nk3: -1e-400\n");  // underflow reads as 0, as strtod has it
  EXPECT_EQ((*ReadCameraYaml(file).distortion)[0], 0.0);
  // A key without a value is absent, as in cv::FileStorage.
  WriteText(file, body + "crf:\n");
  EXPECT_FALSE(ReadCameraYaml(file).crf.has_value());
}

// Messages name the file, the line and the key; types are FileStorage's (a quoted number is a string).
TEST(CameraYaml, ErrorsNameTheLine) {
  TempDir dir;
  const fs::path file = dir / "camera.yaml";
  const std::string head = "%YAML:1.0\n---\nwidth: 640\nheight: 480\n";  // lines 1-4
  const std::string rest = "cx: 320\ncy: 240\ndepth_scale: 5000\n";
  auto error_with = [&](const std::string& lines) {
    WriteText(file, head + lines + rest);
    return ErrorOf([&] { ReadCameraYaml(file); });
  };
  EXPECT_THAT(error_with("fx: \"500\"\nfy: 500\n"), HasSubstr(file.string() + ":5: key 'fx' must be a number"));
  EXPECT_THAT(error_with("fx: 500\nfy: [500]\n"), HasSubstr(file.string() + ":6: key 'fy' must be a number"));
  EXPECT_THAT(error_with("fx: 500\nfy: .inf\n"), HasSubstr(file.string() + ":6: key 'fy' must be finite"));
  EXPECT_THAT(error_with("fx: 500\nfy: 1e999\n"), HasSubstr(file.string() + ":6: key 'fy' must be finite"));
  EXPECT_THAT(error_with("fx: 500\nfy: 0x1F4\n"), HasSubstr(file.string() + ":6: key 'fy' must be a number"));
  EXPECT_THAT(error_with("fx: 500\nfy: 500\nfx: 501\n"), HasSubstr(file.string() + ":7: key 'fx' is repeated"));
  EXPECT_THAT(error_with("fx: 500\n"), HasSubstr(file.string() + ": key 'fy' is missing"));
  EXPECT_THAT(error_with("fx: 500\nfy:\n"), HasSubstr(file.string() + ":6: key 'fy' is missing"));
  WriteText(file, "width: 640.0\n");
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(file.string() + ":1: key 'width' must be an integer"));
  WriteText(file, "width: 99999999999\n");
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(":1: key 'width' must be an integer in"));
  WriteText(file, "width: 640\nheight: [480\n");
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(file.string() + ":3: not valid YAML"));
  WriteText(file, std::string("width: 640\0\n", 12));
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(file.string() + ":1: contains a NUL byte"));
  // Nesting deeper than yaml-cpp's limit is an error, not a stack overflow.
  WriteText(file, "width: " + std::string(100000, '['));
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(file.string() + ":1: not valid YAML: nested too deeply"));
}

TEST(CameraYaml, RejectsBadValues) {
  TempDir dir;
  const fs::path file = dir / "camera.yaml";
  const std::string base = "%YAML:1.0\nwidth: 640\nheight: 480\nfy: 500\ncx: 320\ncy: 240\ndepth_scale: 5000\n";

  WriteText(file, base + "fx: -500\n");
  std::string message = ErrorOf([&] { ReadCameraYaml(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("fx"));

  WriteText(file, base + "fx: \"five hundred\"\n");
  message = ErrorOf([&] { ReadCameraYaml(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("fx"));

  WriteText(file, base + "fx: 500\nk1: 0.1\nk2: 0.2\n");
  message = ErrorOf([&] { ReadCameraYaml(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("k1 k2 p1 p2 k3"));

  WriteText(file, "%YAML:1.0\nwidth: 0\nheight: 480\nfx: 5\nfy: 500\ncx: 320\ncy: 240\ndepth_scale: 5000\n");
  message = ErrorOf([&] { ReadCameraYaml(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("width"));

  WriteText(file, "width: [640\n");
  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(file); }), HasSubstr(file.string()));

  EXPECT_THAT(ErrorOf([&] { ReadCameraYaml(dir / "absent.yaml"); }), HasSubstr("absent.yaml"));
}

// Issue 19: a camera.yaml of 16000x12000 or 1e6x1e6 made capture and export allocate gigabytes and fail in
// OpenCV without naming the file. Each side is at most 16384 pixels and the image at most 64 Mpx (2^26).
TEST(CameraYaml, ImageSizeIsBoundedNamingTheLine) {
  TempDir dir;
  const fs::path file = dir / "camera.yaml";
  const auto error_with = [&](int width, int height) {
    WriteText(file, fmt::format("%YAML:1.0\nwidth: {}\nheight: {}\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n"
                                "depth_scale: 5000\n",
                                width, height));
    return ErrorOf([&] { ReadCameraYaml(file); });
  };
  EXPECT_THAT(error_with(1000000, 1000000), HasSubstr(Loc(file, 2) + " key 'width' = 1000000 is beyond"));
  EXPECT_THAT(error_with(640, 16385), HasSubstr(Loc(file, 3) + " key 'height' = 16385 is beyond"));
  EXPECT_THAT(error_with(16000, 12000), HasSubstr(Loc(file, 3) + " key 'height' = 12000: the image 16000x12000 has"));
  EXPECT_THAT(error_with(16384, 4097), HasSubstr("64 Mpx"));
  // The largest accepted sizes.
  for (const auto& [width, height] : {std::pair{16384, 4096}, std::pair{8192, 8192}, std::pair{1, 16384}}) {
    WriteText(file, fmt::format("width: {}\nheight: {}\nfx: 500\nfy: 500\ncx: 320\ncy: 240\ndepth_scale: 5000\n",
                                width, height));
    EXPECT_EQ(ReadCameraYaml(file).width, width);
  }
  // A camera made in code is held to the same bound.
  CameraInfo camera;
  camera.width = 20000;
  EXPECT_THAT(ErrorOf([&] { camera.Check(); }), HasSubstr("beyond 16384 pixels a side"));
}

TEST(CameraYaml, WriterRefusesInvalidCameraAndWritesNothing) {
  TempDir dir;
  CameraInfo camera;
  camera.depth_scale = 0.0;
  const std::string message = ErrorOf([&] { WriteCameraYaml(dir / "camera.yaml", camera); });
  EXPECT_THAT(message, HasSubstr("camera.yaml"));
  EXPECT_THAT(message, HasSubstr("depth_scale"));
  EXPECT_TRUE(ListFiles(dir.path()).empty());
  EXPECT_FALSE(fs::exists(dir / "camera.yaml"));
}

TEST(TumCameraPreset, HasThePublishedIntrinsics) {
  const CameraInfo fr1 = TumCameraPreset("fr1");
  EXPECT_DOUBLE_EQ(fr1.fx, 517.3);
  EXPECT_DOUBLE_EQ(fr1.fy, 516.5);
  EXPECT_DOUBLE_EQ(fr1.cx, 318.6);
  EXPECT_DOUBLE_EQ(fr1.cy, 255.3);
  ASSERT_TRUE(fr1.distortion.has_value());
  EXPECT_EQ(*fr1.distortion, (std::array<double, 5>{0.2624, -0.9531, -0.0054, 0.0026, 1.1633}));

  const CameraInfo fr2 = TumCameraPreset("fr2");
  EXPECT_DOUBLE_EQ(fr2.fx, 520.9);
  EXPECT_DOUBLE_EQ(fr2.fy, 521.0);
  EXPECT_DOUBLE_EQ(fr2.cx, 325.1);
  EXPECT_DOUBLE_EQ(fr2.cy, 249.7);
  ASSERT_TRUE(fr2.distortion.has_value());
  EXPECT_EQ(*fr2.distortion, (std::array<double, 5>{0.2312, -0.7849, -0.0033, -0.0001, 0.9172}));

  const CameraInfo fr3 = TumCameraPreset("fr3");
  EXPECT_DOUBLE_EQ(fr3.fx, 535.4);
  EXPECT_DOUBLE_EQ(fr3.fy, 539.2);
  EXPECT_DOUBLE_EQ(fr3.cx, 320.1);
  EXPECT_DOUBLE_EQ(fr3.cy, 247.6);
  EXPECT_FALSE(fr3.distortion.has_value());

  for (const CameraInfo& c : {fr1, fr2, fr3}) {
    EXPECT_EQ(c.width, 640);
    EXPECT_EQ(c.height, 480);
    EXPECT_DOUBLE_EQ(c.depth_scale, 5000.0);
  }
  EXPECT_THAT(ErrorOf([] { TumCameraPreset("fr4"); }), HasSubstr("fr4"));
}

}  // namespace
}  // namespace hdrslam
