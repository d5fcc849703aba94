// The small hardware layer the portable firmware runs on: the ESP32 board (src/main.cpp),
// the host simulator (host/sim_hardware.h) and the unit tests each implement it.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "gaitlab/codec.h"

namespace gaitlab {

struct ImuSample {
  int32_t accel_mg[3];
  int32_t gyro_ddps[3];  // 0.1 deg/s
};

// Full-quadrature counting (both edges of both channels: no edge is missed) sees 4 edges a
// pulse; the host, its fitness (the report's alpha is set for 400 pulses a turn) and the
// simulators count pulses. Floor division, so a wheel that turns back crosses each pulse once.
inline int32_t pulses_of_edges(int64_t edges) {
  return static_cast<int32_t>(edges >= 0 ? edges / 4 : -((-edges + 3) / 4));
}

class Hardware {
 public:
  virtual ~Hardware() {}
  virtual uint32_t micros() = 0;  // wraps after ~71 minutes; all arithmetic is modular
  virtual void write_servo(int id, int degrees) = 0;
  virtual void write_led(int id, bool on) = 0;
  virtual bool read_button(int id) = 0;
  virtual int read_pot() = 0;                    // 0-255
  virtual int32_t read_encoder(int id) = 0;      // encoder pulses (400 a wheel turn): see pulses_of_edges
  virtual bool read_imu(ImuSample* out) = 0;     // false when no IMU is fitted
  virtual bool imu_fitted() = 0;
  // This board's identity, as the host files its calibrated limits under: the ESP32's factory
  // MAC (eFuse) as 12 hex digits; letters, digits, '-' and '_' only.
  virtual const char* board_id() = 0;
  // The loop watchdog (the ESP32's task watchdog on the loop task): armed once at boot, fed at
  // every loop pass; a pass that takes longer than the timeout restarts the board, which boots
  // into the rest pose. No-ops where there is no such watchdog.
  virtual void arm_loop_watchdog(uint32_t timeout_ms) { (void)timeout_ms; }
  virtual void feed_loop_watchdog() {}
};

// A serial port: USB or Bluetooth on the board, a pseudo-terminal on the host.
class Link : public Sink {
 public:
  virtual int read() = 0;  // next byte, or -1 when none is waiting (never blocks)
};

// Per-board settings: the servo limits the board enforces whatever the host sends (the host
// may narrow them at runtime with set_limits, never widen them past these), the rest pose
// (legs lifted, seed report section 7.3) and each servo's pulse widths at 0 and 180 degrees.
struct BoardConfig {
  uint8_t servo_min[kServoCount];
  uint8_t servo_max[kServoCount];
  uint8_t rest_pose[kServoCount];
  uint16_t pulse_min_us[kServoCount];  // pulse width commanding 0 degrees
  uint16_t pulse_max_us[kServoCount];  // pulse width commanding 180 degrees
};

// The seed report's robot: servos 0-2 are left.1-3, 3-5 right.1-3 (mounted mirror-image), 6-9
// spare mounts. Per-servo limits that keep the legs clear of the chassis, the ground under
// the robot and each other (derived from the leg geometry: benchmarks/servo_limits.py), the
// legs lifted at rest, and the HS-422/HS-645MG pulse widths. See board_config.cpp.
BoardConfig default_board_config();

}  // namespace gaitlab
