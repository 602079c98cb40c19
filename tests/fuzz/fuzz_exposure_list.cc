// Fuzz target: exposure-stack list files (`path exposure_ms` lines), beside the fixture images.
#include "fuzz_support.h"
#include "hdrslam/io/sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteFile(fuzz::FixtureDir() / "stack.txt",
                                    std::string_view(reinterpret_cast<const char*>(data), size));
  fuzz::Expect([&] { ReadExposureStack(path); });
  return 0;
}
