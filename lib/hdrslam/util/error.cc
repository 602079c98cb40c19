#include "hdrslam/util/error.h"

namespace hdrslam {

std::string FormatLocation(const std::filesystem::path& file, int line, const std::string& message) {
  if (line > 0) return fmt::format("{}:{}: {}", file.string(), line, message);
  return fmt::format("{}: {}", file.string(), message);
}

void ThrowFileError(const std::filesystem::path& file, int line, const std::string& message) {
  throw Error(FormatLocation(file, line, message));
}

}  // namespace hdrslam
