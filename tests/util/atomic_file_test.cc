#include "hdrslam/util/atomic_file.h"

#include <gtest/gtest.h>

#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

using testing::ListFiles;
using testing::ReadText;
using testing::TempDir;

TEST(AtomicFile, WritesAndReplaces) {
  TempDir dir;
  WriteTextFileAtomic(dir / "out.txt", "first");
  WriteTextFileAtomic(dir / "out.txt", "second");
  EXPECT_EQ(ReadText(dir / "out.txt"), "second");
  EXPECT_EQ(ListFiles(dir.path()), std::vector<std::string>{"out.txt"});
}

TEST(AtomicFile, FailedWriteLeavesPreviousFileAndNoTemporary) {
  TempDir dir;
  WriteTextFileAtomic(dir / "out.txt", "complete");
  EXPECT_THROW(WriteFileAtomic(dir / "out.txt",
                               [](const std::filesystem::path& temp) {
                                 testing::WriteText(temp, "half");
                                 throw Error("simulated failure");
                               }),
               Error);
  EXPECT_EQ(ReadText(dir / "out.txt"), "complete");
  EXPECT_EQ(ListFiles(dir.path()), std::vector<std::string>{"out.txt"});
}

TEST(AtomicFile, MissingDirectoryIsNamed) {
  TempDir dir;
  try {
    WriteTextFileAtomic(dir / "missing" / "out.txt", "x");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing/out.txt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
}

TEST(AtomicFile, TemporaryKeepsExtension) {
  TempDir dir;
  AtomicFile file(dir / "plot.png");
  EXPECT_EQ(file.temp_path().extension(), ".png");
  EXPECT_EQ(file.temp_path().parent_path(), dir.path());
}

TEST(CommitDirectory, MovesANewDirectoryAndSwapsAnExistingOne) {
  TempDir dir;
  std::filesystem::create_directories(dir / "out.partial");
  testing::WriteText(dir / "out.partial" / "a.txt", "first");
  CommitDirectory(dir / "out.partial", dir / "out");
  EXPECT_EQ(ReadText(dir / "out" / "a.txt"), "first");
  // A second output replaces the first as a whole (b.txt only), and neither the staged nor the old one remains.
  std::filesystem::create_directories(dir / "out.partial");
  testing::WriteText(dir / "out.partial" / "b.txt", "second");
  CommitDirectory(dir / "out.partial", dir / "out");
  EXPECT_EQ(ListFiles(dir / "out"), std::vector<std::string>{"b.txt"});
  EXPECT_EQ(ListFiles(dir.path()), std::vector<std::string>{});  // only the directory out/ is left
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1);
}

TEST(CommitDirectory, AMissingStagedDirectoryLeavesTheTargetAndIsNamed) {
  TempDir dir;
  std::filesystem::create_directories(dir / "out");
  testing::WriteText(dir / "out" / "a.txt", "kept");
  const std::string message = testing::ErrorOf([&] { CommitDirectory(dir / "nothing", dir / "out"); });
  EXPECT_NE(message.find((dir / "out").string()), std::string::npos) << message;
  EXPECT_EQ(ReadText(dir / "out" / "a.txt"), "kept");
}

}  // namespace
}  // namespace hdrslam
