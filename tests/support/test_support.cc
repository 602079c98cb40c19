#include "support/test_support.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/wait.h>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/sim/camera_path.h"

namespace hdrslam::testing {
namespace fs = std::filesystem;

TempDir::TempDir() {
  std::random_device device;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "hdrslam";
  std::replace(name.begin(), name.end(), '/', '_');
  // fmt rather than operator+: GCC 12 reports a false -Wrestrict on string concatenation at -O3.
  path_ = fs::temp_directory_path() / fmt::format("hdrslam-{}-{}-{}", name, ::getpid(), device() % 100000);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  if (std::getenv("HDRSLAM_KEEP_TEST_FILES") == nullptr) fs::remove_all(path_, ec);
}

fs::path ToolsDir() {
  const char* dir = std::getenv("HDRSLAM_TOOLS_DIR");
  return dir ? fs::path(dir) : fs::path("tools");
}

fs::path SourceDir() {
  const char* dir = std::getenv("HDRSLAM_SOURCE_DIR");
  return dir ? fs::path(dir) : fs::path(".");
}

std::string Quote(const std::filesystem::path& path) { return "'" + path.string() + "'"; }

CommandResult RunToolCommand(const std::string& tool, const std::string& args) {
  return RunCommand(fmt::format("'{}' {}", (ToolsDir() / ("hdrslam-" + tool)).string(), args));
}

CommandResult RunCommand(const std::string& command_line) {
  const std::string command = command_line + " 2>&1";
  CommandResult result;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return result;
  std::array<char, 4096> buffer{};
  std::size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::vector<Eigen::Isometry3d> ScenePathPoses(const Scene& scene, int frames) {
  PathOptions path_options;
  path_options.duration_s = 2.0;
  const Trajectory path = MakeCameraPath(scene.description().path, path_options);
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < frames; ++i) poses.push_back(path.At(path.start_time() + 2.0 * i / frames));
  return poses;
}

std::string Loc(const fs::path& file, int line) { return fmt::format("{}:{}:", file.string(), line); }

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

std::vector<std::string> ListFiles(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_regular_file()) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

CameraInfo ScaledCamera(int width, int height) {
  CameraInfo camera;
  const double scale = width / 640.0;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = 525.0 * scale;
  camera.cx = width / 2.0 - 0.5;
  camera.cy = height / 2.0 - 0.5;
  return camera;
}

}  // namespace hdrslam::testing
