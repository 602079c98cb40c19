// FormatTextTable: aligned columns (first left, others right), a rule under the header, short rows padded.
#include "hdrslam/io/text_table.h"

#include <gtest/gtest.h>

namespace hdrslam {
namespace {

TEST(FormatTextTable, AlignsColumnsUnderTheHeader) {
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
