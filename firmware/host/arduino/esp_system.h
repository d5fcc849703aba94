// Host stand-in for the ESP-IDF system calls src/main.cpp uses.
#pragma once

#include <stdint.h>

typedef enum { ESP_RST_UNKNOWN, ESP_RST_POWERON, ESP_RST_TASK_WDT } esp_reset_reason_t;

uint32_t esp_random();
esp_reset_reason_t esp_reset_reason();
