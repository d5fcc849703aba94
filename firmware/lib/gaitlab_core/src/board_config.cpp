#include "gaitlab/hal.h"

// The board's compiled servo limits, rest pose and servo pulse widths.
//
// kMin/kMax keep the seed report's Lynxmotion legs clear of the chassis, the rear wheels and
// the ground under the robot: derived from the simulator's leg geometry by
// benchmarks/servo_limits.py (tests/firmware/test_default_limits.py checks that these and the
// host's robot.servo_min_deg/servo_max_deg defaults are what it computes). Servos 0-2 are
// left.1-3 (coxa, femur, tibia), 3-5 right.1-3 mounted mirror-image, 6-9 spare mounts (0-180).
// A build may narrow every servo further with build flags (PlatformIO `build_flags =
// -DGAITLAB_SERVO_MIN_DEG=20 -DGAITLAB_SERVO_MAX_DEG=160`); the host narrows them at runtime
// (set_limits, e.g. with a board's calibrated limits), never past them.
#ifndef GAITLAB_SERVO_MIN_DEG
#define GAITLAB_SERVO_MIN_DEG 0
#endif
#ifndef GAITLAB_SERVO_MAX_DEG
#define GAITLAB_SERVO_MAX_DEG 180
#endif

namespace gaitlab {

namespace {

// clang-format off
constexpr uint8_t kMin[kServoCount]  = {49,  59,  46,  0,   0,   0,   0,   0,   0,   0};
constexpr uint8_t kMax[kServoCount]  = {180, 180, 180, 131, 121, 134, 180, 180, 180, 180};
constexpr uint8_t kRest[kServoCount] = {90,  160, 90,  90,  20,  90,  90,  90,  90,  90};
// clang-format on

// Hitec HS-422 (joints 1 and 3) and HS-645MG (joint 2): 1500 us is the centre and 400 us of
// pulse travel turn the horn 45 degrees (both data sheets), so 0-180 degrees is 700-2300 us.
// The spare mounts get the same; change them here for other servos.
constexpr uint16_t kCentreUs = 1500;
constexpr uint16_t kHalfRangeUs = 800;  // 90 degrees at 400 us per 45

constexpr int narrowed_min(int id) { return kMin[id] > GAITLAB_SERVO_MIN_DEG ? kMin[id] : GAITLAB_SERVO_MIN_DEG; }
constexpr int narrowed_max(int id) { return kMax[id] < GAITLAB_SERVO_MAX_DEG ? kMax[id] : GAITLAB_SERVO_MAX_DEG; }

constexpr bool rest_inside_limits() {
  for (int id = 0; id < kServoCount; ++id) {
    if (kRest[id] < narrowed_min(id) || kRest[id] > narrowed_max(id)) return false;
  }
  return true;
}

static_assert(0 <= GAITLAB_SERVO_MIN_DEG && GAITLAB_SERVO_MIN_DEG <= GAITLAB_SERVO_MAX_DEG &&
                  GAITLAB_SERVO_MAX_DEG <= 180,
              "servo limits must satisfy 0 <= GAITLAB_SERVO_MIN_DEG <= GAITLAB_SERVO_MAX_DEG <= 180");
// go_rest() skips a servo whose rest angle it may not drive, so a build must not compile one.
static_assert(rest_inside_limits(), "every rest angle must lie inside the servo limits");

}  // namespace

BoardConfig default_board_config() {
  BoardConfig config;
  for (int id = 0; id < kServoCount; ++id) {
    config.servo_min[id] = static_cast<uint8_t>(narrowed_min(id));
    config.servo_max[id] = static_cast<uint8_t>(narrowed_max(id));
    config.rest_pose[id] = kRest[id];
    config.pulse_min_us[id] = kCentreUs - kHalfRangeUs;
    config.pulse_max_us[id] = kCentreUs + kHalfRangeUs;
  }
  return config;
}

}  // namespace gaitlab
