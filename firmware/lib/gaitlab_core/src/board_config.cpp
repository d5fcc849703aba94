#include "gaitlab/hal.h"

// The compiled servo limits, the same for every mount. A build whose legs cannot reach the
// full range narrows them here or with build flags (PlatformIO `build_flags =
// -DGAITLAB_SERVO_MIN_DEG=20 -DGAITLAB_SERVO_MAX_DEG=160`); per-mount limits go in
// default_board_config() below. The host narrows them further at runtime (set_limits), never
// past them.
#ifndef GAITLAB_SERVO_MIN_DEG
#define GAITLAB_SERVO_MIN_DEG 0
#endif
#ifndef GAITLAB_SERVO_MAX_DEG
#define GAITLAB_SERVO_MAX_DEG 180
#endif

namespace gaitlab {

namespace {

constexpr uint8_t kRest[kServoCount] = {90, 160, 90, 90, 20, 90, 90, 90, 90, 90};

constexpr bool rest_inside_limits() {
  for (int id = 0; id < kServoCount; ++id) {
    int rest = kRest[id];  // as int: with a 0 minimum the comparison is on a uint8_t otherwise
    if (rest < GAITLAB_SERVO_MIN_DEG || rest > GAITLAB_SERVO_MAX_DEG) return false;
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
    config.servo_min[id] = GAITLAB_SERVO_MIN_DEG;
    config.servo_max[id] = GAITLAB_SERVO_MAX_DEG;
    config.rest_pose[id] = kRest[id];
  }
  return config;
}

}  // namespace gaitlab
