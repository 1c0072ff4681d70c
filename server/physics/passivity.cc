#include "server/physics/passivity.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "server/physics/fixtures.h"

namespace kwsim::physics {
namespace {

double PortPower_W(const Wrench& w, const Twist& V_cp, const Twist& V_proxy) {
  return w.force_N.dot(V_cp.v_mps - V_proxy.v_mps) + w.torque_Nm.dot(V_cp.w_radps - V_proxy.w_radps);
}

// Below this relative speed (and angular speed) there is nothing to damp.
constexpr double kMinSpeed2_mps = 1e-12;
constexpr double kMinSpeed2_radps = 1e-10;

}  // namespace

void PassivityParams::ValidateOrThrow() const {
  const auto check = [](const char* field, double v) {
    if (!std::isfinite(v) || v < 0.0) {
      std::ostringstream msg;
      msg << "PassivityParams." << field << " must be finite and >= 0, got " << v;
      throw std::invalid_argument(msg.str());
    }
  };
  check("max_damping_Nspm", max_damping_Nspm);
  check("max_damping_Nmsprad", max_damping_Nmsprad);
}

PassivityState ObservePassivity(const PassivityState& s, const Wrench& held_W, const Twist& V_W_cp,
                                const Twist& V_W_proxy, double dt_s) noexcept {
  PassivityState n = s;
  const double p = PortPower_W(held_W, V_W_cp, V_W_proxy);
  if (!std::isfinite(p)) return n;
  // Power delivered to the user is F·v: what the simulation absorbs is −F·v.
  n.energy_J -= p * dt_s;
  n.min_energy_J = std::min(n.min_energy_J, n.energy_J);
  return n;
}

PassivityControl ControlPassivity(const PassivityParams& p, const PassivityState& s, const Wrench& w_W,
                                  const Twist& V_W_cp, const Twist& V_W_proxy, double dt_s) noexcept {
  PassivityControl r{w_W, s};
  r.state.last_alpha_Nspm = r.state.last_beta_Nmsprad = 0.0;
  if (!p.enabled || !AllFinite(w_W) || !(dt_s > 0.0)) return r;
  // Nothing rendered (Eq 1's free space): nothing to damp, and no force
  // the paper does not have.
  if (w_W.force_N.isZero(0.0) && w_W.torque_Nm.isZero(0.0)) return r;
  const double predicted_J = s.energy_J - PortPower_W(w_W, V_W_cp, V_W_proxy) * dt_s;
  if (!std::isfinite(predicted_J) || predicted_J >= 0.0) return r;
  double deficit_J = -predicted_J;
  const Vec3 v = V_W_cp.v_mps - V_W_proxy.v_mps;
  const Vec3 w = V_W_cp.w_radps - V_W_proxy.w_radps;
  const double v2 = v.squaredNorm(), w2 = w.squaredNorm();
  double alpha = 0.0, beta = 0.0;
  if (v2 > kMinSpeed2_mps) {
    alpha = std::min(p.max_damping_Nspm, deficit_J / (v2 * dt_s));
    deficit_J -= alpha * v2 * dt_s;
  }
  if (deficit_J > 0.0 && w2 > kMinSpeed2_radps) {
    beta = std::min(p.max_damping_Nmsprad, deficit_J / (w2 * dt_s));
    deficit_J -= beta * w2 * dt_s;
  }
  if (alpha <= 0.0 && beta <= 0.0) return r;
  r.wrench.force_N -= alpha * v;
  r.wrench.torque_Nm -= beta * w;
  r.state.dissipated_J += (alpha * v2 + beta * w2) * dt_s;
  r.state.last_alpha_Nspm = alpha;
  r.state.last_beta_Nmsprad = beta;
  r.state.max_alpha_Nspm = std::max(r.state.max_alpha_Nspm, alpha);
  ++r.state.active_ticks;
  return r;
}

Twist ProxyTwist(const Pose& X_W_prev, const Pose& X_W_now, double dt_s) noexcept {
  return {(X_W_now.p_m - X_W_prev.p_m) / dt_s, QuaternionError_rad(X_W_now.q, X_W_prev.q) / dt_s};
}

}  // namespace kwsim::physics
