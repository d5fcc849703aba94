// Host stand-in for the Arduino-ESP32 Preferences (NVS key-value store in flash).
#pragma once

#include <stddef.h>
#include <string.h>

#include <map>
#include <string>

class Preferences {
 public:
  bool begin(const char* name, bool read_only) {
    name_ = name;
    (void)read_only;
    return true;
  }
  void end() {}
  size_t getString(const char* key, char* value, size_t max_len) {
    auto it = store().find(name_ + "/" + key);
    if (it == store().end() || max_len == 0) return 0;
    size_t n = it->second.size() < max_len - 1 ? it->second.size() : max_len - 1;
    memcpy(value, it->second.data(), n);
    value[n] = '\0';
    return n;
  }
  size_t putString(const char* key, const char* value) {
    store()[name_ + "/" + key] = value;
    return strlen(value);
  }
  // The flash, shared by every Preferences object (it survives a restart).
  static std::map<std::string, std::string>& store() {
    static std::map<std::string, std::string> flash;
    return flash;
  }

 private:
  std::string name_;
};
