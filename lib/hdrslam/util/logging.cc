#include "hdrslam/util/logging.h"

#include <spdlog/sinks/stdout_color_sinks.h>

namespace hdrslam {

void ConfigureLogging(int verbosity) {
  auto logger = spdlog::get("hdrslam");
  if (!logger) {
    logger = spdlog::stderr_color_mt("hdrslam");
    spdlog::set_default_logger(logger);
  }
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  spdlog::level::level_enum level = spdlog::level::info;
  if (verbosity < 0) level = spdlog::level::warn;
  if (verbosity == 1) level = spdlog::level::debug;
  if (verbosity >= 2) level = spdlog::level::trace;
  spdlog::set_level(level);
}

}  // namespace hdrslam
