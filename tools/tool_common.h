// What every hdrslam-<tool> shares: -v/-q, --config, exit codes (0 ok, 1 failure, 2 usage), top-level catch.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

#include "hdrslam/util/error.h"

namespace hdrslam {

struct ToolContext {
  int verbosity = 0;  // -q = -1, -v = 1, -vv = 2
  int threads = 0;    // --threads; 0 = HDRSLAM_THREADS, else all cores
};

// Adds -v/-q, --threads and --config (TOML/INI via CLI11, keys = long flag names) to `app`.
void AddCommonOptions(CLI::App& app, ToolContext& context);

// Runs f() and returns its result. An hdrslam::Error whose message does not already name `input` is
// rethrown as "INPUT: message", so library errors (which know no file names) still name the culprit.
template <typename F>
decltype(auto) NamingInput(const std::filesystem::path& input, F&& f) {
  try {
    return f();
  } catch (const Error& e) {
    const std::string message = e.what();
    if (message.find(input.string()) != std::string::npos) throw;
    ThrowFileError(input, message);
  }
}

// Creates `directory` (and parents) unless it exists; an existing non-directory is an error naming it.
void PrepareOutputDirectory(const std::filesystem::path& directory);

// Parses argv, configures logging and the thread count (util/parallel.h), calls run() and maps results and
// exceptions to exit codes.
// run() returns the exit code (0 or 1); hdrslam::Error and other exceptions become 1, CLI errors 2.
int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<int()>& run);

}  // namespace hdrslam
