// scripts/batch-reconstruct end to end (GNU parallel, batch-reconstruct-one, batch-summary) on tiny sequences that
// hdrslam-capture records from the simulator: outputs, evaluations and summary rows, a broken sequence that fails
// alone and sets the exit status, --resume, and the usage errors.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <nlohmann/json.hpp>

#include "hdrslam/io/camera.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunShellCommand;
using testing::RunToolCommand;
using testing::TempDir;
using ::testing::HasSubstr;

nlohmann::json ReadJson(const fs::path& path) { return nlohmann::json::parse(ReadText(path)); }

// 0.5 s of the office at 20 frames/s (11 frames), 160x120, as tests/tools/reconstruct_test.cc records it.
fs::path Record(const TempDir& dir, const std::string& name, const std::string& controller) {
  const fs::path camera = dir / "camera_small.yaml";
  if (!fs::exists(camera)) WriteCameraYaml(camera, testing::ScaledCamera(160, 120));
  const fs::path seq = dir / name;
  const auto run = RunToolCommand("capture", "-q --source synthetic:office --camera " + Quote(camera) +
                                                 " --duration 0.5 --fps 20 --texel 0.03 " + controller + " -o " +
                                                 Quote(seq));
  EXPECT_EQ(run.exit_code, 0) << run.output;
  return seq;
}

// scripts/batch-reconstruct with the build's tools, stdin read from `input`.
testing::CommandResult Batch(const std::string& args, const fs::path& input = "/dev/null") {
  return RunShellCommand(Quote(testing::SourceDir() / "scripts" / "batch-reconstruct") + " --tools-dir " +
                    Quote(testing::ToolsDir()) + " " + args + " <" + Quote(input));
}

// The summary.json row of a sequence.
nlohmann::json Row(const nlohmann::json& summary, const std::string& name) {
  for (const auto& row : summary["rows"])
    if (row["sequence"] == name) return row;
  ADD_FAILURE() << "no row " << name;
  return {};
}

TEST(BatchReconstruct, ReconstructsEvaluatesSummarisesAndResumes) {
  TempDir dir;
  const fs::path auto_seq = Record(dir, "office_auto", "--controller auto");
  const fs::path fixed_seq = Record(dir, "office_fixed", "--controller fixed --exposure 8");
  const fs::path broken = Record(dir, "broken", "--controller auto");
  // The broken sequence has lost its depth index: hdrslam-reconstruct refuses it.
  fs::rename(broken / "depth.txt", dir / "depth.txt.saved");
  const fs::path out = dir / "out";

  // Options after '--' reach hdrslam-reconstruct: 8 of the 11 frames.
  const std::string sequences = Quote(auto_seq) + " " + Quote(fixed_seq) + " " + Quote(broken);
  auto run = Batch("-j 2 -o " + Quote(out) + " " + sequences + " -- --max-frames 8");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr("broken: FAILED at reconstruct"));
  EXPECT_THAT(run.output, HasSubstr("3 sequence(s): 2 ok, 1 failed or not run"));
  for (const char* name : {"office_auto", "office_fixed"}) {
    SCOPED_TRACE(name);
    for (const char* file : {"model.ply", "trajectory.txt", "report.json", "ate.json", "colour.json"})
      EXPECT_TRUE(fs::exists(out / name / file)) << file;
    EXPECT_THAT(ReadText(out / "logs" / (std::string(name) + ".log")), HasSubstr("hdrslam-reconstruct"));
    const nlohmann::json status = ReadJson(out / "logs" / (std::string(name) + ".status.json"));
    EXPECT_EQ(status["status"], "ok");
    EXPECT_EQ(status["evaluated"], nlohmann::json::array({"ate", "colour"}));
    // --world groundtruth was added for the colour evaluation.
    EXPECT_EQ(ReadJson(out / name / "report.json")["world"], "groundtruth");
  }
  EXPECT_FALSE(fs::exists(out / "broken"));
  EXPECT_THAT(ReadText(out / "logs" / "broken.log"), HasSubstr("depth.txt"));

  // The summary's rows are the per-sequence files' numbers.
  const nlohmann::json summary = ReadJson(out / "summary.json");
  EXPECT_EQ(summary["sequences"], 3);
  EXPECT_EQ(summary["ok"], 2);
  EXPECT_EQ(summary["failed"], 1);
  for (const char* name : {"office_auto", "office_fixed"}) {
    SCOPED_TRACE(name);
    const nlohmann::json row = Row(summary, name);
    const nlohmann::json report = ReadJson(out / name / "report.json");
    const nlohmann::json ate = ReadJson(out / name / "ate.json");
    const nlohmann::json colour = ReadJson(out / name / "colour.json");
    EXPECT_EQ(row["status"], "ok");
    EXPECT_EQ(row["frames"], 8);
    EXPECT_EQ(row["frames_per_second"], report["summary"]["frames_per_second"]);
    EXPECT_EQ(row["surfels"], report["summary"]["surfels_written"]);
    EXPECT_EQ(row["ate_rmse_m"], ate["ate_m"]["rmse"]);
    EXPECT_EQ(row["radiance_error_median"], colour["radiance_error"]["median"]);
    EXPECT_EQ(row["colour_completeness"], colour["colour_completeness"]["completeness"]);
    // 8 frames tracked within a centimetre (tests/tools/reconstruct_test.cc's bound on the same recordings).
    EXPECT_LT(row["ate_rmse_m"].get<double>(), 0.01);
    EXPECT_GT(row["colour_completeness"].get<double>(), 0.0);
  }
  const nlohmann::json failed = Row(summary, "broken");
  EXPECT_EQ(failed["status"], "failed");
  EXPECT_EQ(failed["stage"], "reconstruct");
  EXPECT_THAT(failed["message"].get<std::string>(), HasSubstr("depth.txt"));
  EXPECT_TRUE(failed["frames"].is_null());
  // summary.tsv: a header and one line per sequence, in the batch's order.
  std::istringstream tsv(ReadText(out / "summary.tsv"));
  std::vector<std::string> lines;
  for (std::string line; std::getline(tsv, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0].substr(0, 16), "sequence\tstatus\t");
  EXPECT_EQ(lines[1].substr(0, 15), "office_auto\tok\t");
  EXPECT_EQ(lines[3].substr(0, 14), "broken\tfailed\t");
  EXPECT_THAT(ReadText(out / "summary.txt"), HasSubstr("ATE rmse [mm]"));

  // --resume: the complete sequences are skipped (their outputs untouched), the repaired one is redone.
  fs::rename(dir / "depth.txt.saved", broken / "depth.txt");
  const auto report_time = fs::last_write_time(out / "office_auto" / "report.json");
  run = Batch("-j 2 --resume -o " + Quote(out) + " " + sequences + " -- --max-frames 8");
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("office_auto: skipped"));
  EXPECT_THAT(run.output, HasSubstr("office_fixed: skipped"));
  EXPECT_THAT(run.output, HasSubstr("broken: ok"));
  EXPECT_EQ(fs::last_write_time(out / "office_auto" / "report.json"), report_time);
  EXPECT_EQ(ReadJson(out / "summary.json")["ok"], 3);

  // Without --resume or --overwrite, existing outputs are not replaced: each sequence fails alone.
  run = Batch("-o " + Quote(out) + " " + Quote(auto_seq));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr("office_auto: FAILED at reconstruct"));
  EXPECT_EQ(fs::last_write_time(out / "office_auto" / "report.json"), report_time);
}

TEST(BatchReconstruct, MissingSequencesFailAndUsageErrorsAreRefused) {
  TempDir dir;
  const fs::path out = dir / "out";
  // A sequence that does not exist is one failed row; the list from stdin, run through GNU parallel's
  // --sshlogin handling with ':' (this machine: no ssh server needed).
  testing::WriteText(dir / "list.txt", "# a comment\n\n" + (dir / "nowhere").string() + "\n" +
                                           (dir / "no where").string() + "\n");
  auto run = Batch("-o " + Quote(out) + " -S : --no-evaluate - -- --max-frames 3", dir / "list.txt");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr("nowhere: FAILED at input"));
  const nlohmann::json summary = ReadJson(out / "summary.json");
  EXPECT_EQ(summary["sequences"], 2);
  for (const char* name : {"nowhere", "no where"}) {
    const nlohmann::json row = Row(summary, name);
    EXPECT_EQ(row["status"], "failed");
    EXPECT_THAT(row["message"].get<std::string>(), HasSubstr((dir / name).string() + ": no such sequence"));
  }

  // Usage errors: exit 2, nothing run.
  run = Batch("-o " + Quote(dir / "out2") + " " + Quote(dir / "a" / "seq") + " " + Quote(dir / "b" / "seq"));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_THAT(run.output, HasSubstr("two sequences named 'seq'"));
  run = Batch(Quote(dir / "a"));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_THAT(run.output, HasSubstr("-o OUTROOT is required"));
  run = Batch("-o " + Quote(out) + " -j zero " + Quote(dir / "a"));
  EXPECT_EQ(run.exit_code, 2) << run.output;
  run = Batch("--help");
  EXPECT_EQ(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("--sshlogin"));
}

}  // namespace
}  // namespace hdrslam
