// Crash safety (issue 7): hdrslam-reconstruct --overwrite and hdrslam-export --overwrite are killed with SIGKILL at
// pseudo-random points of their run (fixed seed, spread over a run's measured duration). After every kill the
// output directory must hold the complete previous outputs or the complete new ones, every file parsing, never a
// torn file or a mix; the stale OUTDIR.partial a kill leaves must not stop the next run.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <random>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/ply.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/surfel_ply.h"
#include "support/test_support.h"

extern char** environ;

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using testing::ListFiles;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;

// Starts tools/hdrslam-<tool> with `args` (no shell, output discarded); returns its pid.
pid_t Spawn(const std::string& tool, const std::vector<std::string>& args) {
  const std::string program = (testing::ToolsDir() / ("hdrslam-" + tool)).string();
  std::vector<char*> argv{const_cast<char*>(program.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const int error = posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  EXPECT_EQ(error, 0) << program;
  return pid;
}

// Runs to the end; returns the exit status and the wall time.
std::pair<int, double> RunToEnd(const std::string& tool, const std::vector<std::string>& args) {
  const auto start = Clock::now();
  const pid_t pid = Spawn(tool, args);
  int status = 0;
  waitpid(pid, &status, 0);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, std::chrono::duration<double>(Clock::now() - start).count()};
}

// Starts the tool, kills it with SIGKILL after `delay_s` (or lets it finish first); true if the kill hit it.
bool RunAndKill(const std::string& tool, const std::vector<std::string>& args, double delay_s) {
  const pid_t pid = Spawn(tool, args);
  const auto deadline = Clock::now() + std::chrono::duration<double>(delay_s);
  int status = 0;
  while (Clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) return false;  // finished before the kill
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
}

// The kill times: `n` points spread over [0.05, 1.05] x the run's duration (stratified, one per slot, jittered
// with a fixed seed), so the start, the frame loop, the writes and the final renames all get hit.
std::vector<double> KillTimes(int n, double duration_s, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(0.0, 1.0);
  std::vector<double> times;
  for (int k = 0; k < n; ++k) times.push_back(duration_s * (0.05 + (k + jitter(rng)) / n));
  std::shuffle(times.begin(), times.end(), rng);
  return times;
}

nlohmann::json ReadJson(const fs::path& path) { return nlohmann::json::parse(ReadText(path)); }

// OUTDIR of hdrslam-reconstruct is complete and self-consistent: the three files, each parsing, and agreeing with
// each other. Returns the number of frames its report says it processed.
int CheckReconstruction(const fs::path& out) {
  EXPECT_TRUE(fs::is_directory(out)) << out << " is missing";
  if (!fs::is_directory(out)) return -1;
  EXPECT_EQ(ListFiles(out), (std::vector<std::string>{"model.ply", "report.json", "trajectory.txt"}));
  try {
    const nlohmann::json report = ReadJson(out / "report.json");
    const SurfelPlyData model = ReadSurfelPly(out / "model.ply");
    const std::vector<StampedPose> trajectory = ReadTumTrajectory(out / "trajectory.txt");
    EXPECT_EQ(model.size(), report["summary"]["surfels_written"].get<std::size_t>());
    EXPECT_EQ(trajectory.size(), report["summary"]["frames_fused"].get<std::size_t>());
    return report["summary"]["frames"].get<int>();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "torn output in " << out << ": " << e.what();
    return -1;
  }
}

// No temporary, moved-aside or partial directory of a finished run is left beside or inside `out`.
void ExpectNoLeftovers(const fs::path& out) {
  for (const auto& entry : fs::directory_iterator(out.parent_path())) {
    const std::string name = entry.path().filename().string();
    EXPECT_TRUE(name.find(".partial") == std::string::npos && name.find(".replaced-") == std::string::npos &&
                name.find(".tmp") == std::string::npos)
        << entry.path();
  }
}

fs::path RecordSequence(const TempDir& dir) {
  WriteCameraYaml(dir / "camera.yaml", testing::ScaledCamera(160, 120));
  const auto run = RunToolCommand("capture", "-q --source synthetic:office --camera " + Quote(dir / "camera.yaml") +
                                                 " --duration 1.5 --fps 20 --texel 0.03 --controller fixed "
                                                 "--exposure 8 -o " + Quote(dir / "seq"));
  EXPECT_EQ(run.exit_code, 0) << run.output;
  return dir / "seq";
}

TEST(CrashSafety, KilledReconstructLeavesThePreviousOrTheNewOutput) {
  TempDir dir;
  const fs::path seq = RecordSequence(dir);  // 31 frames
  const std::string out = (dir / "out").string();
  // Two generations told apart by their frame count: the previous output has 12 frames, the new one 31.
  auto args = [&](int frames) {
    return std::vector<std::string>{"-q", seq.string(), "-o", out, "--overwrite", "--max-frames",
                                    std::to_string(frames)};
  };
  ASSERT_EQ(RunToEnd("reconstruct", args(12)).first, 0);
  const auto [status, duration_s] = RunToEnd("reconstruct", args(31));
  ASSERT_EQ(status, 0);
  ASSERT_EQ(CheckReconstruction(out), 31);
  int kills = 0;
  int previous = 31;
  const std::vector<double> times = KillTimes(8, duration_s, 20261218);
  for (std::size_t k = 0; k < times.size(); ++k) {
    const int frames = k % 2 == 0 ? 12 : 31;  // alternate, so every kill has a different previous output
    SCOPED_TRACE(fmt::format("kill {} at {:.3f} s of {:.3f} s, {} over {} frames", k, times[k], duration_s, frames,
                             previous));
    kills += RunAndKill("reconstruct", args(frames), times[k]);
    const int found = CheckReconstruction(out);
    EXPECT_TRUE(found == previous || found == frames) << found;
    previous = found;
  }
  EXPECT_GE(kills, 4);  // most kill times fall inside the run
  // A stale out.partial (or a half-removed previous output) from the kills does not stop a normal run.
  ASSERT_EQ(RunToEnd("reconstruct", args(12)).first, 0);
  EXPECT_EQ(CheckReconstruction(out), 12);
  ExpectNoLeftovers(out);
}

// A file's bytes, an EXR's write time (its header's capDate attribute: name, type, int32 size, value) blanked.
std::string Contents(const fs::path& path) {
  std::string bytes = ReadText(path);
  const std::string key("capDate\0string\0", 15);
  const std::size_t at = bytes.find(key);
  if (path.extension() == ".exr" && at != std::string::npos && at + key.size() + 4 <= bytes.size()) {
    std::int32_t size = 0;
    std::memcpy(&size, bytes.data() + at + key.size(), 4);
    const std::size_t value = at + key.size() + 4;
    if (size > 0 && value + size <= bytes.size()) bytes.replace(value, size, std::string(size, '0'));
  }
  return bytes;
}

// Every file of `dir` equals the same-named file of `reference` byte for byte (EXR write times aside).
bool SameFiles(const fs::path& dir, const fs::path& reference) {
  if (ListFiles(dir) != ListFiles(reference)) return false;
  for (const std::string& name : ListFiles(dir))
    if (Contents(dir / name) != Contents(reference / name)) return false;
  return true;
}

TEST(CrashSafety, KilledExportLeavesThePreviousOrTheNewFiles) {
  TempDir dir;
  const fs::path seq = RecordSequence(dir);
  ASSERT_EQ(RunToolCommand("reconstruct", "-q " + Quote(seq) + " -o " + Quote(dir / "model") + " --max-frames 20")
                .exit_code,
            0);
  // Two generations of the same file set: all surfels, or only those of weight >= 6 (fewer vertices, other renders).
  auto args = [&](const fs::path& out, bool filtered) {
    return std::vector<std::string>{
        "-q", (dir / "model" / "model.ply").string(), "-o", out.string(), "--overwrite", "--orbit", "3",
        "--camera", (dir / "camera.yaml").string(), "--threads", "1", "--min-weight", filtered ? "6" : "0"};
  };
  ASSERT_EQ(RunToEnd("export", args(dir / "ref_all", false)).first, 0);
  const auto [status, duration_s] = RunToEnd("export", args(dir / "ref_filtered", true));
  ASSERT_EQ(status, 0);
  ASSERT_FALSE(SameFiles(dir / "ref_all", dir / "ref_filtered"));
  const std::size_t all_vertices = ReadPlyMesh(dir / "ref_all" / "model.ply").vertices.size();
  ASSERT_GT(all_vertices, ReadPlyMesh(dir / "ref_filtered" / "model.ply").vertices.size());

  const fs::path out = dir / "out";
  ASSERT_EQ(RunToEnd("export", args(out, false)).first, 0);
  bool previous_filtered = false;
  int kills = 0;
  const std::vector<double> times = KillTimes(8, duration_s, 1812);
  for (std::size_t k = 0; k < times.size(); ++k) {
    const bool filtered = k % 2 == 0;
    SCOPED_TRACE(fmt::format("kill {} at {:.3f} s of {:.3f} s", k, times[k], duration_s));
    kills += RunAndKill("export", args(out, filtered), times[k]);
    ASSERT_TRUE(fs::is_directory(out));
    const bool is_all = SameFiles(out, dir / "ref_all"), is_filtered = SameFiles(out, dir / "ref_filtered");
    EXPECT_TRUE(is_all || is_filtered) << "neither generation: " << ::testing::PrintToString(ListFiles(out));
    // The generation found is the one just started or the one before it.
    EXPECT_TRUE(!is_filtered || filtered || previous_filtered);
    EXPECT_TRUE(!is_all || !filtered || !previous_filtered);
    EXPECT_NO_THROW(ReadPlyMesh(out / "model.ply"));
    EXPECT_NO_THROW(ReadTumTrajectory(out / "views.txt"));
    previous_filtered = is_filtered;
  }
  EXPECT_GE(kills, 4);
  ASSERT_EQ(RunToEnd("export", args(out, false)).first, 0);
  EXPECT_TRUE(SameFiles(out, dir / "ref_all"));
  ExpectNoLeftovers(out);
}

}  // namespace
}  // namespace hdrslam
