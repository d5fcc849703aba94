// Host stand-in for ESP32Encoder (quadrature counting in the ESP32's PCNT peripheral).
#pragma once

#include <stdint.h>

enum class puType { up, down, none };

class ESP32Encoder {
 public:
  static puType useInternalWeakPullResistors;
  void attachFullQuad(int a, int b) {
    a_ = a;
    b_ = b;
  }
  int64_t getCount() { return count_; }
  void clearCount() { count_ = 0; }
  void setCount(int64_t count) { count_ = count; }

 private:
  int a_ = -1, b_ = -1;
  int64_t count_ = 0;
};
