#include "hdrslam/util/provenance.h"

#include <cstdlib>

namespace hdrslam {

std::time_t ProvenanceTime() {
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH"); epoch != nullptr && *epoch != '\0') {
    char* end = nullptr;
    const long long seconds = std::strtoll(epoch, &end, 10);
    if (*end == '\0' && seconds >= 0) return static_cast<std::time_t>(seconds);
  }
  return std::time(nullptr);
}

std::string FormatProvenanceTime(const char* format) {
  const std::time_t time = ProvenanceTime();
  std::tm utc{};
  gmtime_r(&time, &utc);
  char text[64];
  const std::size_t n = std::strftime(text, sizeof(text), format, &utc);
  return std::string(text, n);
}

}  // namespace hdrslam
