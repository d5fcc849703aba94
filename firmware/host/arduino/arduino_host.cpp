#include "Arduino.h"
#include "ESP32Encoder.h"
#include "Wire.h"

HostSerial Serial;
TwoWire Wire;
puType ESP32Encoder::useInternalWeakPullResistors = puType::none;

namespace {
unsigned long g_micros = 0;
int g_level[64] = {};
uint8_t g_mode[64] = {};
}  // namespace

void pinMode(uint8_t pin, uint8_t mode) { g_mode[pin % 64] = mode; }
void digitalWrite(uint8_t pin, uint8_t value) { g_level[pin % 64] = value; }
int digitalRead(uint8_t pin) { return g_level[pin % 64]; }
uint16_t analogRead(uint8_t pin) { return static_cast<uint16_t>(g_level[pin % 64]); }
unsigned long micros() { return g_micros; }
unsigned long millis() { return g_micros / 1000; }

namespace host {
void set_micros(unsigned long now) { g_micros = now; }
int pin_level(uint8_t pin) { return g_level[pin % 64]; }
uint8_t pin_mode(uint8_t pin) { return g_mode[pin % 64]; }
}  // namespace host
