// Fuzz target: camera.yaml (YAML as OpenCV FileStorage writes it).
#include "fuzz_support.h"
#include "hdrslam/io/camera.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("camera.yaml", data, size);
  fuzz::Expect([&] { ReadCameraYaml(path); });
  return 0;
}
