// The device's continuous-force limit, supervised the way device controllers
// do it: an I²t thermal model of the actuators (paper section 4: the
// Virtuose 6D Desktop renders 3 N continuous, 10 N peak). Heat H integrates
// (|F|² − F_cont²)·dt and never drops below 0; from cold the device gives
// its peak for `peak_time_s`, so H_max = (F_peak² − F_cont²)·peak_time_s.
// Past `derate_from`·H_max the force the device may render glides from the
// peak down to F_cont (a smoothstep of the load, so no force step), which
// holds H at or below H_max: a long push derates smoothly instead of
// faulting. Plain values and pure functions: state in, state out.
// Thread: any. Real-time safe: yes.
#pragma once

#include <algorithm>
#include <cmath>

#include "server/physics/params.h"

namespace kwsim::device {

struct ThermalState {
  double heat_N2s = 0.0;  // I²t above the continuous level, in N²·s
};

inline double ThermalCapacity_N2s(const physics::DeviceLimits& d) noexcept {
  const double f2 = d.peak_force_N * d.peak_force_N - d.continuous_force_N * d.continuous_force_N;
  return std::max(1e-9, f2 * d.peak_time_s);
}

// 0 cold … 1 at the thermal limit (ToolState/ServerStatus continuous_load).
inline double ThermalLoad(const physics::DeviceLimits& d, const ThermalState& s) noexcept {
  return std::clamp(s.heat_N2s / ThermalCapacity_N2s(d), 0.0, 1.0);
}

// The force the device may render now: the peak while cool, gliding to the
// continuous limit between derate_from and 1 of the load.
inline double ThermalAllowedForce_N(const physics::DeviceLimits& d, const ThermalState& s) noexcept {
  const double x = std::clamp((ThermalLoad(d, s) - d.derate_from) / std::max(1e-9, 1.0 - d.derate_from), 0.0, 1.0);
  const double smooth = x * x * (3.0 - 2.0 * x);
  return d.peak_force_N - (d.peak_force_N - d.continuous_force_N) * smooth;
}

// One tick with `rendered_force_N` (the magnitude sent to the device).
inline ThermalState ThermalStep(const physics::DeviceLimits& d, ThermalState s, double rendered_force_N,
                                double dt_s) noexcept {
  const double f = std::isfinite(rendered_force_N) ? rendered_force_N : 0.0;
  s.heat_N2s = std::clamp(s.heat_N2s + (f * f - d.continuous_force_N * d.continuous_force_N) * dt_s, 0.0,
                          ThermalCapacity_N2s(d));
  return s;
}

}  // namespace kwsim::device
