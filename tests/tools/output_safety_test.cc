// Outputs never destroy data (docs/hardening.md, "Outputs"): the tools end to end on device nodes, symlinks, an
// output that is or holds an input, two runs into one OUTDIR, and existing outputs without --overwrite.
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/util/output_paths.h"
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

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Inputs shared by the tests of this file, made once: a small 8-frame recording, a CRF stack and its fit, and a
// trajectory pair for hdrslam-evaluate.
class OutputSafety : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    base_ = new TempDir;
    const TempDir& b = *base_;
    WriteCameraYaml(b / "camera.yaml", testing::ScaledCamera(96, 72));
    auto run = [](const std::string& tool, const std::string& args) {
      const auto result = RunToolCommand(tool, args);
      ASSERT_EQ(result.exit_code, 0) << tool << " " << args << "\n" << result.output;
    };
    run("capture", "-q --source synthetic:office --camera " + Quote(b / "camera.yaml") +
                       " --duration 0.4 --fps 20 --texel 0.05 --controller auto -o " + Quote(b / "seq"));
    run("capture", "-q simulate crf-stack --width 96 --height 72 --exposures 8 -o " + Quote(b / "stack"));
    run("calibrate-crf", "-q " + Quote(b / "stack" / "stack.txt") + " -o " + Quote(b / "crf.txt"));
    ASSERT_TRUE(fs::exists(b / "stack" / "stack.txt"));
  }
  static void TearDownTestSuite() {
    delete base_;
    base_ = nullptr;
  }
  // A fresh copy of the base inputs in the test's own directory (the tests may destroy them if a rule breaks).
  void SetUp() override { fs::copy(base_->path(), dir_.path(), fs::copy_options::recursive); }

  fs::path d(const std::string& name) const { return dir_ / name; }
  std::string q(const std::string& name) const { return Quote(dir_ / name); }
  // The files under `root`, recursively, with their contents' sizes: a fingerprint to compare before and after.
  static std::map<std::string, std::uintmax_t> Tree(const fs::path& root) {
    std::map<std::string, std::uintmax_t> tree;
    for (const auto& entry : fs::recursive_directory_iterator(root))
      if (entry.is_regular_file()) tree[fs::relative(entry.path(), root).string()] = entry.file_size();
    return tree;
  }

  TempDir dir_;
  static TempDir* base_;
};
TempDir* OutputSafety::base_ = nullptr;

// Rule 1: copies of /dev/null and /dev/full stay device nodes; nothing is written through them.
TEST_F(OutputSafety, DeviceNodesAreRefusedAndKept) {
  if (::geteuid() != 0) GTEST_SKIP() << "mknod needs root: device-node outputs not tested";
  ASSERT_EQ(::mknod(d("null").c_str(), S_IFCHR | 0666, makedev(1, 3)), 0);
  ASSERT_EQ(::mknod(d("full").c_str(), S_IFCHR | 0666, makedev(1, 7)), 0);
  ASSERT_EQ(::mknod(d("null.json").c_str(), S_IFCHR | 0666, makedev(1, 3)), 0);
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"calibrate-crf", q("stack/stack.txt") + " -o " + q("full") + " --overwrite"},
      {"calibrate-crf", q("stack/stack.txt") + " -o " + q("crf2.txt") + " --report " + q("null.json") + " --overwrite"},
      {"evaluate", "ate " + q("seq/groundtruth.txt") + " " + q("seq/groundtruth.txt") + " --json " + q("null") +
                       " --overwrite"},
      {"export", "merge " + q("stack/stack.txt") + " --crf " + q("crf.txt") + " -o " + q("full") + " --overwrite"},
  };
  for (const auto& [tool, args] : runs) {
    const auto run = RunToolCommand(tool, "-q " + args);
    EXPECT_EQ(run.exit_code, 1) << tool << " " << args << "\n" << run.output;
    EXPECT_TRUE(Contains(run.output, "character device")) << run.output;
  }
  EXPECT_EQ(fs::status(d("null")).type(), fs::file_type::character);
  EXPECT_EQ(fs::status(d("full")).type(), fs::file_type::character);
  EXPECT_EQ(fs::status(d("null.json")).type(), fs::file_type::character);
  EXPECT_FALSE(fs::exists(d("crf2.txt")));  // all or nothing: the -o of the run whose --report was refused
}

TEST_F(OutputSafety, FifosAndDirectoriesAreRefusedAsOutputFiles) {
  ASSERT_EQ(::mkfifo(d("fifo").c_str(), 0644), 0);
  fs::create_directories(d("dir.txt"));
  for (const char* target : {"fifo", "dir.txt"}) {
    const auto run = RunShellCommand("timeout 60 " + (testing::ToolsDir() / "hdrslam-calibrate-crf").string() +
                                     " -q " + q("stack/stack.txt") + " -o " + q(target) + " --overwrite");
    EXPECT_EQ(run.exit_code, 1) << run.output;
    EXPECT_TRUE(Contains(run.output, d(target).string()) && Contains(run.output, "not a regular file")) << run.output;
  }
  EXPECT_EQ(fs::status(d("fifo")).type(), fs::file_type::fifo);
}

// Rule 1: a symlinked output writes the link's target and keeps the link.
TEST_F(OutputSafety, ASymlinkedOutputWritesItsTarget) {
  fs::create_directories(d("calib"));
  WriteText(d("calib/crf.txt"), "old\n");
  fs::create_symlink("calib/crf.txt", d("link.crf"));
  const auto run = RunToolCommand("calibrate-crf", "-q " + q("stack/stack.txt") + " -o " + q("link.crf") + " --overwrite");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(fs::is_symlink(d("link.crf")));
  const std::string written = ReadText(d("calib/crf.txt"));
  EXPECT_EQ(written.rfind("# hdrslam-calibrate-crf", 0), 0u) << written.substr(0, 200);  // the fit, not "old"
}

// Rule 2: reconstruct into the input, or one of its parents, with --overwrite, deletes nothing.
TEST_F(OutputSafety, AnOutputDirectoryThatIsOrHoldsTheInputIsRefused) {
  fs::create_directories(d("r2/sub"));
  fs::rename(d("seq"), d("r2/sub/seq"));
  WriteText(d("r2/sub/unrelated.txt"), "keep me\n");
  fs::create_symlink("r2/sub", d("alias"));
  const auto before = Tree(d("r2"));
  for (const char* output : {"r2/sub", "r2/sub/seq", "r2/sub/seq/", "r2", "alias", "r2/sub/seq/rgb"}) {
    const auto run = RunToolCommand("reconstruct", "-q " + q("r2/sub/seq") + " -o " + q(output) + " --overwrite");
    EXPECT_EQ(run.exit_code, 1) << output << "\n" << run.output;
    EXPECT_TRUE(Contains(run.output, "input")) << run.output;
  }
  EXPECT_EQ(Tree(d("r2")), before);
  // The CRF given is an input too.
  fs::create_directories(d("calib"));
  fs::copy_file(d("crf.txt"), d("calib/crf.txt"));
  auto run = RunToolCommand("reconstruct", "-q " + q("r2/sub/seq") + " --crf " + q("calib/crf.txt") + " -o " +
                                               q("calib") + " --overwrite");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_TRUE(fs::exists(d("calib/crf.txt")));
  // An output inside the input directory destroys nothing: allowed.
  run = RunToolCommand("reconstruct", "-q " + q("r2/sub/seq") + " -o " + q("r2/sub/seq/model") + " --max-frames 2");
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(fs::exists(d("r2/sub/seq/model/model.ply")));
}

// Rules 2 and 5: calibrate-crf, evaluate and export merge never replace an input, even with --overwrite.
TEST_F(OutputSafety, AnOutputFileThatIsAnInputIsRefused) {
  const std::string list = ReadText(d("stack/stack.txt"));
  fs::create_symlink("stack/stack.txt", d("alias.txt"));
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"calibrate-crf", q("stack/stack.txt") + " -o " + q("stack/stack.txt")},
      {"calibrate-crf", q("stack/stack.txt") + " -o " + q("alias.txt")},
      {"calibrate-crf", q("stack/stack.txt") + " -o " + q("crf.txt") + " --compare " + q("crf.txt")},
      {"evaluate", "ate " + q("seq/groundtruth.txt") + " " + q("seq/groundtruth.txt") + " --json " +
                       q("seq/groundtruth.txt")},
      {"export", "merge " + q("stack/stack.txt") + " --crf " + q("crf.txt") + " -o " + q("crf.txt")},
  };
  const auto before = Tree(dir_.path());
  for (const auto& [tool, args] : runs)
    for (const std::string overwrite : {"", " --overwrite"}) {
      const auto run = RunToolCommand(tool, "-q " + args + overwrite);
      EXPECT_EQ(run.exit_code, 1) << tool << " " << args << overwrite << "\n" << run.output;
      EXPECT_TRUE(Contains(run.output, "input")) << run.output;
    }
  EXPECT_EQ(Tree(dir_.path()), before);
  EXPECT_EQ(ReadText(d("stack/stack.txt")), list);
}

// Rule 5: an existing output file needs --overwrite; an existing plot directory does not.
TEST_F(OutputSafety, ExistingOutputFilesNeedOverwrite) {
  WriteText(d("old.json"), "{}\n");
  const std::string ate = "-q ate " + q("seq/groundtruth.txt") + " " + q("seq/groundtruth.txt");
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"calibrate-crf", "-q " + q("stack/stack.txt") + " -o " + q("crf.txt")},
      {"calibrate-crf", "-q " + q("stack/stack.txt") + " -o " + q("crf2.txt") + " --report " + q("old.json")},
      {"evaluate", ate + " --json " + q("old.json")},
      {"export", "-q merge " + q("stack/stack.txt") + " --crf " + q("crf.txt") + " -o " + q("old.json")},
  };
  for (const auto& [tool, args] : runs) {
    auto run = RunToolCommand(tool, args);
    EXPECT_EQ(run.exit_code, 1) << args << "\n" << run.output;
    EXPECT_TRUE(Contains(run.output, "exists (use --overwrite to replace it)")) << run.output;
    EXPECT_EQ(ReadText(d("old.json")), "{}\n");
    EXPECT_FALSE(fs::exists(d("crf2.txt")));
  }
  EXPECT_EQ(RunToolCommand("evaluate", ate + " --json " + q("old.json") + " --overwrite").exit_code, 0);
  EXPECT_NE(ReadText(d("old.json")), "{}\n");
  // Plots into an existing directory: fine; the same plot files again: refused, unless --overwrite.
  fs::create_directories(d("plots"));
  EXPECT_EQ(RunToolCommand("evaluate", ate + " --plot " + q("plots")).exit_code, 0);
  EXPECT_FALSE(testing::ListFiles(d("plots")).empty());
  EXPECT_EQ(RunToolCommand("evaluate", ate + " --plot " + q("plots")).exit_code, 1);
  EXPECT_EQ(RunToolCommand("evaluate", ate + " --plot " + q("plots") + " --overwrite").exit_code, 0);
}

// Rule 3: a run into an OUTDIR that another run is writing fails at once, naming that run; a run into another
// OUTDIR of the same parent is not blocked.
TEST_F(OutputSafety, ARunIntoAnOutputBeingWrittenFailsAtOnce) {
  {
    OutputLock held(d("out"));  // as a concurrent run of this test's process holds it
    auto run = RunToolCommand("reconstruct", "-q " + q("seq") + " -o " + q("out"));
    EXPECT_EQ(run.exit_code, 1) << run.output;
    EXPECT_TRUE(Contains(run.output, d("out").string() + ": is being written by another run (pid " +
                                         std::to_string(::getpid()) + ")"))
        << run.output;
    run = RunToolCommand("reconstruct", "-q " + q("seq") + " -o " + q("out2") + " --max-frames 3");
    EXPECT_EQ(run.exit_code, 0) << run.output;
    run = RunToolCommand("export", "-q " + q("out2/model.ply") + " -o " + q("out") + " --orbit 1 --camera " +
                                       q("camera.yaml"));
    EXPECT_EQ(run.exit_code, 1) << run.output;
    EXPECT_TRUE(Contains(run.output, "is being written by another run")) << run.output;
    run = RunToolCommand("export", "-q " + q("out2/model.ply") + " -o " + q("exp") + " --orbit 1 --camera " +
                                       q("camera.yaml"));
    EXPECT_EQ(run.exit_code, 0) << run.output;
    EXPECT_FALSE(fs::exists(d("out")));
  }
  EXPECT_FALSE(fs::exists(d("out2.lock")));
  EXPECT_FALSE(fs::exists(d("exp.lock")));
}

// Rule 3, for real: two runs started together into one OUTDIR. One commits a consistent directory (its report's
// frames match its predictions), the other fails with the lock message; no partial directory or lock is left.
TEST_F(OutputSafety, TwoConcurrentRunsNeverMixTheirOutputs) {
  const std::string tool = (testing::ToolsDir() / "hdrslam-reconstruct").string();
  const std::string a = tool + " -q " + q("seq") + " -o " + q("out") + " --predictions --max-frames 8";
  const std::string b = tool + " -q " + q("seq") + " -o " + q("out") + " --predictions --max-frames 4";
  const auto run = RunShellCommand("(" + a + "; echo a=$?) & (" + b + "; echo b=$?) & wait");
  const bool a_ok = Contains(run.output, "a=0"), b_ok = Contains(run.output, "b=0");
  EXPECT_NE(a_ok, b_ok) << run.output;  // exactly one wins
  // The loser met the winner's lock, or (had the winner already finished) its complete OUTDIR.
  EXPECT_TRUE(Contains(run.output, "is being written by another run") ||
              Contains(run.output, "exists (use --overwrite to replace it)"))
      << run.output;
  const nlohmann::json report = nlohmann::json::parse(ReadText(d("out/report.json")));
  const int frames = report["summary"]["frames"].get<int>();
  EXPECT_TRUE(frames == 8 || frames == 4) << frames;
  EXPECT_EQ(testing::ListFiles(d("out/predictions")).size(), 2u * static_cast<std::size_t>(frames));
  for (const auto& entry : fs::directory_iterator(dir_.path())) {
    const std::string name = entry.path().filename().string();
    EXPECT_FALSE(Contains(name, ".partial") || Contains(name, ".lock")) << name;
  }
}

}  // namespace
}  // namespace hdrslam
