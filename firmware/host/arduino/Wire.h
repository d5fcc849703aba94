// Host stand-in for the Arduino TwoWire (I2C) class; no device answers unless a test says so.
#pragma once

#include <stddef.h>
#include <stdint.h>

class TwoWire {
 public:
  bool begin(int sda, int scl) {
    sda_ = sda;
    scl_ = scl;
    return true;
  }
  void beginTransmission(uint8_t address) { address_ = address; }
  size_t write(uint8_t byte) {
    (void)byte;
    return 1;
  }
  uint8_t endTransmission(bool stop = true) {
    (void)stop;
    return device_present ? 0 : 2;  // 2: address not acknowledged
  }
  uint8_t requestFrom(uint8_t address, uint8_t count) {
    (void)address;
    pos_ = 0;
    return device_present ? count : 0;
  }
  int read() { return pos_ < sizeof registers ? registers[pos_++] : -1; }
  bool device_present = false;
  uint8_t registers[14] = {};

 private:
  int sda_ = -1, scl_ = -1;
  uint8_t address_ = 0;
  size_t pos_ = 0;
};

extern TwoWire Wire;
