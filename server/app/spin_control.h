// How long before each 1 kHz deadline the servo stops sleeping and spins
// (servo.cc). A wake-up later than the spin is period error; every µs of
// spin is CPU taken from the other processes. A fixed 100 µs was too short on
// a loaded 2-core VM (wake-ups 150-300 µs late: period p99 282 µs under the
// load bench), 400 µs fixed is too much where the kernel wakes on time.
// So the spin follows the wake-up lateness this machine shows: once per stats
// window (1 s) it is set to cover the window's p99 lateness plus a margin,
// at once when that is more, halfway when it is less. It follows the p99, not
// the worst wake-up: one stall a second (a descheduled VM, up to ms) would
// otherwise keep it at its maximum, half a core for little.
//
// A pure function of plain values: no clock, no allocation (real-time safe).
#pragma once

#include <algorithm>
#include <cstdint>

namespace kwsim::server {

struct SpinModel {
  int64_t min_ns = 50'000;     // never less: the cost of a clock read and a context switch
  int64_t max_ns = 500'000;    // never more than half a period of spinning
  int64_t margin_ns = 50'000;  // above the lateness seen
  bool adaptive = true;        // false: the spin stays at its initial value
};

// The spin for the next window, after one whose wake-ups were `lateness_p99_ns`
// late (p99) after the sleep's target (deadline − spin).
inline int64_t SpinAfterWindow(const SpinModel& m, int64_t spin_ns, int64_t lateness_p99_ns) noexcept {
  if (!m.adaptive) return spin_ns;
  const int64_t need = std::clamp(lateness_p99_ns + m.margin_ns, m.min_ns, m.max_ns);
  if (need >= spin_ns) return need;
  return std::max(need, spin_ns - (spin_ns - need) / 2);
}

}  // namespace kwsim::server
