// Inputs that are not regular files, and messages that were unclear (issue 19, items 10 and 12), end to end:
// a FIFO as rgb.txt, as a list file or as --config is refused at once (every run is under `timeout 20`, so a
// regression fails instead of hanging); an image path that is a directory, a FIFO or a symlink loop says so;
// a UTF-8 BOM is accepted; unknown config keys and sections name the file and line; long or binary tokens are
// cut and escaped; a bad image of a list file names list.txt:LINE; a truncated PNG gets our message only.
#include <sys/stat.h>

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::TempDir;
using testing::WriteText;

// Runs hdrslam-<tool> under `timeout 20` (exit 124 if it blocks).
testing::CommandResult RunUnderTimeout(const std::string& tool, const std::string& args) {
  return testing::RunShellCommand(
      fmt::format("timeout 20 '{}' {}", (testing::ToolsDir() / ("hdrslam-" + tool)).string(), args));
}

void MakeFifo(const fs::path& path) { ASSERT_EQ(mkfifo(path.c_str(), 0600), 0) << path; }

// Ten poses along x, TUM format, optionally behind a UTF-8 byte order mark.
void WriteTrajectory(const fs::path& path, bool bom) {
  std::string text = bom ? "\xEF\xBB\xBF" : "";
  text += "# timestamp tx ty tz qx qy qz qw\n";
  for (int i = 0; i < 10; ++i) text += fmt::format("{}.0 {:.1f} 0 1 0 0 0 1\n", i, 0.1 * i);
  WriteText(path, text);
}

// Three 16x16 PNGs at 1, 2 and 4 ms and the list file naming them (docs/formats.md).
void WriteStack(const fs::path& dir) {
  std::string list;
  for (int k = 0; k < 3; ++k) {
    const std::string name = fmt::format("img{}.png", k);
    WriteImage(dir / name, cv::Mat(16, 16, CV_8UC3, cv::Scalar::all(40 * (k + 1))));
    list += fmt::format("{} {}\n", name, 1 << k);
  }
  WriteText(dir / "list.txt", list);
}

TEST(InputKinds, AFifoAsRgbTxtIsRefusedAtOnce) {
  TempDir dir;
  fs::create_directories(dir / "seq");
  WriteCameraYaml(dir / "seq" / "camera.yaml", testing::ScaledCamera(160, 120));
  MakeFifo(dir / "seq" / "rgb.txt");
  const auto run = RunUnderTimeout("reconstruct", "-q " + Quote(dir / "seq") + " -o " + Quote(dir / "out"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find((dir / "seq" / "rgb.txt").string() + ": is a FIFO, not a regular file"),
            std::string::npos)
      << run.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(InputKinds, AFifoAsAListFileIsRefusedAtOnce) {
  TempDir dir;
  MakeFifo(dir / "list.txt");
  const auto run = RunUnderTimeout("calibrate-crf", "-q " + Quote(dir / "list.txt") + " -o " + Quote(dir / "crf.txt"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find((dir / "list.txt").string() + ": is a FIFO, not a regular file or a directory"),
            std::string::npos)
      << run.output;
  EXPECT_FALSE(fs::exists(dir / "crf.txt"));
}

TEST(InputKinds, AFifoAsConfigIsAUsageError) {
  TempDir dir;
  MakeFifo(dir / "slam.ini");
  const auto run =
      RunUnderTimeout("reconstruct", Quote(dir / "seq") + " -o " + Quote(dir / "out") + " --config " + Quote(dir / "slam.ini"));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_NE(run.output.find((dir / "slam.ini").string() + ": is a FIFO, not a regular file"), std::string::npos)
      << run.output;
}

TEST(InputKinds, AListedImageThatIsNotAFileSaysWhatItIs) {
  const std::vector<std::pair<std::string, std::string>> kinds = {
      {"directory", "is a directory, not a regular file"},
      {"fifo", "is a FIFO, not a regular file"},
      {"loop", "is a symbolic link loop, not a regular file"}};
  for (const auto& [kind, what] : kinds) {
    SCOPED_TRACE(kind);
    TempDir dir;
    WriteStack(dir.path());
    fs::remove(dir / "img1.png");
    if (kind == "directory") fs::create_directory(dir / "img1.png");
    if (kind == "fifo") MakeFifo(dir / "img1.png");
    if (kind == "loop") fs::create_symlink("img1.png", dir / "img1.png");
    const auto run = RunUnderTimeout("calibrate-crf", "-q " + Quote(dir / "list.txt") + " -o " + Quote(dir / "crf.txt"));
    EXPECT_EQ(run.exit_code, 1) << run.output;
    EXPECT_NE(run.output.find(fmt::format("{}:2: image file '{}' {}", (dir / "list.txt").string(),
                                          (dir / "img1.png").string(), what)),
              std::string::npos)
        << run.output;
    EXPECT_EQ(run.output.find("not found"), std::string::npos) << run.output;
  }
}

TEST(InputKinds, AByteOrderMarkIsAccepted) {
  TempDir dir;
  WriteTrajectory(dir / "gt.txt", true);
  WriteTrajectory(dir / "est.txt", true);
  const auto run = RunUnderTimeout("evaluate", "ate " + Quote(dir / "gt.txt") + " " + Quote(dir / "est.txt"));
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("10 of 10 estimated poses associated"), std::string::npos) << run.output;
}

TEST(InputKinds, AByteOrderMarkInAConfigFileIsAccepted) {
  TempDir dir;
  WriteText(dir / "slam.ini", "\xEF\xBB\xBF" "control-step = 0.25\n");
  const auto run =
      RunUnderTimeout("reconstruct", Quote(dir / "seq") + " -o " + Quote(dir / "out") + " --config " + Quote(dir / "slam.ini"));
  EXPECT_EQ(run.exit_code, 2) << run.output;  // the key was read: its value is what is refused
  EXPECT_NE(run.output.find("--control-step 0.25: must be > 1"), std::string::npos) << run.output;
}

TEST(InputKinds, UnknownConfigKeysAndSectionsNameTheFileAndLine) {
  TempDir dir;
  const std::string config = (dir / "slam.ini").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"# my settings\nbogus-key = 1\n", config + ":2: unknown key 'bogus-key'"},
      {"icp-weight = 5\n\n[flat-field]\ncell-size = 8\n", config + ":3: unknown section [flat-field]"},
  };
  for (const auto& [text, message] : cases) {
    WriteText(dir / "slam.ini", text);
    const auto run = RunUnderTimeout("reconstruct", Quote(dir / "seq") + " -o " + Quote(dir / "out") + " --config " +
                                            Quote(dir / "slam.ini"));
    EXPECT_EQ(run.exit_code, 2) << run.output;
    EXPECT_NE(run.output.find(message), std::string::npos) << "expected '" << message << "' in:\n" << run.output;
    EXPECT_EQ(run.output.find("INI was not able to parse"), std::string::npos) << run.output;
  }
}

TEST(InputKinds, AHugeTokenIsCutInTheMessage) {
  TempDir dir;
  WriteTrajectory(dir / "gt.txt", false);
  WriteText(dir / "est.txt", "0.0 " + std::string(10'000'000, '7') + "x 0 1 0 0 0 1\n");
  const auto run = RunUnderTimeout("evaluate", "ate " + Quote(dir / "gt.txt") + " " + Quote(dir / "est.txt"));
  EXPECT_EQ(run.exit_code, 1) << run.output.substr(0, 2000);
  EXPECT_NE(run.output.find("... (10000001 bytes)"), std::string::npos) << run.output.substr(0, 2000);
  EXPECT_LT(run.output.size(), 2000u);
}

TEST(InputKinds, BinaryBytesOfAPlyHeaderAreEscaped) {
  TempDir dir;
  WriteText(dir / "model.ply", "ply\nformat \x01\x1b[31mbinary\x7f 1.0\nend_header\n");
  const auto run = RunUnderTimeout("export", "-q " + Quote(dir / "model.ply") + " -o " + Quote(dir / "out"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("format \\x01\\x1B[31mbinary\\x7F 1.0"), std::string::npos) << run.output;
  for (const char c : run.output) EXPECT_TRUE(c == '\n' || (c >= 0x20 && c < 0x7f)) << "raw byte " << int(c);
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(InputKinds, ABadImageOfAListFileNamesTheListLine) {
  TempDir dir;
  WriteStack(dir.path());
  WriteImage(dir / "img2.png", cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(90)));  // the wrong size
  auto run = RunUnderTimeout("calibrate-crf", "-q " + Quote(dir / "list.txt") + " -o " + Quote(dir / "crf.txt"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find((dir / "list.txt").string() + ":3: " + (dir / "img2.png").string() + ": image is 8x8"),
            std::string::npos)
      << run.output;
}

TEST(InputKinds, ATruncatedPngGetsOneMessageNamingIt) {
  TempDir dir;
  WriteStack(dir.path());
  fs::resize_file(dir / "img1.png", fs::file_size(dir / "img1.png") / 2);
  const auto run = RunUnderTimeout("calibrate-crf", "-q " + Quote(dir / "list.txt") + " -o " + Quote(dir / "crf.txt"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find((dir / "list.txt").string() + ":2: " + (dir / "img1.png").string() +
                            ": truncated PNG file: it does not end with a complete IEND chunk"),
            std::string::npos)
      << run.output;
  EXPECT_EQ(run.output.find("libpng"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(dir / "crf.txt"));
}

}  // namespace
}  // namespace hdrslam
