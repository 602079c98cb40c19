// What every tool shares (tools/tool_common.h, the hdrslam_tool_common library), called without a tool
// executable: PrepareOutputDirectory, and RunTool's exit codes, shared flag checks and the tracing of an options
// error to the flag that causes it.
#include "tool_common.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "hdrslam/util/logging.h"
#include "hdrslam/util/parallel.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::ErrorOf;
using testing::TempDir;
using testing::WriteText;

// ------------------------------------------------------------------------------------------ PrepareOutputDirectory
TEST(PrepareOutputDirectory, CreatesParentsAcceptsADirectoryAndRejectsAFile) {
  TempDir dir;
  const fs::path nested = dir / "a/b/c";
  PrepareOutputDirectory(nested);
  EXPECT_TRUE(fs::is_directory(nested));
  PrepareOutputDirectory(nested);  // existing: fine
  const fs::path file = dir / "file.txt";
  WriteText(file, "x");
  EXPECT_EQ(ErrorOf([&] { PrepareOutputDirectory(file); }), file.string() + ": exists and is not a directory");
  EXPECT_THAT(ErrorOf([&] { PrepareOutputDirectory(file / "below"); }),
              HasSubstr("cannot create the output directory"));
}

// ---------------------------------------------------------------------------------------------------- RunTool
// A small tool: --scale (float, > 0 by its options check), --name (text), --count (int).
struct FakeTool {
  CLI::App app{"fake tool"};
  ToolContext context;
  double scale = 1.0;
  std::string name = "default";
  int count = 3;
  bool device_missing = false;  // an options error that no flag explains
  int runs = 0;

  FakeTool() {
    AddCommonOptions(app, context);
    app.add_option("--scale", scale, "scale")->capture_default_str();
    app.add_option("--name", name, "name")->capture_default_str();
    app.add_option("--count", count, "count")->capture_default_str();
  }

  // Runs the tool on `args`, its options checked as an options struct's Check() would; `log`: what it printed.
  int Run(std::vector<std::string> args, const std::function<int()>& run = {}, std::string* log = nullptr) {
    args.insert(args.begin(), "hdrslam-fake");
    std::vector<char*> argv;
    for (std::string& arg : args) argv.push_back(arg.data());
    const std::function<void()> check = [this] {
      HDRSLAM_CHECK(scale > 0.0, "FakeOptions.scale = {} must be > 0", scale);
      HDRSLAM_CHECK(count < 100 || scale < 10.0, "FakeOptions: count = {} needs scale < 10", count);
      HDRSLAM_CHECK(!device_missing, "cannot open the device");
    };
    ::testing::internal::CaptureStderr();
    const int code = RunTool(app, context, static_cast<int>(argv.size()), argv.data(), check, [&] {
      ++runs;
      return run ? run() : 0;
    });
    const std::string err = ::testing::internal::GetCapturedStderr();
    if (log) *log = err;
    SetDefaultThreadCount(0);
    ConfigureLogging(0);
    return code;
  }
};

TEST(RunTool, ExitCodesOfSuccessFailureAndUsage) {
  FakeTool ok;
  EXPECT_EQ(ok.Run({"--scale", "2", "--name", "n", "--count", "5"}), 0);
  EXPECT_EQ(ok.runs, 1);
  EXPECT_EQ(ok.scale, 2.0);
  EXPECT_EQ(ok.name, "n");
  FakeTool fails;
  EXPECT_EQ(fails.Run({}, [] { return 1; }), 1);
  std::string log;
  FakeTool throws;
  EXPECT_EQ(throws.Run({}, []() -> int { throw Error("input.txt: broken"); }, &log), 1);
  EXPECT_THAT(log, HasSubstr("input.txt: broken"));
  FakeTool unexpected;
  EXPECT_EQ(unexpected.Run({}, []() -> int { throw std::runtime_error("boom"); }, &log), 1);
  EXPECT_THAT(log, HasSubstr("unexpected failure: boom"));
  FakeTool conflict;  // a usage error found after parsing
  EXPECT_EQ(conflict.Run({}, []() -> int { throw CLI::ValidationError("--a", "conflicts with --b"); }), 2);
  FakeTool unknown;
  EXPECT_EQ(unknown.Run({"--no-such-flag"}), 2);
  EXPECT_EQ(unknown.runs, 0);
  FakeTool help;
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(help.Run({"--help"}), 0);
  EXPECT_THAT(::testing::internal::GetCapturedStdout(), HasSubstr("Exit status: 0 success"));
  EXPECT_EQ(help.runs, 0);
}

TEST(RunTool, SharedChecksRejectNonFiniteNumbersAndEmptyText) {
  for (const std::string value : {"nan", "inf", "-inf", "1e39"}) {
    FakeTool tool;
    std::string log;
    EXPECT_EQ(tool.Run({"--scale", value}, {}, &log), 2) << value;
    EXPECT_THAT(log, HasSubstr("is not a finite number within +-3.4e38")) << value;
    EXPECT_EQ(tool.runs, 0);
  }
  FakeTool big;
  EXPECT_EQ(big.Run({"--scale", "3e38"}), 0);  // within float range
  FakeTool empty;
  std::string log;
  EXPECT_EQ(empty.Run({"--name", ""}, {}, &log), 2);
  EXPECT_THAT(log, HasSubstr("an empty value is not allowed"));
  FakeTool threads;
  EXPECT_EQ(threads.Run({"--threads", "5000"}), 2);  // CLI::Range(0, 4096)
}

TEST(RunTool, AnOptionsErrorIsAUsageErrorNamingTheFlag) {
  std::string log;
  FakeTool one;
  EXPECT_EQ(one.Run({"--count", "5", "--scale=-1"}, {}, &log), 2);
  EXPECT_THAT(log, HasSubstr("--scale -1: must be > 0"));
  EXPECT_EQ(one.runs, 0);
  // Two flags that each explain the error: both named, the field kept.
  FakeTool two;
  EXPECT_EQ(two.Run({"--count", "200", "--scale", "20"}, {}, &log), 2);
  EXPECT_THAT(log, HasSubstr("--count 200, --scale 20: count = 200 needs scale < 10"));
  // An error no flag explains is an ordinary failure.
  FakeTool none;
  none.device_missing = true;
  EXPECT_EQ(none.Run({"--count", "5"}, {}, &log), 1);
  EXPECT_THAT(log, HasSubstr("cannot open the device"));
  EXPECT_THAT(log, Not(HasSubstr("--count")));
  EXPECT_EQ(none.runs, 0);
}

TEST(RunTool, AnUnusableThreadsVariableIsAUsageError) {
  const char* saved = std::getenv("HDRSLAM_THREADS");
  const std::string restore = saved ? saved : "";
  for (const char* value : {"abc", "0", "5000", "2x"}) {
    setenv("HDRSLAM_THREADS", value, 1);
    FakeTool tool;
    std::string log;
    EXPECT_EQ(tool.Run({}, {}, &log), 2) << value;
    EXPECT_THAT(log, HasSubstr("must be a whole number of threads in [1, 4096]")) << value;
    EXPECT_EQ(tool.runs, 0);
  }
  setenv("HDRSLAM_THREADS", "2", 1);
  FakeTool fine;
  EXPECT_EQ(fine.Run({}), 0);
  if (saved) setenv("HDRSLAM_THREADS", restore.c_str(), 1);
  else unsetenv("HDRSLAM_THREADS");
}

TEST(RunTool, ConfigFilesUseTheLongFlagNamesAndUnknownKeysNameTheirLine) {
  TempDir dir;
  const fs::path good = dir / "good.ini";
  WriteText(good, "scale = 4\nname = from-config\n");
  FakeTool tool;
  EXPECT_EQ(tool.Run({"--config", good.string()}), 0);
  EXPECT_EQ(tool.scale, 4.0);
  EXPECT_EQ(tool.name, "from-config");
  const fs::path bad = dir / "bad.ini";
  WriteText(bad, "# comment\nscale = 4\nscael = 5\n");
  FakeTool typo;
  std::string log;
  EXPECT_EQ(typo.Run({"--config", bad.string()}, {}, &log), 2);
  EXPECT_THAT(log, HasSubstr(bad.string() + ":3: unknown key 'scael'"));
  FakeTool missing;
  EXPECT_EQ(missing.Run({"--config", (dir / "none.ini").string()}, {}, &log), 2);
  EXPECT_THAT(log, Not(HasSubstr("unexpected failure")));
}

}  // namespace
}  // namespace hdrslam
