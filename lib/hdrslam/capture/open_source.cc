// Source specs of the command line: KIND[:ARGUMENT], so that every tool names its camera the same way.
#include <charconv>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/capture/sources.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

std::unique_ptr<FrameSource> OpenSource(const std::string& spec, const SyntheticSourceOptions& synthetic_defaults) {
  const std::size_t colon = spec.find(':');
  const std::string kind = spec.substr(0, colon);
  const std::string argument = colon == std::string::npos ? "" : spec.substr(colon + 1);
  const bool has_argument = colon != std::string::npos;
  auto fail = [&](const std::string& why) {
    throw Error(fmt::format("source '{}': {} (expected synthetic[:SCENE], bracketed:DIR, openni2[:URI] or "
                            "opencv:INDEX)",
                            spec, why));
  };
  if (has_argument && argument.empty()) fail("nothing after ':'");
  if (kind == "synthetic") {
    SyntheticSourceOptions options = synthetic_defaults;
    if (has_argument) options.scene = argument;
    return MakeSyntheticSource(options);
  }
  if (kind == "bracketed") {
    if (!has_argument) fail("bracketed needs a directory");
    BracketedSourceOptions options;
    options.directory = argument;
    return MakeBracketedSource(options);
  }
  if (kind == "openni2") {
    OpenNI2SourceOptions options;
    options.uri = argument;
    options.width = synthetic_defaults.camera.camera.width;
    options.height = synthetic_defaults.camera.camera.height;
    return MakeOpenNI2Source(options);
  }
  if (kind == "opencv") {
    OpenCVSourceOptions options;
    if (has_argument) {
      const auto [end, error] = std::from_chars(argument.data(), argument.data() + argument.size(), options.index);
      if (error != std::errc() || end != argument.data() + argument.size() || options.index < 0)
        fail("the camera index must be a non-negative integer");
    }
    options.width = synthetic_defaults.camera.camera.width;
    options.height = synthetic_defaults.camera.camera.height;
    return MakeOpenCVSource(options);
  }
  fail("unknown kind '" + kind + "'");
  return nullptr;
}

}  // namespace hdrslam
