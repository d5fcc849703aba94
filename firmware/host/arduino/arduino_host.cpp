#include "Arduino.h"
#include "ESP32Encoder.h"
#include "Wire.h"
#include "esp_system.h"
#include "esp_task_wdt.h"

HostSerial Serial;
EspClass ESP;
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

namespace host {
TaskWatchdog task_watchdog;
}  // namespace host

uint32_t esp_random() { return 4824913u; }  // a fixed draw, so the host tests know the PIN
esp_reset_reason_t esp_reset_reason() { return ESP_RST_POWERON; }

esp_err_t esp_task_wdt_init(uint32_t timeout_s, bool panic) {
  host::task_watchdog.timeout_s = timeout_s;
  host::task_watchdog.panic = panic;
  return ESP_OK;
}

esp_err_t esp_task_wdt_add(void* task) {
  host::task_watchdog.subscribed = task == nullptr;  // nullptr: the calling task (the loop task)
  return ESP_OK;
}

esp_err_t esp_task_wdt_reset() {
  ++host::task_watchdog.feeds;
  return ESP_OK;
}
