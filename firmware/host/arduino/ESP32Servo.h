// Host stand-in for ESP32Servo (LEDC-based servo pulses).
#pragma once

#include <map>
#include <utility>

#include "Arduino.h"

class ESP32PWM {
 public:
  static void allocateTimer(int timer) { (void)timer; }
};

class Servo {
 public:
  void setPeriodHertz(int hz) { hz_ = hz; }
  int attach(int pin, int min_us, int max_us) {
    pin_ = pin;
    min_us_ = min_us;
    max_us_ = max_us;
    attached()[pin] = {min_us, max_us};
    return 1;
  }
  // Pulse widths (us at 0 and 180 degrees) of every servo attached, by pin (host tests).
  static std::map<int, std::pair<int, int>>& attached() {
    static std::map<int, std::pair<int, int>> pins;
    return pins;
  }
  void write(int degrees) { degrees_ = degrees; }
  int read() const { return degrees_; }
  int pin() const { return pin_; }

 private:
  int hz_ = 50, pin_ = -1, min_us_ = 544, max_us_ = 2400, degrees_ = -1;
};
