// Sequence, bracketed and exposure-stack directories: the docs/formats.md examples, association, round trips
// of the writers, and every rejected input naming its file and line.
#include "hdrslam/io/sequence.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <sstream>

#include "hdrslam/util/error.h"
#include "support/docs_examples.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ListFiles;
using testing::ErrorOf;
using testing::WarningsOf;
using testing::Loc;
using testing::TempDir;
using testing::WriteText;

// Creates the (empty) image files an index names; the readers check existence only.
void Touch(const fs::path& path) {
  fs::create_directories(path.parent_path());
  WriteText(path, "");
}

// Verbatim from docs/formats.md.
constexpr const char* kDocRgb = R"(# color images
# timestamp filename
1305031102.175304 rgb/1305031102.175304.png
1305031102.211214 rgb/1305031102.211214.png
1305031102.243211 rgb/1305031102.243211.png
)";
constexpr const char* kDocExposure = R"(# timestamp exposure_ms gain
1305031102.175304 10.0 1.0
1305031102.211214 20.0 1.0
1305031102.243211 20.0 2.5
)";
constexpr const char* kDocGroundTruth = R"(# timestamp tx ty tz qx qy qz qw
1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248
1305031102.211214 1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189
)";
constexpr const char* kDocBrackets = R"(# timestamp exposure_ms path
100.000000 5 shots/100_05.png
100.000000 20 shots/100_20.png
100.000000 10 shots/100_10.png
101.000000 5 shots/101_05.png
101.000000 10 shots/101_10.png
)";
constexpr const char* kDocStackList = R"(# path exposure_ms
stack/img_01.png 1.25
stack/img_02.png 2.5
stack/img_03.png 5
)";

// The documented sequence: rgb + exposure + camera + ground truth from docs/formats.md, depth 4 ms after
// the first two rgb frames and 25 ms after the third (outside the 20 ms window).
void WriteDocSequence(const fs::path& dir) {
  WriteText(dir / "rgb.txt", kDocRgb);
  WriteText(dir / "exposure.txt", kDocExposure);
  WriteText(dir / "camera.yaml", testing::kDocCameraYaml);
  WriteText(dir / "groundtruth.txt", kDocGroundTruth);
  WriteText(dir / "depth.txt",
            "# depth maps\n1305031102.179304 depth/a.png\n1305031102.215214 depth/b.png\n"
            "1305031102.268211 depth/c.png\n");
  for (const char* name : {"1305031102.175304", "1305031102.211214", "1305031102.243211"})
    Touch(dir / "rgb" / (std::string(name) + ".png"));
  for (const char* name : {"a", "b", "c"}) Touch(dir / "depth" / (std::string(name) + ".png"));
}

TEST(TimedPathIndex, ParsesTheDocumentedExample) {
  TempDir dir;
  WriteDocSequence(dir.path());
  const auto entries = ReadTimedPathIndex(dir / "rgb.txt");
  ASSERT_EQ(entries.size(), 3u);
  EXPECT_DOUBLE_EQ(entries[0].timestamp, 1305031102.175304);
  EXPECT_DOUBLE_EQ(entries[2].timestamp, 1305031102.243211);
  EXPECT_EQ(entries[1].path, dir.path() / "rgb" / "1305031102.211214.png");
  EXPECT_TRUE(entries[1].path.is_absolute());
  EXPECT_EQ(entries[0].line, 3);
  EXPECT_EQ(entries[2].line, 5);
}

TEST(ExposureIndex, ParsesTheDocumentedExample) {
  TempDir dir;
  WriteText(dir / "exposure.txt", kDocExposure);
  const auto records = ReadExposureIndex(dir / "exposure.txt");
  ASSERT_EQ(records.size(), 3u);
  EXPECT_DOUBLE_EQ(records[0].exposure_ms, 10.0);
  EXPECT_DOUBLE_EQ(records[1].exposure_ms, 20.0);
  EXPECT_DOUBLE_EQ(records[2].gain, 2.5);
  EXPECT_DOUBLE_EQ(records[0].gain, 1.0);

  WriteText(dir / "exposure.txt", "1.0 3.5\n");  // gain is optional
  const auto no_gain = ReadExposureIndex(dir / "exposure.txt");
  ASSERT_EQ(no_gain.size(), 1u);
  EXPECT_DOUBLE_EQ(no_gain[0].exposure_ms, 3.5);
  EXPECT_DOUBLE_EQ(no_gain[0].gain, 1.0);
}

TEST(Sequence, ReadsTheDocumentedSequence) {
  TempDir dir;
  WriteDocSequence(dir.path());
  const Sequence sequence = ReadSequence(dir.path());
  EXPECT_TRUE(sequence.has_exposures);
  EXPECT_TRUE(sequence.has_groundtruth);
  EXPECT_DOUBLE_EQ(sequence.camera.fx, 517.3);
  EXPECT_EQ(*sequence.camera.crf, dir.path() / "calib" / "camera.crf.txt");
  ASSERT_EQ(sequence.frames.size(), 3u);

  EXPECT_EQ(*sequence.frames[0].depth, dir.path() / "depth" / "a.png");
  EXPECT_EQ(*sequence.frames[1].depth, dir.path() / "depth" / "b.png");
  EXPECT_FALSE(sequence.frames[2].depth.has_value());  // 25 ms away

  EXPECT_DOUBLE_EQ(sequence.frames[1].exposure->exposure_ms, 20.0);
  EXPECT_DOUBLE_EQ(sequence.frames[2].exposure->gain, 2.5);

  ASSERT_TRUE(sequence.frames[0].world_from_camera.has_value());
  EXPECT_NEAR(sequence.frames[1].world_from_camera->translation().x(), 1.3303, 1e-12);
  EXPECT_FALSE(sequence.frames[2].world_from_camera.has_value());  // 32 ms after the last pose

  SequenceReadOptions options;
  options.require_depth = true;
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir.path(), options); }), HasSubstr(Loc(dir / "rgb.txt", 5)));
  options.max_association_s = 0.035;
  EXPECT_EQ(*ReadSequence(dir.path(), options).frames[2].depth, dir.path() / "depth" / "c.png");
}

TEST(Sequence, TumDirectoryWithPresetAndWithoutExposures) {
  TempDir dir;
  WriteDocSequence(dir.path());
  fs::remove(dir / "camera.yaml");
  fs::remove(dir / "exposure.txt");
  fs::remove(dir / "groundtruth.txt");
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir.path()); }), HasSubstr("camera.yaml"));

  SequenceReadOptions options;
  options.camera_preset = "fr2";
  const Sequence sequence = ReadSequence(dir.path(), options);
  EXPECT_DOUBLE_EQ(sequence.camera.fx, 520.9);
  EXPECT_FALSE(sequence.has_exposures);
  EXPECT_FALSE(sequence.has_groundtruth);
  for (const auto& frame : sequence.frames) {
    EXPECT_FALSE(frame.exposure.has_value());
    EXPECT_FALSE(frame.world_from_camera.has_value());
  }
  options.camera_preset = "fr9";
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir.path(), options); }), HasSubstr("fr9"));
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir / "nowhere"); }), HasSubstr("nowhere"));
}

TEST(Sequence, RejectsBadIndexLinesNamingFileAndLine) {
  TempDir dir;
  WriteDocSequence(dir.path());
  const fs::path rgb = dir / "rgb.txt";

  WriteText(rgb, "1.0 rgb/1305031102.175304.png\n1.0 rgb/1305031102.211214.png\n");
  std::string message = ErrorOf([&] { ReadTimedPathIndex(rgb); });
  EXPECT_THAT(message, HasSubstr(Loc(rgb, 2)));
  EXPECT_THAT(message, HasSubstr("duplicate"));

  WriteText(rgb, "2.0 rgb/1305031102.175304.png\n# comment\n1.0 rgb/1305031102.211214.png\n");
  message = ErrorOf([&] { ReadTimedPathIndex(rgb); });
  EXPECT_THAT(message, HasSubstr(Loc(rgb, 3)));
  EXPECT_THAT(message, HasSubstr("smaller"));

  WriteText(rgb, "1.0 rgb/1305031102.175304.png\n2.0 rgb/missing.png\n");
  message = ErrorOf([&] { ReadSequence(dir.path()); });
  EXPECT_THAT(message, HasSubstr(Loc(fs::absolute(rgb).lexically_normal(), 2)));
  EXPECT_THAT(message, HasSubstr("missing.png"));

  WriteText(rgb, "1.0 rgb/1305031102.175304.png extra\n");
  EXPECT_THAT(ErrorOf([&] { ReadTimedPathIndex(rgb); }), HasSubstr(Loc(rgb, 1)));

  WriteText(rgb, "abc rgb/1305031102.175304.png\n");
  EXPECT_THAT(ErrorOf([&] { ReadTimedPathIndex(rgb); }), HasSubstr(Loc(rgb, 1)));

  WriteText(rgb, kDocRgb);
  const fs::path depth = dir / "depth.txt";
  WriteText(depth, "1.0 depth/a.png\n0.5 depth/b.png\n");
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir.path()); }), HasSubstr(Loc(fs::absolute(depth).lexically_normal(), 2)));

  fs::remove(depth);
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir.path()); }), HasSubstr("depth.txt"));
}

TEST(Sequence, DropsTornLastLineOfAnIndex) {
  TempDir dir;
  WriteDocSequence(dir.path());
  WriteText(dir / "depth.txt", "1305031102.179304 depth/a.png\n1305031102.215214 depth/b.png\n1305031102.27");
  const auto depth = ReadTimedPathIndex(dir / "depth.txt");
  ASSERT_EQ(depth.size(), 2u);
  EXPECT_EQ(depth[1].path, dir.path() / "depth" / "b.png");
  // A complete unterminated line is kept.
  WriteText(dir / "depth.txt", "1305031102.179304 depth/a.png\n1305031102.215214 depth/b.png");
  EXPECT_EQ(ReadTimedPathIndex(dir / "depth.txt").size(), 2u);
}

TEST(Sequence, RejectsBadExposures) {
  TempDir dir;
  WriteDocSequence(dir.path());
  const fs::path exposure = dir / "exposure.txt";
  const fs::path exposure_abs = fs::absolute(exposure).lexically_normal();

  WriteText(exposure, "1305031102.175304 10\n1305031102.211214 0\n1305031102.243211 20\n");
  std::string message = ErrorOf([&] { ReadSequence(dir.path()); });
  EXPECT_THAT(message, HasSubstr(Loc(exposure_abs, 2)));
  EXPECT_THAT(message, HasSubstr("exposure_ms"));

  WriteText(exposure, "1305031102.175304 10\n1305031102.211214 -3 1\n1305031102.243211 20\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureIndex(exposure); }), HasSubstr(Loc(exposure, 2)));

  WriteText(exposure, "# t e g\n1305031102.175304 10 1\n1305031102.211214 10 0\n1305031102.243211 20\n");
  message = ErrorOf([&] { ReadSequence(dir.path()); });
  EXPECT_THAT(message, HasSubstr(Loc(exposure_abs, 3)));
  EXPECT_THAT(message, HasSubstr("gain"));

  // 1.5 ms off the rgb timestamp of line 4 of rgb.txt.
  WriteText(exposure, "1305031102.175304 10\n1305031102.211214 10\n1305031102.244711 20\n");
  message = ErrorOf([&] { ReadSequence(dir.path()); });
  EXPECT_THAT(message, HasSubstr(Loc(exposure_abs, 3)));
  EXPECT_THAT(message, HasSubstr("rgb.txt:5"));

  // 0.9 ms off is accepted.
  WriteText(exposure, "1305031102.175304 10\n1305031102.211214 10\n1305031102.244111 20\n");
  EXPECT_EQ(ReadSequence(dir.path()).frames.size(), 3u);

  WriteText(exposure, "1305031102.175304 10\n1305031102.211214 10\n");  // one line short
  message = ErrorOf([&] { ReadSequence(dir.path()); });
  EXPECT_THAT(message, HasSubstr(exposure_abs.string()));
  EXPECT_THAT(message, HasSubstr("rgb.txt:5"));

  WriteText(exposure, "1305031102.175304 10\n1305031102.211214 10\n1305031102.243211 20\n1305031102.3 20\n");
  EXPECT_THAT(ErrorOf([&] { ReadSequence(dir.path()); }), HasSubstr(Loc(exposure_abs, 4)));

  WriteText(exposure, "1305031102.175304 10\n1305031102.175304 10\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureIndex(exposure); }), HasSubstr(Loc(exposure, 2)));
}

// Issue 19: one exposure line of 1e308 among 8 ms ones cut the model's radiance a thousandfold, with exit 0.
// Exposures outside 1 us .. 60 s and gains outside 0.01 .. 1000 are errors naming the line, in every reader.
TEST(Sequence, RejectsExposuresAndGainsOutsideThePhysicalRange) {
  TempDir dir;
  WriteDocSequence(dir.path());
  const fs::path exposure = fs::absolute(dir / "exposure.txt").lexically_normal();
  const auto write_line2 = [&](const std::string& fields) {
    WriteText(exposure, "1305031102.175304 10\n1305031102.211214 " + fields + "\n1305031102.243211 20\n");
  };
  const auto line2 = [&](const std::string& fields) {
    write_line2(fields);
    return ErrorOf([&] { ReadSequence(dir.path()); });
  };
  for (const char* bad : {"1e308", "60001", "0.0009", "1e-300"}) {
    SCOPED_TRACE(bad);
    const std::string message = line2(bad);
    EXPECT_THAT(message, HasSubstr(Loc(exposure, 2)));
    EXPECT_THAT(message, HasSubstr("outside the physical range"));
  }
  for (const char* bad : {"10 1e4", "10 0.001"}) {
    SCOPED_TRACE(bad);
    const std::string message = line2(bad);
    EXPECT_THAT(message, HasSubstr(Loc(exposure, 2)));
    EXPECT_THAT(message, HasSubstr("gain"));
  }
  write_line2("60000 1000");  // the bounds themselves are physical
  EXPECT_NO_THROW(ReadSequence(dir.path()));
  write_line2("0.001 0.01");
  EXPECT_NO_THROW(ReadSequence(dir.path()));

  // A list file and a bracketed directory read the same range.
  const fs::path list = fs::absolute(dir / "stack.txt").lexically_normal();
  Touch(dir / "a.png");
  WriteText(list, "a.png 10\na.png 1e308\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(list); }), HasSubstr(Loc(list, 2)));
  WriteText(list, "a.png 10\na.png 60000\n");
  EXPECT_NO_THROW(ReadExposureStack(list));

  TempDir bracketed;
  WriteText(bracketed / "depth.txt", "100.001 depth/100.png\n");
  WriteText(bracketed / "camera.yaml", testing::kDocCameraYaml);
  Touch(bracketed / "shots" / "a.png");
  Touch(bracketed / "shots" / "b.png");
  Touch(bracketed / "depth" / "100.png");
  const fs::path brackets = fs::absolute(bracketed / "brackets.txt").lexically_normal();
  WriteText(brackets, "100.0 5 shots/a.png\n100.0 8e4 shots/b.png\n");
  EXPECT_THAT(ErrorOf([&] { ReadBracketed(bracketed.path()); }), HasSubstr(Loc(brackets, 2)));
}

// Issue 19: 8000 ms among 8 ms frames is most likely a typo: a warning naming the line, not an error, and only
// for a sequence (a stack sweeps its exposures by nature).
TEST(Sequence, WarnsAboutAnExposureFarFromBothNeighbours) {
  TempDir dir;
  WriteDocSequence(dir.path());
  const fs::path exposure = fs::absolute(dir / "exposure.txt").lexically_normal();
  WriteText(exposure, "# t e g\n1305031102.175304 8\n1305031102.211214 8000\n1305031102.243211 8\n");
  std::string warnings = WarningsOf([&] { EXPECT_EQ(ReadSequence(dir.path()).frames.size(), 3u); });
  EXPECT_THAT(warnings, HasSubstr(Loc(exposure, 3) + " exposure 8000 ms"));
  // exposure x gain is what counts: 8 ms x gain 1000 is the same jump, and 1000 ms x gain 0.01 is none.
  WriteText(exposure, "1305031102.175304 8\n1305031102.211214 8 1000\n1305031102.243211 8\n");
  EXPECT_THAT(WarningsOf([&] { ReadSequence(dir.path()); }), HasSubstr(Loc(exposure, 2)));
  WriteText(exposure, "1305031102.175304 8\n1305031102.211214 1000 0.01\n1305031102.243211 8\n");
  EXPECT_EQ(WarningsOf([&] { ReadSequence(dir.path()); }), "");
  // 64x from one neighbour only (a step, not a spike), or exactly 64x, is no typo.
  WriteText(exposure, "1305031102.175304 8\n1305031102.211214 8000\n1305031102.243211 8000\n");
  EXPECT_EQ(WarningsOf([&] { ReadSequence(dir.path()); }), "");
  WriteText(exposure, "1305031102.175304 8\n1305031102.211214 512\n1305031102.243211 8\n");
  EXPECT_EQ(WarningsOf([&] { ReadSequence(dir.path()); }), "");
  // The same file as an exposure stack: no warning.
  WriteText(exposure, "1305031102.175304 8\n1305031102.211214 8000\n1305031102.243211 8\n");
  EXPECT_EQ(WarningsOf([&] { ReadExposureStack(dir.path()); }), "");
}

TEST(Sequence, IndexWritersRoundTrip) {
  TempDir dir;
  std::vector<TimedPath> entries;
  for (int i = 0; i < 5; ++i) {
    const fs::path image = dir.path() / "rgb" / (std::to_string(i) + ".png");
    Touch(image);
    entries.push_back({10.0 + i / 30.0, image, 0});
  }
  WriteTimedPathIndex(dir / "rgb.txt", entries, "color images\nwritten by a test");
  const std::string text = testing::ReadText(dir / "rgb.txt");
  EXPECT_THAT(text, HasSubstr("# color images\n# written by a test\n"));
  EXPECT_THAT(text, HasSubstr("10.033333 rgb/1.png\n"));
  EXPECT_THAT(text, ::testing::Not(HasSubstr(dir.path().string())));
  const auto back = ReadTimedPathIndex(dir / "rgb.txt");
  ASSERT_EQ(back.size(), entries.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    EXPECT_NEAR(back[i].timestamp, entries[i].timestamp, 5e-7);
    EXPECT_EQ(back[i].path, entries[i].path);
  }

  std::vector<ExposureRecord> records;
  for (int i = 0; i < 5; ++i) records.push_back({10.0 + i / 30.0, 0.5 + 3.25 * i, 1.0 + 0.125 * i});
  WriteExposureIndex(dir / "exposure.txt", records);
  const auto records_back = ReadExposureIndex(dir / "exposure.txt");
  ASSERT_EQ(records_back.size(), records.size());
  for (std::size_t i = 0; i < records.size(); ++i) {
    EXPECT_NEAR(records_back[i].timestamp, records[i].timestamp, 5e-7);
    EXPECT_EQ(records_back[i].exposure_ms, records[i].exposure_ms);
    EXPECT_EQ(records_back[i].gain, records[i].gain);
  }
}

TEST(Sequence, IndexWritersRefuseBadInputAndWriteNothing) {
  TempDir dir;
  std::vector<TimedPath> entries = {{2.0, "rgb/a.png", 0}, {1.0, "rgb/b.png", 0}};
  EXPECT_THAT(ErrorOf([&] { WriteTimedPathIndex(dir / "rgb.txt", entries, ""); }), HasSubstr("rgb.txt"));
  entries = {{1.0, "rgb/a b.png", 0}};
  EXPECT_THAT(ErrorOf([&] { WriteTimedPathIndex(dir / "rgb.txt", entries, ""); }), HasSubstr("whitespace"));

  std::vector<ExposureRecord> records = {{1.0, 10.0, 1.0}, {2.0, 0.0, 1.0}};
  EXPECT_THAT(ErrorOf([&] { WriteExposureIndex(dir / "exposure.txt", records); }), HasSubstr("exposure.txt"));
  records = {{1.0, 10.0, -1.0}};
  EXPECT_THAT(ErrorOf([&] { WriteExposureIndex(dir / "exposure.txt", records); }), HasSubstr("gain"));
  EXPECT_TRUE(ListFiles(dir.path()).empty());
}

TEST(Bracketed, ReadsTheDocumentedExample) {
  TempDir dir;
  WriteText(dir / "brackets.txt", kDocBrackets);
  WriteText(dir / "depth.txt", "100.001 depth/100.png\n101.001 depth/101.png\n");
  WriteText(dir / "camera.yaml", testing::kDocCameraYaml);
  for (const char* name : {"100_05", "100_10", "100_20", "101_05", "101_10"})
    Touch(dir / "shots" / (std::string(name) + ".png"));
  Touch(dir / "depth" / "100.png");
  Touch(dir / "depth" / "101.png");

  const BracketedSequence sequence = ReadBracketed(dir.path());
  ASSERT_EQ(sequence.frames.size(), 2u);
  EXPECT_DOUBLE_EQ(sequence.frames[0].timestamp, 100.0);
  ASSERT_EQ(sequence.frames[0].shots.size(), 3u);
  EXPECT_DOUBLE_EQ(sequence.frames[0].shots[0].exposure_ms, 5.0);
  EXPECT_DOUBLE_EQ(sequence.frames[0].shots[1].exposure_ms, 10.0);
  EXPECT_DOUBLE_EQ(sequence.frames[0].shots[2].exposure_ms, 20.0);
  EXPECT_EQ(sequence.frames[0].shots[1].rgb, dir.path() / "shots" / "100_10.png");
  ASSERT_EQ(sequence.frames[1].shots.size(), 2u);
  EXPECT_EQ(*sequence.frames[1].depth, dir.path() / "depth" / "101.png");
  EXPECT_FALSE(sequence.frames[1].world_from_camera.has_value());
  EXPECT_DOUBLE_EQ(sequence.camera.cy, 255.3);
}

TEST(Bracketed, RejectsBadLinesNamingFileAndLine) {
  TempDir dir;
  WriteText(dir / "depth.txt", "100.0 depth/100.png\n");
  WriteText(dir / "camera.yaml", testing::kDocCameraYaml);
  Touch(dir / "depth" / "100.png");
  for (const char* name : {"a", "b", "c"}) Touch(dir / "shots" / (std::string(name) + ".png"));
  const fs::path brackets = fs::absolute(dir / "brackets.txt").lexically_normal();

  WriteText(brackets, "101 5 shots/a.png\n100 5 shots/b.png\n");
  EXPECT_THAT(ErrorOf([&] { ReadBracketed(dir.path()); }), HasSubstr(Loc(brackets, 2)));

  WriteText(brackets, "100 5 shots/a.png\n101 5 shots/b.png\n100 10 shots/c.png\n");  // not consecutive
  EXPECT_THAT(ErrorOf([&] { ReadBracketed(dir.path()); }), HasSubstr(Loc(brackets, 3)));

  WriteText(brackets, "100 5 shots/a.png\n100 5 shots/b.png\n");
  std::string message = ErrorOf([&] { ReadBracketed(dir.path()); });
  EXPECT_THAT(message, HasSubstr(Loc(brackets, 2)));
  EXPECT_THAT(message, HasSubstr("duplicate exposure"));

  WriteText(brackets, "100 5 shots/a.png\n100 0 shots/b.png\n");
  EXPECT_THAT(ErrorOf([&] { ReadBracketed(dir.path()); }), HasSubstr(Loc(brackets, 2)));

  WriteText(brackets, "100 5 shots/a.png\n100 10 shots/zzz.png\n");
  message = ErrorOf([&] { ReadBracketed(dir.path()); });
  EXPECT_THAT(message, HasSubstr(Loc(brackets, 2)));
  EXPECT_THAT(message, HasSubstr("zzz.png"));

  WriteText(brackets, "100 5 shots/a.png\n100 10 shots/b.png\n100 2");  // torn
  EXPECT_EQ(ReadBracketed(dir.path()).frames[0].shots.size(), 2u);
}

TEST(ExposureStack, ReadsTheDocumentedList) {
  TempDir dir;
  WriteText(dir / "stack.txt", kDocStackList);
  for (const char* name : {"img_01", "img_02", "img_03"}) Touch(dir / "stack" / (std::string(name) + ".png"));
  const ExposureStack stack = ReadExposureStack(dir / "stack.txt");
  ASSERT_EQ(stack.images.size(), 3u);
  EXPECT_DOUBLE_EQ(stack.images[0].exposure_ms, 1.25);
  EXPECT_DOUBLE_EQ(stack.images[2].exposure_ms, 5.0);
  EXPECT_EQ(stack.images[1].path, dir.path() / "stack" / "img_02.png");
  EXPECT_EQ(stack.images[1].line, 3);
}

TEST(ExposureStack, ReadsASequenceDirectoryWithEffectiveExposure) {
  TempDir dir;
  WriteDocSequence(dir.path());
  fs::remove(dir / "depth.txt");  // not needed for a stack
  const ExposureStack stack = ReadExposureStack(dir.path());
  ASSERT_EQ(stack.images.size(), 3u);
  EXPECT_DOUBLE_EQ(stack.images[0].exposure_ms, 10.0);
  EXPECT_DOUBLE_EQ(stack.images[2].exposure_ms, 50.0);  // 20 ms x gain 2.5
  EXPECT_EQ(stack.images[1].path, dir.path() / "rgb" / "1305031102.211214.png");

  fs::remove(dir / "exposure.txt");
  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(dir.path()); }), HasSubstr("exposure.txt"));
}

TEST(ExposureStack, RejectsBadListsNamingFileAndLine) {
  TempDir dir;
  const fs::path list = fs::absolute(dir / "stack.txt").lexically_normal();
  Touch(dir / "a.png");

  WriteText(list, "a.png 10\nb.png 20\n");
  std::string message = ErrorOf([&] { ReadExposureStack(list); });
  EXPECT_THAT(message, HasSubstr(Loc(list, 2)));
  EXPECT_THAT(message, HasSubstr("b.png"));

  WriteText(list, "# stack\na.png 0\n");
  message = ErrorOf([&] { ReadExposureStack(list); });
  EXPECT_THAT(message, HasSubstr(Loc(list, 2)));
  EXPECT_THAT(message, HasSubstr("exposure_ms"));

  WriteText(list, "a.png -1\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(list); }), HasSubstr(Loc(list, 1)));

  WriteText(list, "a.png inf\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(list); }), HasSubstr(Loc(list, 1)));

  WriteText(list, "a.png\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(list); }), HasSubstr(Loc(list, 1)));

  WriteText(list, "# nothing\n");
  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(list); }), HasSubstr(list.string()));

  EXPECT_THAT(ErrorOf([&] { ReadExposureStack(dir / "none.txt"); }), HasSubstr("none.txt"));
}

TEST(ExposureStack, ListWriterRoundTripAndRefusal) {
  TempDir dir;
  std::vector<StackImage> images;
  for (int i = 0; i < 4; ++i) {
    const fs::path image = dir.path() / "imgs" / (std::to_string(i) + ".png");
    Touch(image);
    images.push_back({image, 0.1 * (1 << i), 0});
  }
  WriteExposureList(dir / "stack.txt", images);
  EXPECT_THAT(testing::ReadText(dir / "stack.txt"), HasSubstr("imgs/2.png 0.4\n"));
  const ExposureStack back = ReadExposureStack(dir / "stack.txt");
  ASSERT_EQ(back.images.size(), images.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    EXPECT_EQ(back.images[i].path, images[i].path);
    EXPECT_NEAR(back.images[i].exposure_ms, images[i].exposure_ms, 1e-9 * images[i].exposure_ms);
  }

  TempDir empty;
  images[2].exposure_ms = 0.0;
  EXPECT_THAT(ErrorOf([&] { WriteExposureList(empty / "stack.txt", images); }), HasSubstr("stack.txt"));
  EXPECT_TRUE(ListFiles(empty.path()).empty());
}

TEST(SequenceReadOptions, CheckNamesTheField) {
  SequenceReadOptions options;
  EXPECT_TRUE(options.Check());
  options.max_association_s = 0.0;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("max_association_s"));
}

}  // namespace
}  // namespace hdrslam
