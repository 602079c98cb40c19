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

}  // namespace
}  // namespace hdrslam
