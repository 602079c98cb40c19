// Fuzz target: the mesh PLY reader of hdrslam-export mesh's mesh.ply (docs/formats.md "Mesh PLY").
#include "fuzz_support.h"
#include "hdrslam/io/mesh_ply.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("mesh.ply", data, size);
  fuzz::Expect([&] { ReadColouredMeshPly(path); });
  return 0;
}
