// Fuzz target: the vignetting reader (OpenEXR, radical's .vgn, TUM's vignette.png through OpenImageIO), read
// as it comes and resampled to an 8x6 colour image, as the tools ask for it.
#include "fuzz_support.h"
#include "hdrslam/radiometry/calibration_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("vignette.png", data, size);
  fuzz::Expect([&] { ReadVignetting(path); });
  fuzz::Expect([&] { ReadVignetting(path, cv::Size(8, 6)); });
  return 0;
}
