// Boundary validation of Command, DeviceInput and HandPose samples: every
// rejection names the field and the value.
#include "common/validate/validate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace kwsim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

kwsim_Command GoodCommand(kwsim_CommandKind kind) {
  kwsim_Command c{};
  std::snprintf(c.client_id, sizeof c.client_id, "gui-1");
  c.command_id = 1;
  c.kind = kind;
  c.wire_id = 2;
  c.wire_instance = 1;
  std::snprintf(c.text, sizeof c.text, "default");
  return c;
}

kwsim_DeviceInput GoodDevice() {
  kwsim_DeviceInput d{};
  std::snprintf(d.device_id, sizeof d.device_id, "remote");
  d.pose.orientation = {1, 0, 0, 0};
  d.pose.position_m = {0.01, 0.02, 0.03};
  d.drill_rpm = 1500;
  return d;
}

// Expects a rejection whose message contains every fragment.
void ExpectRejected(const ValidationError& e, std::initializer_list<const char*> fragments) {
  ASSERT_TRUE(e.has_value()) << "expected a rejection";
  for (const char* f : fragments) EXPECT_NE(e->find(f), std::string::npos) << "'" << f << "' not in: " << *e;
}

TEST(ValidateCommand, AcceptsEveryWellFormedKind) {
  for (auto kind : {kwsim_COMMAND_SELECT_WIRE, kwsim_COMMAND_ALIGN_WIRE, kwsim_COMMAND_XRAY_SHOT, kwsim_COMMAND_RESET,
                    kwsim_COMMAND_LOAD_SCENARIO, kwsim_COMMAND_FLUORO_PEDAL}) {
    EXPECT_FALSE(ValidateCommand(GoodCommand(kind)).has_value()) << *ValidateCommand(GoodCommand(kind));
  }
  auto c = GoodCommand(kwsim_COMMAND_SET_PARAMETER);
  std::snprintf(c.text, sizeof c.text, "thrust_scale");
  c.value = 2.0;
  EXPECT_FALSE(ValidateCommand(c).has_value());
}

TEST(ValidateCommand, RejectsUnknownKindNamingTheValue) {
  auto c = GoodCommand(kwsim_COMMAND_RESET);
  const int bad_kind = 42;  // as a peer could send it: raw bytes, not a C++ enum value
  std::memcpy(&c.kind, &bad_kind, sizeof bad_kind);
  ExpectRejected(ValidateCommand(c), {"Command.kind", "42"});
}

TEST(ValidateCommand, RejectsOutOfRangeAndNonFiniteParameters) {
  auto c = GoodCommand(kwsim_COMMAND_SET_PARAMETER);
  std::snprintf(c.text, sizeof c.text, "thrust_scale");
  c.value = 9.0;
  ExpectRejected(ValidateCommand(c), {"Command.value", "thrust_scale", "9", "[0.5, 5]"});
  c.value = kNaN;
  ExpectRejected(ValidateCommand(c), {"Command.value", "not a finite number"});
  c.value = kInf;
  ExpectRejected(ValidateCommand(c), {"Command.value", "inf"});
  std::snprintf(c.text, sizeof c.text, "warp_factor");
  c.value = 1.0;
  ExpectRejected(ValidateCommand(c), {"Command.text", "unknown parameter", "warp_factor"});
}

TEST(ValidateCommand, RejectsBadWireAndXrayFields) {
  auto c = GoodCommand(kwsim_COMMAND_SELECT_WIRE);
  c.wire_id = 0;
  ExpectRejected(ValidateCommand(c), {"Command.wire_id", "0"});
  c.wire_id = 65;
  ExpectRejected(ValidateCommand(c), {"Command.wire_id", "65"});
  c = GoodCommand(kwsim_COMMAND_ALIGN_WIRE);
  c.wire_instance = 0;  // "the last discarded wire"
  EXPECT_FALSE(ValidateCommand(c).has_value());
  c = GoodCommand(kwsim_COMMAND_XRAY_SHOT);
  const int bad_view = 9;
  std::memcpy(&c.xray_view, &bad_view, sizeof bad_view);
  ExpectRejected(ValidateCommand(c), {"Command.xray_view", "9"});
  c.xray_view = kwsim_XRAY_CUSTOM;
  c.carm_angles_rad[0] = 4.0;
  ExpectRejected(ValidateCommand(c), {"Command.carm_angles_rad[0]", "4"});
  c = GoodCommand(kwsim_COMMAND_FLUORO_PEDAL);
  c.value = 0.5;
  ExpectRejected(ValidateCommand(c), {"Command.value", "0.5", "FLUORO_PEDAL"});
  c = GoodCommand(kwsim_COMMAND_LOAD_SCENARIO);
  c.text[0] = '\0';
  ExpectRejected(ValidateCommand(c), {"Command.text", "empty"});
  // EXPORT_VOLUME: value 0..3 (bit 0 density, bit 1 uncompressed).
  for (double v : {0.0, 1.0, 2.0, 3.0}) {
    c = GoodCommand(kwsim_COMMAND_EXPORT_VOLUME);
    c.value = v;
    EXPECT_FALSE(ValidateCommand(c).has_value()) << v;
  }
  for (double v : {-1.0, 0.5, 4.0, std::nan("")}) {
    c = GoodCommand(kwsim_COMMAND_EXPORT_VOLUME);
    c.value = v;
    ExpectRejected(ValidateCommand(c), {"Command.value", "EXPORT_VOLUME"});
  }
}

TEST(ValidateCommand, RejectsUnterminatedOrEmptyStrings) {
  auto c = GoodCommand(kwsim_COMMAND_RESET);
  std::memset(c.client_id, 'x', sizeof c.client_id);
  ExpectRejected(ValidateCommand(c), {"Command.client_id", "NUL"});
  c = GoodCommand(kwsim_COMMAND_RESET);
  c.client_id[0] = '\0';
  ExpectRejected(ValidateCommand(c), {"Command.client_id", "empty"});
}

TEST(ValidateDeviceInput, AcceptsAWellFormedSample) { EXPECT_FALSE(ValidateDeviceInput(GoodDevice()).has_value()); }

TEST(ValidateDeviceInput, RejectsNonFinitePoseNamingTheComponent) {
  auto d = GoodDevice();
  d.pose.position_m.y = kNaN;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.pose.position_m.y", "nan"});
  d = GoodDevice();
  d.pose.orientation.z = kInf;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.pose.orientation.z", "inf"});
}

TEST(ValidateDeviceInput, RejectsUnnormalisedQuaternionAndFarPositions) {
  auto d = GoodDevice();
  d.pose.orientation = {2, 0, 0, 0};
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.pose.orientation", "norm 2"});
  d = GoodDevice();
  d.pose.position_m.x = 50;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.pose.position_m", "50"});
}

TEST(ValidateDeviceInput, RejectsExcessiveVelocitiesAndRpm) {
  auto d = GoodDevice();
  d.velocity_mps.z = 11;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.velocity_mps", "11"});
  d = GoodDevice();
  d.angular_velocity_radps.x = -kInf;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.angular_velocity_radps.x"});
  d = GoodDevice();
  d.drill_rpm = -5;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.drill_rpm", "-5"});
  d.drill_rpm = 1e6;
  ExpectRejected(ValidateDeviceInput(d), {"DeviceInput.drill_rpm", "1e+06"});
}

TEST(ValidateHandPose, RejectsNonFiniteAndBadResidual) {
  kwsim_HandPose h{};
  std::snprintf(h.marker_set, sizeof h.marker_set, "hand");
  h.pose.orientation = {1, 0, 0, 0};
  EXPECT_FALSE(ValidateHandPose(h).has_value());
  h.pose.position_m.x = kNaN;
  ExpectRejected(ValidateHandPose(h), {"HandPose.pose.position_m.x"});
  h.pose.position_m.x = 0;
  h.residual_m = -1;
  ExpectRejected(ValidateHandPose(h), {"HandPose.residual_m", "-1"});
}

TEST(ParameterSpecs, EveryParameterHasARangeAndUnit) {
  size_t n = 0;
  const ParameterSpec* specs = ParameterSpecs(&n);
  ASSERT_GT(n, 5u);
  for (size_t i = 0; i < n; ++i) {
    EXPECT_LT(specs[i].min, specs[i].max) << specs[i].name;
    EXPECT_EQ(FindParameter(specs[i].name), &specs[i]);
  }
  EXPECT_EQ(FindParameter("nope"), nullptr);
}

}  // namespace
}  // namespace kwsim
