// The servo's adaptive spin (server/app/spin_control.h), by hand values.
#include <gtest/gtest.h>

#include "server/app/spin_control.h"

namespace kwsim::server {
namespace {

const SpinModel kModel{};  // 50 µs min, 500 µs max, 50 µs margin, adaptive

TEST(SpinAfterWindow, AWindowThatNeededMoreRaisesTheSpinAtOnceToItsP99PlusTheMargin) {
  EXPECT_EQ(SpinAfterWindow(kModel, 100'000, 180'000), 230'000);
  EXPECT_EQ(SpinAfterWindow(kModel, 100'000, 450'000), 500'000);
  EXPECT_EQ(SpinAfterWindow(kModel, 100'000, 2'000'000), 500'000);  // capped at half a period
}

TEST(SpinAfterWindow, AWindowThatNeededLessLowersItHalfwayAndNeverBelowTheNeedOrTheMinimum) {
  // Need = p99 30 µs + 50 µs margin = 80 µs; from 400 µs halfway: 240 µs, then 160.
  EXPECT_EQ(SpinAfterWindow(kModel, 400'000, 30'000), 240'000);
  EXPECT_EQ(SpinAfterWindow(kModel, 240'000, 30'000), 160'000);
  EXPECT_EQ(SpinAfterWindow(kModel, 81'000, 30'000), 80'500);
  EXPECT_EQ(SpinAfterWindow(kModel, 80'000, 30'000), 80'000);
  EXPECT_EQ(SpinAfterWindow(kModel, 60'000, 0), 55'000);  // need 0 + 50 = 50 µs, the minimum
  EXPECT_EQ(SpinAfterWindow(kModel, 50'000, 0), 50'000);
}

TEST(SpinAfterWindow, FixedNeverMoves) {
  const SpinModel fixed{.adaptive = false};
  EXPECT_EQ(SpinAfterWindow(fixed, 100'000, 900'000), 100'000);
  EXPECT_EQ(SpinAfterWindow(fixed, 100'000, 0), 100'000);
}

}  // namespace
}  // namespace kwsim::server
