// Host stand-in for ESP32Encoder (quadrature counting in the ESP32's PCNT peripheral).
#pragma once

#include <stdint.h>

#include <vector>

enum class puType { up, down, none };

class ESP32Encoder {
 public:
  static puType useInternalWeakPullResistors;
  void attachFullQuad(int a, int b) {
    a_ = a;
    b_ = b;
    pins().push_back(a);
    pins().push_back(b);
    attached().push_back(this);
  }
  // Every encoder attached, in order (host tests turn their wheels with setCount).
  static std::vector<ESP32Encoder*>& attached() {
    static std::vector<ESP32Encoder*> encoders;
    return encoders;
  }
  // Every pin an encoder was attached to (host tests).
  static std::vector<int>& pins() {
    static std::vector<int> attached;
    return attached;
  }
  int64_t getCount() { return count_; }
  void clearCount() { count_ = 0; }
  void setCount(int64_t count) { count_ = count; }

 private:
  int a_ = -1, b_ = -1;
  int64_t count_ = 0;
};
