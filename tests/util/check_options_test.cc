#include "hdrslam/util/check_options.h"

#include <limits>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace hdrslam {
namespace {

struct TestOptions {
  double radius_m = 1.0;
  double min_exposure_ms = 2.0;
  double max_exposure_ms = 10.0;
  int num_threads = 0;
  float fraction = 0.25f;
  int level = 5;

  bool Check() const {
    HDRSLAM_CHECK_OPTION_FINITE_GT(TestOptions, radius_m, 0);
    HDRSLAM_CHECK_OPTION_GE(TestOptions, max_exposure_ms, min_exposure_ms);
    HDRSLAM_CHECK_OPTION_GE(TestOptions, num_threads, 0, "0 = all cores");
    HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(TestOptions, fraction, 0, 0.5);
    HDRSLAM_CHECK_OPTION_IN(TestOptions, level, 1, 8);
    return true;
  }
};

std::string Message(const TestOptions& options) {
  try {
    options.Check();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(CheckOptionsTest, OneMessageShapeForEveryBound) {
  TestOptions options;
  EXPECT_EQ(Message(options), "");
  options.radius_m = -1;
  EXPECT_EQ(Message(options), "TestOptions.radius_m = -1 must be > 0");
  options = {.num_threads = -2};
  EXPECT_EQ(Message(options), "TestOptions.num_threads = -2 must be >= 0 (0 = all cores)");
  options = {.fraction = 0.5f};
  EXPECT_EQ(Message(options), "TestOptions.fraction = 0.5 must lie in [0, 0.5)");
  options = {.level = 9};
  EXPECT_EQ(Message(options), "TestOptions.level = 9 must lie in [1, 8]");
}

TEST(CheckOptionsTest, ABoundNamingAFieldShowsItsValue) {
  TestOptions options{.min_exposure_ms = 20};
  EXPECT_EQ(Message(options), "TestOptions.max_exposure_ms = 10 must be >= min_exposure_ms = 20");
}

TEST(CheckOptionsTest, NaNAlwaysFails) {
  EXPECT_EQ(Message({.radius_m = kNaN}), "TestOptions.radius_m = nan must be > 0");
  EXPECT_EQ(Message({.max_exposure_ms = kNaN}), "TestOptions.max_exposure_ms = nan must be >= min_exposure_ms = 2");
  EXPECT_EQ(Message({.fraction = std::numeric_limits<float>::quiet_NaN()}),
            "TestOptions.fraction = nan must lie in [0, 0.5)");
  const double value = kNaN;
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_LT(Local, value, 1), Error);
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_LE(Local, value, 1), Error);
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_IN_OPEN(Local, value, 0, 1), Error);
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(Local, value, 0, 1), Error);
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_FINITE(Local, value), Error);
}

TEST(CheckOptionsTest, InfinityPassesOnlyThePlainComparisons) {
  const double value = kInf;
  EXPECT_NO_THROW(HDRSLAM_CHECK_OPTION_GT(Local, value, 0));  // an upper limit of inf: no limit
  EXPECT_EQ(Message({.radius_m = kInf}), "TestOptions.radius_m = inf must be > 0");
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_IN(Local, value, 0, 1e300), Error);
  try {
    HDRSLAM_CHECK_OPTION_FINITE(Local, value, "a time");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "Local.value = inf must be finite (a time)");
  }
}

TEST(CheckOptionsTest, OpenAndClosedEnds) {
  const double zero = 0.0, one = 1.0;
  EXPECT_NO_THROW(HDRSLAM_CHECK_OPTION_IN(Local, zero, 0, 1));
  EXPECT_NO_THROW(HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(Local, zero, 0, 1));
  EXPECT_NO_THROW(HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(Local, one, 0, 1));
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(Local, zero, 0, 1), Error);
  EXPECT_THROW(HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(Local, one, 0, 1), Error);
  try {
    HDRSLAM_CHECK_OPTION_IN_OPEN(Local, one, -1, 1);
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "Local.one = 1 must lie in (-1, 1)");
  }
  try {
    HDRSLAM_CHECK_OPTION_LE(Local, one, zero);
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "Local.one = 1 must be <= zero = 0");
  }
}

}  // namespace
}  // namespace hdrslam
