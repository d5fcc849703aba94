// Host stand-in for the Arduino-ESP32 BluetoothSerial (SPP) class.
#pragma once

#include "Arduino.h"

class BluetoothSerial : public HostSerial {
 public:
  bool begin(const char* name) {
    name_ = name;
    return true;
  }
  bool hasClient() { return true; }
  std::string name_;
};
