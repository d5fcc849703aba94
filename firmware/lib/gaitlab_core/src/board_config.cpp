#include "gaitlab/hal.h"

namespace gaitlab {

BoardConfig default_board_config() {
  static const uint8_t kRest[kServoCount] = {90, 160, 90, 90, 20, 90, 90, 90, 90, 90};
  BoardConfig config;
  for (int id = 0; id < kServoCount; ++id) {
    config.servo_min[id] = 0;
    config.servo_max[id] = 180;
    config.rest_pose[id] = kRest[id];
  }
  return config;
}

}  // namespace gaitlab
