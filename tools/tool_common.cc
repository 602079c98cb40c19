#include "tool_common.h"

#include <cstdlib>

#include <spdlog/spdlog.h>

#include "hdrslam/util/error.h"
#include "hdrslam/util/interrupt.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/version.h"

namespace hdrslam {

void AddCommonOptions(CLI::App& app, ToolContext& context) {
  app.set_version_flag("--version", std::string("hdrslam ") + HDRSLAM_VERSION);
  app.set_config("--config", "", "Read options from a TOML/INI file (keys are the long flag names)");
  app.allow_config_extras(false);  // a mistyped key in a config file is a usage error, not silently ignored
  app.fallthrough();  // subcommands created after this accept -v/-q/--config too (CLI11 copies the setting)
  app.add_flag_function(
      "-v,--verbose", [&context](std::int64_t count) { context.verbosity = static_cast<int>(count); },
      "More log output on stderr (-v debug, -vv trace)");
  app.add_flag_function(
      "-q,--quiet", [&context](std::int64_t) { context.verbosity = -1; }, "Only warnings and errors on stderr");
  app.add_option("--threads", context.threads,
                 "Worker threads of the parallel loops and fits (0 = the environment variable HDRSLAM_THREADS if set, "
                 "else all cores; at most 4 x the cores, a larger count is capped with a warning); the outputs are "
                 "the same for any count, only the speed differs")
      ->capture_default_str()->check(CLI::Range(0, 4096));
  app.footer("Exit status: 0 success, 1 failure (bad input, failed fit), 2 usage error, 130/143 interrupted by "
             "SIGINT/SIGTERM (reconstruct: partial outputs written; export: nothing written; capture: Ctrl-C is its "
             "normal stop, 0).");
}

void PrepareOutputDirectory(const std::filesystem::path& directory) {
  std::error_code ec;
  if (std::filesystem::exists(directory, ec) && !std::filesystem::is_directory(directory, ec))
    ThrowFileError(directory, "exists and is not a directory");
  std::filesystem::create_directories(directory, ec);
  if (ec) ThrowFileError(directory, "cannot create the output directory: " + ec.message());
}

int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<int()>& run) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints help/version (code 0) or the usage error
    return code == 0 ? 0 : 2;
  }
  ConfigureLogging(context.verbosity);
  // An unusable HDRSLAM_THREADS is a usage error here (the library silently falls back to all cores).
  if (const char* env = std::getenv("HDRSLAM_THREADS"); env != nullptr && *env != '\0') {
    char* end = nullptr;
    const long value = std::strtol(env, &end, 10);
    if (*end != '\0' || value < 1 || value > 4096) {
      spdlog::error("HDRSLAM_THREADS='{}' must be a whole number of threads in [1, 4096] (or unset)", env);
      return 2;
    }
    if (context.threads == 0 && value > MaxThreadCount())
      spdlog::warn("HDRSLAM_THREADS={} is above the maximum of {} threads (4 x the hardware concurrency); using {}",
                   value, MaxThreadCount(), MaxThreadCount());
  }
  if (SetDefaultThreadCount(context.threads) < context.threads)
    spdlog::warn("--threads {} is above the maximum of {} threads (4 x the hardware concurrency); using {}",
                 context.threads, MaxThreadCount(), MaxThreadCount());
  try {
    return run();
  } catch (const CLI::Error& e) {  // a usage error only found after parsing (e.g. two flags that conflict)
    spdlog::error("{}: {}", e.get_name(), e.what());
    return 2;
  } catch (const Interrupted& e) {  // a run that stops at SIGINT/SIGTERM and keeps nothing (export)
    spdlog::warn("{}; nothing was written", e.what());
    return InterruptExitCode(e.signal());
  } catch (const Error& e) {
    spdlog::error("{}", e.what());
  } catch (const std::exception& e) {
    spdlog::error("unexpected failure: {}", e.what());
  }
  return 1;
}

}  // namespace hdrslam
