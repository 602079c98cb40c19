// Fuzz target: scene files (YAML); the fixture's mesh.ply lies beside the scene for mesh shapes.
#include "fuzz_support.h"
#include "hdrslam/sim/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteFile(fuzz::FixtureDir() / "scene.yaml",
                                    std::string_view(reinterpret_cast<const char*>(data), size));
  fuzz::Expect([&] { ReadSceneYaml(path); });
  return 0;
}
