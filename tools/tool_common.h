// What every hdrslam-<tool> shares: -v/-q, --config, exit codes (0 ok, 1 failure, 2 usage), top-level catch.
#pragma once

#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace hdrslam {

struct ToolContext {
  int verbosity = 0;  // -q = -1, -v = 1, -vv = 2
};

// Adds -v/-q and --config (TOML/INI via CLI11, keys = long flag names) to `app`.
void AddCommonOptions(CLI::App& app, ToolContext& context);

// Parses argv, configures logging, calls run() and maps results and exceptions to exit codes.
// run() returns the exit code (0 or 1); hdrslam::Error and other exceptions become 1, CLI errors 2.
int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<int()>& run);

}  // namespace hdrslam
