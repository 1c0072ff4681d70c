// The desk device's 1 kHz loop allocates nothing of its own: StepMotion and
// the seqlocks never touch the heap, and a publisher tick's allocations are
// Cyclone's dds_write alone (counted here with a writer that has no reader
// and with one that has: the figure is printed and bounded by what a bare
// dds_write of the same sample costs); every sample it wrote passes the
// server's DeviceInput validation, with seq rising by one.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "client/desk/motion.h"
#include "client/desk/publisher.h"
#include "common/dds/endpoint.h"
#include "common/validate/validate.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/subprocess.h"

namespace kwsim::desk {
namespace {

TEST(DeskAlloc, StepMotionAllocatesNothing) {
  OperatorCommand cmd;
  cmd.place_X_W_cp.p_m = Vec3(0, 0, 0.1);
  cmd.place_request = 1;
  MotionState s;
  StepMotion(MotionLimits{}, cmd, 1e-3, &s);
  cmd.v_W_mps = Vec3(0.01, 0.02, 0);
  cmd.w_W_radps = Vec3(0, 0.3, 0.1);
  cmd.pivot_offset_m = 0.07;
  cmd.drill_button = true;
  cmd.drill_rpm = 1500;
  cmd.home_X_W_cp.p_m = Vec3(0.02, 0, 0);
  long count = 0;
  {
    test::AllocationCounter counter;
    for (int k = 0; k < 20000; ++k) {
      if (k == 10000) {
        ++cmd.home_request;
        cmd.v_W_mps.setZero();
        cmd.w_W_radps.setZero();
      }
      StepMotion(MotionLimits{}, cmd, 1e-3, &s);
    }
    count = counter.Count();
  }
  std::printf("[alloc] 20000 motion steps (moving, then homing): %ld allocations\n", count);
  EXPECT_EQ(count, 0);
}

TEST(DeskAlloc, APublisherTickAllocatesNoMoreThanABareDdsWrite) {
  test::IsolatedDomain();
  dds::Participant p({dds::DomainFromEnv(0), "", "desk-alloc"});
  DeskPublisher pub(p, PublisherOptions{});
  dds::Reader<kwsim_DeviceInput> reader(p, dds::TopicTraits<kwsim_DeviceInput>::kProfile,
                                        dds::TopicTraits<kwsim_DeviceInput>::kName,
                                        {.history_depth = 8192, .liveliness_lease_ns = 0});
  dds::Writer<kwsim_DeviceInput> bare(p);
  ASSERT_TRUE(bare.WaitForReaders(1, std::chrono::seconds(10)));
  ASSERT_TRUE(reader.WaitForWriters(2, std::chrono::seconds(10)));
  OperatorCommand cmd;
  cmd.place_X_W_cp.p_m = Vec3(0, 0, 0.1);
  cmd.place_request = 1;
  pub.SetCommand(cmd);
  int64_t t = MonotonicNs();
  for (int k = 0; k < 50; ++k) pub.Tick(t += 1000000);  // warm-up: first writes set up caches
  cmd.v_W_mps = Vec3(0.01, 0, 0);
  pub.SetCommand(cmd);
  kwsim_DeviceInput sample{};
  sample.pose.orientation.w = 1;
  for (int k = 0; k < 50; ++k) bare.Write(sample);
  constexpr int kTicks = 2000;
  long tick_allocs = 0, write_allocs = 0;
  {
    test::AllocationCounter counter(test::AllocationCounter::Scope::kThisThread);
    for (int k = 0; k < kTicks; ++k) pub.Tick(t += 1000000);
    tick_allocs = counter.Count();
  }
  {
    test::AllocationCounter counter(test::AllocationCounter::Scope::kThisThread);
    for (int k = 0; k < kTicks; ++k) {
      sample.seq = static_cast<uint64_t>(k + 1);
      bare.Write(sample);
    }
    write_allocs = counter.Count();
  }
  uint64_t desk_samples = 0, invalid = 0, seq_breaks = 0, last_seq = 0;
  std::string first_error;
  for (int pass = 0; pass < 50 && desk_samples < 50u + kTicks; ++pass) {
    reader.WaitTakeEach([&](const kwsim_DeviceInput& d, const dds::SampleInfo&) {
      if (std::string(d.device_id) != "desk") return;  // the bare writer's
      ++desk_samples;
      if (auto err = ValidateDeviceInput(d)) {
        if (first_error.empty()) first_error = *err;
        ++invalid;
      }
      if (last_seq && d.seq != last_seq + 1) ++seq_breaks;
      last_seq = d.seq;
    }, std::chrono::milliseconds(100), 8192);
  }
  std::printf("[alloc] the reader took %llu of the publisher's samples: %llu invalid, %llu seq breaks\n",
              static_cast<unsigned long long>(desk_samples), static_cast<unsigned long long>(invalid),
              static_cast<unsigned long long>(seq_breaks));
  EXPECT_EQ(desk_samples, 50u + kTicks);
  EXPECT_EQ(invalid, 0u) << first_error;
  EXPECT_EQ(seq_breaks, 0u);
  std::printf("[alloc] %d publisher ticks: %ld allocations; %d bare dds_write calls: %ld (%s)\n", kTicks, tick_allocs, kTicks,
              write_allocs, test::AllocationCounter::CountsMalloc() ? "malloc counted" : "operator new only (ASan)");
  EXPECT_EQ(pub.status().published, 50u + kTicks);
  EXPECT_LE(tick_allocs, write_allocs) << "the tick allocates beyond what dds_write does";
}

}  // namespace
}  // namespace kwsim::desk
