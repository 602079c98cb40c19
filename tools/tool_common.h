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

// Creates `directory` (and parents) unless it exists; an existing non-directory is an error naming it.
void PrepareOutputDirectory(const std::filesystem::path& directory);

// Parses argv, configures logging and the thread count (util/parallel.h), calls run() and maps results and
// exceptions to exit codes.
// run() returns the exit code (0 or 1); hdrslam::Error and other exceptions become 1, CLI errors 2.
// Every option of `app` and its subcommands also gets the checks all flags share: a number is finite and
// within float range (|x| <= 3.4e38), a text value (a path, a name) is not empty.
int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<int()>& run);

// The same, with check_options() run right after parsing, before run(): it fills and validates the options
// structs from the parsed flags (their Check()), touching no file. An hdrslam::Error it throws is a usage error
// (exit 2) named after the flag that causes it, "--flag VALUE: reason": each flag given is set back to its
// default in turn, and the first one whose default makes that error go away is named. check_options() must
// therefore be cheap and may run several times. An error no flag explains is an ordinary failure (exit 1).
int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<void()>& check_options,
            const std::function<int()>& run);

}  // namespace hdrslam
