// Simulated board for the host build: servos slew towards their commands, the legs push the
// wheels when a foot is down, and the wheels turn the encoders.
#pragma once

#include <stdint.h>
#include <stdio.h>

#include "gaitlab/hal.h"

namespace gaitlab {

class SimHardware : public Hardware {
 public:
  static constexpr double kSlewDegPerS = 375.0;    // Hitec HS-422: 0.16 s per 60 degrees
  static constexpr double kCountsPerDeg = 2.0;     // wheel counts per degree of hip swing on the ground

  explicit SimHardware(bool imu = true) : imu_(imu) {}

  // Drive the clock by hand (tests) instead of the monotonic clock (the pty simulator).
  void set_manual_clock(bool manual) { manual_ = manual; }
  void advance_to(uint32_t now_us);
  // Move the plant up to the current time; the simulator calls this every loop.
  void step_plant();
  void trace_to(FILE* file) { trace_ = file; }

  uint32_t micros() override;
  void write_servo(int id, int degrees) override;
  void write_led(int id, bool on) override { led_[id] = on; }
  bool read_button(int id) override { return button_[id]; }
  int read_pot() override { return 128; }
  int32_t read_encoder(int id) override { return static_cast<int32_t>(wheel_[id]); }
  bool read_imu(ImuSample* out) override;
  bool imu_fitted() override { return imu_; }

  double position(int id) const { return position_[id]; }
  int command(int id) const { return command_[id]; }
  bool led(int id) const { return led_[id]; }
  void press(int id, bool down) { button_[id] = down; }

 private:
  void integrate(double dt);

  bool imu_;
  bool manual_ = false;
  uint32_t manual_now_ = 0;
  uint32_t plant_now_ = 0;
  bool plant_started_ = false;
  FILE* trace_ = nullptr;
  double position_[kServoCount] = {90, 160, 90, 90, 20, 90, 90, 90, 90, 90};
  int command_[kServoCount] = {90, 160, 90, 90, 20, 90, 90, 90, 90, 90};
  double wheel_[kEncoderCount] = {};
  double speed_[kEncoderCount] = {};
  bool led_[kLedCount] = {};
  bool button_[kButtonCount] = {};
};

}  // namespace gaitlab
