// The capture loop and the calibration captures, read back with the io readers: used exposures in
// exposure.txt, requested vs used in capture_log.txt, refusals, clamping, interruption, unwritable outputs,
// CRF stacks and flat-field sets.
#include "hdrslam/capture/recorder.h"

#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <csignal>
#include <cmath>
#include <sstream>

#include "fake_source.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/io/text_table.h"
#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::FakeSource;
using testing::TempDir;

struct LogLine {
  double timestamp, requested_ms, requested_gain, used_ms, used_gain;
  int clamped;
};
std::vector<LogLine> ReadCaptureLog(const fs::path& file) {
  const TextTable table = ReadTextTable(file);
  std::vector<LogLine> lines;
  for (const TextRow& row : table.rows) {
    EXPECT_EQ(row.fields.size(), 6u) << file << ":" << row.line;
    lines.push_back({table.Double(row, 0, "t"), table.Double(row, 1, "rq"), table.Double(row, 2, "rg"),
                     table.Double(row, 3, "u"), table.Double(row, 4, "ug"), table.Int(row, 5, "c")});
  }
  return lines;
}

TEST(RecordSequence, WritesAReadableSequenceWithUsedExposures) {
  TempDir dir;
  FakeSource::Options fake;
  fake.depth = true;
  fake.poses = true;
  fake.num_frames = 12;
  fake.level_per_ms = 2.0;
  fake.max_gain = 4.0;
  FakeSource source(fake);
  AutoControllerOptions auto_options;
  auto_options.max_exposure_ms = 20.0;  // forces gain into play: 110 needs ~85 ms x gain
  const auto controller = MakeAutoController(auto_options);
  const fs::path out = dir / "rec";
  const RecordResult result = RecordSequence(source, *controller, out);
  EXPECT_EQ(result.frames, 12);
  EXPECT_FALSE(result.interrupted);
  EXPECT_EQ(result.clamped_requests, 0);

  const Sequence sequence = ReadSequence(out, {std::nullopt, 0.020, true});
  ASSERT_EQ(sequence.frames.size(), 12u);
  EXPECT_TRUE(sequence.has_exposures);
  EXPECT_TRUE(sequence.has_groundtruth);
  EXPECT_EQ(sequence.camera.width, fake.width);
  EXPECT_EQ(sequence.camera.depth_scale, 1000.0);
  const auto log = ReadCaptureLog(out / "capture_log.txt");
  ASSERT_EQ(log.size(), 12u);
  double sum_ms = 0.0;
  for (int i = 0; i < 12; ++i) {
    const SequenceFrame& frame = sequence.frames[i];
    EXPECT_NEAR(frame.timestamp, 1000.0 + i / 30.0, 1e-6);
    EXPECT_EQ(frame.rgb.filename().string(), fmt::format("{:.6f}.png", frame.timestamp));
    ASSERT_TRUE(frame.exposure && frame.depth && frame.world_from_camera);
    const ExposureRequest used = ClampRequest(source.received()[i], source.info());
    EXPECT_NEAR(frame.exposure->exposure_ms, used.exposure_ms, 1e-7 * used.exposure_ms);
    EXPECT_NEAR(frame.exposure->gain, used.gain, 1e-7 * used.gain);
    EXPECT_NEAR(log[i].requested_ms, source.received()[i].exposure_ms, 1e-7 * used.exposure_ms);
    EXPECT_NEAR(log[i].used_ms, used.exposure_ms, 1e-7 * used.exposure_ms);
    EXPECT_NEAR(log[i].used_gain, used.gain, 1e-7);
    EXPECT_EQ(log[i].clamped, 0);
    EXPECT_NEAR(frame.world_from_camera->translation().x(), 0.01 * i, 1e-8);
    const Eigen::AngleAxisd rotation(frame.world_from_camera->linear());
    EXPECT_NEAR(rotation.angle(), 0.02 * i, 1e-7);
    const cv::Mat depth = ReadImage(*frame.depth);
    ASSERT_EQ(depth.type(), CV_16UC1);
    EXPECT_EQ(depth.at<std::uint16_t>(2, 5), 1500 + 5 + i);
    const cv::Mat rgb = ReadRgb8(frame.rgb);
    const double level = std::round(fake.level_per_ms * source.Pattern(9, 4) * used.exposure_ms * used.gain);
    EXPECT_EQ(rgb.at<cv::Vec3b>(4, 9)[1], std::clamp(level, 0.0, 255.0));  // the image of the used exposure
    sum_ms += used.exposure_ms;
  }
  EXPECT_NEAR(result.mean_exposure_ms, sum_ms / 12, 1e-9);
  // The controller did use gain once the exposure reached its 20 ms cap.
  EXPECT_GT(sequence.frames.back().exposure->gain, 1.0);
  EXPECT_NEAR(sequence.frames.back().exposure->exposure_ms, 20.0, 1e-9);
  EXPECT_THAT(result.BriefReport(), HasSubstr("12 frame(s)"));
}

TEST(RecordSequence, ImagesAreTheFramesGrabbed) {
  TempDir dir;
  FakeSource::Options fake;
  fake.num_frames = 3;
  FakeSource source(fake);
  FakeSource twin(fake);  // same frames, for comparison
  const auto controller = MakeFixedController({});
  RecordSequence(source, *controller, dir / "rec");
  const Sequence sequence = ReadSequence(dir / "rec");
  for (const SequenceFrame& frame : sequence.frames) {
    CapturedFrame expected;
    ASSERT_TRUE(twin.Grab({10.0, 1.0}, &expected));
    EXPECT_EQ(cv::norm(ReadRgb8(frame.rgb), expected.rgb, cv::NORM_INF), 0.0);
    EXPECT_FALSE(frame.depth.has_value());
  }
  EXPECT_FALSE(sequence.has_groundtruth);
  EXPECT_FALSE(fs::exists(dir / "rec/groundtruth.txt"));
}

TEST(RecordSequence, RefusesAnExistingRecording) {
  TempDir dir;
  FakeSource::Options fake;
  fake.num_frames = 2;
  FakeSource first(fake), second(fake);
  const auto controller = MakeFixedController({});
  RecordSequence(first, *controller, dir / "rec");
  const std::string before = testing::ReadText(dir / "rec/rgb.txt");
  EXPECT_THAT(ErrorOf([&] { RecordSequence(second, *controller, dir / "rec"); }),
              ::testing::AllOf(HasSubstr("rgb.txt"), HasSubstr("already")));
  EXPECT_EQ(testing::ReadText(dir / "rec/rgb.txt"), before);
  EXPECT_EQ(second.grabs(), 0);
}

TEST(RecordSequence, ClampsAndCountsRequestsOutsideTheLimits) {
  TempDir dir;
  FakeSource::Options fake;
  fake.num_frames = 4;
  fake.max_exposure_ms = 50.0;
  fake.level_per_ms = 1.0;
  FakeSource source(fake);
  const auto controller = MakeFixedController({500.0, 2.0});
  const RecordResult result = RecordSequence(source, *controller, dir / "rec");
  EXPECT_EQ(result.frames, 4);
  EXPECT_EQ(result.clamped_requests, 4);
  for (const ExposureRequest& received : source.received()) {  // the source got the clamped request
    EXPECT_EQ(received.exposure_ms, 50.0);
    EXPECT_EQ(received.gain, 1.0);
  }
  const auto log = ReadCaptureLog(dir / "rec/capture_log.txt");
  ASSERT_EQ(log.size(), 4u);
  EXPECT_EQ(log[0].requested_ms, 500.0);
  EXPECT_EQ(log[0].requested_gain, 2.0);
  EXPECT_EQ(log[0].used_ms, 50.0);
  EXPECT_EQ(log[0].used_gain, 1.0);
  EXPECT_EQ(log[0].clamped, 1);
  EXPECT_EQ(ReadExposureIndex(dir / "rec/exposure.txt")[3].exposure_ms, 50.0);
  EXPECT_THAT(result.BriefReport(), HasSubstr("4 request(s) clamped"));
}

TEST(RecordSequence, StopFlagEndsAfterTheCurrentFrame) {
  TempDir dir;
  std::atomic<bool> stop{false};
  FakeSource::Options fake;  // endless
  fake.stop = &stop;
  fake.stop_at = 4;  // set while frame 5 (index 4) is grabbed
  FakeSource source(fake);
  const auto controller = MakeAutoController({});
  RecordOptions options;
  options.stop = &stop;
  const RecordResult result = RecordSequence(source, *controller, dir / "rec", options);
  EXPECT_EQ(result.frames, 5);
  EXPECT_TRUE(result.interrupted);
  EXPECT_EQ(source.grabs(), 5);
  const Sequence sequence = ReadSequence(dir / "rec");
  EXPECT_EQ(sequence.frames.size(), 5u);
  EXPECT_EQ(ReadCaptureLog(dir / "rec/capture_log.txt").size(), 5u);
}

TEST(RecordSequence, MaxFrames) {
  TempDir dir;
  FakeSource source(FakeSource::Options{});
  const auto controller = MakeFixedController({});
  RecordOptions options;
  options.max_frames = 3;
  EXPECT_EQ(RecordSequence(source, *controller, dir / "rec", options).frames, 3);
  EXPECT_EQ(ReadSequence(dir / "rec").frames.size(), 3u);
  options.max_frames = -1;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("max_frames"));
}

TEST(RecordSequence, UnwritableOutputIsNamed) {
  TempDir dir;
  {
    // A path below a regular file cannot be created, even by root.
    testing::WriteText(dir / "file", "x");
    FakeSource source(FakeSource::Options{});
    const auto controller = MakeFixedController({});
    EXPECT_THAT(ErrorOf([&] { RecordSequence(source, *controller, dir / "file/rec"); }),
                ::testing::AllOf(HasSubstr((dir / "file/rec").string()), HasSubstr("cannot create")));
    EXPECT_EQ(source.grabs(), 0);
  }
  const fs::path locked = dir / "locked";
  fs::create_directories(locked);
  fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
  if (::access(locked.c_str(), W_OK) == 0) {
    fs::permissions(locked, fs::perms::owner_all);
    GTEST_SKIP() << "running as a user who can write anywhere (root?)";
  }
  FakeSource::Options fake;
  fake.num_frames = 2;
  FakeSource source(fake);
  const auto controller = MakeFixedController({});
  EXPECT_THAT(ErrorOf([&] { RecordSequence(source, *controller, locked); }),
              ::testing::AllOf(HasSubstr(locked.string()), HasSubstr("not writable")));
  EXPECT_THAT(ErrorOf([&] { RecordSequence(source, *controller, locked / "rec"); }), HasSubstr("rec"));
  EXPECT_EQ(source.grabs(), 0);
  fs::permissions(locked, fs::perms::owner_all);
}

TEST(RecordSequence, FailureMidwayLeavesTheFramesBefore) {
  TempDir dir;
  FakeSource::Options fake;
  fake.num_frames = 6;
  FakeSource source(fake);
  const auto controller = MakeFixedController({});
  // Frame 3's image path is taken by a directory: its write fails, naming the file.
  fs::create_directories(dir / "rec/rgb" / fmt::format("{:.6f}.png", 1000.0 + 3 / 30.0));
  const std::string message = ErrorOf([&] { RecordSequence(source, *controller, dir / "rec"); });
  EXPECT_THAT(message, HasSubstr(fmt::format("{:.6f}.png", 1000.0 + 3 / 30.0)));
  const Sequence sequence = ReadSequence(dir / "rec");
  EXPECT_EQ(sequence.frames.size(), 3u);
}

TEST(RecordSequence, AFailedFirstFrameLeavesNoRecordingInTheWayOfARetry) {
  TempDir dir;
  FakeSource::Options fake;
  fake.num_frames = 4;
  const auto controller = MakeFixedController({});
  const fs::path blocker = dir / "rec/rgb" / fmt::format("{:.6f}.png", 1000.0);
  fs::create_directories(blocker);
  {
    FakeSource source(fake);
    EXPECT_THAT(ErrorOf([&] { RecordSequence(source, *controller, dir / "rec"); }), HasSubstr("1000.000000.png"));
  }
  EXPECT_FALSE(fs::exists(dir / "rec" / "rgb.txt"));
  fs::remove(blocker);
  FakeSource source(fake);
  EXPECT_EQ(RecordSequence(source, *controller, dir / "rec").frames, 4);
  EXPECT_EQ(ReadSequence(dir / "rec").frames.size(), 4u);
}

// A camera that fails on its first grab (a device that stops responding).
class FailingSource : public FakeSource {
 public:
  using FakeSource::FakeSource;
  bool Grab(const ExposureRequest&, CapturedFrame*) override { throw Error("fake: the camera stopped responding"); }
};

TEST(RecordSequence, AStartThatFailsBeforeTheFirstFrameRemovesWhatItCreated) {
  TempDir dir;
  FakeSource::Options fake;
  fake.depth = true;
  fake.poses = true;
  const auto controller = MakeFixedController({});
  // A directory the capture creates (with its parent) is removed whole.
  {
    FailingSource source(fake);
    EXPECT_THAT(ErrorOf([&] { RecordSequence(source, *controller, dir / "new" / "rec/"); }),
                HasSubstr("stopped responding"));
  }
  EXPECT_FALSE(fs::exists(dir / "new"));
  // In a directory that existed, only the capture's own entries go; the others stay as they were.
  fs::create_directories(dir / "mine" / "notes");
  testing::WriteText(dir / "mine" / "notes" / "a.txt", "mine");
  testing::WriteText(dir / "mine" / "readme.txt", "mine");
  {
    FailingSource source(fake);
    EXPECT_THAT(ErrorOf([&] { RecordSequence(source, *controller, dir / "mine"); }), HasSubstr("stopped responding"));
  }
  EXPECT_EQ(testing::ListFiles(dir / "mine"), std::vector<std::string>{"readme.txt"});
  EXPECT_EQ(testing::ReadText(dir / "mine" / "notes" / "a.txt"), "mine");
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir / "mine")) ++entries;
  EXPECT_EQ(entries, 2u);  // notes/ and readme.txt: no camera.yaml, rgb/, depth/ or index files
  // A calibration stack likewise.
  {
    FailingSource source(fake);
    StackCaptureOptions stack;
    stack.settle_frames = 0;
    EXPECT_THAT(ErrorOf([&] { RecordStack(source, dir / "stack", stack); }), HasSubstr("stopped responding"));
  }
  EXPECT_FALSE(fs::exists(dir / "stack"));
}

TEST(RecordStack, CrfSweepIsGeometricAndReadable) {
  TempDir dir;
  FakeSource::Options fake;
  fake.min_exposure_ms = 0.2;
  fake.max_exposure_ms = 50.0;
  fake.level_per_ms = 4.0;
  FakeSource source(fake);
  StackCaptureOptions options;
  options.kind = StackKind::kCrf;
  options.min_exposure_ms = 0.05;  // clamped to 0.2
  options.max_exposure_ms = 200.0; // clamped to 50
  options.steps = 6;
  options.frames_per_step = 2;
  options.settle_frames = 1;
  const RecordResult result = RecordStack(source, dir / "stack", options);
  EXPECT_EQ(result.frames, 12);
  EXPECT_EQ(source.grabs(), 6 * (1 + 2));
  EXPECT_EQ(result.clamped_requests, 0);
  const ExposureStack stack = ReadExposureStack(dir / "stack");
  ASSERT_EQ(stack.images.size(), 12u);
  const double ratio = std::pow(50.0 / 0.2, 1.0 / 5.0);
  for (int step = 0; step < 6; ++step) {
    for (int k = 0; k < 2; ++k)
      EXPECT_NEAR(stack.images[2 * step + k].exposure_ms, 0.2 * std::pow(ratio, step), 1e-7 * std::pow(ratio, step));
  }
  EXPECT_NEAR(result.min_exposure_ms, 0.2, 1e-12);
  EXPECT_NEAR(result.max_exposure_ms, 50.0, 1e-9);
}

TEST(StackCaptureOptions, DurationCoversTheWholeCapture) {
  StackCaptureOptions options;
  options.steps = 6;
  options.frames_per_step = 2;
  options.settle_frames = 1;
  options.kind = StackKind::kCrf;
  EXPECT_DOUBLE_EQ(options.DurationS(10.0), (6 * (1 + 2) + 1) / 10.0);  // every step's frames, and one more
  options.kind = StackKind::kFlatField;
  EXPECT_DOUBLE_EQ(options.DurationS(10.0), (16 * (1 + 1) + 2) / 10.0);  // the exposure search, then the frames
  // A source that runs exactly that long records the whole capture.
  for (const StackKind kind : {StackKind::kCrf, StackKind::kFlatField}) {
    TempDir dir;
    options.kind = kind;
    FakeSource::Options fake;
    fake.num_frames = static_cast<int>(std::lround(options.DurationS(30.0) * 30.0));
    FakeSource source(fake);
    const RecordResult result = RecordStack(source, dir / "stack", options);
    EXPECT_EQ(result.frames, kind == StackKind::kCrf ? 12 : 2);
  }
}

TEST(RecordStack, SourceEndingEarlyLeavesAValidShorterStack) {
  TempDir dir;
  FakeSource::Options fake;
  fake.num_frames = 7;
  FakeSource source(fake);
  StackCaptureOptions options;
  options.steps = 5;
  options.frames_per_step = 2;
  options.settle_frames = 0;
  const RecordResult result = RecordStack(source, dir / "stack", options);
  EXPECT_EQ(result.frames, 7);
  EXPECT_EQ(ReadExposureStack(dir / "stack").images.size(), 7u);
}

TEST(RecordStack, FlatFieldSettlesThe99thPercentile) {
  TempDir dir;
  FakeSource::Options fake;
  fake.width = 64;
  fake.height = 48;
  fake.level_per_ms = 3.0;
  fake.min_exposure_ms = 0.05;
  fake.max_exposure_ms = 400.0;  // start at the geometric mean (~4.5 ms): p99 ~ 13
  FakeSource source(fake);
  StackCaptureOptions options;
  options.kind = StackKind::kFlatField;
  options.frames_per_step = 4;
  options.settle_frames = 1;
  options.flat_target_level = 200.0;
  const RecordResult result = RecordStack(source, dir / "flat", options);
  EXPECT_EQ(result.frames, 4);
  const auto frames = LoadFlatFieldFrames(dir / "flat");
  ASSERT_EQ(frames.size(), 4u);
  for (const FlatFieldFrame& frame : frames) {
    EXPECT_EQ(frame.exposure_ms, frames[0].exposure_ms);  // one fixed exposure
    cv::Mat green;
    cv::extractChannel(frame.rgb, green, 1);
    std::vector<unsigned char> values(green.begin<unsigned char>(), green.end<unsigned char>());
    std::sort(values.begin(), values.end());
    const double p99 = values[static_cast<std::size_t>(std::ceil(0.99 * values.size())) - 1];
    EXPECT_NEAR(p99, 200.0, 0.03 * 200.0 + 1.0);  // the settle tolerance, plus rounding to levels
  }
}

TEST(RecordStack, OptionsAreChecked) {
  StackCaptureOptions options;
  options.steps = 1;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("steps"));
  options = {};
  options.max_exposure_ms = 0.01;
  EXPECT_THAT(ErrorOf([&] { options.Check(); }), HasSubstr("max_exposure_ms"));
}

TEST(InterruptFlag, SigintSetsTheFlagAndASecondOneKills) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");  // the library may have started threads
  const std::atomic<bool>* flag = InstallInterruptFlag();
  ASSERT_NE(flag, nullptr);
  EXPECT_EQ(flag, InstallInterruptFlag());
  std::raise(SIGINT);
  EXPECT_TRUE(flag->load());
  EXPECT_EXIT(
      {
        InstallInterruptFlag();
        std::raise(SIGINT);
        std::raise(SIGINT);
        std::exit(0);
      },
      ::testing::KilledBySignal(SIGINT), "");
}

}  // namespace
}  // namespace hdrslam
