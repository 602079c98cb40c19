// Device sources without devices: opening a camera that is not there is a clear hdrslam::Error, not a crash
// or a hang; without OpenNI2 the factory says hdrslam was built without it.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hdrslam/capture/sources.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;

TEST(OpenCVSource, MissingDeviceIsAClearError) {
  OpenCVSourceOptions options;
  options.index = 99;
  EXPECT_THAT(ErrorOf([&] { MakeOpenCVSource(options); }),
              ::testing::AllOf(HasSubstr("opencv:99"), HasSubstr("cannot open video device 99")));
  options.exposure_units_per_ms = 0.0;
  EXPECT_THAT(ErrorOf([&] { MakeOpenCVSource(options); }), HasSubstr("exposure_units_per_ms"));
}

TEST(OpenNI2Source, MissingDeviceOrMissingLibraryIsAClearError) {
  OpenNI2SourceOptions options;
  options.uri = "hdrslam-test://no-such-device";
  const std::string message = ErrorOf([&] { MakeOpenNI2Source(options); });
  if (HaveOpenNI2()) {
    EXPECT_THAT(message, HasSubstr("openni2:hdrslam-test://no-such-device"));
    EXPECT_THAT(message, ::testing::AnyOf(HasSubstr("Device::open failed"), HasSubstr("OpenNI::initialize failed")));
  } else {
    EXPECT_THAT(message, HasSubstr("built without OpenNI2"));
  }
  options.fps = 0.0;
  EXPECT_THAT(ErrorOf([&] { MakeOpenNI2Source(options); }), HasSubstr("fps"));
}

}  // namespace
}  // namespace hdrslam
