// Host stand-in for the few Arduino-ESP32 calls src/main.cpp uses, so the ESP32 entry file
// compiles, links and runs on every CI machine. Not an emulator: pins are plain arrays.
#pragma once

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include <string>

#define HIGH 1
#define LOW 0
#define INPUT 0x01
#define OUTPUT 0x03

void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t value);
int digitalRead(uint8_t pin);
uint16_t analogRead(uint8_t pin);
unsigned long micros();
unsigned long millis();

class Stream {
 public:
  virtual ~Stream() {}
  virtual int available() = 0;
  virtual int read() = 0;
  virtual size_t write(const uint8_t* data, size_t size) = 0;
};

// A serial port whose input tests fill and whose output tests read.
class HostSerial : public Stream {
 public:
  void begin(unsigned long baud) { baud_ = baud; }
  int available() override { return static_cast<int>(input.size() - pos_); }
  int read() override { return pos_ < input.size() ? static_cast<uint8_t>(input[pos_++]) : -1; }
  size_t write(const uint8_t* data, size_t size) override {
    output.append(reinterpret_cast<const char*>(data), size);
    return size;
  }
  unsigned long baud() const { return baud_; }
  std::string input, output;

 private:
  size_t pos_ = 0;
  unsigned long baud_ = 0;
};

extern HostSerial Serial;

// The chip: its factory MAC from eFuse.
class EspClass {
 public:
  uint64_t getEfuseMac() { return efuse_mac; }
  uint64_t efuse_mac = 0x0000c4b2a1286f24ull;  // MAC 24:6f:28:a1:b2:c4, stored low byte first
};

extern EspClass ESP;

// Host-side hooks for tests.
namespace host {
void set_micros(unsigned long now);
int pin_level(uint8_t pin);
uint8_t pin_mode(uint8_t pin);
}  // namespace host
