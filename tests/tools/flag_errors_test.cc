// Bad flag values are usage errors (exit 2) named after the flag as typed, found before any work (issue 19,
// item 9): NaN, Inf and values beyond float range, which CLI11's number validators let through; values only
// the library's options Check() rejects, mapped back to their flag; integer overflow; empty paths. Each case runs
// one tool on inputs that do not exist (or on a placeholder file where the flag parser itself wants one), so any
// work before the flag check would fail differently (exit 1, "not found"), and checks that nothing was created.
#include <gtest/gtest.h>

#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

struct FlagCase {
  std::string tool;
  std::string args;     // "{d}" stands for the case's (quoted) directory
  std::string message;  // must appear in the output
};

std::string Expand(std::string text, const fs::path& dir) {
  for (std::size_t at = text.find("{d}"); at != std::string::npos; at = text.find("{d}", at))
    text.replace(at, 3, dir.string());
  return text;
}

TEST(FlagErrors, AreUsageErrorsNamingTheFlagBeforeAnyWork) {
  const std::string rec = "{d}/seq -o {d}/out ";
  const std::string exp = "{d}/model.ply -o {d}/out ";
  const std::string ate = "ate {d}/gt.txt {d}/est.txt ";
  const std::string cap = "--source synthetic:office -o {d}/out ";
  const std::vector<FlagCase> cases = {
      // The examples of the issue.
      {"reconstruct", rec + "--max-translation nan", "--max-translation: 'nan' is not a finite number"},
      {"reconstruct", rec + "--normal-gate nan", "--normal-gate: 'nan' is not a finite number"},
      {"reconstruct", rec + "--control-step 0.5", "--control-step 0.5: must be > 1"},
      {"reconstruct", rec + "--depth-gate 1e308", "--depth-gate: '1e308' is not a finite number within +-3.4e38"},
      {"export", exp + "--box 1 1 1 -1 -1 -1", "--box 1 1 1 -1 -1 -1: need finite corners with min <= max"},
      {"evaluate", ate + "--offset nan", "--offset: 'nan' is not a finite number"},
      {"evaluate", "rpe {d}/gt.txt {d}/est.txt --delta 3000000000f", "--delta '3000000000f': at most 2147483647 frames"},
      {"reconstruct", "{d}/seq -o ''", "--output: an empty value is not allowed"},
      // More of each tool: the number checks, the options' Check() through its flag (as typed: -o, not --output).
      {"reconstruct", rec + "--max-rotation inf", "--max-rotation: 'inf' is not a finite number"},
      {"reconstruct", rec + "--min-depth 5 --max-depth 1",
       "--min-depth 5, --max-depth 1: max_depth_m = 1 must be > min_depth_m = 5"},
      {"reconstruct", rec + "--control-min-exposure 50 --control-max-exposure 10",
       "--control-min-exposure 50, --control-max-exposure 10"},
      {"reconstruct", "'' -o {d}/out", "SEQDIR: an empty value is not allowed"},
      {"export", exp + "--percentile nan", "--percentile: 'nan' is not a finite number"},
      {"export", exp + "--up 0 0 0", "--up 0 0 0: must be a non-zero vector"},
      {"export", "{d}/model.ply -o ''", "--output: an empty value is not allowed"},
      {"evaluate", ate + "--max-difference inf", "--max-difference: 'inf' is not a finite number"},
      {"evaluate", "colour {d}/model.ply --truth builtin:office --tolerance nan", "--tolerance: 'nan'"},
      {"calibrate-crf", "{d}/list.txt -o {d}/crf.txt --smoothness nan", "--smoothness: 'nan' is not a finite number"},
      {"calibrate-crf", "{d}/list.txt -o {d}/crf.txt --robust-scale 1e39", "--robust-scale: '1e39'"},
      {"calibrate-crf", "{d}/list.txt --output ''", "--output: an empty value is not allowed"},
      {"calibrate-vignetting", "flat-field {d}/list.txt -o {d}/v.exr --loss-scale inf", "--loss-scale: 'inf'"},
      {"calibrate-vignetting", "scene {d}/seq -o {d}/v.exr --curvature-sigma nan", "--curvature-sigma: 'nan'"},
      {"capture", cap + "--controller fixed --exposure nan", "--exposure: 'nan' is not a finite number"},
      {"capture", cap + "--controller auto --auto-max-exposure 0", "--auto-max-exposure 0: must be > 0"},
      {"capture", cap + "--controller map --control-step 0.9", "--control-step 0.9: must be > 1"},
      {"capture", "simulate crf-stack -o {d}/out --min-exposure 20 --max-exposure 10",
       "--min-exposure 20, --max-exposure 10: max_exposure_ms = 10 must be >= min_exposure_ms = 20"},
      {"capture", "--source synthetic:office -o ''", "--output: an empty value is not allowed"},
  };
  TempDir work;
  int index = 0;
  for (const FlagCase& c : cases) {
    const fs::path dir = work / std::to_string(index++);
    fs::create_directories(dir);
    WriteText(dir / "model.ply", "placeholder: the flag check comes before the model is read\n");
    const std::string args = Expand(c.args, dir);
    SCOPED_TRACE(c.tool + " " + args);
    const testing::CommandResult run = RunToolCommand(c.tool, args);
    EXPECT_EQ(run.exit_code, 2) << run.output;
    EXPECT_NE(run.output.find(c.message), std::string::npos) << "expected '" << c.message << "' in:\n" << run.output;
    EXPECT_EQ(run.output.find("Options."), std::string::npos) << "an internal name in:\n" << run.output;
    EXPECT_EQ(testing::ListFiles(dir), std::vector<std::string>{"model.ply"}) << "a file was created";
    for (const auto& entry : fs::directory_iterator(dir))
      EXPECT_FALSE(entry.is_directory()) << entry.path() << " was created";
  }
}

// A value from --config is checked like one from the command line, and named by its long flag.
TEST(FlagErrors, ConfigValuesAreCheckedLikeFlags) {
  TempDir dir;
  WriteText(dir / "slam.ini", "control-step = 0.25\n");
  const auto run = RunToolCommand("reconstruct", testing::Quote(dir / "seq") + " -o " + testing::Quote(dir / "out") +
                                                     " --config " + testing::Quote(dir / "slam.ini"));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_NE(run.output.find("--control-step 0.25: must be > 1"), std::string::npos) << run.output;
}

}  // namespace
}  // namespace hdrslam
