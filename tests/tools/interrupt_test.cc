// Interrupted runs (issue 19 item 11): SIGINT or SIGTERM during hdrslam-reconstruct still writes the consistent
// outputs of the frames done, says that they are partial and exits 130 / 143 (128 + the signal), so that scripts
// and Slurm see the interruption; during hdrslam-export it removes the partial output and exits 130 / 143.
// Each run is started in the background and signalled once its -v log shows it has done a few frames or views
// (polling, not a fixed sleep), on inputs far too long to finish first.
#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/trajectory.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunShellCommand;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

// Runs `tool` with -v `args` in the background, waits (up to 60 s) until its log holds `lines` lines matching
// the grep pattern `progress`, sends `signal_name` (INT or TERM) and returns the tool's exit status, with its log
// in *log.
int RunAndSignal(const std::string& tool, const std::string& args, const std::string& progress, int lines,
                 const std::string& signal_name, const fs::path& log_file, std::string* log) {
  // The log is created first: the background job's own redirection may come after the first poll.
  const std::string command =
      ": > " + Quote(log_file) + "; '" + (testing::ToolsDir() / ("hdrslam-" + tool)).string() + "' -v " + args +
      " > " + Quote(log_file) + " 2>&1 & pid=$!; i=0; while [ \"$(grep -c '" + progress + "' " + Quote(log_file) +
      ")\" -lt " + std::to_string(lines) + " ] && [ $i -lt 3000 ]; do sleep 0.02; i=$((i + 1)); done; kill -" +
      signal_name + " $pid; wait $pid; echo \"rc=$?\"";
  const auto run = RunShellCommand(command);
  *log = ReadText(log_file);
  const std::size_t at = run.output.rfind("rc=");
  return at == std::string::npos ? -1 : std::stoi(run.output.substr(at + 3));
}

// Entries of `dir` (recursively) whose names mark a partial or temporary output.
std::vector<std::string> Leftovers(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.find(".partial") != std::string::npos || name.find(".tmp") != std::string::npos)
      found.push_back(entry.path().string());
  }
  return found;
}

class InterruptedRun : public ::testing::Test {
 protected:
  // A 3000-frame sequence of one recorded frame repeated (a camera standing still): long enough never to finish
  // before the signal, and cheap to make.
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    WriteCameraYaml(*dir_ / "camera.yaml", testing::ScaledCamera(80, 60));
    const fs::path shot = *dir_ / "shot";
    const auto capture = RunToolCommand("capture", "-q --source synthetic:office --camera " +
                                                       Quote(*dir_ / "camera.yaml") +
                                                       " --duration 0.1 --fps 10 --texel 0.03 --controller fixed "
                                                       "--exposure 8 -o " + Quote(shot));
    ASSERT_EQ(capture.exit_code, 0) << capture.output;
    const fs::path seq = *dir_ / "seq";
    fs::create_directories(seq);
    fs::copy_file(shot / "camera.yaml", seq / "camera.yaml");
    fs::copy(shot / "truth", seq / "truth", fs::copy_options::recursive);  // the CRF and vignetting camera.yaml names
    fs::copy_file(shot / "rgb" / FirstName(shot / "rgb.txt"), seq / "rgb.png");
    fs::copy_file(shot / "depth" / FirstName(shot / "depth.txt"), seq / "depth.png");
    std::string rgb = "# timestamp filename\n", depth = rgb, exposure = "# timestamp exposure_ms gain\n";
    for (int k = 0; k < 3000; ++k) {
      const std::string stamp = fmt::format("{:.6f}", 1.0 + k / 30.0);
      rgb += stamp + " rgb.png\n";
      depth += stamp + " depth.png\n";
      exposure += stamp + " 8 1\n";
    }
    WriteText(seq / "rgb.txt", rgb);
    WriteText(seq / "depth.txt", depth);
    WriteText(seq / "exposure.txt", exposure);
  }
  static void TearDownTestSuite() { delete dir_; }

  // The file name of the first entry of an index file (rgb.txt, depth.txt) of a recording.
  static std::string FirstName(const fs::path& index) {
    std::istringstream lines(ReadText(index));
    for (std::string line; std::getline(lines, line);)
      if (!line.empty() && line[0] != '#') return fs::path(line.substr(line.find(' ') + 1)).filename().string();
    return {};
  }

  static TempDir* dir_;
};
TempDir* InterruptedRun::dir_ = nullptr;

TEST_F(InterruptedRun, ReconstructWritesTheFramesDoneAndExits128PlusTheSignal) {
  for (const auto& [signal_name, code, name] :
       {std::tuple<std::string, int, std::string>{"INT", 130, "SIGINT"}, {"TERM", 143, "SIGTERM"}}) {
    SCOPED_TRACE(name);
    const fs::path out = *dir_ / ("model_" + signal_name);
    std::string log;
    const int rc = RunAndSignal("reconstruct", "--threads 1 " + Quote(*dir_ / "seq") + " -o " + Quote(out),
                                "\\] frame [0-9]*:", 3, signal_name, *dir_ / ("reconstruct_" + signal_name + ".log"),
                                &log);
    EXPECT_EQ(rc, code) << log;
    EXPECT_NE(log.find("interrupted by " + name + ": the outputs in " + out.string() + " are partial"),
              std::string::npos) << log;
    // The outputs of the frames done, consistent with each other.
    ASSERT_TRUE(fs::is_regular_file(out / "model.ply")) << log;
    ASSERT_TRUE(fs::is_regular_file(out / "trajectory.txt")) << log;
    const nlohmann::json report = nlohmann::json::parse(ReadText(out / "report.json"));
    const nlohmann::json& summary = report.at("summary");
    EXPECT_TRUE(summary.at("interrupted").get<bool>());
    const int frames = summary.at("frames").get<int>();
    EXPECT_GE(frames, 3);
    EXPECT_LT(frames, 3000);
    EXPECT_EQ(static_cast<int>(report.at("frames").size()), frames);
    EXPECT_EQ(static_cast<int>(ReadTumTrajectory(out / "trajectory.txt").size()),
              summary.at("frames_fused").get<int>());
    EXPECT_GT(summary.at("surfels_written").get<int>(), 0);
    EXPECT_TRUE(Leftovers(dir_->path()).empty()) << Leftovers(dir_->path()).front();
  }
}

TEST_F(InterruptedRun, ExportRemovesItsPartialOutputAndExits128PlusTheSignal) {
  const fs::path model = *dir_ / "model";
  const auto reconstruct =
      RunToolCommand("reconstruct", "-q --max-frames 5 --all " + Quote(*dir_ / "seq") + " -o " + Quote(model));
  ASSERT_EQ(reconstruct.exit_code, 0) << reconstruct.output;
  for (const auto& [signal_name, code, name] :
       {std::tuple<std::string, int, std::string>{"INT", 130, "SIGINT"}, {"TERM", 143, "SIGTERM"}}) {
    SCOPED_TRACE(name);
    const fs::path parent = *dir_ / ("export_" + signal_name);
    fs::create_directories(parent);
    const fs::path out = parent / "views";
    std::string log;
    // 100000 orbit views: hours, were it not interrupted after the third.
    const int rc = RunAndSignal("export", "--threads 1 " + Quote(model / "model.ply") + " --orbit 100000 -o " +
                                    Quote(out), "\\] view [0-9]* written", 3, signal_name,
                                *dir_ / ("export_" + signal_name + ".log"), &log);
    EXPECT_EQ(rc, code) << log;
    EXPECT_NE(log.find("interrupted by " + name + "; nothing was written"), std::string::npos) << log;
    EXPECT_FALSE(fs::exists(out / "view_000.exr")) << log;
    EXPECT_TRUE(Leftovers(parent).empty()) << Leftovers(parent).front() << " was left behind\n" << log;
  }
}

}  // namespace
}  // namespace hdrslam
