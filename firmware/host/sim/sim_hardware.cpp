#include "sim_hardware.h"

#include <math.h>
#include <time.h>

namespace gaitlab {

uint32_t SimHardware::micros() {
  if (manual_) return manual_now_;
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint32_t>(static_cast<uint64_t>(ts.tv_sec) * 1000000u + ts.tv_nsec / 1000);
}

void SimHardware::advance_to(uint32_t now_us) {
  manual_now_ = now_us;
  step_plant();
}

void SimHardware::step_plant() {
  uint32_t now = micros();
  if (!plant_started_) {
    plant_started_ = true;
    plant_now_ = now;
    return;
  }
  uint32_t dt_us = now - plant_now_;
  plant_now_ = now;
  // Sub-steps of at most 1 ms keep the contact model stable when the loop stalls.
  while (dt_us > 0) {
    uint32_t chunk = dt_us > 1000 ? 1000 : dt_us;
    integrate(chunk * 1e-6);
    dt_us -= chunk;
  }
}

void SimHardware::write_servo(int id, int degrees) {
  command_[id] = degrees;
  if (trace_) fprintf(trace_, "%u %d %d\n", static_cast<unsigned>(micros()), id, degrees);
}

// Left leg: servos 0-2, foot down when the knee (servo 1) is below 90 degrees; the right leg
// (3-5) is its mirror image. A foot on the ground swinging backwards pushes its wheel on.
void SimHardware::integrate(double dt) {
  double before[kServoCount];
  for (int id = 0; id < kServoCount; ++id) {
    before[id] = position_[id];
    double error = command_[id] - position_[id];
    double limit = kSlewDegPerS * dt;
    position_[id] += error > limit ? limit : error < -limit ? -limit : error;
  }
  const double sign[kEncoderCount] = {-1.0, 1.0};
  for (int leg = 0; leg < kEncoderCount; ++leg) {
    int hip = 3 * leg, knee = 3 * leg + 1;
    double lowered = sign[leg] < 0 ? 90.0 - position_[knee] : position_[knee] - 90.0;
    double contact = fmin(fmax(lowered / 30.0, 0.0), 1.0);
    double push = sign[leg] * (position_[hip] - before[hip]) * contact * kCountsPerDeg;
    speed_[leg] = dt > 0 ? push / dt : 0.0;
    wheel_[leg] += push;
  }
}

bool SimHardware::read_imu(ImuSample* out) {
  if (!imu_) return false;
  // Level on its wheels: gravity on z; the forward push shows up on x.
  out->accel_mg[0] = static_cast<int32_t>((speed_[0] + speed_[1]) * 0.01);
  out->accel_mg[1] = 0;
  out->accel_mg[2] = 1000;
  out->gyro_ddps[0] = out->gyro_ddps[1] = 0;
  out->gyro_ddps[2] = static_cast<int32_t>((speed_[1] - speed_[0]) * 0.05);
  return true;
}

}  // namespace gaitlab
