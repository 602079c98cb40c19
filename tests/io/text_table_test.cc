// The text-table reader under every list and index format: comments, blank lines, CRLF, line numbers in
// errors, and the torn-last-line rule of docs/formats.md; and FormatTextTable, the tools' printed tables.
#include "hdrslam/io/text_table.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;
using testing::ErrorOf;
using testing::Loc;
using testing::TempDir;
using testing::WriteText;

TEST(TextTable, SkipsCommentsAndBlankLinesAndKeepsLineNumbers) {
  TempDir dir;
  WriteText(dir / "t.txt", "# header\n\n  a 1.5 # trailing comment\n\t \r\nb\t2   3\r\n#only\nc 4\n");
  const TextTable table = ReadTextTable(dir / "t.txt");
  EXPECT_EQ(table.path, dir / "t.txt");
  EXPECT_FALSE(table.last_line_unterminated);
  ASSERT_EQ(table.rows.size(), 3u);
  EXPECT_EQ(table.rows[0].line, 3);
  EXPECT_EQ(table.rows[0].fields, (std::vector<std::string>{"a", "1.5"}));
  EXPECT_EQ(table.rows[1].line, 5);
  EXPECT_EQ(table.rows[1].fields, (std::vector<std::string>{"b", "2", "3"}));  // the \r is not a field
  EXPECT_EQ(table.rows[2].line, 7);
  EXPECT_DOUBLE_EQ(table.Double(table.rows[0], 1, "value"), 1.5);
  EXPECT_EQ(table.Int(table.rows[1], 2, "count"), 3);
  EXPECT_DOUBLE_EQ(table.Double(table.rows[1], 1, "value"), 2.0);
}

TEST(TextTable, EmptyAndCommentOnlyFilesHaveNoRows) {
  TempDir dir;
  WriteText(dir / "empty.txt", "");
  EXPECT_TRUE(ReadTextTable(dir / "empty.txt").rows.empty());
  EXPECT_FALSE(ReadTextTable(dir / "empty.txt").last_line_unterminated);
  WriteText(dir / "comments.txt", "# a\n# b");
  const TextTable table = ReadTextTable(dir / "comments.txt");
  EXPECT_TRUE(table.rows.empty());
  EXPECT_TRUE(table.last_line_unterminated);
}

TEST(TextTable, NumberErrorsNameFileLineAndField) {
  TempDir dir;
  const fs::path path = dir / "n.txt";
  WriteText(path, "# t value\n1 2\n\n3 abc\n4 nan\n5 inf\n6 1.5x\n7 2.5\n");
  const TextTable table = ReadTextTable(path);
  ASSERT_EQ(table.rows.size(), 6u);
  EXPECT_EQ(ErrorOf([&] { table.Double(table.rows[1], 1, "exposure_ms"); }),
            Loc(path, 4) + " expected a finite number for exposure_ms, found 'abc'");
  EXPECT_THAT(ErrorOf([&] { table.Double(table.rows[2], 1, "exposure_ms"); }),
              StartsWith(Loc(path, 5) + " expected a finite number"));
  EXPECT_THAT(ErrorOf([&] { table.Double(table.rows[3], 1, "exposure_ms"); }),
              StartsWith(Loc(path, 6) + " expected a finite number"));
  EXPECT_THAT(ErrorOf([&] { table.Double(table.rows[4], 1, "exposure_ms"); }), HasSubstr("found '1.5x'"));
  EXPECT_EQ(ErrorOf([&] { table.Int(table.rows[5], 1, "count"); }),
            Loc(path, 8) + " expected an integer for count, found '2.5'");
  EXPECT_EQ(ErrorOf([&] { table.Double(table.rows[0], 2, "gain"); }), Loc(path, 2) + " missing gain");
  EXPECT_EQ(ErrorOf([&] { table.RequireFields(table.rows[0], 3, "t value gain"); }),
            Loc(path, 2) + " expected 't value gain', found 2 field(s)");
  EXPECT_NO_THROW(table.RequireFields(table.rows[0], 2, "t value"));
  EXPECT_EQ(ErrorOf([&] { table.Fail(table.rows[5], "custom"); }), Loc(path, 8) + " custom");
}

TEST(TextTable, MissingFileAndDirectoryAreNamed) {
  TempDir dir;
  EXPECT_EQ(ErrorOf([&] { ReadTextTable(dir / "none.txt"); }), (dir / "none.txt").string() + ": file not found");
  EXPECT_THAT(ErrorOf([&] { ReadTextTable(dir.path()); }), HasSubstr("is a directory"));
}

TEST(TextTable, TornLastLineIsDroppedOnlyWhenUnterminatedAndShort) {
  TempDir dir;
  // Unterminated and short: a torn write; dropped.
  WriteText(dir / "torn.txt", "1 a\n2 b\n3");
  TextTable torn = ReadTextTable(dir / "torn.txt");
  EXPECT_TRUE(torn.last_line_unterminated);
  ASSERT_EQ(torn.rows.size(), 3u);
  EXPECT_TRUE(DropTornLastRow(torn, 2));
  ASSERT_EQ(torn.rows.size(), 2u);
  EXPECT_EQ(torn.rows.back().line, 2);
  // Unterminated but complete: kept.
  WriteText(dir / "complete.txt", "1 a\n2 b\n3 c");
  TextTable complete = ReadTextTable(dir / "complete.txt");
  EXPECT_TRUE(complete.last_line_unterminated);
  EXPECT_FALSE(DropTornLastRow(complete, 2));
  EXPECT_EQ(complete.rows.size(), 3u);
  // Terminated but short: a malformed line, not a torn one; kept (the format's parser reports it).
  WriteText(dir / "short.txt", "1 a\n2 b\n3\n");
  TextTable terminated = ReadTextTable(dir / "short.txt");
  EXPECT_FALSE(terminated.last_line_unterminated);
  EXPECT_FALSE(DropTornLastRow(terminated, 2));
  EXPECT_EQ(terminated.rows.size(), 3u);
  // A trailing comment without newline is not a row: nothing to drop, the last data row stays.
  WriteText(dir / "comment.txt", "1 a\n2 b\n# end");
  TextTable comment = ReadTextTable(dir / "comment.txt");
  EXPECT_TRUE(comment.last_line_unterminated);
  EXPECT_EQ(comment.rows.size(), 2u);
  // ... and a short data row before such a comment is malformed, not torn: it is kept for the parser.
  WriteText(dir / "short_then_comment.txt", "1 a b\n2 c\n# end");
  TextTable short_then_comment = ReadTextTable(dir / "short_then_comment.txt");
  EXPECT_FALSE(DropTornLastRow(short_then_comment, 3));
  EXPECT_EQ(short_then_comment.rows.size(), 2u);
  // An empty table never drops.
  TextTable empty;
  empty.last_line_unterminated = true;
  EXPECT_FALSE(DropTornLastRow(empty, 2));
}

TEST(FormatTextTable, AlignsColumnsUnderTheHeader) {
  // The first column left-aligned, the others right-aligned; short rows padded, trailing blanks dropped.
  const std::string table = FormatTextTable({"channel", "rms", "max"}, {{"R", "0.123%", "1.5%"}, {"green", "12%"}});
  EXPECT_EQ(table,
            "channel     rms   max\n"
            "---------------------\n"
            "R        0.123%  1.5%\n"
            "green       12%\n");
  EXPECT_EQ(FormatTextTable({"a"}, {}), "a\n-\n");
}

}  // namespace
}  // namespace hdrslam
