// The input checks every reader runs before opening a path (util/input_file.h): what is there, named in the
// message, a FIFO refused instead of blocking; and Excerpt, the one way messages quote file content.
#include "hdrslam/util/input_file.h"

#include <sys/stat.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/io/text_table.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::TempDir;
using testing::WriteText;

// One of each kind in `dir`: file, dir, fifo, loop (a symlink to itself), dangling, link (to file).
void MakeOneOfEachKind(const TempDir& dir) {
  WriteText(dir / "file", "x\n");
  fs::create_directory(dir / "dir");
  ASSERT_EQ(mkfifo((dir / "fifo").c_str(), 0600), 0);
  fs::create_symlink("loop", dir / "loop");
  fs::create_symlink("nothing", dir / "dangling");
  fs::create_symlink("file", dir / "link");
}

TEST(InputFile, DescribesWhatIsThere) {
  TempDir dir;
  MakeOneOfEachKind(dir);
  EXPECT_EQ(DescribeFileType(dir / "file"), "a regular file");
  EXPECT_EQ(DescribeFileType(dir / "link"), "a regular file");  // followed
  EXPECT_EQ(DescribeFileType(dir / "dir"), "a directory");
  EXPECT_EQ(DescribeFileType(dir / "fifo"), "a FIFO");
  EXPECT_EQ(DescribeFileType(dir / "loop"), "a symbolic link loop");
  EXPECT_EQ(DescribeFileType(dir / "dangling"), "a dangling symbolic link");
  EXPECT_EQ(DescribeFileType(dir / "missing"), "");
  EXPECT_EQ(DescribeFileType("/dev/null"), "a character device");
}

TEST(InputFile, NamesThePathAndWhatItIs) {
  TempDir dir;
  MakeOneOfEachKind(dir);
  EXPECT_NO_THROW(CheckInputFile(dir / "file"));
  EXPECT_NO_THROW(CheckInputDirectory(dir / "dir"));
  EXPECT_NO_THROW(CheckInputFileOrDirectory(dir / "dir"));
  EXPECT_NO_THROW(CheckInputFileOrDirectory(dir / "file"));
  const std::string fifo = (dir / "fifo").string();
  EXPECT_EQ(ErrorOf([&] { CheckInputFile(dir / "fifo"); }), fifo + ": is a FIFO, not a regular file");
  EXPECT_EQ(ErrorOf([&] { CheckInputFileOrDirectory(dir / "fifo"); }),
            fifo + ": is a FIFO, not a regular file or a directory");
  EXPECT_EQ(ErrorOf([&] { CheckInputFile(dir / "dir", "image file"); }),
            (dir / "dir").string() + ": is a directory, not a regular file");
  EXPECT_EQ(ErrorOf([&] { CheckInputFile(dir / "loop"); }),
            (dir / "loop").string() + ": is a symbolic link loop, not a regular file");
  EXPECT_EQ(ErrorOf([&] { CheckInputFile(dir / "missing", "image file"); }),
            (dir / "missing").string() + ": image file not found");
  EXPECT_EQ(ErrorOf([&] { CheckInputDirectory(dir / "file"); }),
            (dir / "file").string() + ": is a regular file, not a directory");
}

// The shared text reader (every list, index and trajectory) refuses a FIFO at once instead of blocking on it.
TEST(InputFile, TextTableRefusesAFifo) {
  TempDir dir;
  ASSERT_EQ(mkfifo((dir / "rgb.txt").c_str(), 0600), 0);
  EXPECT_THAT(ErrorOf([&] { ReadTextTable(dir / "rgb.txt"); }), HasSubstr("rgb.txt: is a FIFO, not a regular file"));
}

TEST(Excerpt, EscapesNonPrintableBytesAndCutsLongTokens) {
  EXPECT_EQ(Excerpt("plain text"), "plain text");
  EXPECT_EQ(Excerpt(std::string("a\x01\x7f\xff\n", 5)), "a\\x01\\x7F\\xFF\\x0A");
  EXPECT_EQ(Excerpt(std::string("\0b", 2)), "\\x00b");
  const std::string huge(10'000'000, 'x');
  const std::string shown = Excerpt(huge);
  EXPECT_EQ(shown, std::string(80, 'x') + "... (10000000 bytes)");
  EXPECT_EQ(Excerpt(std::string(80, 'y')), std::string(80, 'y'));  // exactly the limit: not cut
  EXPECT_EQ(Excerpt("abcdef", 3), "abc... (6 bytes)");
}

TEST(ByteOrderMark, IsStrippedOnlyAtTheStart) {
  std::string line = "\xEF\xBB\xBF" "1.0 rgb/1.png";
  StripByteOrderMark(line);
  EXPECT_EQ(line, "1.0 rgb/1.png");
  std::string inner = "a\xEF\xBB\xBF";
  StripByteOrderMark(inner);
  EXPECT_EQ(inner, "a\xEF\xBB\xBF");
}

TEST(ByteOrderMark, TextTableReadsTheFirstFieldWithoutIt) {
  TempDir dir;
  WriteText(dir / "rgb.txt", "\xEF\xBB\xBF" "1.0 rgb/1.png\n2.0 rgb/2.png\n");
  const TextTable table = ReadTextTable(dir / "rgb.txt");
  ASSERT_EQ(table.rows.size(), 2u);
  EXPECT_EQ(table.rows[0].fields, (std::vector<std::string>{"1.0", "rgb/1.png"}));
  EXPECT_DOUBLE_EQ(table.Double(table.rows[0], 0, "timestamp"), 1.0);
}

TEST(Excerpt, TextTableQuotesABadTokenShortAndEscaped) {
  TempDir dir;
  WriteText(dir / "t.txt", "1.0 " + std::string(1'000'000, 'z') + "\n2.0 \x01\x02\n");
  const TextTable table = ReadTextTable(dir / "t.txt");
  const std::string long_message = ErrorOf([&] { table.Double(table.rows[0], 1, "value"); });
  EXPECT_THAT(long_message, HasSubstr(std::string(80, 'z') + "... (1000000 bytes)'"));
  EXPECT_LT(long_message.size(), 300u);
  EXPECT_THAT(ErrorOf([&] { table.Double(table.rows[1], 1, "value"); }), HasSubstr("found '\\x01\\x02'"));
}

}  // namespace
}  // namespace hdrslam
