// Controllers on a linear fake camera: auto exposure converges into its dead band, damping gives monotone
// convergence, saturated starts recover, gain only beyond the exposure cap; the fixed controller stays fixed.
#include "hdrslam/capture/controller.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "fake_source.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::FakeSource;

// Runs `frames` frames of the control loop; returns the frames' metrics (mean green, border included: the
// 1-pixel ring changes the mean of this ramp by well under a level).
struct LoopRun {
  std::vector<double> metric;
  std::vector<CapturedFrame> frames;
};
LoopRun Loop(FakeSource& source, ExposureController& controller, int frames) {
  LoopRun run;
  ExposureRequest request = controller.Initial(source.info());
  for (int i = 0; i < frames; ++i) {
    CapturedFrame frame;
    EXPECT_TRUE(source.Grab(ClampRequest(request, source.info()), &frame));
    run.metric.push_back(testing::MeanGreen(frame.rgb));
    run.frames.push_back(frame);
    request = controller.Next(frame, source.info());
  }
  return run;
}

double LogError(double target, double metric) { return std::abs(std::log(target / metric)); }

TEST(AutoController, ConvergesIntoTheDeadBand) {
  FakeSource::Options fake;
  fake.level_per_ms = 2.0;  // 10 ms: mean about 13, far below the target
  FakeSource source(fake);
  AutoControllerOptions options;
  options.max_exposure_ms = 100.0;
  const auto controller = MakeAutoController(options);
  const LoopRun run = Loop(source, *controller, 25);
  // Damping 0.5 halves the log error per frame: from log(110/13) ~ 2.1, max_step 1 first, then halving:
  // below the dead band (0.04) in about 8 frames. Allow 12, then it must stay there (plus rounding slack).
  for (int i = 12; i < 25; ++i)
    EXPECT_LT(LogError(options.target_level, run.metric[i]), options.dead_band + 0.01) << "frame " << i;
  // Once inside the dead band, the exposure no longer changes.
  EXPECT_DOUBLE_EQ(run.frames[23].exposure_ms, run.frames[24].exposure_ms);
}

TEST(AutoController, DampedConvergenceIsMonotoneWithoutOvershoot) {
  for (const double damping : {0.2, 0.5}) {
    for (const double level_per_ms : {3.0, 60.0}) {  // from below (mean ~20) and from above (mean ~195)
      FakeSource::Options fake;
      fake.level_per_ms = level_per_ms;
      FakeSource source(fake);
      AutoControllerOptions options;
      options.damping = damping;
      options.max_exposure_ms = 100.0;
      options.initial_exposure_ms = level_per_ms > 10 ? 5.0 : 10.0;
      const auto controller = MakeAutoController(options);
      const LoopRun run = Loop(source, *controller, 30);
      const double sign = run.metric[0] < options.target_level ? 1.0 : -1.0;
      for (std::size_t i = 1; i < run.metric.size(); ++i) {
        // Rounding to levels: allow half a level against the direction of travel.
        EXPECT_GE(sign * (run.metric[i] - run.metric[i - 1]), -0.5) << "damping " << damping << " frame " << i;
        EXPECT_LE(sign * (run.metric[i] - options.target_level), options.target_level * 0.01)
            << "overshoot, damping " << damping << " frame " << i;
      }
      EXPECT_LT(LogError(options.target_level, run.metric.back()), options.dead_band + 0.01);
    }
  }
}

TEST(AutoController, RecoversFromASaturatedStart) {
  FakeSource::Options fake;
  fake.level_per_ms = 50.0;  // 30 ms: every pixel saturates
  FakeSource source(fake);
  AutoControllerOptions options;
  options.initial_exposure_ms = 30.0;
  const auto controller = MakeAutoController(options);
  const LoopRun run = Loop(source, *controller, 30);
  EXPECT_EQ(run.metric[0], 255.0);
  // A saturated frame asks for at most half the exposure, whatever the damping.
  EXPECT_LE(run.frames[1].exposure_ms, 0.5 * run.frames[0].exposure_ms + 1e-12);
  EXPECT_LT(LogError(options.target_level, run.metric.back()), options.dead_band + 0.01);
  EXPECT_LT(run.metric[12], 250.0);
}

TEST(AutoController, GainRisesOnlyAtTheExposureCapAndFallsFirst) {
  FakeSource::Options fake;
  fake.level_per_ms = 0.5;  // 33 ms at gain 1: mean ~11; needs gain ~10 -> max_gain 8 limits it
  fake.max_gain = 8.0;
  FakeSource source(fake);
  AutoControllerOptions options;  // max_exposure_ms 33 below the source's 100
  const auto controller = MakeAutoController(options);
  LoopRun run = Loop(source, *controller, 30);
  bool used_gain = false;
  for (const CapturedFrame& frame : run.frames) {
    if (frame.gain > 1.0) {
      used_gain = true;
      EXPECT_DOUBLE_EQ(frame.exposure_ms, options.max_exposure_ms);
    }
    EXPECT_LE(frame.exposure_ms, options.max_exposure_ms);
  }
  EXPECT_TRUE(used_gain);
  EXPECT_NEAR(run.frames.back().gain, 8.0, 1e-9);  // needs ~10, limited by the source

  // The scene brightens 20x (the target then needs ~17 ms at gain 1): gain comes down before the exposure.
  source.set_level_per_ms(10.0);
  ExposureRequest request = controller->Next(run.frames.back(), source.info());
  double previous_gain = run.frames.back().gain;
  bool exposure_dropped = false;
  for (int i = 0; i < 30; ++i) {
    CapturedFrame frame;
    ASSERT_TRUE(source.Grab(ClampRequest(request, source.info()), &frame));
    if (frame.exposure_ms < options.max_exposure_ms) {
      exposure_dropped = true;
      EXPECT_DOUBLE_EQ(frame.gain, 1.0) << "exposure went down while gain was still above 1";
    }
    EXPECT_LE(frame.gain, previous_gain + 1e-12);
    previous_gain = frame.gain;
    request = controller->Next(frame, source.info());
  }
  EXPECT_DOUBLE_EQ(previous_gain, 1.0);
  EXPECT_TRUE(exposure_dropped);
}

TEST(AutoController, MedianMeteringConverges) {
  FakeSource::Options fake;
  fake.level_per_ms = 3.0;
  FakeSource source(fake);
  AutoControllerOptions options;
  options.metering = MeteringMode::kMedian;
  options.target_level = 90.0;
  options.max_exposure_ms = 100.0;  // 90 needs ~46 ms
  const auto controller = MakeAutoController(options);
  const LoopRun run = Loop(source, *controller, 25);
  cv::Mat green;
  cv::extractChannel(run.frames.back().rgb, green, 1);
  std::vector<unsigned char> values(green.begin<unsigned char>(), green.end<unsigned char>());
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  EXPECT_LT(LogError(options.target_level, values[values.size() / 2]), options.dead_band + 0.02);
}

TEST(FixedController, AlwaysAsksTheSame) {
  FakeSource source(FakeSource::Options{});
  FixedControllerOptions options;
  options.exposure_ms = 7.5;
  options.gain = 2.0;
  const auto controller = MakeFixedController(options);
  const LoopRun run = Loop(source, *controller, 5);
  for (const ExposureRequest& request : source.received()) {
    EXPECT_EQ(request.exposure_ms, 7.5);
    EXPECT_EQ(request.gain, 1.0);  // clamped by the source's max_gain 1 in Loop
  }
  EXPECT_EQ(controller->Next(run.frames.back(), source.info()).gain, 2.0);
  EXPECT_EQ(controller->name(), "fixed");
}

TEST(Controllers, OptionsAndMeteringNames) {
  EXPECT_STREQ(ToString(MeteringMode::kMedian), "median");
  EXPECT_EQ(MeteringModeFromString("mean"), MeteringMode::kMean);
  EXPECT_THAT(ErrorOf([] { MeteringModeFromString("spot"); }), HasSubstr("'spot'"));
  AutoControllerOptions bad;
  bad.damping = 0.0;
  EXPECT_THAT(ErrorOf([&] { MakeAutoController(bad); }), HasSubstr("damping"));
  bad = {};
  bad.target_level = 300.0;
  EXPECT_THAT(ErrorOf([&] { bad.Check(); }), HasSubstr("target_level"));
  FixedControllerOptions fixed;
  fixed.exposure_ms = -1.0;
  EXPECT_THAT(ErrorOf([&] { MakeFixedController(fixed); }), HasSubstr("exposure_ms"));
}

}  // namespace
}  // namespace hdrslam

namespace hdrslam {
namespace {

TEST(ScheduleController, CyclesItsExposuresAndChecksThem) {
  ScheduleControllerOptions options;
  options.exposures_ms = {2.0, 8.0, 32.0};
  options.gain = 2.0;
  auto controller = MakeScheduleController(options);
  const SourceInfo info;
  CapturedFrame frame;
  std::vector<double> seen = {controller->Initial(info).exposure_ms};
  for (int i = 0; i < 6; ++i) {
    const ExposureRequest request = controller->Next(frame, info);
    EXPECT_EQ(request.gain, 2.0);
    seen.push_back(request.exposure_ms);
  }
  EXPECT_EQ(seen, (std::vector<double>{2, 8, 32, 2, 8, 32, 2}));
  options.exposures_ms = {4.0, -1.0};
  EXPECT_NE(testing::ErrorOf([&] { MakeScheduleController(options); }).find("-1"), std::string::npos);
  options.exposures_ms.clear();
  EXPECT_NE(testing::ErrorOf([&] { MakeScheduleController(options); }).find("empty"), std::string::npos);
}

}  // namespace
}  // namespace hdrslam
