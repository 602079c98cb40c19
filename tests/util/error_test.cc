// RethrowNamingFile's three rules: which errors get the file's name, which pass unchanged.
#include "hdrslam/util/error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <new>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "support/test_support.h"

namespace hdrslam {
namespace {

using ::testing::HasSubstr;
using testing::ErrorOf;

TEST(RethrowNamingFile, ReturnsTheResultAndPrefixesErrorsThatDoNotNameTheFile) {
  EXPECT_EQ(RethrowNamingFile("in.png", [] { return 42; }), 42);
  RethrowNamingFile("in.png", [] {});  // void works too
  EXPECT_EQ(ErrorOf([] { RethrowNamingFile("in.png", []() -> int { throw Error("bad pixel"); }); }),
            "in.png: bad pixel");
  // A message that names the file already is passed on unchanged.
  EXPECT_EQ(ErrorOf([] { RethrowNamingFile("in.png", []() -> int { throw Error("in.png:3: bad line"); }); }),
            "in.png:3: bad line");
  // Other exceptions are not hdrslam's messages: they pass through untouched.
  EXPECT_THROW(RethrowNamingFile("in.png", []() -> int { throw std::logic_error("x"); }), std::logic_error);
}

TEST(RethrowNamingFile, AllocationFailuresNameTheFile) {
  EXPECT_THAT(ErrorOf([] { RethrowNamingFile("big.exr", []() -> int { throw std::bad_alloc(); }); }),
              HasSubstr("big.exr: out of memory while processing ("));
  const cv::Exception no_memory(cv::Error::StsNoMem, "Failed to allocate 99 bytes", "f", "file.cpp", 1);
  EXPECT_THAT(ErrorOf([&] { RethrowNamingFile("big.exr", [&]() -> int { throw no_memory; }); }),
              HasSubstr("big.exr: out of memory while processing (OpenCV: Failed to allocate 99 bytes)"));
  // Any other OpenCV error is rethrown as it is.
  const cv::Exception other(cv::Error::StsBadArg, "bad argument", "f", "file.cpp", 1);
  EXPECT_THROW(RethrowNamingFile("big.exr", [&]() -> int { throw other; }), cv::Exception);
}

TEST(RethrowNamingFile, AllocationFailuresOnlyLeavesErrorsAsTheyAre) {
  const auto naming = FileNaming::kAllocationFailures;
  EXPECT_EQ(ErrorOf([&] { RethrowNamingFile("big.exr", []() -> int { throw Error("bad"); }, naming); }), "bad");
  EXPECT_THAT(ErrorOf([&] { RethrowNamingFile("big.exr", []() -> int { throw std::bad_alloc(); }, naming); }),
              HasSubstr("big.exr: out of memory while processing ("));
}

TEST(RethrowNamingFile, EveryErrorPrefixesEvenANamedMessageAndTakesAPrefix) {
  const auto naming = FileNaming::kEveryError;
  EXPECT_EQ(ErrorOf([&] { RethrowNamingFile("a.yaml", [] { throw Error("a.yaml is odd"); }, naming); }),
            "a.yaml: a.yaml is odd");
  EXPECT_EQ(ErrorOf([&] { RethrowNamingFile("a.yaml", [] { throw Error("bad"); }, naming, "refusing to write: "); }),
            "a.yaml: refusing to write: bad");
  // Allocation failures pass unchanged.
  EXPECT_THROW(RethrowNamingFile("a.yaml", [] { throw std::bad_alloc(); }, naming), std::bad_alloc);
}

}  // namespace
}  // namespace hdrslam
