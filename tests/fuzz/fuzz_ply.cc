// Fuzz target: the PLY mesh reader (ascii and binary_little_endian).
#include "fuzz_support.h"
#include "hdrslam/io/ply.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("mesh.ply", data, size);
  fuzz::Expect([&] { ReadPlyMesh(path); });
  return 0;
}
