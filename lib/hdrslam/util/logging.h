// Logging on stderr through spdlog, so stdout stays free for a tool's machine-readable output.
#pragma once

#include <spdlog/spdlog.h>

namespace hdrslam {

// verbosity: -1 quiet (warnings and errors), 0 info, 1 debug, >= 2 trace.
void ConfigureLogging(int verbosity);

}  // namespace hdrslam
