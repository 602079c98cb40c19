// The bracketed source: the shot nearest in log exposure, the exposure used reported, depth and poses passed
// through, the end of the directory, and files that vanish naming themselves.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "hdrslam/capture/sources.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::TempDir;
using testing::WriteText;

constexpr int kWidth = 16, kHeight = 12;
constexpr double kExposuresMs[] = {2.0, 8.0, 32.0};

// Three views at t = 100, 101, 102 s; shot level (green) = 4 x exposure_ms, red = the view's index, depth =
// 1000 + index, poses translated by index along x.
void WriteBracketed(const fs::path& dir) {
  CameraInfo camera;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.depth_scale = 1000.0;
  WriteCameraYaml(dir / "camera.yaml", camera);
  fs::create_directories(dir / "shots");
  fs::create_directories(dir / "depth");
  std::string brackets = "# timestamp exposure_ms path\n", depth = "# timestamp filename\n",
              groundtruth = "# timestamp tx ty tz qx qy qz qw\n";
  for (int view = 0; view < 3; ++view) {
    const std::string stamp = fmt::format("{:.6f}", 100.0 + view);
    for (const double exposure_ms : kExposuresMs) {
      const std::string name = fmt::format("shots/{}_{:02.0f}.png", view, exposure_ms);
      WriteImage(dir / name, cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(view, 4.0 * exposure_ms, 7)));
      brackets += fmt::format("{} {} {}\n", stamp, exposure_ms, name);
    }
    WriteImage(dir / ("depth/" + stamp + ".png"), cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(1000 + view)));
    depth += stamp + " depth/" + stamp + ".png\n";
    groundtruth += fmt::format("{} {} 0 0 0 0 0 1\n", stamp, 0.5 * view);
  }
  WriteText(dir / "brackets.txt", brackets);
  WriteText(dir / "depth.txt", depth);
  WriteText(dir / "groundtruth.txt", groundtruth);
}

TEST(BracketedSource, InfoFromTheDirectory) {
  TempDir dir;
  WriteBracketed(dir.path());
  const auto source = MakeBracketedSource({dir.path(), std::nullopt});
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.min_exposure_ms, 2.0);
  EXPECT_EQ(info.max_exposure_ms, 32.0);
  EXPECT_EQ(info.min_gain, 1.0);
  EXPECT_EQ(info.max_gain, 1.0);
  EXPECT_TRUE(info.exposure_control);
  EXPECT_TRUE(info.has_depth);
  EXPECT_TRUE(info.has_poses);
  ASSERT_TRUE(info.num_frames.has_value());
  EXPECT_EQ(*info.num_frames, 3);
  EXPECT_EQ(info.camera.width, kWidth);
  EXPECT_DOUBLE_EQ(info.frame_rate_hz, 1.0);
}

TEST(BracketedSource, NearestShotInLogExposure) {
  TempDir dir;
  WriteBracketed(dir.path());
  const auto source = MakeBracketedSource({dir.path(), std::nullopt});
  // 4.5 ms: nearest in log is 8 (ln 1.78 < ln 2.25), nearest linearly would be 2. 17 ms: 32 in log (ln 1.88 <
  // ln 2.13), 8 linearly. 1 ms: below every shot, the shortest.
  const double requested[] = {4.5, 17.0, 1.0};
  const double expected[] = {8.0, 32.0, 2.0};
  for (int view = 0; view < 3; ++view) {
    CapturedFrame frame;
    ASSERT_TRUE(source->Grab({requested[view], 1.0}, &frame));
    EXPECT_DOUBLE_EQ(frame.timestamp, 100.0 + view);
    EXPECT_EQ(frame.exposure_ms, expected[view]) << "view " << view;
    EXPECT_EQ(frame.gain, 1.0);
    EXPECT_EQ(frame.requested.exposure_ms, requested[view]);
    ASSERT_EQ(frame.rgb.type(), CV_8UC3);
    const cv::Vec3b pixel = frame.rgb.at<cv::Vec3b>(5, 7);
    EXPECT_EQ(pixel[0], view);  // RGB order: red carries the view
    EXPECT_EQ(pixel[1], 4.0 * expected[view]);
    ASSERT_EQ(frame.depth.type(), CV_16UC1);
    EXPECT_EQ(frame.depth.at<std::uint16_t>(3, 3), 1000 + view);
    ASSERT_TRUE(frame.world_from_camera.has_value());
    EXPECT_NEAR(frame.world_from_camera->translation().x(), 0.5 * view, 1e-12);
  }
  CapturedFrame frame;
  EXPECT_FALSE(source->Grab({8.0, 1.0}, &frame));
}

TEST(BracketedSource, GainCountsTowardTheExposure) {
  TempDir dir;
  WriteBracketed(dir.path());
  const auto source = MakeBracketedSource({dir.path(), std::nullopt});
  CapturedFrame frame;
  ASSERT_TRUE(source->Grab({4.0, 8.0}, &frame));  // effective 32 ms
  EXPECT_EQ(frame.exposure_ms, 32.0);
  EXPECT_EQ(frame.gain, 1.0);
}

TEST(BracketedSource, WithoutDepthAndPoses) {
  TempDir dir;
  WriteBracketed(dir.path());
  WriteText(dir / "depth.txt", "# none\n");
  fs::remove(dir / "groundtruth.txt");
  const auto source = MakeBracketedSource({dir.path(), std::nullopt});
  EXPECT_FALSE(source->info().has_depth);
  EXPECT_FALSE(source->info().has_poses);
  CapturedFrame frame;
  ASSERT_TRUE(source->Grab({8.0, 1.0}, &frame));
  EXPECT_TRUE(frame.depth.empty());
  EXPECT_FALSE(frame.world_from_camera.has_value());
}

TEST(BracketedSource, MissingFilesAreNamed) {
  TempDir dir;
  WriteBracketed(dir.path());
  fs::remove(dir / "shots/1_08.png");
  // Missing when the directory is read: ReadBracketed names brackets.txt and the line.
  EXPECT_THAT(ErrorOf([&] { MakeBracketedSource({dir.path(), std::nullopt}); }),
              ::testing::AllOf(HasSubstr("brackets.txt:6"), HasSubstr("1_08.png")));
  WriteBracketed(dir.path());
  const auto source = MakeBracketedSource({dir.path(), std::nullopt});
  // Vanished after: the Grab that needs it names it; the other shots of that view are not needed.
  fs::remove(dir / "shots/1_08.png");
  CapturedFrame frame;
  ASSERT_TRUE(source->Grab({8.0, 1.0}, &frame));
  EXPECT_THAT(ErrorOf([&] { source->Grab({8.0, 1.0}, &frame); }), HasSubstr("1_08.png"));
  // A corrupt depth image is named too.
  WriteText(dir / "depth/102.000000.png", "not a png");
  EXPECT_THAT(ErrorOf([&] { source->Grab({8.0, 1.0}, &frame); }), HasSubstr("102.000000.png"));
}

TEST(BracketedSource, MissingDirectory) {
  TempDir dir;
  EXPECT_THAT(ErrorOf([&] { MakeBracketedSource({dir / "nothing", std::nullopt}); }), HasSubstr("nothing"));
}

}  // namespace
}  // namespace hdrslam
