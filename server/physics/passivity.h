// Time-domain passivity observer and controller (Hannaford & Ryu, IEEE TRO
// 2002) on the wrench the fixtures render: whatever a fixture does — a proxy
// re-initialised at a transition, an Eq 7 gain rising under load, the
// zero-order hold of a stiff spring — the energy the simulation hands to the
// user can never exceed what the user put in.
//
// The observed network is the virtual coupling between the handle (C) and
// the fixture's proxy: the port power is (F, T)·(V_cp − V_proxy), so a proxy
// moving on purpose (the Align wire guide of Eq 11, the bone following the
// tracked hand, the tip proxy advancing at Eq 12's feed) is accounted as the
// source it is and a proxy that jumps (its velocity is not credited in the
// tick it is re-initialised) is not. In Free the proxy is at rest: the whole
// contact world, body included, is observed.
//
//   Observer, each tick n (wrench W_{n−1} held over the last interval, the
//   velocities at its end):
//     E_n = E_{n−1} − W_{n−1} · (V_cp,n − V_proxy,n) dt        [J, ≥ 0 passive]
//   Controller, on the new wrench W_n before saturation: if the energy after
//   this tick, predicted with today's velocities, would be negative, add the
//   damping that brings it back to zero,
//     F += −α (v_cp − v_proxy),  α = min(α_max, deficit / (|v_rel|² dt)),
//   first in translation, the rest in rotation (β ≤ β_max).
//
// Thread: any (pure functions on plain values). Real-time safe: yes.
#pragma once

#include <cstdint>

#include "common/math/spatial.h"
#include "server/physics/params.h"

namespace kwsim::physics {

struct PassivityState {
  double energy_J = 0.0;       // E_n: energy absorbed from the user, net (observer)
  double min_energy_J = 0.0;   // lowest E_n observed (0 at start)
  double dissipated_J = 0.0;   // energy the controller's damping is predicted to take out
  uint64_t active_ticks = 0;   // ticks the controller added damping
  double last_alpha_Nspm = 0.0;     // the damping it added in the last tick
  double last_beta_Nmsprad = 0.0;
  double max_alpha_Nspm = 0.0;      // the most it ever added
};

// The observer's step: the wrench held over the last interval and the
// handle's and the proxy's twists at its end (both in W, about/at C).
PassivityState ObservePassivity(const PassivityState& s, const Wrench& held_W, const Twist& V_W_cp,
                                const Twist& V_W_proxy, double dt_s) noexcept;

struct PassivityControl {
  Wrench wrench;  // the wrench with the controller's damping added
  PassivityState state;
};

// The controller's step on the new wrench (unsaturated). A zero wrench (Eq 1)
// gets no damping; a non-finite one is returned unchanged (the saturation
// stage zeroes it).
PassivityControl ControlPassivity(const PassivityParams& p, const PassivityState& s, const Wrench& w_W,
                                  const Twist& V_W_cp, const Twist& V_W_proxy, double dt_s) noexcept;

// A proxy's twist from two consecutive poses (v = Δp/dt, ω = Eq 9's
// orientation error from the last to the new pose over dt).
Twist ProxyTwist(const Pose& X_W_prev, const Pose& X_W_now, double dt_s) noexcept;

}  // namespace kwsim::physics
