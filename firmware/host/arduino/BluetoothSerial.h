// Host stand-in for the Arduino-ESP32 BluetoothSerial (SPP) class.
#pragma once

#include <functional>
#include <string>

#include "Arduino.h"

class BluetoothSerial : public HostSerial {
 public:
  typedef std::function<void(uint32_t)> ConfirmRequestCb;
  bool begin(const char* name) {
    name_ = name;
    started() = this;
    return true;
  }
  // The port begun last (host tests reach the firmware's through it).
  static BluetoothSerial*& started() {
    static BluetoothSerial* port = nullptr;
    return port;
  }
  bool hasClient() { return true; }
  void enableSSP() { ssp_ = true; }
  bool setPin(const char* pin) {
    pin_ = pin;
    return true;
  }
  void onConfirmRequest(ConfirmRequestCb cb) { confirm_request_ = cb; }
  void confirmReply(bool confirm) { replies.push_back(confirm ? '1' : '0'); }
  std::string name_, pin_;
  bool ssp_ = false;
  ConfirmRequestCb confirm_request_;  // a test calls it as the Bluetooth stack would
  std::string replies;                // 1 accepted, 0 rejected, in order
};
