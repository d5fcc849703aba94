// Simulated board for the host build: servos slew towards their commands, the legs push the
// wheels when a foot is down, and the wheels turn the encoders.
#pragma once

#include <stdint.h>
#include <stdio.h>

#include <string>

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
  void set_board_id(const std::string& id) { board_id_ = id; }
  // The loop watchdog as the ESP32's task watchdog would see it: true once the loop has not fed
  // it for longer than its timeout (the simulator then restarts the firmware).
  bool loop_watchdog_expired() { return loop_armed_ && micros() - loop_fed_ > loop_timeout_us_; }
  uint32_t loop_watchdog_timeout_ms() const { return loop_timeout_us_ / 1000u; }

  uint32_t micros() override;
  void write_servo(int id, int degrees) override;
  void write_led(int id, bool on) override { led_[id] = on; }
  bool read_button(int id) override { return button_[id]; }
  int read_pot() override { return 128; }
  int32_t read_encoder(int id) override { return static_cast<int32_t>(wheel_[id]); }
  bool read_imu(ImuSample* out) override;
  bool imu_fitted() override { return imu_; }
  const char* board_id() override { return board_id_.c_str(); }
  void arm_loop_watchdog(uint32_t timeout_ms) override {
    loop_armed_ = true;
    loop_timeout_us_ = timeout_ms * 1000u;
    loop_fed_ = micros();
  }
  void feed_loop_watchdog() override { loop_fed_ = micros(); }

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
  std::string board_id_ = "sim000000001";
  bool loop_armed_ = false;
  uint32_t loop_timeout_us_ = 0;
  uint32_t loop_fed_ = 0;
  double position_[kServoCount] = {90, 160, 90, 90, 20, 90, 90, 90, 90, 90};
  int command_[kServoCount] = {90, 160, 90, 90, 20, 90, 90, 90, 90, 90};
  double wheel_[kEncoderCount] = {};
  double speed_[kEncoderCount] = {};
  bool led_[kLedCount] = {};
  bool button_[kButtonCount] = {};
};

}  // namespace gaitlab
