// The recorder's gap count from sample sequence numbers, hand-counted.
#include "client/record/seq_gaps.h"

#include <gtest/gtest.h>

namespace kwsim::record {
namespace {

TEST(SeqGaps, CountsSkippedSamplesOnTheStepGridPerStream) {
  SeqGaps g;
  for (uint64_t s : {4, 8, 12, 24, 28}) g.See("tool", s, 4);  // 16 and 20 missing
  EXPECT_EQ(g.missed(), 2u);
  g.See("a", 1);
  g.See("a", 2);
  g.See("a", 5);  // 3, 4
  g.See("b", 7);  // another stream: its first sample is no gap
  EXPECT_EQ(g.missed(), 4u);
  EXPECT_EQ(g.restarts(), 0u);
  EXPECT_EQ(g.seen(), 9u);
}

TEST(SeqGaps, ASequenceThatGoesBackIsARestartNotAGap) {
  SeqGaps g;
  g.See("s", 10);
  g.See("s", 11);
  g.See("s", 1);  // the server restarted
  g.See("s", 2);
  EXPECT_EQ(g.missed(), 0u);
  EXPECT_EQ(g.restarts(), 1u);
  g.See("s", 2);  // a duplicate counts as going back too
  EXPECT_EQ(g.restarts(), 2u);
}

}  // namespace
}  // namespace kwsim::record
