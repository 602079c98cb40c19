// How RunTool turns flags into usage errors: the checks every flag shares, and the tracing of an options error
// (a Check() message) back to the flag that causes it, "--flag VALUE: reason". Internal to hdrslam_tool_common.
#pragma once

#include <functional>
#include <map>
#include <string>

#include <CLI/CLI.hpp>

namespace hdrslam {

// Adds the checks every flag of `app` and its subcommands shares, by type: a number is finite and within float
// range (|x| <= 3.4e38), a text value (a path, a name) is not empty.
void AddSharedChecks(CLI::App& app);

// Each option's default as a string CLI11 can parse back (captured before parsing; empty where it has none).
std::map<CLI::Option*, std::string> CaptureDefaults(CLI::App& app);

// Runs check_options(); an hdrslam::Error it throws is traced to the flag whose default (from CaptureDefaults)
// makes it go away ("--flag VALUE: reason", returned) or, when no flag does, rethrown. "" when it passes.
std::string CheckOptions(CLI::App& app, const std::map<CLI::Option*, std::string>& defaults, int argc, char** argv,
                         const std::function<void()>& check_options);

}  // namespace hdrslam
