// Host stand-in for the ESP-IDF 4.4 task watchdog API (Arduino-ESP32 core 2.0.x).
#pragma once

#include <stdint.h>

typedef int esp_err_t;
#define ESP_OK 0

esp_err_t esp_task_wdt_init(uint32_t timeout_s, bool panic);
esp_err_t esp_task_wdt_add(void* task);
esp_err_t esp_task_wdt_reset();

namespace host {
// What the firmware asked of the task watchdog: its timeout, whether it panics (restarts the
// board), whether the loop task was subscribed, and how often it was fed.
struct TaskWatchdog {
  uint32_t timeout_s = 0;
  bool panic = false;
  bool subscribed = false;
  unsigned long feeds = 0;
};
extern TaskWatchdog task_watchdog;
}  // namespace host
