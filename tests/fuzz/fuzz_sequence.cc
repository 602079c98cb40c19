// Fuzz target: a sequence directory. The input holds rgb.txt, depth.txt, exposure.txt and groundtruth.txt
// separated by '%%' lines (fewer sections: the later files are absent); camera.yaml and the images are the
// fixture's. Read as a sequence and as an exposure stack directory.
#include "fuzz_support.h"
#include "hdrslam/io/sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto& dir = fuzz::FixtureDir();
  fuzz::WriteSections(dir, fuzz::SplitSections(data, size, 4),
                      {"rgb.txt", "depth.txt", "exposure.txt", "groundtruth.txt"});
  fuzz::Expect([&] { ReadSequence(dir); });
  fuzz::Expect([&] { ReadExposureStack(dir); });
  return 0;
}
