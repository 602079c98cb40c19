// Fuzz target: ElasticFusion .klg logs at 8x6 (the seeds' resolution): the header walk at open, then every
// frame's zlib depth and raw or JPEG colour.
#include "fuzz_support.h"
#include "hdrslam/io/klg.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hdrslam;
  const auto path = fuzz::WriteInput("log.klg", data, size);
  KlgOptions options;
  options.width = 8;
  options.height = 6;
  fuzz::Expect([&] {
    KlgReader reader(path, options);
    KlgFrame frame;
    while (reader.Next(&frame)) {
    }
  });
  return 0;
}
