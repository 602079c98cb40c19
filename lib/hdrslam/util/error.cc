#include "hdrslam/util/error.h"

#include "hdrslam/util/atomic_file.h"

namespace hdrslam {

std::string FormatLocation(const std::filesystem::path& file, int line, const std::string& message) {
  if (line > 0) return fmt::format("{}:{}: {}", file.string(), line, message);
  return fmt::format("{}: {}", file.string(), message);
}

void ThrowFileError(const std::filesystem::path& file, int line, const std::string& message) {
  // A writer given a temporary (AtomicOutputs, nested atomic writes) still names the output.
  throw Error(FormatLocation(OutputNamed(file), line, message));
}

}  // namespace hdrslam
