// RecordedTexel: the lighting-cache spacing of a recording's truth.json, the fallback without one, and an error
// naming the file for anything else there.
#include "hdrslam/sim/simulated_outputs.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::TempDir;
using testing::WriteText;

TEST(RecordedTexelTest, ReadsTheSpacingOfTruthJson) {
  TempDir dir;
  WriteText(dir / "truth.json", R"({"cache_texel_m": 0.03, "scale": [1, 1, 1]})");
  EXPECT_DOUBLE_EQ(RecordedTexel(dir.path(), 0.01), 0.03);
}

TEST(RecordedTexelTest, WithoutTruthJsonReturnsTheFallback) {
  TempDir dir;
  EXPECT_DOUBLE_EQ(RecordedTexel(dir.path(), 0.02), 0.02);
  EXPECT_DOUBLE_EQ(RecordedTexel(dir / "missing", 0.01), 0.01);
}

TEST(RecordedTexelTest, ABadTruthJsonIsAnErrorNamingIt) {
  TempDir dir;
  const std::string path = (dir / "truth.json").string();
  for (const char* text : {"not json", "[0.03]", R"({"cache_texel_m": "0.03"})", R"({"scale": 1})"}) {
    WriteText(dir / "truth.json", text);
    const std::string message = ErrorOf([&] { RecordedTexel(dir.path(), 0.01); });
    EXPECT_THAT(message, HasSubstr(path)) << text;
    EXPECT_THAT(message, HasSubstr("'cache_texel_m'")) << text;
  }
  std::filesystem::remove(dir / "truth.json");
  std::filesystem::create_directory(dir / "truth.json");  // not a file: named, not read
  EXPECT_THAT(ErrorOf([&] { RecordedTexel(dir.path(), 0.01); }), HasSubstr(path));
}

}  // namespace
}  // namespace hdrslam
