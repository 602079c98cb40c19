// Fuzz target: TUM trajectory files.
#include "fuzz_support.h"
#include "hdrslam/io/trajectory.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("groundtruth.txt", data, size);
  fuzz::Expect([&] { ReadTumTrajectory(path); });
  return 0;
}
