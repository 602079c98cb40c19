// The interrupt flag (util/interrupt.h) remembers which signal set it, for the tools' exit status 128 + signal.
#include "hdrslam/util/interrupt.h"

#include <gtest/gtest.h>

#include <csignal>

namespace hdrslam {
namespace {

TEST(InterruptFlag, RemembersTheSignalAndThrowsInterrupted) {
  const std::atomic<bool>* flag = InstallInterruptFlag();
  ASSERT_NE(flag, nullptr);
  EXPECT_FALSE(flag->load());
  EXPECT_EQ(InterruptSignal(), 0);
  EXPECT_NO_THROW(ThrowIfInterrupted(flag));
  EXPECT_NO_THROW(ThrowIfInterrupted(nullptr));
  std::raise(SIGTERM);  // handled: sets the flag instead of ending the test
  EXPECT_TRUE(flag->load());
  EXPECT_EQ(InterruptSignal(), SIGTERM);
  EXPECT_EQ(InterruptExitCode(SIGTERM), 143);
  EXPECT_EQ(InterruptExitCode(SIGINT), 130);
  try {
    ThrowIfInterrupted(flag);
    ADD_FAILURE() << "expected Interrupted";
  } catch (const Interrupted& e) {
    EXPECT_EQ(e.signal(), SIGTERM);
    EXPECT_STREQ(e.what(), "interrupted by SIGTERM");
  }
  EXPECT_EQ(SignalName(SIGINT), "SIGINT");
  EXPECT_EQ(SignalName(9), "signal 9");
}

}  // namespace
}  // namespace hdrslam
