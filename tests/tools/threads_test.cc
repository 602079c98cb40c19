// --threads and HDRSLAM_THREADS above the documented maximum (issue 19 item 7): every tool caps the count at
// 4 x the hardware concurrency with a warning that names the flag (or variable) and the cap, and runs.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <thread>

#include "support/test_support.h"

namespace hdrslam {
namespace {
using testing::Quote;
using testing::RunShellCommand;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

TEST(ThreadCount, AboveTheMaximumIsCappedWithAWarning) {
  TempDir dir;
  std::string trajectory;
  for (int k = 0; k < 5; ++k) trajectory += std::to_string(k) + ".0 " + std::to_string(0.1 * k) + " 0 0 0 0 0 1\n";
  WriteText(dir / "gt.txt", trajectory);
  WriteText(dir / "est.txt", trajectory);
  const std::string args = "-q ate " + Quote(dir / "gt.txt") + " " + Quote(dir / "est.txt");
  const int cap = 4 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const std::string warning = "is above the maximum of " + std::to_string(cap) +
                              " threads (4 x the hardware concurrency); using " + std::to_string(cap);

  const auto flag = RunToolCommand("evaluate", "--threads 4096 " + args);
  EXPECT_EQ(flag.exit_code, 0) << flag.output;
  EXPECT_NE(flag.output.find("--threads 4096 " + warning), std::string::npos) << flag.output;

  const auto env = RunShellCommand("HDRSLAM_THREADS=4096 '" + (testing::ToolsDir() / "hdrslam-evaluate").string() +
                                   "' " + args);
  EXPECT_EQ(env.exit_code, 0) << env.output;
  EXPECT_NE(env.output.find("HDRSLAM_THREADS=4096 " + warning), std::string::npos) << env.output;

  // The cap itself, and --threads overriding the variable: no warning.
  const auto at_cap = RunShellCommand("HDRSLAM_THREADS=4096 '" +
                                      (testing::ToolsDir() / "hdrslam-evaluate").string() + "' --threads " +
                                      std::to_string(cap) + " " + args);
  EXPECT_EQ(at_cap.exit_code, 0) << at_cap.output;
  EXPECT_EQ(at_cap.output.find("above the maximum"), std::string::npos) << at_cap.output;
  // Beyond 4096 stays a usage error.
  EXPECT_EQ(RunToolCommand("evaluate", "--threads 4097 " + args).exit_code, 2);
}

}  // namespace
}  // namespace hdrslam
