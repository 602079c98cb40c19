// Shared test helpers: a fresh temporary directory per test, and running the built tools end to end.
#pragma once

#include <filesystem>
#include <memory>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/util/error.h"

namespace hdrslam::testing {

// A unique directory under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// `path` in single quotes, for RunToolCommand's argument strings (the test directories hold no quote).
std::string Quote(const std::filesystem::path& path);

// Runs tools/hdrslam-<tool> with `args` (a shell-quoted string) from the build tree.
CommandResult RunToolCommand(const std::string& tool, const std::string& args);
// Runs `command` with /bin/sh, stderr into stdout; exit_code -1 if a signal ended it.
CommandResult RunShellCommand(const std::string& command);

// Directory of the build's tools and of the source tree (set by CTest's environment).
std::filesystem::path ToolsDir();
std::filesystem::path SourceDir();

// The message of the hdrslam::Error that f() throws; a test failure (and "") if it throws none.
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected hdrslam::Error";
  return {};
}

// The warnings f() logs (spdlog's default logger, level warn and up); the previous logger is restored after.
template <typename F>
std::string WarningsOf(F&& f) {
  std::ostringstream stream;
  const auto previous = spdlog::default_logger();
  auto logger = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::ostream_sink_mt>(stream));
  logger->set_level(spdlog::level::warn);
  spdlog::set_default_logger(logger);
  f();
  spdlog::set_default_logger(previous);
  return stream.str();
}

// The default 640x480 camera (f = 525 px) scaled to `width` x `height` (smaller images keep tests fast); pixel
// centres stay consistent: c = size / 2 - 0.5.
CameraInfo ScaledCamera(int width, int height);

// `frames` poses evenly spread over the first 2 s of the scene's camera path (MakeCameraPath's defaults).
std::vector<Eigen::Isometry3d> ScenePathPoses(const Scene& scene, int frames);

// "FILE:LINE:", the prefix of a message that names a line of a file.
std::string Loc(const std::filesystem::path& file, int line);

void WriteText(const std::filesystem::path& path, const std::string& text);
std::string ReadText(const std::filesystem::path& path);
// Names of the regular files in `dir` (no directories), sorted.
std::vector<std::string> ListFiles(const std::filesystem::path& dir);

}  // namespace hdrslam::testing
