// Fuzz target: the CRF reader (our text format, TUM pcalib.txt, radical's binary .crf).
#include "fuzz_support.h"
#include "hdrslam/radiometry/calibration_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("response.crf", data, size);
  fuzz::Expect([&] { ReadInverseResponse(path); });
  return 0;
}
