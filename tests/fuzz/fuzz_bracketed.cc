// Fuzz target: a bracketed directory. The input holds brackets.txt, depth.txt and groundtruth.txt separated by
// '%%' lines (fewer sections: the later files are absent); camera.yaml and the images are the fixture's.
#include "fuzz_support.h"
#include "hdrslam/io/sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto& dir = fuzz::FixtureDir();
  fuzz::WriteSections(dir, fuzz::SplitSections(data, size, 3), {"brackets.txt", "depth.txt", "groundtruth.txt"});
  fuzz::Expect([&] { ReadBracketed(dir); });
  return 0;
}
